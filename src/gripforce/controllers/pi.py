"""``pi``: explicit PI force control with a bumpless start, ``u = k_p e0 + k_i integral(e0)``.

The integral starts at the static input of the force measured at the first closed-loop sample (``y/K_u``, since
``G(0) = K_u``), so the command does not jump.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numba
import numpy as np

from gripforce.controllers.base import ControllerConfig, new_output, register
from gripforce.controllers.vss import STATE
from gripforce.layout import new_record, record
from gripforce.params import param
from gripforce.registry import PackContext


@dataclass(frozen=True, kw_only=True)
class PIConfig(ControllerConfig):
    """Explicit PI force control: ``u = k_p e0 + k_i integral(e0)``, started bumpless.

    The integral starts at the static input of the force measured at the first closed-loop sample
    (``y/K_u``, since ``G(0) = K_u``), so the command does not jump. Tuning rule: ``k_p = 2/K_u`` and
    ``k_i = omega_i/K_u`` with ``omega_i = 80 rad/s``, the best pair of a grid search over the known box's
    corners (worst overshoot 5.7 %, worst 2 % settling 0.61 s on the reference gripper). No fixed PI is both
    fast on the softest and well damped on the hardest workpiece: the soft workpiece's slow pole-zero pair
    (-1.5 and -5 rad/s at k_w = 500) leaves a slow tail.
    """

    section: ClassVar[str] = "controller.pi"

    k_p: float = param(0.2, "V/N", lo_open=False, doc="proportional gain")
    k_i: float = param(8.0, "V/(N*s)", lo_open=False, doc="integral gain")


PARAMS = record("controller:pi", ("kp", 1), ("ki", 1), ("ku", 1), ("ts", 1))


@numba.njit(cache=True)
def step(p, s, out, est, y: float, yd: float, yd_dot: float) -> float:
    """One sample; returns the unsaturated voltage [V]."""
    e0 = yd - y
    if s.active == 0.0:
        s.active = 1.0
        # Bumpless start: the integral holds the static input of the force measured now, y / K_u.
        s.integral = y / (p.ku * p.ki) if p.ki > 0.0 else 0.0
    out.s = np.nan
    out.u_eq = np.nan
    u = p.kp * e0 + p.ki * s.integral
    s.integral += p.ts * e0
    return u


def pack(cfg: PIConfig, ctx: PackContext) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    p = new_record(PARAMS, {"kp": cfg.k_p, "ki": cfg.k_i, "ku": ctx.gripper.K_u, "ts": ctx.sample_period_s})
    return p, new_record(STATE), new_output()


SPEC = register("pi", config=PIConfig, params=PARAMS, state=STATE, pack=pack, step=step,
                summary="PI force control with a bumpless start: slow tail on soft workpieces")
