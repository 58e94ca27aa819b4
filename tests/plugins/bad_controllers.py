"""Controllers that break the contract, each in one way, so the conformance checks are seen to fail."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numba
import numpy as np

from gripforce.controllers import ControllerConfig, register
from gripforce.controllers.base import new_output
from gripforce.layout import new_record, record
from gripforce.params import param


@dataclass(frozen=True, kw_only=True)
class AllocConfig(ControllerConfig):
    section: ClassVar[str] = "controller.bad-alloc"

    k_p: float = param(0.3, "V/N", lo_open=False, doc="proportional gain")


ALLOC = record("controller:bad-alloc", ("kp", 1), ("ku", 1))
STATE = record("controller:bad/state", ("last", 1))


@numba.njit(cache=True)
def alloc_step(p, s, out, est, y, yd, yd_dot):
    scratch = np.empty(4)  # a heap allocation in the step: what no board can afford
    scratch[0] = yd - y
    out.s = scratch[0]
    out.u_eq = math.nan
    return yd / p.ku + p.kp * scratch[0]


@dataclass(frozen=True, kw_only=True)
class DriftConfig(ControllerConfig):
    section: ClassVar[str] = "controller.bad-reset"

    k_p: float = param(0.3, "V/N", lo_open=False, doc="proportional gain")


DRIFT = record("controller:bad-reset", ("kp", 1), ("ku", 1))


@numba.njit(cache=True, inline="always")
def drift_step(p, s, out, est, y, yd, yd_dot):
    p.kp = p.kp * 1.0001  # writes its parameters: a reset cannot restore them
    out.s = yd - y
    out.u_eq = math.nan
    return yd / p.ku + p.kp * (yd - y)


def _pack(layout):
    def pack(cfg, ctx):
        return new_record(layout, {"kp": cfg.k_p, "ku": ctx.gripper.K_u}), new_record(STATE), new_output()

    return pack


ALLOC_SPEC = register("bad-alloc", config=AllocConfig, params=ALLOC, state=STATE, pack=_pack(ALLOC),
                      step=alloc_step, summary="allocates in its step (test only)")
DRIFT_SPEC = register("bad-reset", config=DriftConfig, params=DRIFT, state=STATE, pack=_pack(DRIFT),
                      step=drift_step, summary="writes its parameters (test only)")
