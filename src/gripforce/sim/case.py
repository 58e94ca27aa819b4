"""Packing: scenarios into the one typed structure the engine runs (:class:`gripforce.sim.engine.Batch`)."""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from typing import Any

import numpy as np

from gripforce import registry
from gripforce.errors import ConfigError
from gripforce.estimators import build_estimator
from gripforce.estimators.base import OUTPUT as EST_OUTPUT
from gripforce.layout import new_record
from gripforce.metrics import hf_window_needs_fft
from gripforce.plant.sampled import pack_linear
from gripforce.scenario.types import Scenario
from gripforce.sim.engine import METRIC_OPTIONS, WINDOW_EXACT, WINDOW_FFT, Batch
from gripforce.sim.protocol import ProtocolArrays

__all__ = ["Packed", "pack_algorithms", "pack_batch"]


@dataclasses.dataclass(frozen=True)
class Packed:
    """One scenario's estimator and controller as records (one element each), ready for the compiled step."""

    ep: np.ndarray
    es: np.ndarray
    eo: np.ndarray
    cp: np.ndarray
    cs: np.ndarray
    co: np.ndarray


def pack_algorithms(sc: Scenario) -> Packed:
    """The estimator and controller records of a scenario, built for its model gripper and sample period."""
    model = sc.model_gripper or sc.gripper
    Ts = sc.sample_period_s
    est = build_estimator(sc.estimator or "none", gripper=model, sample_period_s=Ts, config=sc.estimator_config)
    ctrl = registry.get("controller", sc.controller)
    ctx = registry.PackContext(gripper=model, sample_period_s=Ts, estimator=sc.estimator_config)
    cp, cs, co = ctrl.pack(sc.controller_config, ctx)
    return Packed(ep=est.params, es=est.state0, eo=est.output0, cp=cp, cs=cs, co=co)


def _stack(records: Sequence[np.ndarray]) -> np.ndarray:
    """One record array from one-element records of one layout (joined as bytes: np.concatenate promotes the
    structured dtype field by field, 150 us a case). A recarray, so that plain Python (NUMBA_DISABLE_JIT=1)
    reaches the fields by attribute like numba."""
    dtype = records[0].dtype
    data = b"".join(r.tobytes() for r in records)
    return np.frombuffer(data, dtype=dtype).copy().view(np.recarray)


def _timing(protocol: Any) -> tuple[Any, ...]:
    # Everything of a protocol but its force level: what the cases of a batch share.
    return tuple(getattr(protocol, f.name) for f in dataclasses.fields(protocol) if f.name != "force_N")


def pack_batch(scenarios: Sequence[Scenario], pa: ProtocolArrays, *, case_index: np.ndarray | None = None,
               seed: int | None = None) -> Batch:
    """Pack scenarios that share a controller, an estimator, a sample period and a protocol's timing.

    Case ``i`` draws its noise from the stream of ``(seed, case_index[i])``; ``seed`` defaults to the first
    scenario's sensor seed and ``case_index`` to ``0..n-1``.
    """
    if len(scenarios) == 0:
        raise ConfigError("a batch needs at least one scenario")
    first = scenarios[0]
    Ts = first.sample_period_s
    nc = len(scenarios)
    shared = _timing(first.protocol)
    plants: list[np.ndarray] = []
    packed: list[Packed] = []
    cache: dict[Any, Packed] = {}
    for sc in scenarios:
        if (sc.controller, sc.estimator, sc.sample_period_s, _timing(sc.protocol)) != (
                first.controller, first.estimator, Ts, shared):
            raise ConfigError("a batch shares its controller, estimator, sample period and protocol timing")
        plants.append(pack_linear(sc.gripper, sc.workpiece, Ts))
        # Cases with the same model gripper and configurations share their records (copied below).
        key = (sc.model_gripper or sc.gripper, sc.controller_config, sc.estimator_config)
        if key not in cache:
            cache[key] = pack_algorithms(sc)
        packed.append(cache[key])
    if case_index is None:
        idx = np.arange(nc, dtype=np.int64)
    else:
        raw = np.asarray(case_index)
        # Not coerced: float or boolean indices (or negative ones) would silently pick other noise streams.
        if raw.dtype.kind not in "iu" or raw.shape != (nc,) or (raw.size and int(raw.min()) < 0):
            raise ConfigError(f"case_index needs {nc} non-negative integers, got {raw.dtype} of shape {raw.shape}")
        idx = raw.astype(np.int64)
    eo = _stack([p.eo for p in packed])
    assert eo.dtype == EST_OUTPUT
    return Batch(
        plant=_stack(plants),
        ep=_stack([p.ep for p in packed]), es=_stack([p.es for p in packed]), eo=eo,
        cp=_stack([p.cp for p in packed]), cs=_stack([p.cs for p in packed]), co=_stack([p.co for p in packed]),
        force_N=np.array([sc.protocol.force_N for sc in scenarios]),
        noise_std=np.array([sc.sensor.noise_std_N for sc in scenarios]),
        quant=np.array([sc.sensor.quantization_N for sc in scenarios]),
        delay=np.array([sc.sensor.delay_samples for sc in scenarios], dtype=np.int64),
        u_max=np.array([sc.simulation.u_max_V for sc in scenarios]),
        case_index=idx,
        mode=pa.mode, u_open=pa.u_open, shape=pa.shape, shape_dot=pa.shape_dot, adapt=pa.adapt,
        seed=int(first.sensor.seed if seed is None else seed), Ts=float(Ts),
        force_limit=float(first.simulation.force_limit_N),
        sat_steps=max(1, int(round(first.simulation.saturation_limit_s / Ts))), k_force=int(pa.k_force),
        window=new_record(WINDOW_FFT if hf_window_needs_fft(pa.n - pa.k_force, Ts, METRIC_OPTIONS[0],
                                                            METRIC_OPTIONS[1]) else WINDOW_EXACT),
    )
