"""One sample of the controller side: the code the simulator, the real-time runner and the C all execute."""

from __future__ import annotations

import math

import numba

from gripforce.registry import controller_step, estimator_input, estimator_update

__all__ = ["controller_sample"]


@numba.njit(cache=True, inline="always")
def controller_sample(ep, es, eo, cp, cs, co, y_meas: float, closed: bool, u_open: float, yd: float, yd_dot: float,
                      adapt: bool, u_max: float) -> tuple[float, float]:
    """One sample; returns ``(u_unsaturated, u_applied)`` [V].

    The estimator takes the measured force ``y_meas`` [N] (adapting if ``adapt``); in closed loop the controller
    computes the command from it and the reference ``yd`` [N] with slope ``yd_dot`` [N/s], in open loop the
    command is ``u_open``; it is saturated to ``+-u_max`` and recorded by the estimator as the input held until
    the next sample. A non-finite command is never applied (0 V instead; the simulator ends the case).
    """
    estimator_update(ep, es, eo, y_meas, adapt)
    if closed:
        u_raw = controller_step(cp, cs, co, eo, y_meas, yd, yd_dot)
    else:
        u_raw = u_open
    if math.isfinite(u_raw):
        u = min(max(u_raw, -u_max), u_max)
    else:
        u = 0.0
    estimator_input(ep, es, eo, u)
    return u_raw, u
