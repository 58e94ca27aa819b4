"""``admittance``: damping control through the motor's back-EMF, ``u = y/K_u + (B/(K_u b_d)) e0``.

The force error commands a finger velocity ``v = (y_d - y)/b_d``. The finger obeys ``M dv/dt + B v = K_u u - F``,
so the voltage that holds velocity ``v`` against the measured force is ``u = y/K_u + (B/(K_u b_d)) e0``. The force
then approaches ``y_d`` with a time constant of about ``b_d/k_w``: fast on hard, slow on soft workpieces, which is
why damping control needs its gain tuned to the workpiece.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numba
import numpy as np

from gripforce.controllers.base import ControllerConfig, new_output, register
from gripforce.layout import new_record, record
from gripforce.params import param
from gripforce.registry import PackContext


@dataclass(frozen=True, kw_only=True)
class AdmittanceConfig(ControllerConfig):
    """Damping (admittance) control: the force error commands a finger velocity ``v = (y_d - y)/b_d``."""

    section: ClassVar[str] = "controller.admittance"

    b_d: float = param(250.0, "N*s/m", doc="desired damping")


PARAMS = record("controller:admittance", ("ka", 1), ("ku", 1))  # ka = B/(K_u b_d) [V/N]
STATE = record("controller:admittance/state", ("unused", 1))


@numba.njit(cache=True)
def step(p, s, out, est, y: float, yd: float, yd_dot: float) -> float:
    """One sample; returns the unsaturated voltage [V]."""
    out.s = np.nan
    out.u_eq = np.nan
    return y / p.ku + p.ka * (yd - y)


def pack(cfg: AdmittanceConfig, ctx: PackContext) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    g = ctx.gripper
    p = new_record(PARAMS, {"ka": g.B / (g.K_u * cfg.b_d), "ku": g.K_u})
    return p, new_record(STATE), new_output()


SPEC = register("admittance", config=AdmittanceConfig, params=PARAMS, state=STATE, pack=pack, step=step,
                summary="damping control through the back-EMF: needs its gain tuned to the workpiece")
