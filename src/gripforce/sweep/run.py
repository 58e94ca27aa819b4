"""Running a sweep: :func:`sweep`, from the spec through the locked output directory to ``results.parquet``."""

from __future__ import annotations

import tempfile
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from gripforce.errors import ConfigError, ParameterError
from gripforce.params import KNOWN_BOX, Box
from gripforce.scenario import check_writable_dir
from gripforce.sweep.axes import Axis, make_range, parse_range
from gripforce.sweep.backends import connect, run_chunks
from gripforce.sweep.chunk import schema
from gripforce.sweep.identity import identity_diff
from gripforce.sweep.lock import OutputLock
from gripforce.sweep.progress import default_enabled, progress_bar
from gripforce.sweep.result import SweepResult
from gripforce.sweep.spec import DEFAULT_CHUNK_SIZE, Chunk, SweepSpec
from gripforce.sweep.storage import Store, part_record

__all__ = ["sweep"]


def sweep(base: Any = None, *, controllers: Sequence[str] | str | None = None, estimator: str | None = None,
          grid: Mapping[str, Iterable[Any]] | None = None, k_w: Iterable[float] | str | None = None,
          b_w: Iterable[float] | str | None = None, monte_carlo: int = 0, box: Box = KNOWN_BOX, seed: int = 0,
          gripper_uncertainty: float = 0.0, out: str | Path | None = None, chunk_size: int | None = None,
          resume: bool = False, workers: int | None = None, scheduler: str | None = None, client: Any = None,
          scheduler_timeout_s: float = 10.0, save_traces: int = 0, progress: bool | None = None,
          spec: SweepSpec | None = None, log: Callable[[str], None] | None = None) -> SweepResult:
    """Run a robustness sweep and return its :class:`SweepResult`.

    Parameters
    ----------
    base : Scenario, optional
        The scenario every case starts from (default: the reference protocol).
    controllers : str or sequence of str, optional
        Controllers compared side by side (``"vss,vss-ao"`` works too).
    grid : mapping, optional
        Axis path to values, e.g. ``{"workpiece.k_w": [100, 1000], "controller.vss-ao.c": [10, 20]}``.
    k_w, b_w : values or ``"START:STOP:COUNT"`` (log-spaced), optional
        Shorthand for the ``workpiece.k_w`` and ``workpiece.b_w`` axes. Without any axis and without Monte Carlo
        the sweep is the known box, 20 x 10 log-spaced.
    monte_carlo, box, seed, gripper_uncertainty
        See :class:`SweepSpec`.
    out : path, optional
        Output directory (default: a temporary one, removed after the results are loaded into memory). It is
        locked for the run: a second run into it raises :class:`~gripforce.sweep.lock.DirectoryLocked`.
    chunk_size : int, optional
        Cases per kernel call and per Parquet part (default 256; on resume, the one on disk).
    resume : bool
        Keep the parts already in ``out`` that verify against the manifest (which must describe the same
        sweep, computed by the same code, else :class:`ConfigError` with the differences); recompute the rest.
    workers, scheduler, client
        Dask: a ``LocalCluster`` of ``workers`` processes, an existing scheduler address, or a connected
        ``distributed.Client``. Default: in-process.
    scheduler_timeout_s : float
        Seconds to reach the scheduler, and to wait for a worker when the cluster has none left.
    save_traces : int
        Keep the full traces of the first K cases of each controller in ``out/traces/``.
    progress : bool, optional
        Progress bar (default: on a terminal or in a notebook; ``tqdm.auto`` if installed).
    """
    if spec is None:
        axes: list[Axis] = []
        for path, v in (("workpiece.k_w", k_w), ("workpiece.b_w", b_w)):
            if v is not None:
                vals = parse_range(v, name=path) if isinstance(v, str) else tuple(float(x) for x in v)
                axes.append(Axis(path, vals))
        for path, vals in (grid or {}).items():
            axes.append(Axis(path, tuple(vals)))
        if not axes and not monte_carlo:
            axes = [Axis("workpiece.k_w", make_range(KNOWN_BOX.k_w_min, KNOWN_BOX.k_w_max, 20)),
                    Axis("workpiece.b_w", make_range(KNOWN_BOX.b_w_min, KNOWN_BOX.b_w_max, 10))]
        if isinstance(controllers, str):
            controllers = [c.strip() for c in controllers.split(",") if c.strip()]
        spec = SweepSpec(base=base, controllers=tuple(controllers or ()), estimator=estimator, axes=tuple(axes),
                         monte_carlo=int(monte_carlo), box=box, seed=int(seed),
                         gripper_uncertainty=float(gripper_uncertainty))
    if workers is not None and (isinstance(workers, bool) or int(workers) < 1):
        raise ParameterError("sweep.workers", workers, "an integer >= 1")
    if save_traces < 0:
        raise ParameterError("sweep.save_traces", save_traces, "an integer >= 0")
    if progress is None:
        progress = default_enabled()
    tmp = None
    if out is None:
        if resume:
            raise ConfigError("resume needs an output directory")
        tmp = tempfile.TemporaryDirectory(prefix="gripforce-sweep-")
        out = tmp.name
    cluster = None
    own_client = False
    try:
        d = check_writable_dir(out)
        with OutputLock(d):  # before anything is read: the manifest seen is the one this run extends
            if client is not None:
                info = {"backend": "dask", "scheduler": str(client.scheduler.address),
                        "workers": len(client.scheduler_info().get("workers", {}))}
            elif workers is not None or scheduler is not None:
                client, cluster, info = connect(scheduler, workers, scheduler_timeout_s)
                own_client = True
            else:
                info = {"backend": "in-process"}
            result = _sweep_into(spec, d, chunk_size=chunk_size, resume=resume, client=client, info=info,
                                 save_traces=int(save_traces), progress=bool(progress), log=log or (lambda m: None),
                                 worker_timeout_s=float(scheduler_timeout_s))
            if tmp is not None:
                result.to_dataframe()
                result.out_dir = None
        return result
    finally:
        if own_client:
            _close_quietly(client, cluster)
        if tmp is not None:
            tmp.cleanup()


