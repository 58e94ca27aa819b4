"""The controller as it runs on a board: one sample at a time, with input checks and latched faults.

The real-time :class:`gripforce.sim.runner.Runner` and the generated C both run these functions, so they fault
alike. A sample whose input is not finite, or whose force or reference lies beyond a plausibility bound
(:attr:`gripforce.scenario.SimulationConfig.force_limit_N` times :data:`PLAUSIBILITY_FACTOR` by default), is not
applied to the estimator or controller state: the last applied voltage is held and the input fault is latched.
A non-finite command is replaced by 0 V and latches the output fault. Clearing the faults resumes control,
because a rejected sample never reached the state.
"""

from __future__ import annotations

import math

import numba

from gripforce.layout import record
from gripforce.sim.sample import controller_sample

__all__ = ["FAULT_DIVERGED", "FAULT_INPUT", "FAULT_OUTPUT", "PARAMS", "PLAUSIBILITY_FACTOR", "STATE", "observe",
           "step"]

PLAUSIBILITY_FACTOR = 100.0
"""A measured force or a reference beyond this many times the scenario's force limit is implausible."""

FAULT_INPUT = 1  # a non-finite or implausible input was passed (sample ignored)
FAULT_DIVERGED = 2  # the estimate became non-finite; adaptation stopped
FAULT_OUTPUT = 4  # the command was non-finite and 0 V was applied instead

PARAMS = record("board", ("u_max", 1),  # command saturation [V]
                ("y_bound", 1))  # plausibility bound on |force| and |reference| [N]
STATE = record("board/state", ("u_held", 1),  # the voltage applied at the last accepted sample [V]
               ("frozen", 1),  # 1: estimates frozen
               ("fault_input", 1), ("fault_output", 1))  # latched faults (0 or 1)


@numba.njit(cache=True)
def observe(bp, bs, ep, es, eo, cp, cs, co, y: float, u: float) -> float:
    """One identification sample: force ``y`` [N] now, input ``u`` [V] held until the next; returns the applied u."""
    if not (abs(y) <= bp.y_bound) or not math.isfinite(u):
        bs.fault_input = 1.0
        return bs.u_held
    _, u_applied = controller_sample(ep, es, eo, cp, cs, co, y, False, u, 0.0, 0.0, bs.frozen == 0.0,
                                         bp.u_max)
    bs.u_held = u_applied
    return u_applied


@numba.njit(cache=True)
def step(bp, bs, ep, es, eo, cp, cs, co, y: float, yd: float, yd_dot: float) -> float:
    """One closed-loop sample: force ``y`` [N], reference ``yd`` [N] and its slope [N/s]; returns the command [V]."""
    if not (abs(y) <= bp.y_bound) or not (abs(yd) <= bp.y_bound) or not math.isfinite(yd_dot):
        bs.fault_input = 1.0
        return bs.u_held
    u_raw, u = controller_sample(ep, es, eo, cp, cs, co, y, True, 0.0, yd, yd_dot, bs.frozen == 0.0, bp.u_max)
    if not math.isfinite(u_raw):
        bs.fault_output = 1.0
    bs.u_held = u
    return u


@numba.njit(cache=True)
def status(bs, eo) -> int:
    """The latched faults as a bit set of FAULT_*; 0 is OK."""
    flags = 0
    if bs.fault_input != 0.0:
        flags += FAULT_INPUT
    if eo.status != 0.0:
        flags += FAULT_DIVERGED
    if bs.fault_output != 0.0:
        flags += FAULT_OUTPUT
    return flags
