"""An independent generator of calibration logs, for tests/test_calibrate.py.

It shares no model code with gripforce: the plants are typed in again from spec §2 (physical matrices, as
tests/conftest.py does) and spec §8 (the armature current ``i`` [A] as a state, in physical parameters), and
they are discretised and simulated by scipy (``signal.cont2discrete``, ``signal.dlsim``), not by
gripforce's ``expm``. ``integrate`` is a second route (``solve_ivp``) that checks the first.
"""

from __future__ import annotations

import numpy as np
from scipy import integrate, signal

from gripforce.params import Gripper, Workpiece

SPEC_L_A = 0.24e-3  # spec §3: 0.24 mH


def lumped(g: Gripper) -> dict[str, float]:
    """The lumped M, B, K_u of spec §2 (and k_s, b_s), written out again."""
    ratio2 = (g.n / g.r) ** 2
    return {"M": g.m_r + ratio2 * g.J_m, "B": g.b_r + ratio2 * (g.B_m + g.k_t * g.k_e / g.R_a),
            "K_u": g.A_m * g.n * g.k_t / (g.r * g.R_a), "k_s": g.k_s, "b_s": g.b_s}


def contact(g: Gripper, w: Workpiece, L_a: float = 0.0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(A, B, C)`` in contact: spec §2 (states x_r, x_w, v_r, v_w) or, with ``L_a``, spec §8 with ``i`` last."""
    n, r = g.n, g.r
    a0 = n**2 * g.J_m + r**2 * g.m_r  # spec §2: a0 = n^2 J_m + r^2 m_r
    if L_a == 0.0:
        a3 = -(n**2 * g.k_e * g.k_t + g.R_a * n**2 * g.B_m + g.R_a * r**2 * (g.b_r + g.b_s)) / (g.R_a * a0)
        A = np.array([[0, 0, 1, 0], [0, 0, 0, 1],
                      [-(r**2) * g.k_s / a0, r**2 * g.k_s / a0, a3, r**2 * g.b_s / a0],
                      [g.k_s / w.m_w, -(g.k_s + w.k_w) / w.m_w, g.b_s / w.m_w, -(g.b_s + w.b_w) / w.m_w]], float)
        return A, np.array([0, 0, g.A_m * r * n * g.k_t / (g.R_a * a0), 0.0]), np.array([g.k_s, -g.k_s, g.b_s, -g.b_s])
    # Spec §8: M dv_r/dt = (n k_t / r) i - B_mech v_r - F, L_a di/dt = A_m u - R_a i - k_e (n/r) v_r.
    M = a0 / r**2
    B_mech = g.b_r + (n / r) ** 2 * g.B_m
    A = np.array([[0, 0, 1, 0, 0], [0, 0, 0, 1, 0],
                  [-g.k_s / M, g.k_s / M, -(B_mech + g.b_s) / M, g.b_s / M, n * g.k_t / (r * M)],
                  [g.k_s / w.m_w, -(g.k_s + w.k_w) / w.m_w, g.b_s / w.m_w, -(g.b_s + w.b_w) / w.m_w, 0],
                  [0, 0, -g.k_e * n / (r * L_a), 0, -g.R_a / L_a]], float)
    return A, np.array([0, 0, 0, 0, g.A_m / L_a]), np.array([g.k_s, -g.k_s, g.b_s, -g.b_s, 0.0])


def free(g: Gripper, L_a: float = 0.0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(A, B, C)`` in free space (no force), output the rack position x_r [m]; states x_r, v_r (, i)."""
    n, r = g.n, g.r
    M = g.m_r + (n / r) ** 2 * g.J_m
    B_mech = g.b_r + (n / r) ** 2 * g.B_m
    if L_a == 0.0:
        B = B_mech + (n / r) ** 2 * g.k_t * g.k_e / g.R_a
        return (np.array([[0, 1.0], [0, -B / M]]), np.array([0, g.A_m * n * g.k_t / (r * g.R_a * M)]),
                np.array([1.0, 0.0]))
    A = np.array([[0, 1, 0], [0, -B_mech / M, n * g.k_t / (r * M)], [0, -g.k_e * n / (r * L_a), -g.R_a / L_a]])
    return A, np.array([0, 0, g.A_m / L_a]), np.array([1.0, 0, 0])


def simulate(A: np.ndarray, B: np.ndarray, C: np.ndarray, u: np.ndarray, Ts: float, x0: np.ndarray) -> np.ndarray:
    """Output at ``k Ts`` for ``u[k]`` held on ``[k Ts, (k+1) Ts)``, by scipy's exact ZOH and ``dlsim``."""
    Ad, Bd, Cd, Dd, _ = signal.cont2discrete((A, B[:, None], C[None, :], np.zeros((1, 1))), Ts, method="zoh")
    _, y, _ = signal.dlsim((Ad, Bd, Cd, Dd, Ts), u, x0=x0)
    return y[:, 0]


def integrate_ivp(A: np.ndarray, B: np.ndarray, C: np.ndarray, u: np.ndarray, Ts: float, x0: np.ndarray
                  ) -> np.ndarray:
    """The same output by ``solve_ivp`` (DOP853, rtol 1e-12), one held interval at a time."""
    x = np.array(x0, dtype=float)
    y = np.empty(u.shape[0])
    for k, uk in enumerate(u):
        y[k] = C @ x
        sol = integrate.solve_ivp(lambda _t, s, uk=uk: A @ s + B * uk, (0.0, Ts), x, method="DOP853", rtol=1e-12,
                                  atol=1e-15)
        x = sol.y[:, -1]
    return y


def at_rest(A: np.ndarray, B: np.ndarray, u0: float) -> np.ndarray:
    """The equilibrium under a constant ``u0`` (the grasp held at ``u0`` before the log starts)."""
    return -np.linalg.solve(A, B * u0)


def perturbed(rng: np.random.Generator, spread: float = 0.3) -> Gripper:
    """The reference gripper with k_s, b_s, m_r, b_r, J_m, R_a, k_t each scaled by U(1 - spread, 1 + spread)."""
    ref = Gripper()
    f = {name: float(rng.uniform(1 - spread, 1 + spread)) for name in ("k_s", "b_s", "m_r", "b_r", "J_m", "R_a", "k_t")}
    return Gripper(**{name: getattr(ref, name) * f[name] for name in f})
