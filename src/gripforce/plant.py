"""The gripper-sensor-workpiece plant (spec §2): state space, transfer function, ZOH discretisation.

State ``x_p = [x_r, x_w, dx_r/dt, dx_w/dt]`` [m, m, m/s, m/s], input ``u`` [V], output ``y = F`` [N].
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from typing import TYPE_CHECKING, Any

import numpy as np
import scipy.linalg

from gripforce.params import SOFT, Gripper, Workpiece

if TYPE_CHECKING:
    import control

__all__ = ["Plant", "zoh", "zoh_foh"]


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
    e = scipy.linalg.expm(big)
    return e[:n, :n], e[:n, n:].reshape(B.shape)


def zoh_foh(A: np.ndarray, B: np.ndarray, Ts: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Exact discretisation for an input that is linear between samples (first-order hold).

    Returns ``(Ad, G0, G1)`` such that ``x[k+1] = Ad x[k] + G0 u[k] + G1 u[k+1]`` when ``u`` is the
    straight line through ``u[k]`` and ``u[k+1]``. ``B`` may be a vector or a matrix.
    """
    A = np.asarray(A, dtype=float)
    B = np.asarray(B, dtype=float)
    b2 = B.reshape(A.shape[0], -1)
    n, m = b2.shape
    # Van Loan block: d/dt [x; u; du/dt] with du/dt constant over the interval.
    big = np.zeros((n + 2 * m, n + 2 * m))
    big[:n, :n] = A * Ts
    big[:n, n : n + m] = b2 * Ts
    big[n : n + m, n + m :] = np.eye(m)
    e = scipy.linalg.expm(big)
    ad = e[:n, :n]
    g_u = e[:n, n : n + m]  # response to a constant input
    g_r = e[:n, n + m :]  # response to the ramp u = (t/Ts) * delta
    g1 = g_r
    g0 = g_u - g_r
    return ad, g0.reshape(B.shape), g1.reshape(B.shape)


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
        if not (isinstance(Ts, (int, float)) and np.isfinite(Ts) and Ts > 0):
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
