"""``vss-ao``: the VSS with the adaptive observer (paper Fig. 4), ``u = u_eq + Delta u`` (eqs 28–32, spec §5).

``u_eq = (c e0 + dy_d/dt - ahat1 y - xhat2 - xhat3 - xhat4) / bhat1`` is the equivalent control computed from the
estimator's output, and ``Delta u = (psi1 |y| + psi2 |xhat2| + psi3 |xhat3| + psi4 |xhat4| + psi5 |e0| + k_f)
sgn(s)`` is the paper's ``psi_j = +-psi_bar_j`` switching written out. ``u_eq`` inverts the plant, so it amplifies
sensor noise and needs the 10 kHz rate (spec §5, §6).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numba
import numpy as np

from gripforce.controllers.base import ControllerConfig, new_output, register, sgn
from gripforce.controllers.vss import STATE
from gripforce.layout import new_record, record
from gripforce.params import flag, param
from gripforce.registry import PackContext


@dataclass(frozen=True, kw_only=True)
class VSSAOConfig(ControllerConfig):
    """VSS with the observer (paper Fig. 4): ``u = u_eq + Delta u`` (eqs 28–32, spec §5).

    ``u_eq = (c e0 + dy_d/dt - ahat1 y - xhat2 - xhat3 - xhat4) / bhat1`` and
    ``Delta u = (psi1 |y| + psi2 |xhat2| + psi3 |xhat3| + psi4 |xhat4| + psi5 |e0| + k_f) sgn(s)``, which is
    the paper's ``psi_j = +-psi_bar_j`` switching written out.
    """

    section: ClassVar[str] = "controller.vss-ao"
    uses_estimator: ClassVar[bool] = True
    # The grasp protocol gives it the paper's identification phase at the contact (issue #13, docs/grasp.md):
    # its equivalent control inverts the estimated plant, which is unknown until then.
    grasp_identification: ClassVar[bool] = True

    c: float = param(20.0, "1/s", doc="sliding-surface gain")
    psi1: float = param(0.002, "V/N", lo_open=False, doc="switching gain on |y|")
    psi2: float = param(0.0, "V/N", lo_open=False, doc="switching gain on |xhat2|")
    psi3: float = param(0.0, "V/N", lo_open=False, doc="switching gain on |xhat3|")
    psi4: float = param(0.0, "V/N", lo_open=False, doc="switching gain on |xhat4|")
    psi5: float = param(0.005, "V/N", lo_open=False, doc="switching gain on |e0|")
    k_f: float = param(0.02, "V", lo_open=False, doc="constant switching gain")
    fix_b1: bool = flag(True, "use the known bhat1 = C_p B_p = K_u b_s / M instead of the estimate")
    b1_floor: float = param(10.0, "N/(V*s)", doc="projection floor on the estimated bhat1")


PARAMS = record("controller:vss-ao", ("c", 1), ("psi1", 1), ("psi2", 1), ("psi3", 1), ("psi4", 1), ("psi5", 1),
                ("kf", 1),
                ("b1", 1),  # fixed bhat1 [N/(V*s)]; 0 means use the estimator's
                ("b1floor", 1),  # projection floor on bhat1 when taken from the estimator
                ("ts", 1))


@numba.njit(cache=True)
def step(p, s, out, est, y: float, yd: float, yd_dot: float) -> float:
    """One sample; returns the unsaturated voltage [V]."""
    e0 = yd - y
    c = p.c
    if s.active == 0.0:
        s.active = 1.0
        s.integral = -e0 / c
    sv = c * s.integral + e0
    out.s = sv
    b1 = p.b1
    if b1 <= 0.0:
        b1 = max(est.theta[4], p.b1floor)
    x2 = est.xhat[1]
    x3 = est.xhat[2]
    x4 = est.xhat[3]
    ueq = (c * e0 + yd_dot - est.theta[0] * y - x2 - x3 - x4) / b1
    out.u_eq = ueq
    gain = (p.psi1 * abs(y) + p.psi2 * abs(x2) + p.psi3 * abs(x3) + p.psi4 * abs(x4) + p.psi5 * abs(e0) + p.kf)
    u = ueq + gain * sgn(sv)
    s.integral += p.ts * e0
    return u


def pack(cfg: VSSAOConfig, ctx: PackContext) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    p = new_record(PARAMS, {"c": cfg.c, "psi1": cfg.psi1, "psi2": cfg.psi2, "psi3": cfg.psi3, "psi4": cfg.psi4,
                            "psi5": cfg.psi5, "kf": cfg.k_f, "b1": ctx.gripper.hf_gain if cfg.fix_b1 else 0.0,
                            "b1floor": cfg.b1_floor, "ts": ctx.sample_period_s})
    return p, new_record(STATE), new_output()


SPEC = register("vss-ao", config=VSSAOConfig, params=PARAMS, state=STATE, pack=pack, step=step,
                summary="the paper's VSS with the adaptive observer (Fig. 4); needs noise-free 10 kHz data")
