"""The sampled-data models that :mod:`gripforce.calibration` fits, in lumped gripper parameters.

Two experiments, each an exact zero-order-hold discretisation (:func:`gripforce.plant.zoh`) of a linear
model:

- **contact**: the finger squeezes a workpiece ``(k_w, b_w, m_w)`` through the sensor; the output is the
  sensor force [N]. Without armature inductance this is spec §2 with states ``[x_r, x_w, v_r, v_w]``; with
  it, spec §8 in contact (gap 0), with the current as a fifth state.
- **free**: the finger moves in free space (no force); the output is the encoder position [m]. States
  ``[x_r, v_r]``, or ``[x_r, v_r, f_i]`` with inductance.

With inductance the current ``i`` is carried as the motor force ``f_i = (n k_t / r) i`` [N], so that the model
needs only the lumped parameters and two more numbers: the electrical time constant ``tau_e = L_a / R_a`` and
the share ``phi`` of the lumped damping ``B`` that is back-EMF, ``B_e = (n/r)^2 k_t k_e / R_a = phi B``. From
spec §8, ``L_a di/dt = A_m u - R_a i - k_e (n/r) v_r`` times ``n k_t / (r R_a)`` gives
``tau_e df_i/dt = K_u u - f_i - B_e v_r``, and ``M dv_r/dt = f_i - (1 - phi) B v_r - F``. As ``tau_e -> 0`` it
is the model without inductance. This in-contact form is written here on its own, apart from the full hybrid
plant (contact, release, current limit), to be reconciled with it.
"""

from __future__ import annotations

import math

import numba
import numpy as np
from scipy import stats

from gripforce.plant import zoh

__all__ = ["contact_model", "free_model", "ljung_box", "projected_residual", "responses"]


