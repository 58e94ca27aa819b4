"""Batches and single runs on a chosen plant (:class:`~gripforce.cosim.plantspec.PlantSpec`).

:func:`simulate_batch_on` returns the :class:`~gripforce.simulate.BatchResult` of
:func:`gripforce.simulate.simulate_batch` whatever the plant, so the sweep's chunk, ``identify`` and the
commands need one call for both. On the exact plant it *is* ``simulate_batch``. On MuJoCo each case is one
compiled co-simulation (:func:`gripforce.cosim.mujoco.run_mujoco_case`, or for the grasp protocol
:func:`gripforce.cosim.mjgrasp_case.run_mujoco_grasp_case`) on its own model, built from the case's scenario (its
gap included); case ``i`` draws the noise stream of ``(seed, case_index[i])``, the stream its exact-engine twin
draws, so a case's result depends on nothing else (not the batch, the chunking, the thread or the backend).
The co-simulation loops release the GIL, so ``threads > 1`` runs cases in parallel threads.
"""

from __future__ import annotations

from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor
from typing import Any

import numpy as np

from gripforce.cosim.plantspec import PlantSpec
from gripforce.errors import ConfigError
from gripforce.scenario.types import Scenario
from gripforce.sim.results import BatchResult, SimulationResult

__all__ = ["simulate_batch_on", "simulate_on"]


def simulate_batch_on(plant: PlantSpec | None, scenarios: Sequence[Scenario], *,
                      case_index: np.ndarray | None = None, seed: int | None = None, n_traces: int = 0,
                      excitation: np.ndarray | None = None, parallel: bool = True, threads: int = 1) -> BatchResult:
    """:func:`gripforce.simulate.simulate_batch` with the plant ``plant`` (None: the exact plant).

    ``parallel`` is the exact engine's (numba's parallel loop); ``threads`` the number of MuJoCo cases run at
    once. Neither changes a bit of the results.
    """
    from gripforce.sim.batch import simulate_batch

    if plant is None or plant.is_exact:
        return simulate_batch(scenarios, case_index=case_index, seed=seed, n_traces=n_traces, excitation=excitation,
                              parallel=parallel)
    from gripforce.cosim.mjgrasp_case import check_grasp_gripper, run_mujoco_grasp_case
    from gripforce.cosim.mujoco import run_mujoco_case
    from gripforce.metrics import N_METRICS

    scs = list(scenarios)
    if not scs:
        raise ConfigError("simulate_batch_on needs at least one scenario")
    first = scs[0]
    for s in scs[1:]:
        if (s.estimator, s.controller, s.protocol, s.sample_period_s) != (
                first.estimator, first.controller, first.protocol, first.sample_period_s):
            raise ConfigError("the scenarios of a batch must share controller, estimator, protocol and sample period")
    idx = np.arange(len(scs), dtype=np.int64) if case_index is None else np.asarray(case_index, dtype=np.int64)
    if idx.shape != (len(scs),):
        raise ConfigError(f"case_index has shape {idx.shape}, expected ({len(scs)},)")
    base_seed = first.sensor.seed if seed is None else int(seed)
    grasp = first.grasp is not None
    if any((s.grasp is not None) != grasp for s in scs):
        raise ConfigError("a batch is either grasp scenarios or reference-protocol scenarios")
    if grasp:
        if excitation is not None:
            raise ConfigError("the grasp protocol has no identification phase: excitation does not apply")
        for s in scs:
            check_grasp_gripper(s)
    plant.check(first)  # a bad model or substep: one clear error before any case runs

    def one(i: int) -> Any:
        if grasp:
            return run_mujoco_grasp_case(scs[i], plant.build(scs[i]), case_index=int(idx[i]), seed=base_seed)
        return run_mujoco_case(scs[i], plant.build(scs[i]), excitation=excitation, case_index=int(idx[i]),
                               seed=base_seed)

    n_thr = max(1, min(int(threads), len(scs)))
    if n_thr == 1:
        cases = [one(i) for i in range(len(scs))]
    else:
        with ThreadPoolExecutor(max_workers=n_thr, thread_name_prefix="gripforce-mujoco") as pool:
            cases = list(pool.map(one, range(len(scs))))
    n_tr = min(int(n_traces), len(scs))
    est = np.empty(len(scs), dtype=cases[0].estimate.dtype)
    metrics = np.empty((len(scs), N_METRICS))
    for i, c in enumerate(cases):
        est[i] = c.estimate[0]
        metrics[i] = c.metrics
    traces = np.empty((n_tr, cases[0].trace.shape[0], cases[0].trace.shape[1]))
    for i in range(n_tr):
        traces[i] = cases[i].trace
    extra: dict[str, Any] = {}
    if grasp:
        extra["grasp"] = np.stack([c.grasp for c in cases])
        extra["phases"] = np.concatenate([c.supervisor for c in cases])
    return BatchResult(metrics=metrics, termination=np.array([c.termination for c in cases], dtype=np.int8),
                       steps=np.array([c.steps for c in cases], dtype=np.int64), estimates=est, traces=traces,
                       **extra)


def simulate_on(plant: PlantSpec | None, scenario: Scenario | None = None, *,
                excitation: np.ndarray | None = None) -> SimulationResult:
    """:func:`gripforce.simulate.simulate` with the plant ``plant`` (None: the exact plant)."""
    from gripforce.sim.batch import simulate

    sc = scenario if scenario is not None else Scenario()
    if plant is None or plant.is_exact:
        return simulate(scenario=sc, excitation=excitation)
    from gripforce.cosim.mujoco import simulate_mujoco

    plant.check(sc)
    return simulate_mujoco(scenario=sc, plant=plant.build(sc), excitation=excitation)
