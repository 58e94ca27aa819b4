"""The grasp as it runs on a board: the supervisor's sample behind the board's input checks and latched faults.

:func:`grasp_step` is what :class:`gripforce.sim.runner.Runner` runs for a grasp scenario and what the generated
C exports as ``gf_step(s, y, encoder_count)``: the same checks as :func:`gripforce.sim.board.step` (a non-finite
or implausible force is not applied, the last voltage is held and ``FAULT_INPUT`` latched; a non-finite command
is replaced by 0 V and latches ``FAULT_OUTPUT``), around :func:`gripforce.sim.supervisor.grasp_sample`.
"""

from __future__ import annotations

import math

import numba

from gripforce.sim.supervisor import grasp_sample

__all__ = ["grasp_step", "phase"]


@numba.njit(cache=True)
def grasp_step(bp, bs, gp, gs, ep, es, eo, cp, cs, co, y: float, count: int) -> float:
    """One grasp sample: force ``y`` [N] and encoder ``count`` measured now; returns the command [V] to hold."""
    if not (abs(y) <= bp.y_bound):
        bs.fault_input = 1.0
        return bs.u_held
    u_raw, u = grasp_sample(gp, gs, ep, es, eo, cp, cs, co, y, count, bp.u_max, bs.frozen == 0.0)
    if not math.isfinite(u_raw):
        bs.fault_output = 1.0
    bs.u_held = u
    return u


@numba.njit(cache=True)
def phase(gs) -> int:
    """The supervisor's phase (an index into :data:`gripforce.sim.supervisor.PHASES`)."""
    return int(gs.phase)
