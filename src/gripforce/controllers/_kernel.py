"""Compiled controller step code, shared by the batch simulator, the real-time runner and the C generator.

A controller has a flat configuration vector ``cp`` and a flat state ``cs`` (offsets below). One step maps
the measured force ``y`` [N], the reference ``y_d`` and its slope ``dy_d/dt`` [N/s], and the estimator
state ``es`` to an unsaturated voltage ``u`` [V].
"""

from __future__ import annotations

import math

import numba
import numpy as np

from gripforce.estimators._kernel import S_CONF, S_THETA, S_V, S_W, S_XHAT, _offsets

# --- controller kinds ------------------------------------------------------------------------------------
VSS = 0  # switching VSS without observer (paper Fig. 3)
VSS_AO = 1  # VSS with equivalent control from the estimator (paper Fig. 4)
VSS_BL = 2  # VSS without observer, boundary layer sat(s/phi)
STA = 3  # super-twisting
PI = 4  # explicit PI force control with static feedforward
ADMITTANCE = 5  # damping (admittance) control through the motor's back-EMF
ONLINE = 6  # super-twisting sliding mode plus the equivalent control of the estimated reference model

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
 C_BETA,  # weight of the reference-model equivalent control (vss-ao-online; 0 switches it off)
 C_ECT,  # exp(-c Ts): one-step decay of the reference model's error
 C_RPHI, C_RG0, C_RG1, C_RH,  # 3 each: hold weights of the model's filters at lambda_2..4
 C_K1C, C_K2C,  # super-twisting gains once the estimate is trusted (vss-ao-online)
 C_N) = _offsets(("c", 1), ("psi1", 1), ("psi2", 1), ("psi3", 1), ("psi4", 1), ("psi5", 1), ("kf", 1),
                 ("phi", 1), ("b1", 1), ("b1floor", 1), ("k1", 1), ("k2", 1), ("ku", 1), ("kp", 1), ("ki", 1),
                 ("ka", 1), ("ts", 1), ("beta", 1), ("ect", 1), ("rphi", 3), ("rg0", 3), ("rg1", 3),
                 ("rh", 3), ("k1c", 1), ("k2c", 1))

# --- state layout (cs) -----------------------------------------------------------------------------------
(CS_ACTIVE,  # 1 after the first closed-loop step
 CS_INT,  # integral of e0 [N*s]
 CS_V,  # super-twisting integral term [V]
 CS_S,  # last sliding variable s [N]
 CS_UEQ,  # last equivalent control [V] (NaN where none)
 CS_YR,  # reference-model force [N]
 CS_VR,  # 3: model filters y_r/(s + lambda_i)
 CS_WR,  # 3: model filters u_ff/(s + lambda_i)
 CS_WFF,  # weight given to the feedforward at the previous step
 CS_N) = _offsets(("active", 1), ("int", 1), ("v", 1), ("s", 1), ("ueq", 1), ("yr", 1), ("vr", 3), ("wr", 3),
                  ("wff", 1))


@numba.njit(cache=True, inline="always")
def _sgn(x: float) -> float:
    if x > 0.0:
        return 1.0
    if x < 0.0:
        return -1.0
    return 0.0


