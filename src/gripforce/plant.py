"""The gripper-sensor-workpiece plant (spec §2): state space, transfer function, ZOH discretisation.

State ``x_p = [x_r, x_w, dx_r/dt, dx_w/dt]`` [m, m, m/s, m/s], input ``u`` [V], output ``y = F`` [N].
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property
from typing import TYPE_CHECKING, Any

import numba
import numpy as np

from gripforce.params import SOFT, Gripper, Workpiece

if TYPE_CHECKING:
    import control

__all__ = ["Plant", "expm", "hold_weights", "impedance_tf", "zoh", "zoh_foh"]

# Coefficients of the [13/13] Pade approximant of exp (Higham 2005, "The scaling and squaring method for the
# matrix exponential revisited", SIAM J. Matrix Anal. Appl. 26(4)), and the bound on the scaled matrix below
# which it is accurate to double precision.
_PADE13 = (64764752532480000.0, 32382376266240000.0, 7771770303897600.0, 1187353796428800.0, 129060195264000.0,
           10559470521600.0, 670442572800.0, 33522128640.0, 1323241920.0, 40840800.0, 960960.0, 16380.0, 182.0, 1.0)
_THETA13 = 4.25  # for the scaling from ||M^k||^(1/k) (Al-Mohy and Higham 2009)


@numba.njit(cache=True)
def _matmul(A: np.ndarray, B: np.ndarray, out: np.ndarray) -> None:
    # Explicit loops, not BLAS: see expm.
    n = A.shape[0]
    m = B.shape[1]
    for i in range(n):
        for j in range(m):
            acc = 0.0
            for k in range(n):
                acc += A[i, k] * B[k, j]
            out[i, j] = acc


@numba.njit(cache=True)
def _solve(P: np.ndarray, Q: np.ndarray) -> np.ndarray:
    """``P^-1 Q`` by Gaussian elimination with partial pivoting (P and Q are overwritten)."""
    n = P.shape[0]
    for c in range(n):
        piv = c
        for r in range(c + 1, n):
            if abs(P[r, c]) > abs(P[piv, c]):
                piv = r
        if piv != c:
            for j in range(n):
                P[c, j], P[piv, j] = P[piv, j], P[c, j]
                Q[c, j], Q[piv, j] = Q[piv, j], Q[c, j]
        for r in range(c + 1, n):
            f = P[r, c] / P[c, c]
            if f != 0.0:
                for j in range(c, n):
                    P[r, j] -= f * P[c, j]
                for j in range(n):
                    Q[r, j] -= f * Q[c, j]
    for c in range(n - 1, -1, -1):
        for j in range(n):
            acc = Q[c, j]
            for k in range(c + 1, n):
                acc -= P[c, k] * Q[k, j]
            Q[c, j] = acc / P[c, c]
    return Q


@numba.njit(cache=True)
def _norm1(A: np.ndarray) -> float:
    norm = 0.0
    for j in range(A.shape[1]):
        col = 0.0
        for i in range(A.shape[0]):
            col += abs(A[i, j])
        norm = max(norm, col)
    return norm


@numba.njit(cache=True)
def _expm(M: np.ndarray) -> np.ndarray:
    n = M.shape[0]
    M2 = np.empty((n, n))
    M4 = np.empty((n, n))
    M6 = np.empty((n, n))
    M8 = np.empty((n, n))
    M10 = np.empty((n, n))
    _matmul(M, M, M2)
    _matmul(M2, M2, M4)
    _matmul(M2, M4, M6)
    _matmul(M4, M4, M8)
    _matmul(M4, M6, M10)
    # Scaling from ||M^k||^(1/k) rather than ||M||: the plant's matrices are far from normal (||M|| overstates
    # their growth by orders of magnitude), and every needless squaring doubles the rounding error
    # (Al-Mohy and Higham 2009, "A new scaling and squaring algorithm for the matrix exponential").
    d6 = _norm1(M6) ** (1.0 / 6.0)
    d8 = _norm1(M8) ** (1.0 / 8.0)
    d10 = _norm1(M10) ** (1.0 / 10.0)
    eta = min(max(d6, d8), max(d8, d10))
    if not math.isfinite(eta):  # the powers overflowed: beyond double range (the wrapper raises)
        return np.full((n, n), np.nan)
    s = 0
    while eta > _THETA13:
        eta *= 0.5
        s += 1
    # Scaled powers; 2^-s is exact.
    c = 0.5**s
    A = M * c
    A2 = M2 * c**2
    A4 = M4 * c**4
    A6 = M6 * c**6
    b = _PADE13
    W = np.empty((n, n))  # the odd part before the last multiplication by A
    Z = np.empty((n, n))
    V = np.empty((n, n))
    for i in range(n):
        for j in range(n):
            W[i, j] = b[13] * A6[i, j] + b[11] * A4[i, j] + b[9] * A2[i, j]
            Z[i, j] = b[12] * A6[i, j] + b[10] * A4[i, j] + b[8] * A2[i, j]
    T = np.empty((n, n))
    _matmul(A6, W, T)
    for i in range(n):
        for j in range(n):
            W[i, j] = T[i, j] + b[7] * A6[i, j] + b[5] * A4[i, j] + b[3] * A2[i, j] + (b[1] if i == j else 0.0)
    U = np.empty((n, n))
    _matmul(A, W, U)
    _matmul(A6, Z, V)
    for i in range(n):
        for j in range(n):
            V[i, j] += b[6] * A6[i, j] + b[4] * A4[i, j] + b[2] * A2[i, j] + (b[0] if i == j else 0.0)
    # E = (V - U)^-1 (V + U); the two commute, so solve the transposed system: row pivoting on (V - U)^T (a
    # division from the right) keeps the small entries of the plant's E accurate where pivoting on V - U
    # lost up to 1e-7 of them relative to scipy.
    E = _solve((V - U).T.copy(), (V + U).T.copy()).T.copy()
    for _ in range(s):
        _matmul(E, E, T)
        E, T = T, E
    return E


def expm(M: np.ndarray) -> np.ndarray:
    """Matrix exponential of a small square matrix: [13/13] Pade approximant with scaling and squaring.

    For the plant's few-state matrices, compiled and free of BLAS and LAPACK: ``scipy.linalg.expm`` enters
    OpenBLAS, whose worker threads then wake and busy-wait on the cores the simulation kernels run on (a
    256-case batch run next to another thread's set-up took up to 1.9x as long).
    """
    if np.iscomplexobj(M):
        raise ValueError("expm takes a real matrix")
    M = np.ascontiguousarray(M, dtype=np.float64)
    if M.ndim != 2 or M.shape[0] != M.shape[1]:
        raise ValueError(f"expm needs a square matrix, got shape {M.shape}")
    if not np.all(np.isfinite(M)):
        raise ValueError("expm needs a finite matrix")
    E = _expm(M)
    if not np.all(np.isfinite(E)):
        raise ValueError(f"expm failed for this matrix (1-norm {np.abs(M).sum(axis=0).max():.3g}): its powers or "
                         "its exponential overflow double precision")
    return E


def zoh(A: np.ndarray, B: np.ndarray, Ts: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact zero-order-hold discretisation ``(Ad, Bd)`` of ``dx/dt = A x + B u`` at period ``Ts`` [s].

    ``B`` may be a vector or a matrix; ``Bd`` has the same shape.
    """
    A = np.asarray(A, dtype=float)
    B = np.asarray(B, dtype=float)
    b2 = B.reshape(A.shape[0], -1)
    n, m = b2.shape
    big = np.zeros((n + m, n + m))
    big[:n, :n] = A * Ts
    big[:n, n:] = b2 * Ts
    e = expm(big)
    return e[:n, :n], e[:n, n:].reshape(B.shape)


def hold_weights(A: np.ndarray, B: np.ndarray, Ts: float) -> tuple[np.ndarray, ...]:
    """Exact one-period responses of ``dx/dt = A x + B u`` (``B`` a vector) to polynomial inputs.

    Returns ``(Ad, G0, G1, Gc)`` such that, for ``u`` the straight line through ``u[k]`` and ``u[k+1]`` minus
    the parabola ``c tau (Ts - tau) / 2`` (``c`` being the curvature of ``u`` on the interval),
    ``x[k+1] = Ad x[k] + G0 u[k] + G1 u[k+1] + Gc c``. With ``c = 0`` this is the first-order hold.
    """
    A = np.asarray(A, dtype=float)
    b = np.asarray(B, dtype=float).reshape(-1)
    n = A.shape[0]
    # Scaled time sigma = tau/Ts on [0, 1]; p2 = sigma^2, p1 = sigma, p0 = 1 are generated by the chain.
    big = np.zeros((n + 3, n + 3))
    big[:n, :n] = A * Ts
    big[:n, n] = b * Ts
    big[n, n + 1] = 2.0
    big[n + 1, n + 2] = 1.0
    e = expm(big)
    ad = e[:n, :n]
    g_const = e[:n, n]  # input 1
    g_lin = e[:n, n + 1] / 2.0  # input sigma
    g_quad = e[:n, n + 2]  # input sigma^2
    g1 = g_lin
    g0 = g_const - g_lin
    # tau (Ts - tau) = Ts^2 (sigma - sigma^2)
    gc = -0.5 * Ts**2 * (g_lin - g_quad)
    return ad, g0, g1, gc


def zoh_foh(A: np.ndarray, B: np.ndarray, Ts: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Exact discretisation for an input that is linear between samples (first-order hold).

    Returns ``(Ad, G0, G1)`` such that ``x[k+1] = Ad x[k] + G0 u[k] + G1 u[k+1]`` when ``u`` is the
    straight line through ``u[k]`` and ``u[k+1]``. ``B`` is a vector (one input).
    """
    ad, g0, g1, _ = hold_weights(A, B, Ts)
    return ad, g0, g1


@dataclass(frozen=True, kw_only=True)
class Plant:
    """The linear plant for one gripper and one workpiece.

    Parameters
    ----------
    gripper : Gripper
        Known gripper and sensor parameters.
    workpiece : Workpiece
        The (in practice unknown) workpiece.
    """

    gripper: Gripper = field(default_factory=Gripper)
    workpiece: Workpiece = SOFT

    @cached_property
    def matrices(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(A_p, B_p, C_p)``, with ``B_p`` and ``C_p`` as 1-D arrays of length 4."""
        g, w = self.gripper, self.workpiece
        a0 = g.n**2 * g.J_m + g.r**2 * g.m_r
        a1 = -(g.r**2) * g.k_s / a0
        a2 = g.r**2 * g.k_s / a0
        a3 = -(g.n**2 * g.k_e * g.k_t + g.R_a * g.n**2 * g.B_m + g.R_a * g.r**2 * (g.b_r + g.b_s)) / (g.R_a * a0)
        a4 = g.r**2 * g.b_s / a0
        a5 = g.k_s / w.m_w
        a6 = -(g.k_s + w.k_w) / w.m_w
        a7 = g.b_s / w.m_w
        a8 = -(g.b_s + w.b_w) / w.m_w
        b = g.A_m * g.r * g.n * g.k_t / (g.R_a * a0)
        A = np.array([[0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0], [a1, a2, a3, a4], [a5, a6, a7, a8]])
        B = np.array([0.0, 0.0, b, 0.0])
        C = np.array([g.k_s, -g.k_s, g.b_s, -g.b_s])
        for arr in (A, B, C):
            arr.setflags(write=False)
        return A, B, C

    @property
    def A(self) -> np.ndarray:
        return self.matrices[0]

    @property
    def B(self) -> np.ndarray:
        return self.matrices[1]

    @property
    def C(self) -> np.ndarray:
        return self.matrices[2]

    # Lumped quantities, re-exported for convenience.
    @property
    def M(self) -> float:
        """Lumped finger mass [kg]."""
        return self.gripper.M

    @property
    def B_lumped(self) -> float:
        """Lumped finger damping [N*s/m]."""
        return self.gripper.B

    @property
    def K_u(self) -> float:
        """Stall force per volt [N/V]."""
        return self.gripper.K_u

    @cached_property
    def tf(self) -> tuple[np.ndarray, np.ndarray]:
        """``(num, den)`` of ``G(s) = F(s)/u(s)``: num has 4 coefficients (s^3 first), den 5 and is monic.

        Computed from the lumped impedances (spec §2), which are affine in the workpiece.
        """
        num_raw, den_raw = impedance_tf(self.gripper, self.workpiece)
        lead = den_raw[0]
        return num_raw / lead, den_raw / lead

    @property
    def poles(self) -> np.ndarray:
        """Plant poles [rad/s], sorted by real part, descending."""
        p = np.linalg.eigvals(self.A)
        return p[np.lexsort((p.imag, -p.real))]

    @property
    def zeros(self) -> np.ndarray:
        """Transmission zeros [rad/s], sorted by real part, descending."""
        z = np.roots(self.tf[0])
        return z[np.lexsort((z.imag, -z.real))]

    @property
    def dc_gain(self) -> float:
        """``G(0)`` [N/V]; equals ``K_u`` for every workpiece."""
        A, B, C = self.matrices
        return float(-C @ np.linalg.solve(A, B))

    @property
    def hf_gain(self) -> float:
        """First Markov parameter ``C_p B_p`` [N/(V*s)]; equals ``K_u b_s / M``."""
        return float(self.C @ self.B)

    def discretize(self, Ts: float) -> tuple[np.ndarray, np.ndarray]:
        """Exact zero-order-hold ``(Ad, Bd)`` at sample period ``Ts`` [s]."""
        if isinstance(Ts, bool) or not (isinstance(Ts, (int, float)) and np.isfinite(Ts) and Ts > 0):
            from gripforce.errors import ParameterError

            raise ParameterError("Ts", Ts, "(0, inf) s")
        return zoh(self.A, self.B, float(Ts))

    def to_statespace(self) -> control.StateSpace:
        """The plant as a ``control.StateSpace`` (requires the optional ``control`` package)."""
        import control

        A, B, C = self.matrices
        return control.ss(A, B.reshape(4, 1), C.reshape(1, 4), np.zeros((1, 1)))

    def summary(self) -> dict[str, Any]:
        """A JSON-ready summary of the model (the ``gripforce plant --json`` contract, less ``canonical``)."""
        num, den = self.tf
        return {
            "A": self.A.tolist(),
            "B": self.B.tolist(),
            "C": self.C.tolist(),
            "num": num.tolist(),
            "den": den.tolist(),
            "poles": [[float(p.real), float(p.imag)] for p in self.poles],
            "zeros": [[float(z.real), float(z.imag)] for z in self.zeros],
            "dc_gain": self.dc_gain,
            "hf_gain": self.hf_gain,
            "M": self.M,
            "B_lumped": self.B_lumped,
            "K_u": self.K_u,
        }


def impedance_tf(gripper: Gripper, workpiece: Workpiece) -> tuple[np.ndarray, np.ndarray]:
    """Unnormalised ``(num, den)`` of G from the lumped impedances (spec §2).

    ``num = K_u Z_w Z_s`` (degree 3) and ``den = (M s^2 + B s)(Z_w + Z_s) + Z_w Z_s`` (degree 4); both are
    affine in ``(m_w, b_w, k_w)``.
    """
    g, w = gripper, workpiece
    zs = np.array([g.b_s, g.k_s])
    zw = np.array([w.m_w, w.b_w, w.k_w])
    robot = np.array([g.M, g.B, 0.0])
    zwzs = np.polymul(zw, zs)
    den = np.polyadd(np.polymul(robot, np.polyadd(zw, zs)), zwzs)
    num = g.K_u * zwzs
    return num, den
