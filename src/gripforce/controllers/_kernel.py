"""Compiled controller step code, shared by the batch simulator, the real-time runner and the C generator.

A controller has a flat configuration vector ``cp`` and a flat state ``cs`` (offsets below). One step maps
the measured force ``y`` [N], the reference ``y_d`` and its slope ``dy_d/dt`` [N/s], and the estimator
state ``es`` to an unsaturated voltage ``u`` [V].
"""

from __future__ import annotations

import math

import numba
import numpy as np

from gripforce.estimators._kernel import S_THETA, S_XHAT, _offsets

# --- controller kinds ------------------------------------------------------------------------------------
VSS = 0  # switching VSS without observer (paper Fig. 3)
VSS_AO = 1  # VSS with equivalent control from the estimator (paper Fig. 4)
VSS_BL = 2  # VSS without observer, boundary layer sat(s/phi)
STA = 3  # super-twisting
PI = 4  # explicit PI force control with static feedforward
ADMITTANCE = 5  # damping (admittance) control through the motor's back-EMF

# --- configuration layout (cp) ---------------------------------------------------------------------------
(C_C,  # sliding-surface gain c [1/s]
 C_PSI1, C_PSI2, C_PSI3, C_PSI4, C_PSI5,  # switching gains psi_bar_1..5
 C_KF,  # switching gain k_f [V]
 C_PHI,  # boundary-layer width [N]
 C_B1,  # fixed bhat_1 [N/(V*s)]; 0 means use the estimator's
 C_B1FLOOR,  # projection floor on bhat_1 when taken from the estimator
 C_K1, C_K2,  # super-twisting gains
 C_KU,  # stall force per volt K_u [N/V] (feedforward)
 C_KP, C_KI,  # PI gains [V/N], [V/(N*s)]
 C_KA,  # admittance gain [V/N]
 C_TS,  # sample period [s]
 C_N) = _offsets(("c", 1), ("psi1", 1), ("psi2", 1), ("psi3", 1), ("psi4", 1), ("psi5", 1), ("kf", 1),
                 ("phi", 1), ("b1", 1), ("b1floor", 1), ("k1", 1), ("k2", 1), ("ku", 1), ("kp", 1), ("ki", 1),
                 ("ka", 1), ("ts", 1))

# --- state layout (cs) -----------------------------------------------------------------------------------
(CS_ACTIVE,  # 1 after the first closed-loop step
 CS_INT,  # integral of e0 [N*s]
 CS_V,  # super-twisting integral term [V]
 CS_S,  # last sliding variable s [N]
 CS_UEQ,  # last equivalent control [V] (NaN where none)
 CS_N) = _offsets(("active", 1), ("int", 1), ("v", 1), ("s", 1), ("ueq", 1))


@numba.njit(cache=True, inline="always")
def _sgn(x: float) -> float:
    if x > 0.0:
        return 1.0
    if x < 0.0:
        return -1.0
    return 0.0


@numba.njit(cache=True, inline="always")
def ctrl_step(kind: int, cp: np.ndarray, cs: np.ndarray, es: np.ndarray, y: float, yd: float,
              yd_dot: float) -> float:
    """One controller step; returns the unsaturated voltage [V]. ``es`` is the estimator state."""
    e0 = yd - y
    c = cp[C_C]
    if cs[CS_ACTIVE] == 0.0:
        cs[CS_ACTIVE] = 1.0
        # Integral sliding mode: start the integral on the surface, s(0) = 0, so there is no reaching phase.
        if kind == PI:
            # Bumpless start: the integral holds the static input of the force measured now, y / K_u.
            cs[CS_INT] = y / (cp[C_KU] * cp[C_KI]) if cp[C_KI] > 0.0 else 0.0
        elif kind == ADMITTANCE:
            cs[CS_INT] = 0.0
        else:
            cs[CS_INT] = -e0 / c
        cs[CS_V] = yd / cp[C_KU] if cp[C_KU] > 0.0 else 0.0
    s = c * cs[CS_INT] + e0
    cs[CS_S] = s
    cs[CS_UEQ] = math.nan
    if kind == VSS:
        u = (cp[C_PSI1] * abs(y) + cp[C_PSI5] * abs(e0) + cp[C_KF]) * _sgn(s)
    elif kind == VSS_BL:
        sat = min(1.0, max(-1.0, s / cp[C_PHI]))
        u = (cp[C_PSI1] * abs(y) + cp[C_PSI5] * abs(e0) + cp[C_KF]) * sat
    elif kind == VSS_AO:
        b1 = cp[C_B1]
        if b1 <= 0.0:
            b1 = max(es[S_THETA + 4], cp[C_B1FLOOR])
        x2 = es[S_XHAT + 1]
        x3 = es[S_XHAT + 2]
        x4 = es[S_XHAT + 3]
        ueq = (c * e0 + yd_dot - es[S_THETA] * y - x2 - x3 - x4) / b1
        cs[CS_UEQ] = ueq
        gain = (cp[C_PSI1] * abs(y) + cp[C_PSI2] * abs(x2) + cp[C_PSI3] * abs(x3) + cp[C_PSI4] * abs(x4)
                + cp[C_PSI5] * abs(e0) + cp[C_KF])
        u = ueq + gain * _sgn(s)
    elif kind == STA:
        u = cp[C_K1] * math.sqrt(abs(s)) * _sgn(s) + cs[CS_V]
        cs[CS_V] += cp[C_TS] * cp[C_K2] * _sgn(s)
    elif kind == PI:
        u = cp[C_KP] * e0 + cp[C_KI] * cs[CS_INT]
    else:  # ADMITTANCE: the motor's static force y / K_u plus the voltage that drives the finger at e0 / b_d
        u = y / cp[C_KU] + cp[C_KA] * e0
    cs[CS_INT] += cp[C_TS] * e0
    return u