def _close_quietly(client: Any, cluster: Any) -> None:
    """Close a Dask client and cluster that may have lost their scheduler (which must not add a traceback)."""
    try:
        client.close(timeout=5)
    except Exception:  # a lost scheduler: nothing left to close cleanly
        pass
    if cluster is not None:
        try:
            cluster.close(timeout=5)
        except Exception:
            pass


def _verified(store: Store, plan: Sequence[Chunk], old: Mapping[str, Any], log: Callable[[str], None]
              ) -> dict[int, Any]:
    """The records of the parts on disk that verify; the others are deleted, and each one that was there
    is named with the reason."""
    records = store.recorded(old)
    good: dict[int, Any] = {}
    bad = []
    for ch in plan:
        why = store.verify_part(ch, records.get(ch.id))
        if why is None:
            good[ch.id] = records[ch.id]
        elif why != "missing":
            bad.append(f"{ch.file} ({why})")
            (store.parts / ch.file).unlink(missing_ok=True)
    for line in bad[:20]:
        log(f"resume: recomputing {line}")
    if len(bad) > 20:
        log(f"resume: ... and {len(bad) - 20} more parts that fail their check")
    return good


def _sweep_into(spec: SweepSpec, d: Path, *, chunk_size: int | None, resume: bool, client: Any,
                info: dict[str, Any], save_traces: int, progress: bool, log: Callable[[str], None],
                worker_timeout_s: float) -> SweepResult:
    t_start = time.perf_counter()
    store = Store(d)
    ident = spec.identity()
    old = store.read_manifest()
    if old is not None:
        if not resume:
            raise ConfigError(f"{d} already holds a sweep (manifest.json); pass --resume to continue it, or choose "
                              f"another output directory")
        diff = identity_diff(old.get("sweep", {}), ident)
        if diff:
            raise ConfigError(f"cannot resume: {d} holds a different sweep; differences:\n  " + "\n  ".join(diff))
        on_disk = old.get("chunk_size")
        if isinstance(on_disk, bool) or not isinstance(on_disk, int) or on_disk < 1:
            raise ConfigError(f"{store.manifest_path}: chunk_size {on_disk!r} is damaged; cannot resume")
        if chunk_size is not None and chunk_size != on_disk:
            log(f"resume: keeping the chunk size on disk ({on_disk}), not {chunk_size}")
        chunk_size = on_disk
    elif resume and store.parts.is_dir() and any(store.parts.glob("part-*.parquet")):
        raise ConfigError(f"cannot resume: {d} has parts but no manifest.json")
    chunk_size = int(chunk_size or DEFAULT_CHUNK_SIZE)
    plan = spec.chunk_plan(chunk_size)
    store.clean_temporaries()
    store.make_dirs(traces=bool(save_traces))
    if old is None:
        store.drop_journal()  # a journal without a manifest belongs to nothing
        records: dict[int, Any] = {}
    else:
        records = _verified(store, plan, old, log)
    results_ok = (old is not None and old.get("status") == "complete"
                  and store.results_ok(old.get("results"), spec.n_cases))
    if old is not None and old.get("status") == "complete" and not results_ok:
        log("resume: results.parquet does not match the manifest; assembling it again from verified parts")
    runs = old.get("runs", []) if old is not None and isinstance(old.get("runs"), list) else []
    manifest: dict[str, Any] = {
        "gripforce_version": ident["kernel"]["gripforce_version"],
        "sweep": ident,
        "scenario_toml": spec.base.to_toml(),
        "n_cases": spec.n_cases,
        "cases_per_controller": spec.block_sizes(),
        "chunk_size": chunk_size,
        "chunks": [part_record(c, records.get(c.id, {}).get("sha256")) for c in plan],
        "results": old.get("results") if results_ok else None,
        "save_traces": save_traces,
        "status": "running",
        "runs": runs,
    }
    store.write_manifest(manifest)
    todo = [c for c in plan if c.id not in records]
    bar = progress_bar(spec.n_cases, sum(c.n for c in plan if c.id in records), enabled=progress)

    def traces_for(ch: Chunk) -> int:
        return max(0, min(save_traces - ch.start, ch.n)) if save_traces else 0

    def on_done(ch: Chunk, table: Any, tr: Any) -> None:
        if tr is not None and len(tr):
            import pyarrow as pa

            from gripforce.sim.engine import TRACE_SIGNALS

            Ts = spec.scenario(ch.block, ch.start).sample_period_s
            for i in range(tr.shape[0]):
                store.write_trace(ch.case0 + i, pa.table({"t_s": np.arange(tr.shape[1]) * Ts,
                                                          **{s: tr[i, :, k] for k, s in enumerate(TRACE_SIGNALS)}}))
        records[ch.id] = store.write_part(ch, table)
        bar.update(ch.n)

    t_run = time.perf_counter()
    try:
        info = run_chunks(spec, todo, traces_for, on_done, client, info,
                          source_hash=ident["kernel"]["source_hash"], worker_timeout_s=worker_timeout_s)
    finally:
        bar.close()
        store.close()
    t_sim = time.perf_counter() - t_run
    if not results_ok:  # a good results.parquet is never rewritten (its parts recompute to the same bytes)
        manifest["results"] = store.assemble(plan, records, schema(spec), spec.n_cases)
    total = time.perf_counter() - t_start
    run = {"backend": info, "chunks_run": len(todo), "cases_run": sum(c.n for c in todo),
           "chunks_resumed": len(plan) - len(todo), "simulate_s": t_sim, "total_s": total,
           "finished_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())}
    manifest["chunks"] = [part_record(c, records[c.id]["sha256"]) for c in plan]
    manifest["runs"] = [*runs, run]
    manifest["timing"] = run
    manifest["status"] = "complete"
    store.write_manifest(manifest)
    store.drop_journal()
    return SweepResult(d, spec, manifest)
