"""Continuous dynamics and guards of each mode of the hybrid plant (spec §8).

In every mode ``dx/dt = A x + b u`` on the state of :mod:`gripforce.plant.hybrid.layout`; entries that a mode does
not use have zero rows, so they stay constant there. Lumped quantities at the finger (spec §2):
``M = m_r + (n/r)^2 J_m``, ``B = b_r + (n/r)^2 (B_m + k_t k_e / R_a)``, ``K_u = A_m n k_t / (r R_a)``, and
``B_mech = b_r + (n/r)^2 B_m``, ``kf = n k_t / r`` [N/A], ``kv = k_e n / r`` [V*s/m].
"""

from __future__ import annotations

import numpy as np

from gripforce.params import Gripper, Workpiece
from gripforce.plant import Plant
from gripforce.plant.hybrid.layout import (
    CONTACT,
    EV_LIMIT_NEG,
    EV_LIMIT_OFF,
    EV_LIMIT_POS,
    EV_RELEASE,
    EV_TOUCH,
    LIM_NEG,
    LIM_POS,
    N_G,
    N_X,
    VOLTAGE,
)

__all__ = [
    "TOL_CURRENT_A",
    "TOL_FORCE_N",
    "TOL_GAP_M",
    "TOL_VOLTAGE_V",
    "mode_dynamics",
    "mode_guards",
    "reachable_modes",
]

# Hysteresis of the guards: an event fires when a guard falls below -tol, not 0. Each tolerance is far above
# the rounding of its guard (about 1e-11 N, 1e-17 m, 1e-14 V, 1e-16 A for the states met here) so a guard that
# starts a mode at its boundary cannot re-fire on rounding, and far below what the tests resolve: the event
# moves by tol/|dg/dt|, and the force by at most k_s * TOL_GAP_M = 5e-10 N (touch) or TOL_FORCE_N (release).
TOL_FORCE_N = 1e-9
TOL_GAP_M = 1e-14
TOL_VOLTAGE_V = 1e-10
TOL_CURRENT_A = 1e-11


def _lumped(g: Gripper) -> tuple[float, float, float, float, float, float]:
    ratio2 = (g.n / g.r) ** 2
    M = g.m_r + ratio2 * g.J_m
    B_mech = g.b_r + ratio2 * g.B_m
    return M, g.B, B_mech, g.K_u, g.n * g.k_t / g.r, g.k_e * g.n / g.r


def mode_dynamics(g: Gripper, w: Workpiece, mode: int) -> tuple[np.ndarray, np.ndarray]:
    """``(A, b)`` of ``dx/dt = A x + b u`` in ``mode`` (6x6 and 6).

    The contact mode with ``L_a = 0`` driven by voltage is today's plant: its 4x4 block is
    ``Plant(g, w).A`` and ``Plant(g, w).B`` itself (the same numbers, so the same discretisation).
    """
    contact = mode & 1
    elec = mode >> 1
    M, B, B_mech, K_u, kf, kv = _lumped(g)
    A = np.zeros((N_X, N_X))
    b = np.zeros(N_X)
    if contact and elec == VOLTAGE and g.L_a == 0.0:
        plant = Plant(gripper=g, workpiece=w)
        A[:4, :4] = plant.A
        b[:4] = plant.B
        return A, b
    A[0, 2] = 1.0
    A[1, 3] = 1.0
    if elec == VOLTAGE and g.L_a == 0.0:
        B_r = B  # the electrical damping kf kv / R_a is part of B
        b[2] = K_u / M
    else:
        B_r = B_mech
        A[2, 5] = kf / M  # motor force kf i
        if elec == VOLTAGE:  # L_a di/dt = A_m u - R_a i - kv v_r
            A[5, 2] = -kv / g.L_a
            A[5, 5] = -g.R_a / g.L_a
            b[5] = g.A_m / g.L_a
        # at a current limit i is held at +-i_max: a constant state (zero row)
    A[2, 2] = -B_r / M
    A[3, 1] = -w.k_w / w.m_w
    A[3, 3] = -w.b_w / w.m_w
    if contact:  # F = k_s (X_r - x_w) + b_s (v_r - v_w) acts on both bodies
        A[2, 0] -= g.k_s / M
        A[2, 1] += g.k_s / M
        A[2, 2] -= g.b_s / M
        A[2, 3] += g.b_s / M
        A[3, 0] += g.k_s / w.m_w
        A[3, 1] -= g.k_s / w.m_w
        A[3, 2] += g.b_s / w.m_w
        A[3, 3] -= g.b_s / w.m_w
    else:  # F = 0: the massless sensor relaxes, b_s dq/dt + k_s q = 0
        A[4, 4] = -g.k_s / g.b_s
    return A, b


