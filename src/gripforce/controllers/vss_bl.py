"""``vss-bl``: :mod:`~gripforce.controllers.vss` with the sign replaced by the boundary layer ``sat(s/phi)``.

Smooth, so it does not chatter; inside the layer it is a high-gain linear controller.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numba
import numpy as np

from gripforce.controllers.base import new_output, register
from gripforce.controllers.vss import STATE, VSSConfig
from gripforce.layout import new_record, record
from gripforce.params import param
from gripforce.registry import PackContext


@dataclass(frozen=True, kw_only=True)
class VSSBLConfig(VSSConfig):
    """:class:`VSSConfig` with the sign replaced by the boundary layer ``sat(s/phi)`` (smooth, no chattering)."""

    section: ClassVar[str] = "controller.vss-bl"

    phi: float = param(0.5, "N", doc="boundary-layer width")


PARAMS = record("controller:vss-bl", ("c", 1), ("psi1", 1), ("psi5", 1), ("kf", 1), ("phi", 1), ("ts", 1))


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
    sat = min(1.0, max(-1.0, sv / p.phi))
    u = (p.psi1 * abs(y) + p.psi5 * abs(e0) + p.kf) * sat
    s.integral += p.ts * e0
    return u


def pack(cfg: VSSBLConfig, ctx: PackContext) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    p = new_record(PARAMS, {"c": cfg.c, "psi1": cfg.psi1, "psi5": cfg.psi5, "kf": cfg.k_f, "phi": cfg.phi,
                            "ts": ctx.sample_period_s})
    return p, new_record(STATE), new_output()


SPEC = register("vss-bl", config=VSSBLConfig, params=PARAMS, state=STATE, pack=pack, step=step,
                summary="VSS with a boundary layer sat(s/phi): smooth, no chattering")
