"""``vss-ao-online``: super-twisting sliding mode plus the paper's equivalent control on a reference model.

``u = w u_ff + k1 |s|^(1/2) sgn(s) + v``, ``dv/dt = k2 sgn(s)``, on the surface ``s = c integral(e0) + e0``.
``u_ff`` is the equivalent control (29) evaluated on the estimated canonical model driven along the sliding
dynamics ``dy_r/dt = c (y_d - y_r) + dy_d/dt``, not on the measured force: it carries the nominal input without
amplifying sensor noise and without closing a plant inversion inside the loop. Along the model, (29) leaves its
zero dynamics ``dx/dt = A_z x + f`` with ``A_z = -diag(lambda) - bhat bhat1^-1 1'`` (eigenvalues: the plant
zeros, down to -1e4 rad/s), integrated implicitly so that they stay stable at any sample period. The weight ``w``
hands over from the super-twisting integral to ``u_ff`` as the estimator's confidence grows. Meant to run with
the estimator adapting from t = 0. See docs/beyond-the-paper.md.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numba
import numpy as np

from gripforce.canonical import DEFAULT_LAMBDAS
from gripforce.controllers.base import ControllerConfig, new_output, register, sgn
from gripforce.layout import new_record, record
from gripforce.params import flag, param
from gripforce.plant import hold_weights, zoh
from gripforce.registry import PackContext


@dataclass(frozen=True, kw_only=True)
class OnlineConfig(ControllerConfig):
    """Online VSS with the observer: super-twisting sliding mode plus a reference-model equivalent control.

    ``u = u_ff + k1 |s|^(1/2) sgn(s) + v``, ``dv/dt = k2 sgn(s)``, on the surface ``s = c integral(e0) + e0``.
    ``u_ff`` is the paper's equivalent control (29) evaluated on the estimated model driven along the sliding
    dynamics ``dy_r/dt = c (y_d - y_r)``, not on the measured force. Meant to run with the estimator adapting from
    t = 0 (``protocol.adapt_during_force``). See docs/beyond-the-paper.md.
    """

    section: ClassVar[str] = "controller.vss-ao-online"
    uses_estimator: ClassVar[bool] = True

    c: float = param(20.0, "1/s", doc="sliding-surface gain")
    k1: float = param(0.6, "V/N^0.5", lo_open=False, doc="super-twisting proportional-root gain")
    k2: float = param(30.0, "V/s", lo_open=False, doc="super-twisting integral gain")
    k1_trusted: float = param(0.05, "V/N^0.5", lo_open=False, doc="k1 once the estimate is trusted")
    k2_trusted: float = param(1.0, "V/s", lo_open=False, doc="k2 once the estimate is trusted")
    beta: float = param(1.0, "1", lo_open=False, hi=1.0, hi_open=False,
                        doc="weight of the reference-model equivalent control (0: plain super-twisting)")
    fix_b1: bool = flag(True, "use the known bhat1 = C_p B_p")
    b1_floor: float = param(10.0, "N/(V*s)", doc="projection floor on the estimated bhat1")


PARAMS = record("controller:vss-ao-online", ("c", 1), ("k1", 1), ("k2", 1),
                ("k1c", 1), ("k2c", 1),  # super-twisting gains once the estimate is trusted
                ("ku", 1),  # K_u [N/V]: the static input of the reference y_d / K_u
                ("b1", 1), ("b1floor", 1),  # fixed bhat1 (0: the estimate's, floored)
                ("beta", 1),  # weight of the reference-model equivalent control (0 switches it off)
                ("ect", 1),  # exp(-c Ts): one-step decay of the reference model's error
                ("rphi", 3), ("rg0", 3), ("rg1", 3), ("rh", 3),  # hold weights of the model's filters at lambda_2..4
                ("ts", 1))
STATE = record("controller:vss-ao-online/state",
               ("active", 1),  # 1 after the first closed-loop step
               ("integral", 1),  # integral of e0 [N*s]
               ("v", 1),  # super-twisting integral term [V]
               ("yr", 1),  # reference-model force [N]
               ("vr", 3), ("wr", 3),  # model filters y_r/(s + lambda_i), u_ff/(s + lambda_i)
               ("wff", 1))  # weight given to the feedforward at the previous step


@numba.njit(cache=True)
def step(p, s, out, est, y: float, yd: float, yd_dot: float) -> float:
    """One sample; returns the unsaturated voltage [V]."""
    c = p.c
    Ts = p.ts
    if s.active == 0.0:
        s.active = 1.0
        s.integral = -(yd - y) / c
        # The model starts where the plant is: the measured force and the estimator's filter states.
        s.yr = y
        for i in range(3):
            s.vr[i] = est.v[1 + i]
            s.wr[i] = est.w[1 + i]
        # The part of the static input y_d / K_u that the (not yet trusted) feedforward does not carry starts in
        # the super-twisting integral.
        w0 = p.beta * est.confidence
        s.v = (1.0 - w0) * yd / p.ku
        s.wff = w0
    e0 = yd - y
    sv = c * s.integral + e0
    out.s = sv
    conf = est.confidence
    u_ff = 0.0
    if p.beta > 0.0:
        b1 = p.b1
        if b1 <= 0.0:
            b1 = max(est.theta[4], p.b1floor)
        yr = s.yr
        # Next model force and the slope it must have then: the model error y_d - y_r decays as exp(-c t) while
        # y_d moves on with its slope (exact for steps and ramps).
        yd1 = yd + yd_dot * Ts
        yr1 = yd1 + (yr - yd) * p.ect
        dyr1 = c * (yd1 - yr1) + yd_dot
        # The canonical form at the end of the period, dy/dt = a1 y + sum(a_i v_i + b_i w_i) + b1 u with the held
        # u = u_ff, is solved for u_ff: implicit in u_ff, so the inverted zero dynamics (down to -1e4 rad/s) stay
        # stable at any period; the model states are a_i v_i + b_i w_i for whatever the current estimate is
        # (observer identity), so a new estimate needs no re-initialisation.
        acc = dyr1 - est.theta[0] * yr1
        den = b1
        for i in range(3):
            vr1 = p.rphi[i] * s.vr[i] + p.rg0[i] * yr + p.rg1[i] * yr1
            s.vr[i] = vr1
            acc -= est.theta[1 + i] * vr1 + est.theta[5 + i] * p.rphi[i] * s.wr[i]
            den += est.theta[5 + i] * p.rh[i]
        u_ff = acc / den
        for i in range(3):
            s.wr[i] = p.rphi[i] * s.wr[i] + p.rh[i] * u_ff
        s.yr = yr1
    # Hand over from the super-twisting integral to the feedforward as the estimator's confidence grows, without
    # a bump: what the feedforward gains, the integral gives up.
    w = p.beta * conf
    s.v -= (w - s.wff) * u_ff
    s.wff = w
    out.u_eq = w * u_ff
    k1 = p.k1c + (1.0 - conf) * (p.k1 - p.k1c)
    k2 = p.k2c + (1.0 - conf) * (p.k2 - p.k2c)
    u = w * u_ff + k1 * math.sqrt(abs(sv)) * sgn(sv) + s.v
    s.v += Ts * k2 * sgn(sv)
    s.integral += Ts * e0
    return u


def pack(cfg: OnlineConfig, ctx: PackContext) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    Ts = ctx.sample_period_s
    lambdas = ctx.estimator.lambdas if getattr(ctx.estimator, "lambdas", None) else DEFAULT_LAMBDAS
    vals: dict[str, object] = {
        "c": cfg.c, "k1": cfg.k1, "k2": cfg.k2, "k1c": cfg.k1_trusted, "k2c": cfg.k2_trusted,
        "ku": ctx.gripper.K_u, "b1": ctx.gripper.hf_gain if cfg.fix_b1 else 0.0, "b1floor": cfg.b1_floor,
        "beta": cfg.beta, "ect": math.exp(-cfg.c * Ts), "ts": Ts,
    }
    rphi, rg0, rg1, rh = (np.empty(3) for _ in range(4))
    for i, lam in enumerate(lambdas):
        ad, g0, g1, _ = hold_weights(np.array([[-lam]]), np.array([1.0]), Ts)
        rphi[i], rg0[i], rg1[i] = ad[0, 0], g0[0], g1[0]
        rh[i] = zoh(np.array([[-lam]]), np.array([1.0]), Ts)[1][0]
    vals.update(rphi=rphi, rg0=rg0, rg1=rg1, rh=rh)
    return new_record(PARAMS, vals), new_record(STATE), new_output()


SPEC = register("vss-ao-online", config=OnlineConfig, params=PARAMS, state=STATE, pack=pack, step=step,
                summary="super-twisting plus the equivalent control of the estimated model: robust, adapts "
                        "online; the recommended controller")
