"""A plain proportional force controller, ``u = y_d / K_u + k_p (y_d - y)``, as a user would add one.

This one file is the whole controller: configuration, layouts, packing and compiled step; the last statement
registers it. Nothing else in gripforce changes, yet simulate, sweeps, the CLI, the real-time runner and the C
generator all take it (tests/test_registry.py).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numba

from gripforce.controllers import ControllerConfig, register
from gripforce.controllers.base import new_output
from gripforce.layout import new_record, record
from gripforce.params import param


@dataclass(frozen=True, kw_only=True)
class PConfig(ControllerConfig):
    """Proportional control with a static feedforward of the reference."""

    section: ClassVar[str] = "controller.p"

    k_p: float = param(0.3, "V/N", lo_open=False, doc="proportional gain")


PARAMS = record("controller:p", ("kp", 1), ("ku", 1))
STATE = record("controller:p/state", ("unused", 1))


@numba.njit(cache=True, inline="always")
def step(p, s, out, est, y, yd, yd_dot):
    out.s = yd - y
    out.u_eq = yd / p.ku
    return yd / p.ku + p.kp * (yd - y)


def pack(cfg, ctx):
    return new_record(PARAMS, {"kp": cfg.k_p, "ku": ctx.gripper.K_u}), new_record(STATE), new_output()


SPEC = register("p", config=PConfig, params=PARAMS, state=STATE, pack=pack, step=step,
                summary="proportional control (a plug-in written in the tests)")
