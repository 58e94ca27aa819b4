"""Batch and single simulation: pack, run the compiled engine, return results."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from gripforce import _cache
from gripforce.errors import ConfigError
from gripforce.limits import check_count
from gripforce.metrics import METRIC_NAMES, N_METRICS
from gripforce.scenario.types import Scenario
from gripforce.sim import engine
from gripforce.sim.case import pack_batch
from gripforce.sim.protocol import protocol_arrays
from gripforce.sim.results import BatchResult, SimulationResult, identified_workpiece

__all__ = ["signal_names", "simulate", "simulate_batch"]


def simulate_batch(scenarios: Sequence[Scenario], *, case_index: np.ndarray | None = None, seed: int | None = None,
                   n_traces: int = 0, excitation: np.ndarray | None = None, parallel: bool = True) -> BatchResult:
    """Simulate many scenarios in one compiled call.

    The scenarios must share controller, estimator, sample period and protocol. Case ``i`` draws its noise
    from the stream of ``(seed, case_index[i])``; ``seed`` defaults to the first scenario's sensor seed and
    ``case_index`` to ``0..n-1``. ``parallel=False`` runs the cases on the calling thread (without the GIL),
    so that several threads can each run a batch at once; the results are the same bits either way.
    """
    if len(scenarios) == 0:
        raise ConfigError("simulate_batch needs at least one scenario")
    # Counts are integers, never rounded: n_traces=2.7 or seed=1.5 is a caller's mistake to report.
    n_traces = check_count("simulate_batch(n_traces)", n_traces, 0, 2**62)
    if seed is not None:
        seed = check_count("simulate_batch(seed)", seed, 0, 2**63 - 1)
    first = scenarios[0]
    if first.grasp is not None:
        if excitation is not None:
            raise ConfigError("the grasp protocol has no identification phase: excitation does not apply")
        return _simulate_grasp_batch(scenarios, case_index=case_index, seed=seed, n_traces=n_traces,
                                     parallel=parallel)
    if any(sc.grasp is not None for sc in scenarios):
        raise ConfigError("a batch is either grasp scenarios or reference-protocol scenarios")
    pa = protocol_arrays(first.protocol, first.sample_period_s, excitation)
    b = pack_batch(scenarios, pa, case_index=case_index, seed=seed)
    nc = len(scenarios)
    n_tr = min(n_traces, nc)
    out = engine.Outputs(trace=np.empty((n_tr, pa.n, engine.N_SIG)), metrics=np.empty((nc, N_METRICS)),
                         termination=np.empty(nc, dtype=np.int8), steps=np.empty(nc, dtype=np.int64))
    # A single case runs on the calling thread: starting the thread pool costs more than the case.
    kernel = engine.run_batch if parallel and nc > 1 else engine.run_batch_serial
    name = kernel.__name__  # type: ignore[attr-defined]  # numba's Dispatcher has its function's __name__
    plant = first.simulation.plant
    key = f"{name}:{plant}:{first.estimator}:{first.controller}"
    # CPU seconds of a cold compile on this project's 2-core machine (benchmarks/bench_coldstart.py): the
    # hybrid plant's event location roughly doubles the linear plant's kernel.
    _cache.compiling_notice(key, f"the simulation kernel for {first.controller} with estimator {first.estimator} "
                                 f"on the {plant} plant", estimate_s=20.0 if plant == "hybrid" else 11.0)
    kernel(b, out)
    _cache.compiled(key)
    return BatchResult(metrics=out.metrics, termination=out.termination, steps=out.steps, estimates=b.eo,
                       traces=out.trace)


def _simulate_grasp_batch(scenarios: Sequence[Scenario], *, case_index: np.ndarray | None, seed: int | None,
                          n_traces: int, parallel: bool) -> BatchResult:
    from gripforce.sim import grasp_engine
    from gripforce.sim.grasp_case import pack_grasp_batch

    b = pack_grasp_batch(scenarios, case_index=case_index, seed=seed)
    nc = len(scenarios)
    n_tr = min(int(n_traces), nc)
    out = grasp_engine.GraspOutputs(trace=np.empty((n_tr, b.n, engine.N_SIG)), metrics=np.empty((nc, N_METRICS)),
                                    grasp=np.empty((nc, grasp_engine.N_GRASP)),
                                    termination=np.empty(nc, dtype=np.int8), steps=np.empty(nc, dtype=np.int64))
    kernel = grasp_engine.run_grasp_batch if parallel and nc > 1 else grasp_engine.run_grasp_batch_serial
    first = scenarios[0]
    key = f"{'parallel' if kernel is grasp_engine.run_grasp_batch else 'serial'}:{first.estimator}:{first.controller}"
    _cache.compiling_notice(key, f"the grasp kernel for {first.controller} with estimator {first.estimator}",
                            estimate_s=21.0)
    kernel(b, out)
    _cache.compiled(key)
    return BatchResult(metrics=out.metrics, termination=out.termination, steps=out.steps, estimates=b.eo,
                       traces=out.trace, grasp=out.grasp, phases=b.gs)


def signal_names(sc: Scenario) -> tuple[str, ...]:
    """The traced signals of a scenario: the paper's model has the first 18; the hybrid plant adds the armature
    current (algebraic when L_a = 0), the realistic plant the encoder, the grasp protocol its supervisor's phase
    (:data:`gripforce.sim.engine.TRACE_SIGNALS`)."""
    g = sc.gripper
    names = engine.TRACE_SIGNALS[:engine.N_SIG_REFERENCE]
    hybrid = sc.grasp is not None or sc.simulation.plant == "hybrid"
    if hybrid:
        names += ("current_A",)
    if sc.grasp is not None or (hybrid and (g.L_a > 0.0 or g.i_max > 0.0 or g.counts_per_rev > 0)):
        names += ("encoder_count",)
    if sc.grasp is not None:
        names += ("phase",)
    return names


def simulate(*, scenario: Scenario | None = None, excitation: np.ndarray | None = None, case_index: int = 0,
             **changes: Any) -> SimulationResult:
    """Simulate one scenario with full traces.

    Parameters
    ----------
    scenario : Scenario, optional
        The base scenario (default: the reference protocol, ``vss-ao-online`` with the physical estimator, soft
        workpiece).
    excitation : ndarray, optional
        A user-given identification input [V], one value per sample of the identification phase.
    case_index : int
        The noise stream is that of ``(sensor.seed, case_index)``, as case ``case_index`` of a batch or sweep
        draws it (default 0: the scenario's own stream).
    **changes
        Scenario fields to replace, e.g. ``workpiece=HARD, controller="vss"``.
    """
    if scenario is not None and not isinstance(scenario, Scenario):
        raise ConfigError(f"simulate(scenario=...) must be a Scenario, got {type(scenario).__name__}")
    sc = (scenario or Scenario()).replace(**changes) if changes else (scenario or Scenario())
    batch = simulate_batch([sc], n_traces=1, excitation=excitation, case_index=np.array([case_index], dtype=np.int64))
    Ts = sc.sample_period_s
    tr = batch.traces[0]
    names = signal_names(sc)
    signals = {name: tr[:, j].copy() for j, name in enumerate(engine.TRACE_SIGNALS) if name in names}
    metrics = {name: float(v) for name, v in zip(METRIC_NAMES, batch.metrics[0], strict=True)}
    identified = identified_workpiece(batch.estimates)
    n = tr.shape[0]
    grasp = None
    k_force = int(round(sc.protocol.identification_s / Ts))
    if batch.grasp is not None:
        from gripforce.sim.grasp_case import hand_over_index
        from gripforce.sim.grasp_engine import GRASP_METRICS

        grasp = {name: float(v) for name, v in zip(GRASP_METRICS, batch.grasp[0], strict=True)}
        k_force = hand_over_index(signals["phase"])
    return SimulationResult(scenario=sc, time_s=np.arange(n) * Ts, signals=signals, metrics=metrics,
                            termination=engine.TERMINATIONS[int(batch.termination[0])], steps=int(batch.steps[0]),
                            identified=identified, theta_hat=batch.estimates["theta"][0].copy(),
                            k_force=k_force, grasp=grasp)
