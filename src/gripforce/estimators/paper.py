"""``paper``: the paper's gradient adaptive law (20), with the corrections of spec §4.2.

``dthetahat/dt = -Gamma e1 omega`` on the regressor ``omega = [y, v2, v3, v4, u, w2, w3, w4]``, integrated by
forward Euler at the sample period, with an optional dead zone and sigma-modification. Implemented faithfully:
the regression is ill-conditioned (spec §4.3), so the estimate does not converge in any practical time although
the observer error e1 falls. It reports full confidence (a gradient law has no covariance).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numba
import numpy as np

from gripforce.estimators import bank
from gripforce.estimators.base import NOMINAL_WORKPIECE, EstimatorConfig, register
from gripforce.layout import record
from gripforce.params import param
from gripforce.registry import PackContext


@dataclass(frozen=True, kw_only=True)
class PaperConfig(EstimatorConfig):
    """The paper's gradient law (20), with the corrections of spec §4.2.

    ``Gamma_j = gamma * |theta_nom_j| / (omega_nom_j * Y_nom)``: the adaptation rate of each parameter,
    relative to its nominal size, is ``gamma`` times the normalised error.
    """

    section: ClassVar[str] = "estimator.paper"

    gamma: float = param(1000.0, "1/s", doc="normalised adaptation gain")
    deadzone_N: float = param(0.0, "N", lo_open=False, doc="no adaptation while |e1| is below this")
    sigma_per_s: float = param(0.0, "1/s", lo_open=False, doc="sigma-modification leakage towards theta_nom")


PARAMS = record("estimator:paper", *bank.PARAM_FIELDS,
                ("gamma", 8),  # adaptation gains Gamma_j
                ("deadzone", 1),  # [N]
                ("sigma", 1))  # [1/s]
STATE = record("estimator:paper/state", *bank.STATE_FIELDS)


@numba.njit(cache=True)
def update(p, s, out, y: float, adapt: bool) -> None:
    """Take the force sample ``y`` [N]; adapt the estimate by the gradient law if ``adapt``."""
    bank.bank_advance(p, s, out, y)  # the gradient law needs no regression filter of its own
    q_new = bank.bank_observe(p, s, out, y)
    if adapt and out.status == 0.0:
        e1 = out.e1
        if abs(e1) > p.deadzone:
            u_prev = s.uprev
            for i in range(8):
                if i == 0:
                    om = y
                elif i < 4:
                    om = out.v[i]
                elif i == 4:
                    om = u_prev
                else:
                    om = out.w[i - 4]
                th = out.theta[i]
                out.theta[i] = th - p.ts * (p.gamma[i] * e1 * om + p.sigma * (th - p.thnom[i]))
        if out.theta[4] < p.b1floor:
            out.theta[4] = p.b1floor
        if not bank.finite8(out.theta):
            out.status = 1.0
    bank.bank_finish(p, s, out, y, q_new)


def pack(cfg: PaperConfig, ctx: PackContext) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    g = ctx.gripper
    p, s, out, vals = bank.pack_bank(cfg, g, ctx.sample_period_s, NOMINAL_WORKPIECE, PARAMS, STATE)
    lam = vals["lam"]
    th_nom = vals["thnom"]
    u_nom = 0.5
    y_nom = g.K_u * u_nom
    om_nom = np.array([y_nom, *(y_nom / lam[1:]), u_nom, *(u_nom / lam[1:])])
    p["gamma"][0] = cfg.gamma * np.abs(th_nom) / (om_nom * y_nom)
    p["deadzone"] = cfg.deadzone_N
    p["sigma"] = cfg.sigma_per_s
    out["confidence"] = 1.0
    return p, s, out


SPEC = register("paper", config=PaperConfig, params=PARAMS, state=STATE, pack=pack, update=update,
                set_input=bank.set_input,
                summary="the paper's gradient law (20), faithfully: e1 falls, theta does not converge")
