"""The hybrid contact plant of spec §8 (issue #13): gap, unilateral contact, release, armature inductance,
current limit and encoder, propagated exactly between events that are located inside the sample period.

Python side: :func:`build` precomputes everything the compiled step needs into a parameter record
(:data:`PARAM_DTYPE`); :func:`initial_state` gives the state record (:data:`STATE_DTYPE`). Compiled side
(``numba.njit``, allocation-free, in the subset that translates to C99): :func:`step` advances the state
over one sample period under a held voltage (:func:`step_cached` the same for loops that keep the state in
scalar locals), and the outputs :func:`force`, :func:`current`,
:func:`encoder_count`, :func:`encoder_position`, :func:`finger_position` and :func:`compression` read it.
:func:`simulate` runs a whole input sequence (for studies and tests). See ``docs/contact.md``.
"""

from __future__ import annotations

from gripforce.plant.hybrid.build import build, initial_state
from gripforce.plant.hybrid.layout import (
    CONTACT,
    EV_LIMIT_NEG,
    EV_LIMIT_OFF,
    EV_LIMIT_POS,
    EV_NAMES,
    EV_RELEASE,
    EV_TOUCH,
    FREE,
    MODE_NAMES,
    PARAM_DTYPE,
    STATE_DTYPE,
    STATUS_OK,
    STATUS_TOO_MANY_EVENTS,
)
from gripforce.plant.hybrid.outputs import compression, current, encoder_count, encoder_position, finger_position, force
from gripforce.plant.hybrid.run import simulate
from gripforce.plant.hybrid.step import step, step_cached

__all__ = [
    "CONTACT",
    "EV_LIMIT_NEG",
    "EV_LIMIT_OFF",
    "EV_LIMIT_POS",
    "EV_NAMES",
    "EV_RELEASE",
    "EV_TOUCH",
    "FREE",
    "MODE_NAMES",
    "PARAM_DTYPE",
    "STATE_DTYPE",
    "STATUS_OK",
    "STATUS_TOO_MANY_EVENTS",
    "build",
    "compression",
    "current",
    "encoder_count",
    "encoder_position",
    "finger_position",
    "force",
    "initial_state",
    "simulate",
    "step",
    "step_cached",
]