@numba.njit(cache=True, inline="always")
def _online_step(cp: np.ndarray, cs: np.ndarray, es: np.ndarray, y: float, yd: float, yd_dot: float) -> float:
    """vss-ao-online: ``u = u_ff + k1 |s|^(1/2) sgn(s) + v``, ``dv/dt = k2 sgn(s)``.

    ``u_ff`` is the equivalent control (29) evaluated on a reference model instead of the measured force: the
    estimated canonical model whose force ``y_r`` obeys the sliding dynamics ``dy_r/dt = c (y_d - y_r) +
    dy_d/dt``. Along it, (29) leaves the model's zero dynamics ``dx/dt = A_z x + f`` with
    ``A_z = -diag(lambda) - bhat bhat1^-1 1'`` (eigenvalues: the plant zeros, down to -1e4 rad/s), integrated
    by backward Euler so that they stay stable at any sample period. ``u_ff`` never sees the sensor noise;
    the super-twisting term corrects what the estimate gets wrong.
    """
    c = cp[C_C]
    Ts = cp[C_TS]
    if cs[CS_ACTIVE] == 0.0:
        cs[CS_ACTIVE] = 1.0
        cs[CS_INT] = -(yd - y) / c
        # The model starts where the plant is: the measured force and the estimator's filter states.
        cs[CS_YR] = y
        for i in range(3):
            cs[CS_VR + i] = es[S_V + 1 + i]
            cs[CS_WR + i] = es[S_W + 1 + i]
        # The part of the static input y_d / K_u that the (not yet trusted) feedforward does not carry starts
        # in the super-twisting integral.
        w0 = cp[C_BETA] * es[S_CONF]
        cs[CS_V] = (1.0 - w0) * yd / cp[C_KU]
        cs[CS_WFF] = w0
    e0 = yd - y
    s = c * cs[CS_INT] + e0
    cs[CS_S] = s
    conf = es[S_CONF]
    u_ff = 0.0
    if cp[C_BETA] > 0.0:
        b1 = cp[C_B1]
        if b1 <= 0.0:
            b1 = max(es[S_THETA + 4], cp[C_B1FLOOR])
        yr = cs[CS_YR]
        # Next model force and the slope it must have then: the model error y_d - y_r decays as exp(-c t)
        # while y_d moves on with its slope (exact for steps and ramps).
        yd1 = yd + yd_dot * Ts
        yr1 = yd1 + (yr - yd) * cp[C_ECT]
        dyr1 = c * (yd1 - yr1) + yd_dot
        # The canonical form at the end of the period, dy/dt = a1 y + sum(a_i v_i + b_i w_i) + b1 u with the
        # held u = u_ff, is solved for u_ff: implicit in u_ff, so the inverted zero dynamics (down to
        # -1e4 rad/s) stay stable at any period; the model states are a_i v_i + b_i w_i for whatever the
        # current estimate is (observer identity), so a new estimate needs no re-initialisation.
        acc = dyr1 - es[S_THETA] * yr1
        den = b1
        for i in range(3):
            vr1 = cp[C_RPHI + i] * cs[CS_VR + i] + cp[C_RG0 + i] * yr + cp[C_RG1 + i] * yr1
            cs[CS_VR + i] = vr1
            acc -= es[S_THETA + 1 + i] * vr1 + es[S_THETA + 5 + i] * cp[C_RPHI + i] * cs[CS_WR + i]
            den += es[S_THETA + 5 + i] * cp[C_RH + i]
        u_ff = acc / den
        for i in range(3):
            cs[CS_WR + i] = cp[C_RPHI + i] * cs[CS_WR + i] + cp[C_RH + i] * u_ff
        cs[CS_YR] = yr1
    # Hand over from the super-twisting integral to the feedforward as the estimator's confidence grows,
    # without a bump: what the feedforward gains, the integral gives up.
    w = cp[C_BETA] * conf
    cs[CS_V] -= (w - cs[CS_WFF]) * u_ff
    cs[CS_WFF] = w
    cs[CS_UEQ] = w * u_ff
    k1 = cp[C_K1C] + (1.0 - conf) * (cp[C_K1] - cp[C_K1C])
    k2 = cp[C_K2C] + (1.0 - conf) * (cp[C_K2] - cp[C_K2C])
    u = w * u_ff + k1 * math.sqrt(abs(s)) * _sgn(s) + cs[CS_V]
    cs[CS_V] += Ts * k2 * _sgn(s)
    cs[CS_INT] += Ts * e0
    return u


@numba.njit(cache=True, inline="always")
def ctrl_step(kind: int, cp: np.ndarray, cs: np.ndarray, es: np.ndarray, y: float, yd: float,
              yd_dot: float) -> float:
    """One controller step; returns the unsaturated voltage [V]. ``es`` is the estimator state."""
    if kind == ONLINE:
        return _online_step(cp, cs, es, y, yd, yd_dot)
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
