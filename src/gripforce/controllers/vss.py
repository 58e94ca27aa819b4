"""``vss``: the switching VSS without observer (paper Fig. 3), ``u = (psi1 |y| + psi5 |e0| + k_f) sgn(s)``.

The sliding surface is ``s = c integral(e0) + e0`` with ``e0 = y_d - y`` [N], started on the surface (``s = 0`` at
the first closed-loop sample: integral sliding mode, no reaching phase). Sliding needs ``psi1 > 1/K_u`` and
``psi5 > c/b1`` (spec §5). It chatters: that is what Fig. 3 shows.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numba
import numpy as np

from gripforce.controllers.base import ControllerConfig, new_output, register, sgn
from gripforce.layout import new_record, record
from gripforce.params import param
from gripforce.registry import PackContext


@dataclass(frozen=True, kw_only=True)
class VSSConfig(ControllerConfig):
    """Switching VSS without observer (paper Fig. 3): ``u = (psi1 |y| + psi5 |e0| + k_f) sgn(s)``.

    Sliding needs ``psi1 > 1/K_u`` and ``psi5 > c/b1`` (spec §5).
    """

    section: ClassVar[str] = "controller.vss"

    c: float = param(20.0, "1/s", doc="sliding-surface gain")
    psi1: float = param(0.15, "V/N", lo_open=False, doc="switching gain on |y|")
    psi5: float = param(0.2, "V/N", lo_open=False, doc="switching gain on |e0|")
    k_f: float = param(1.0, "V", lo_open=False, doc="constant switching gain")


PARAMS = record("controller:vss", ("c", 1), ("psi1", 1), ("psi5", 1), ("kf", 1), ("ts", 1))
STATE = record("controller:vss/state",
               ("active", 1),  # 1 after the first closed-loop step
               ("integral", 1))  # integral of e0 [N*s]


@numba.njit(cache=True)
def step(p, s, out, est, y: float, yd: float, yd_dot: float) -> float:
    """One sample; returns the unsaturated voltage [V]."""
    e0 = yd - y
    if s.active == 0.0:
        s.active = 1.0
        s.integral = -e0 / p.c
    sv = p.c * s.integral + e0
    out.s = sv
    out.u_eq = np.nan
    u = (p.psi1 * abs(y) + p.psi5 * abs(e0) + p.kf) * sgn(sv)
    s.integral += p.ts * e0
    return u


def pack(cfg: VSSConfig, ctx: PackContext) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    p = new_record(PARAMS, {"c": cfg.c, "psi1": cfg.psi1, "psi5": cfg.psi5, "kf": cfg.k_f,
                            "ts": ctx.sample_period_s})
    return p, new_record(STATE), new_output()


SPEC = register("vss", config=VSSConfig, params=PARAMS, state=STATE, pack=pack, step=step,
                summary="switching VSS without observer (paper Fig. 3); chatters")
