"""One chunk of a sweep: its scenarios through one compiled batch call, tabulated as an Arrow table.

This is what runs on a Dask worker too: it needs the spec and the chunk, nothing on disk.
"""

from __future__ import annotations

import threading
from typing import Any

import numpy as np

from gripforce.metrics import METRIC_NAMES
from gripforce.sweep.spec import GRIPPER_FIELDS, WP_FIELDS, Chunk, SweepSpec

__all__ = ["EST_COLUMNS", "run_chunk", "schema"]

EST_COLUMNS = ("m_w_hat", "b_w_hat", "k_w_hat", *(f"theta_hat_{i}" for i in range(8)))
_KERNEL_LOCK = threading.Lock()  # numba's workqueue layer forbids concurrent parallel calls in one process


def schema(spec: SweepSpec) -> Any:
    """The Arrow schema of a sweep's results: one row per case."""
    import pyarrow as pa

    cols = [("case", pa.int64()), ("controller", pa.string()), ("estimator", pa.string()), ("sample", pa.int64()),
            ("seed", pa.int64()), ("case_seed", pa.uint64())]
    cols += [(f"workpiece.{f}", pa.float64()) for f in WP_FIELDS]
    cols += [(f"gripper.{f}", pa.float64()) for f in GRIPPER_FIELDS]
    cols += [("sensor.noise_std_N", pa.float64()), ("simulation.sample_period_s", pa.float64())]
    cols += [(a.path, pa.string() if a.is_text else pa.int64() if a.is_int else pa.float64())
             for a in spec.extra_columns()]
    cols += [(m, pa.float64()) for m in METRIC_NAMES]
    cols += [(c, pa.float64()) for c in EST_COLUMNS]
    cols += [("k_w_err_pct", pa.float64()), ("b_w_err_pct", pa.float64()), ("ident_err_pct", pa.float64()),
             ("termination", pa.string()), ("steps", pa.int64())]
    return pa.schema(cols)


def run_chunk(spec: SweepSpec, chunk: Chunk, n_traces: int = 0, n_threads: int | None = None
              ) -> tuple[Any, np.ndarray | None]:
    """Simulate one chunk; returns ``(pyarrow.Table, traces or None)``. Runs on a Dask worker too."""
    import pyarrow as pa

    from gripforce.canonical import canonical_from_tf
    from gripforce.plant import Plant
    from gripforce.sim.engine import TERMINATIONS
    from gripforce.sim.noise import case_seed
    from gripforce.simulate import simulate_batch

    samples = np.arange(chunk.start, chunk.stop, dtype=np.int64)
    scs = [spec.scenario(chunk.block, int(j)) for j in samples]
    if n_threads == 1:  # the serial kernel releases the GIL and may run in several threads at once
        res = simulate_batch(scs, case_index=samples, seed=int(spec.seed), n_traces=int(n_traces), parallel=False)
    else:
        with _KERNEL_LOCK:
            if n_threads is not None:
                import numba

                numba.set_num_threads(max(1, min(int(n_threads), numba.config.NUMBA_NUM_THREADS)))
            res = simulate_batch(scs, case_index=samples, seed=int(spec.seed), n_traces=int(n_traces))
    n = len(scs)
    ename = scs[0].estimator
    k_true = np.array([s.workpiece.k_w for s in scs])
    b_true = np.array([s.workpiece.b_w for s in scs])
    e = np.concatenate([res.estimates["workpiece"], res.estimates["theta"]], axis=1)
    if ename == "physical":
        k_err = 100.0 * np.abs(e[:, 2] - k_true) / k_true
        b_err = 100.0 * np.abs(e[:, 1] - b_true) / np.where(b_true > 0, b_true, np.nan)
        ident = np.fmax(k_err, b_err)
    else:
        k_err = np.full(n, np.nan)
        b_err = np.full(n, np.nan)
        ident = np.full(n, np.nan)
        if ename in ("paper", "rls"):
            lam = scs[0].estimator_config.lambdas
            for i, s in enumerate(scs):
                a, b = canonical_from_tf(*Plant(gripper=s.gripper, workpiece=s.workpiece).tf, lam)
                th = np.concatenate([a, b])
                ident[i] = 100.0 * float(np.max(np.abs(e[i, 3:] - th) / np.abs(th)))
    cols: dict[str, Any] = {
        "case": samples + (chunk.case0 - chunk.start),
        "controller": [chunk.controller] * n,
        "estimator": [ename] * n,
        "sample": samples,
        "seed": np.full(n, int(spec.seed), dtype=np.int64),
        "case_seed": np.array([case_seed(int(spec.seed), int(j)) for j in samples], dtype=np.uint64),
    }
    for f in WP_FIELDS:
        cols[f"workpiece.{f}"] = np.array([getattr(s.workpiece, f) for s in scs], dtype=float)
    for f in GRIPPER_FIELDS:
        cols[f"gripper.{f}"] = np.array([getattr(s.gripper, f) for s in scs], dtype=float)
    cols["sensor.noise_std_N"] = np.array([s.sensor.noise_std_N for s in scs])
    cols["simulation.sample_period_s"] = np.array([s.sample_period_s for s in scs])
    for a in spec.extra_columns():
        blk_axes = {x.path for x in spec._blocks[chunk.block].axes}
        if a.path in blk_axes:
            vals = [spec.case_values(chunk.block, int(j))[0][a.path] for j in samples]
            cols[a.path] = ([str(v) for v in vals] if a.is_text else np.array(vals, dtype=np.int64) if a.is_int
                            else np.array(vals, dtype=float))
        else:  # an axis of another controller's or estimator's block
            cols[a.path] = [None] * n if a.is_text or a.is_int else np.full(n, np.nan)
    for k, m in enumerate(METRIC_NAMES):
        cols[m] = res.metrics[:, k]
    for k, c in enumerate(EST_COLUMNS):
        cols[c] = e[:, k]
    cols["k_w_err_pct"] = k_err
    cols["b_w_err_pct"] = b_err
    cols["ident_err_pct"] = ident
    cols["termination"] = [TERMINATIONS[int(t)] for t in res.termination]
    cols["steps"] = res.steps.astype(np.int64)
    table = pa.Table.from_pydict(cols, schema=schema(spec))
    return table, (res.traces if n_traces > 0 else None)
