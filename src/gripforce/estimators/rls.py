"""``rls``: recursive least squares on the paper's 8-parameter canonical regression (spec §4.2–4.3).

The regression ``z = s/(s + lambda_1)[y] = theta' omega/(s + lambda_1)`` is solved in coordinates scaled by a
nominal theta (the 8 parameters span 1e2 to 1e7). Converges to about 1e-6 in 0.25 s noise-free; with sensor noise
the 8-parameter estimates become useless although the predictor stays good (spec §4.3).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numba
import numpy as np

from gripforce.estimators import bank
from gripforce.estimators.base import NOMINAL_WORKPIECE, EstimatorConfig, register
from gripforce.estimators.lsq import rls_update
from gripforce.layout import record
from gripforce.params import flag, param
from gripforce.registry import PackContext


@dataclass(frozen=True, kw_only=True)
class RLSConfig(EstimatorConfig):
    """Least squares on the paper's 8-parameter regression, in coordinates scaled by a nominal theta."""

    section: ClassVar[str] = "estimator.rls"

    forgetting: float = param(1.0, "1", hi=1.0, hi_open=False, doc="forgetting factor per sample")
    p0: float = param(1e6, "1", doc="initial covariance (scaled coordinates)")
    p_max: float = param(1e9, "1", doc="bound on trace(P)")
    p_min: float = param(0.0, "1", lo_open=False, doc="floor on diag(P)")
    estimate_b1: bool = flag(False, "also estimate bhat_1 (else fixed at its known value C_p B_p)")


PARAMS = record("estimator:rls", *bank.PARAM_FIELDS,
                ("forget", 1), ("pmax", 1), ("pmin", 1), ("p0", 1),
                ("invz", 1))  # 1 / signal scale of the regression [1/N]
STATE = record("estimator:rls/state", *bank.STATE_FIELDS,
               ("vartheta", 8),  # scaled estimate theta / theta_nom
               ("P", 64),  # covariance (scaled coordinates), 8 x 8 row-major
               ("phi", 8), ("pphi", 8))  # scaled regressor, P phi (scratch)


@numba.njit(cache=True)
def update(p, s, out, y: float, adapt: bool) -> None:
    """Take the force sample ``y`` [N]; one least-squares step if ``adapt``."""
    bank.bank_advance(p, s, out, y)
    q_new = bank.bank_observe(p, s, out, y)
    if adapt and out.status == 0.0:
        invz = p.invz
        for i in range(8):
            s.phi[i] = s.zeta[i] * p.thnom[i] * invz
        z = (y - p.lam[0] * out.v[0]) * invz
        rls_update(s.vartheta, s.P, s.phi, s.pphi, 8, z, p.forget, p.pmax, p.pmin)
        for i in range(8):
            out.theta[i] = s.vartheta[i] * p.thnom[i]
        p_worst = 0.0
        for i in range(8):
            p_worst = max(p_worst, s.P[9 * i])
        s.confp = bank.confidence(p, p_worst)
        if out.theta[4] < p.b1floor:
            out.theta[4] = p.b1floor
        if not bank.finite8(out.theta):
            out.status = 1.0
    bank.consistency(p, s, out)
    bank.bank_finish(p, s, out, y, q_new)


def pack(cfg: RLSConfig, ctx: PackContext) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    g = ctx.gripper
    p, s, out, _ = bank.pack_bank(cfg, g, ctx.sample_period_s, NOMINAL_WORKPIECE, PARAMS, STATE)
    lam1 = float(cfg.lambda1)
    G = bank.nominal_transfer(g, NOMINAL_WORKPIECE)
    p["forget"] = cfg.forgetting
    p["pmax"] = cfg.p_max
    p["pmin"] = cfg.p_min
    p["p0"] = cfg.p0
    p["invz"] = 1.0 / bank.reference_scale(lambda sv: sv / (sv + lam1) * G(sv))
    s["vartheta"] = 1.0
    p_init = cfg.p0 * np.eye(8)
    if not cfg.estimate_b1:
        # theta_nom's b1 is the known C_p B_p exactly; a zero row and column keep RLS from moving it.
        p_init[4, 4] = 0.0
    s["P"][0] = p_init.ravel()
    return p, s, out


SPEC = register("rls", config=RLSConfig, params=PARAMS, state=STATE, pack=pack, update=update,
                set_input=bank.set_input,
                summary="least squares on the 8 canonical parameters: fast noise-free, useless under noise")
