"""``sta``: super-twisting sliding mode, ``u = k1 |s|^(1/2) sgn(s) + v``, ``dv/dt = k2 sgn(s)``, ``v(0) = y_d/K_u``.

A second-order sliding mode on the same surface ``s = c integral(e0) + e0``: continuous in u, so no chattering,
and model-free (it needs no estimator).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numba
import numpy as np

from gripforce.controllers.base import ControllerConfig, new_output, register, sgn
from gripforce.layout import new_record, record
from gripforce.params import param
from gripforce.registry import PackContext


@dataclass(frozen=True, kw_only=True)
class STAConfig(ControllerConfig):
    """Super-twisting: ``u = k1 |s|^(1/2) sgn(s) + v``, ``dv/dt = k2 sgn(s)``, ``v(0) = y_d/K_u``."""

    section: ClassVar[str] = "controller.sta"

    c: float = param(20.0, "1/s", doc="sliding-surface gain")
    k1: float = param(0.6, "V/N^0.5", doc="proportional-root gain")
    k2: float = param(30.0, "V/s", doc="integral switching gain")


PARAMS = record("controller:sta", ("c", 1), ("k1", 1), ("k2", 1), ("ku", 1), ("ts", 1))
STATE = record("controller:sta/state",
               ("active", 1),  # 1 after the first closed-loop step
               ("integral", 1),  # integral of e0 [N*s]
               ("v", 1))  # the integral term [V]


@numba.njit(cache=True)
def step(p, s, out, est, y: float, yd: float, yd_dot: float) -> float:
    """One sample; returns the unsaturated voltage [V]."""
    e0 = yd - y
    if s.active == 0.0:
        s.active = 1.0
        s.integral = -e0 / p.c
        s.v = yd / p.ku if p.ku > 0.0 else 0.0
    sv = p.c * s.integral + e0
    out.s = sv
    out.u_eq = np.nan
    u = p.k1 * math.sqrt(abs(sv)) * sgn(sv) + s.v
    s.v += p.ts * p.k2 * sgn(sv)
    s.integral += p.ts * e0
    return u


def pack(cfg: STAConfig, ctx: PackContext) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    p = new_record(PARAMS, {"c": cfg.c, "k1": cfg.k1, "k2": cfg.k2, "ku": ctx.gripper.K_u,
                            "ts": ctx.sample_period_s})
    return p, new_record(STATE), new_output()


SPEC = register("sta", config=STAConfig, params=PARAMS, state=STATE, pack=pack, step=step,
                summary="super-twisting sliding mode: model-free, continuous, robust to noise")