def contact_model(M: float, B: float, K_u: float, k_s: float, b_s: float, k_w: float, b_w: float, m_w: float,
                  tau_e: float = 0.0, phi: float = 0.0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(A, B_u, C)`` of the in-contact plant; output the sensor force [N].

    Parameters
    ----------
    M, B, K_u, k_s, b_s : float
        Lumped mass [kg], damping [N*s/m], stall force per volt [N/V], sensor stiffness [N/m] and damping
        [N*s/m] (spec §2).
    k_w, b_w, m_w : float
        The workpiece [N/m], [N*s/m], [kg].
    tau_e : float
        ``L_a / R_a`` [s]; 0 for no inductance (4 states), else 5 states with the motor force last.
    phi : float
        Back-EMF share of ``B`` (used only when ``tau_e > 0``).
    """
    if tau_e == 0.0:
        A = np.array([[0.0, 0.0, 1.0, 0.0],
                      [0.0, 0.0, 0.0, 1.0],
                      [-k_s / M, k_s / M, -(B + b_s) / M, b_s / M],
                      [k_s / m_w, -(k_s + k_w) / m_w, b_s / m_w, -(b_s + b_w) / m_w]])
        return A, np.array([0.0, 0.0, K_u / M, 0.0]), np.array([k_s, -k_s, b_s, -b_s])
    B_mech, B_e = (1.0 - phi) * B, phi * B
    A = np.array([[0.0, 0.0, 1.0, 0.0, 0.0],
                  [0.0, 0.0, 0.0, 1.0, 0.0],
                  [-k_s / M, k_s / M, -(B_mech + b_s) / M, b_s / M, 1.0 / M],
                  [k_s / m_w, -(k_s + k_w) / m_w, b_s / m_w, -(b_s + b_w) / m_w, 0.0],
                  [0.0, 0.0, -B_e / tau_e, 0.0, -1.0 / tau_e]])
    return A, np.array([0.0, 0.0, 0.0, 0.0, K_u / tau_e]), np.array([k_s, -k_s, b_s, -b_s, 0.0])


def free_model(M: float, B: float, K_u: float, tau_e: float = 0.0, phi: float = 0.0
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(A, B_u, C)`` of the finger in free space; output the position [m] (arguments as :func:`contact_model`)."""
    if tau_e == 0.0:
        return (np.array([[0.0, 1.0], [0.0, -B / M]]), np.array([0.0, K_u / M]), np.array([1.0, 0.0]))
    B_mech, B_e = (1.0 - phi) * B, phi * B
    A = np.array([[0.0, 1.0, 0.0], [0.0, -B_mech / M, 1.0 / M], [0.0, -B_e / tau_e, -1.0 / tau_e]])
    return A, np.array([0.0, 0.0, K_u / tau_e]), np.array([1.0, 0.0, 0.0])


@numba.njit(cache=True)
def _responses(Ad: np.ndarray, Bd: np.ndarray, C: np.ndarray, u: np.ndarray, out: np.ndarray) -> None:
    n = Ad.shape[0]
    x = np.zeros(n)
    xn = np.zeros(n)
    c = C.copy()  # row vector C Ad^k: the free response to each initial state
    cn = np.zeros(n)
    for k in range(u.shape[0]):
        # Output at sample k, before u[k] acts (the log semantics: force measured, then u computed and held).
        acc = 0.0
        for i in range(n):
            acc += C[i] * x[i]
            out[1 + i, k] = c[i]
        out[0, k] = acc
        uk = u[k]
        for i in range(n):
            a = Bd[i] * uk
            b = 0.0
            for j in range(n):
                a += Ad[i, j] * x[j]
                b += c[j] * Ad[j, i]
            xn[i] = a
            cn[i] = b
        for i in range(n):
            x[i] = xn[i]
            c[i] = cn[i]


def responses(A: np.ndarray, B: np.ndarray, C: np.ndarray, u: np.ndarray, Ts: float) -> np.ndarray:
    """Sampled responses of the ZOH plant: row 0 to ``u`` from rest, row ``1 + i`` to ``x0 = e_i`` (no input).

    Column ``k`` is the output at ``t = k Ts``, before ``u[k]`` is applied; the output at ``k`` is therefore
    ``out[0, k] + out[1:, k] @ x0`` for an initial state ``x0``.
    """
    Ad, Bd = zoh(A, B, Ts)
    out = np.empty((A.shape[0] + 1, u.shape[0]))
    _responses(np.ascontiguousarray(Ad), np.ascontiguousarray(Bd), np.ascontiguousarray(C, dtype=float),
               np.ascontiguousarray(u, dtype=float), out)
    return out


@numba.njit(cache=True)
def _dot(a: np.ndarray, b: np.ndarray) -> float:
    acc = 0.0
    for k in range(a.shape[0]):
        acc += a[k] * b[k]
    return acc


@numba.njit(cache=True)
def _orthogonalise(v: np.ndarray, q: np.ndarray, rank: int) -> None:
    # Classical Gram-Schmidt applied twice ("twice is enough", Giraud et al. 2005, Numer. Math. 101): as
    # accurate as Householder QR for a projection, and without LAPACK, whose threads contend for the cores.
    for _ in range(2):
        for i in range(rank):
            c = _dot(q[i], v)
            for k in range(v.shape[0]):
                v[k] -= c * q[i, k]


@numba.njit(cache=True)
def _project_out(phi_t: np.ndarray, r: np.ndarray, tol: float) -> tuple[np.ndarray, int]:
    m, n = phi_t.shape
    q = np.empty((m, n))  # orthonormal rows spanning the free responses
    rank = 0
    for j in range(m):
        v = phi_t[j].copy()
        norm0 = math.sqrt(_dot(v, v))
        if norm0 == 0.0:
            continue
        _orthogonalise(v, q, rank)
        norm = math.sqrt(_dot(v, v))
        if norm > tol * norm0:  # else already spanned: a mode that dies out within a sample adds nothing
            for k in range(n):
                q[rank, k] = v[k] / norm
            rank += 1
    res = r.copy()
    _orthogonalise(res, q, rank)
    return res, rank


def projected_residual(resp: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, int]:
    """Residual ``y - y_model`` with the initial state eliminated by linear least squares (variable projection).

    Returns ``(residual, rank)``: ``rank`` is the number of initial-state directions the data determine (a
    fast mode that dies out within a sample adds none).
    """
    return _project_out(resp[1:], y - resp[0], 1e-8)


def ljung_box(residual: np.ndarray, lags: int = 20) -> tuple[float, float]:
    """Ljung-Box portmanteau test of whiteness: ``(Q, p_value)`` over lags ``1..lags``.

    ``Q = n (n + 2) sum_k rho_k^2 / (n - k)`` with ``rho_k`` the sample autocorrelation at lag ``k``; under
    white residuals ``Q`` is chi-squared with ``lags`` degrees of freedom (Ljung and Box 1978,
    Biometrika 65(2)). A small p-value (say < 0.05) says the residuals are correlated: the model misses
    dynamics, or the noise is coloured.
    """
    e = np.asarray(residual, dtype=float) - float(np.mean(residual))
    n = e.shape[0]
    if not 0 < lags < n:
        raise ValueError(f"lags must be in [1, {n - 1}], got {lags}")
    den = float(e @ e)
    if den == 0.0:
        return 0.0, 1.0
    q = 0.0
    for k in range(1, lags + 1):
        rho = float(e[k:] @ e[:-k]) / den
        q += rho * rho / (n - k)
    q *= n * (n + 2)
    return q, float(stats.chi2.sf(q, lags)) if math.isfinite(q) else 0.0
