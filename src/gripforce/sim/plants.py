"""The plant a case runs on, chosen at compile time by the type of its parameter record (as the algorithms are).

Two plants: the linear in-contact plant of spec §2 (:data:`gripforce.plant.sampled.LINEAR`, one ZOH product per
period, which can pull on the workpiece) and the hybrid contact plant of spec §8 (:mod:`gripforce.plant.hybrid`:
gap, unilateral contact and release, armature inductance, current limit, encoder). The loops call the generic
functions below; numba's ``@overload`` picks the plant's own code from the numba type of the parameter record,
so a batch compiles only the plant it uses and the loop has no branch on it.

The plant state travels in six scalar locals ``x0..x5`` (the linear plant uses four; LLVM drops the others), so
that it stays in registers across periods. With ``g = 0``, ``L_a = 0``, no current limit and no release the
hybrid plant computes the linear plant's ZOH product and force operation for operation (bit for bit).
"""

from __future__ import annotations

import functools
from typing import Any

import numba
import numpy as np
from numba.extending import overload

from gripforce.layout import new_record, record
from gripforce.plant import hybrid
from gripforce.plant.hybrid.layout import PARAM_DTYPE, STATE_DTYPE
from gripforce.plant.sampled import LINEAR, force, pack_linear, zoh_step
from gripforce.scenario.types import Scenario

__all__ = ["LINEAR_STATE", "pack_plants", "plant_current", "plant_encoder", "plant_event", "plant_force",
           "plant_n_events", "plant_start", "plant_step"]

LINEAR_STATE = record("plant:linear/state", ("unused", 1))
"""The linear plant's state record: one unused field. Its four states live in the loop's locals; the record exists
so that both plant kinds pass the engine the same (params, state) pair."""

_LINEAR_T = numba.from_dtype(LINEAR)
_HYBRID_T = numba.from_dtype(PARAM_DTYPE)


def _kind(pl: Any) -> str:
    """``"linear"`` or ``"hybrid"``, from a numba type (compiling) or a record (plain Python)."""
    if isinstance(pl, numba.types.Type):
        if pl == _LINEAR_T:
            return "linear"
        if pl == _HYBRID_T:
            return "hybrid"
        raise TypeError(f"no plant has the parameter record type {pl}")
    return "hybrid" if pl.dtype == PARAM_DTYPE else "linear"


# ------------------------------------------------------------------------------------------------ packing
@functools.lru_cache(maxsize=256)
def _hybrid_record(gripper: Any, workpiece: Any, Ts: float, u_max: float) -> np.void:
    # The record does not depend on the gap but through its field ``gap`` (set per case): cases that differ in the
    # gap, the seed, the controller or the grasp settings share one build (about 1.5 ms, 6-8 ms with L_a and i_max).
    return hybrid.build(gripper, workpiece, 0.0, Ts, u_max_V=u_max)


def pack_plants(scenarios: list[Scenario]) -> tuple[np.ndarray, np.ndarray]:
    """The plant parameter and state records of a batch: ``(plant, plant_state)``, one element per case.

    Every case of a batch has the same plant kind (``simulation.plant``, shared by a batch).
    """
    kind = scenarios[0].simulation.plant
    nc = len(scenarios)
    if kind == "linear":
        recs = [pack_linear(sc.gripper, sc.workpiece, sc.sample_period_s) for sc in scenarios]
        plant = (np.concatenate(recs) if nc > 1 else recs[0].copy()).view(np.recarray)
        return plant, np.concatenate([new_record(LINEAR_STATE)] * nc).view(np.recarray)
    plant_h = np.zeros(nc, dtype=PARAM_DTYPE)
    state = np.zeros(nc, dtype=STATE_DTYPE)
    for i, sc in enumerate(scenarios):
        plant_h[i] = _hybrid_record(sc.gripper, sc.workpiece, float(sc.sample_period_s), float(sc.simulation.u_max_V))
        plant_h[i]["gap"] = sc.grasp.gap_m if sc.grasp is not None else 0.0
        state[i] = hybrid.initial_state(plant_h[i])
    return plant_h.view(np.recarray), state.view(np.recarray)


# ------------------------------------------------------------------------------- generic (plain Python)
# These bodies run with NUMBA_DISABLE_JIT=1; compiled callers get the overloads below.
def plant_start(pl: Any, ps: Any) -> tuple[float, float, float, float, float, float]:
    """The initial state ``x0..x5`` (the linear plant starts at rest in contact: zeros)."""
    if _kind(pl) == "hybrid":
        x = ps.x
        return x[0], x[1], x[2], x[3], x[4], x[5]
    return 0.0, 0.0, 0.0, 0.0, 0.0, 0.0