def mode_guards(g: Gripper, mode: int) -> dict[str, np.ndarray]:
    """The guards of ``mode``: ``g_j = G[j] x + gu[j] u + g0[j] >= 0`` while the mode lasts.

    Slot 0 is the contact guard: the force ``F`` in contact (release when it falls below ``-TOL_FORCE_N``),
    the gap ``x_w + q - X_r`` in free mode (touch). Slots 1 and 2 are the current limit, when ``i_max > 0``;
    unused slots hold the constant guard 1.
    With ``L_a = 0`` the current is ``(A_m u - kv v_r)/R_a``, so the guards are voltages; with ``L_a > 0`` the
    voltage-driven mode guards the current state, and a limit mode ends when the amplifier would have to
    lower the current, ``A_m u - R_a i_max - kv v_r < 0`` (``> 0`` at the negative limit).
    """
    contact = mode & 1
    elec = mode >> 1
    kv = g.k_e * g.n / g.r
    G = np.zeros((N_G, N_X))
    gu = np.zeros(N_G)
    g0 = np.zeros(N_G)
    on = np.zeros(N_G, dtype=np.int64)
    kind = np.zeros(N_G, dtype=np.int64)
    tol = np.zeros(N_G)
    g0[:] = 1.0  # unused slots: the constant guard 1, which never fires (the fast path evaluates every slot)
    g0[0] = 0.0
    on[0] = 1
    if contact == CONTACT:
        G[0, :4] = (g.k_s, -g.k_s, g.b_s, -g.b_s)
        kind[0], tol[0] = EV_RELEASE, TOL_FORCE_N
    else:
        G[0, 0], G[0, 1], G[0, 4] = -1.0, 1.0, 1.0
        kind[0], tol[0] = EV_TOUCH, TOL_GAP_M
    if g.i_max > 0.0:
        v_lim = g.R_a * g.i_max
        if elec == VOLTAGE:
            on[1] = on[2] = 1
            kind[1], kind[2] = EV_LIMIT_POS, EV_LIMIT_NEG
            if g.L_a == 0.0:  # R_a i_max -+ (A_m u - kv v_r) >= 0
                G[1, 2], gu[1], g0[1] = kv, -g.A_m, v_lim
                G[2, 2], gu[2], g0[2] = -kv, g.A_m, v_lim
                tol[1] = tol[2] = TOL_VOLTAGE_V
            else:  # i_max -+ i >= 0
                G[1, 5], g0[1] = -1.0, g.i_max
                G[2, 5], g0[2] = 1.0, g.i_max
                tol[1] = tol[2] = TOL_CURRENT_A
        else:
            on[1] = 1
            kind[1], tol[1] = EV_LIMIT_OFF, TOL_VOLTAGE_V
            if elec == LIM_POS:  # A_m u - R_a i_max - kv v_r >= 0
                G[1, 2], gu[1], g0[1] = -kv, g.A_m, -v_lim
            elif elec == LIM_NEG:  # kv v_r - A_m u - R_a i_max >= 0
                G[1, 2], gu[1], g0[1] = kv, -g.A_m, -v_lim
    return {"G": G, "gu": gu, "g0": g0, "on": on, "kind": kind, "tol": tol}


def reachable_modes(g: Gripper) -> list[int]:
    """Modes the plant can enter: both contact modes, times the limit modes when ``i_max > 0``."""
    elecs = [VOLTAGE, LIM_POS, LIM_NEG] if g.i_max > 0.0 else [VOLTAGE]
    return [c + 2 * e for e in elecs for c in (0, 1)]

