"""Packing grasp scenarios into the grasp loop's batch (:class:`gripforce.sim.grasp_engine.GraspBatch`)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from gripforce.errors import ConfigError
from gripforce.layout import new_record
from gripforce.metrics import hf_window_needs_fft
from gripforce.scenario.types import Scenario
from gripforce.sim.case import Packed, _stack, pack_algorithms
from gripforce.sim.engine import METRIC_OPTIONS, WINDOW_EXACT, WINDOW_FFT
from gripforce.sim.grasp_engine import GraspBatch
from gripforce.sim.plants import pack_plants
from gripforce.sim.supervisor import SQUEEZE, pack_supervisor

__all__ = ["grasp_samples", "hand_over_index", "pack_grasp_batch"]


def grasp_samples(sc: Scenario) -> int:
    """The number of samples of a grasp scenario."""
    assert sc.grasp is not None
    return int(round(sc.grasp.duration_s / sc.sample_period_s))


def pack_grasp_batch(scenarios: Sequence[Scenario], *, case_index: np.ndarray | None = None,
                     seed: int | None = None) -> GraspBatch:
    """Pack grasp scenarios that share a controller, an estimator, a sample period and a duration.

    Gap, approach speed and every other grasp setting, the gripper, workpiece and sensor may differ per case.
    """
    if len(scenarios) == 0:
        raise ConfigError("a batch needs at least one scenario")
    first = scenarios[0]
    if first.grasp is None:
        raise ConfigError("pack_grasp_batch needs grasp scenarios")
    Ts = first.sample_period_s
    n = grasp_samples(first)
    nc = len(scenarios)
    packed: list[Packed] = []
    sup: list[tuple[np.ndarray, np.ndarray]] = []
    cache: dict[object, Packed] = {}
    for sc in scenarios:
        if sc.grasp is None or (sc.controller, sc.estimator, sc.sample_period_s, grasp_samples(sc)) != (
                first.controller, first.estimator, Ts, n):
            raise ConfigError("a grasp batch shares its controller, estimator, sample period and duration")
        key = (sc.model_gripper or sc.gripper, sc.controller_config, sc.estimator_config)
        if key not in cache:
            cache[key] = pack_algorithms(sc)
        packed.append(cache[key])
        sup.append(pack_supervisor(sc))
    idx = np.arange(nc, dtype=np.int64) if case_index is None else np.asarray(case_index, dtype=np.int64)
    if idx.shape != (nc,):
        raise ConfigError(f"case_index needs {nc} entries, got shape {idx.shape}")
    plant, plant_state = pack_plants(list(scenarios))
    return GraspBatch(
        plant=plant, plant_state=plant_state,
        ep=_stack([p.ep for p in packed]), es=_stack([p.es for p in packed]), eo=_stack([p.eo for p in packed]),
        cp=_stack([p.cp for p in packed]), cs=_stack([p.cs for p in packed]), co=_stack([p.co for p in packed]),
        gp=_stack([g for g, _ in sup]), gs=_stack([s for _, s in sup]),
        force_N=np.array([sc.protocol.force_N for sc in scenarios]),
        noise_std=np.array([sc.sensor.noise_std_N for sc in scenarios]),
        quant=np.array([sc.sensor.quantization_N for sc in scenarios]),
        delay=np.array([sc.sensor.delay_samples for sc in scenarios], dtype=np.int64),
        u_max=np.array([sc.simulation.u_max_V for sc in scenarios]),
        case_index=idx, seed=int(first.sensor.seed if seed is None else seed), Ts=float(Ts), n=n,
        force_limit=float(first.simulation.force_limit_N),
        sat_steps=max(1, int(round(first.simulation.saturation_limit_s / Ts))),
        window=new_record(WINDOW_FFT if hf_window_needs_fft(n, Ts, METRIC_OPTIONS[0], METRIC_OPTIONS[1])
                          else WINDOW_EXACT),
    )


def hand_over_index(phase: np.ndarray) -> int:
    """The first sample of force control in a traced ``phase`` (squeeze or later), or its length if none."""
    on = phase >= SQUEEZE
    return int(np.argmax(on)) if np.any(on) else int(phase.shape[0])