def plant_force(pl: Any, ps: Any, x0: float, x1: float, x2: float, x3: float, x4: float, x5: float) -> float:
    """The sensor force [N] at the current instant."""
    if _kind(pl) == "hybrid":
        return hybrid.force(pl, ps)
    return force(pl, x0, x1, x2, x3)


def plant_step(pl: Any, ps: Any, x0: float, x1: float, x2: float, x3: float, x4: float, x5: float, u: float
               ) -> tuple[float, float, float, float, float, float]:
    """The state after one sample period under the held command ``u`` [V]."""
    if _kind(pl) == "hybrid":
        return hybrid.step_cached(pl, ps, x0, x1, x2, x3, x4, x5, u)
    n0, n1, n2, n3 = zoh_step(pl, x0, x1, x2, x3, u)
    return n0, n1, n2, n3, x4, x5


def plant_current(pl: Any, ps: Any) -> float:
    """The armature current [A] at the current instant (NaN for the linear plant, which does not model it)."""
    if _kind(pl) == "hybrid":
        return hybrid.current(pl, ps)
    return np.nan


def plant_encoder(pl: Any, ps: Any) -> int:
    """The encoder count now (0 for the linear plant and without an encoder)."""
    if _kind(pl) == "hybrid":
        return hybrid.encoder_count(pl, ps)
    return 0


def plant_n_events(pl: Any, ps: Any) -> int:
    """Events located in the last period (touch, release, current limit)."""
    if _kind(pl) == "hybrid":
        return ps.n_ev
    return 0


def plant_event(pl: Any, ps: Any, j: int) -> tuple[int, float]:
    """Event ``j`` of the last period: ``(kind, time from the period's start [s])`` (``j < min(n, N_EV_REC)``)."""
    if _kind(pl) == "hybrid":
        return ps.ev_kind[j], ps.ev_t[j]
    return 0, 0.0


# ----------------------------------------------------------------------------------------- overloads
@overload(plant_start, inline="always")
def _plant_start(pl, ps):
    if _kind(pl) == "hybrid":
        def impl(pl, ps):
            x = ps.x
            return x[0], x[1], x[2], x[3], x[4], x[5]
    else:
        def impl(pl, ps):
            return 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    return impl


@overload(plant_force, inline="always")
def _plant_force(pl, ps, x0, x1, x2, x3, x4, x5):
    if _kind(pl) == "hybrid":
        def impl(pl, ps, x0, x1, x2, x3, x4, x5):
            return hybrid.force(pl, ps)
    else:
        def impl(pl, ps, x0, x1, x2, x3, x4, x5):
            return force(pl, x0, x1, x2, x3)
    return impl


@overload(plant_step, inline="always")
def _plant_step(pl, ps, x0, x1, x2, x3, x4, x5, u):
    if _kind(pl) == "hybrid":
        def impl(pl, ps, x0, x1, x2, x3, x4, x5, u):
            return hybrid.step_cached(pl, ps, x0, x1, x2, x3, x4, x5, u)
    else:
        def impl(pl, ps, x0, x1, x2, x3, x4, x5, u):
            n0, n1, n2, n3 = zoh_step(pl, x0, x1, x2, x3, u)
            return n0, n1, n2, n3, x4, x5
    return impl


@overload(plant_current, inline="always")
def _plant_current(pl, ps):
    if _kind(pl) == "hybrid":
        def impl(pl, ps):
            return hybrid.current(pl, ps)
    else:
        def impl(pl, ps):
            return np.nan
    return impl


@overload(plant_encoder, inline="always")
def _plant_encoder(pl, ps):
    if _kind(pl) == "hybrid":
        def impl(pl, ps):
            return hybrid.encoder_count(pl, ps)
    else:
        def impl(pl, ps):
            return 0
    return impl


@overload(plant_n_events, inline="always")
def _plant_n_events(pl, ps):
    if _kind(pl) == "hybrid":
        def impl(pl, ps):
            return ps.n_ev
    else:
        def impl(pl, ps):
            return 0
    return impl


@overload(plant_event, inline="always")
def _plant_event(pl, ps, j):
    if _kind(pl) == "hybrid":
        def impl(pl, ps, j):
            return ps.ev_kind[j], ps.ev_t[j]
    else:
        def impl(pl, ps, j):
            return 0, 0.0
    return impl
