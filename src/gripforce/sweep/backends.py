"""Where chunks run: in this process (threads on the serial kernel, or numba's parallel loop) or on Dask.

Chunks are computed on the workers and written by the client, so workers need no shared file system. Each
Dask task carries the pickled spec (a few kB) rather than a scattered copy: a scattered spec lives on the
workers and dies with them, while a task's arguments live on the scheduler, so replacement workers can run
whatever is left. A worker that returns a chunk computed by other gripforce code (another source hash) is
refused. When no worker is left for ``worker_timeout_s``, or the scheduler is lost, the run ends with
:class:`BackendLost`: the parts already written stay, and ``--resume`` finishes the sweep.
"""

from __future__ import annotations

import hashlib
import itertools
import os
import pickle
import time
from collections.abc import Callable, Sequence
from concurrent.futures import CancelledError
from typing import Any

from gripforce.errors import ConfigError
from gripforce.sweep.chunk import run_chunk
from gripforce.sweep.spec import Chunk, SweepSpec

__all__ = ["BackendLost", "connect", "cpu_count", "run_chunks", "run_in_process"]

_RESUBMITS = 3  # a chunk whose workers died this many more times is given up (with the run)
_POLL_S = 1.0  # how often a waiting client checks that the cluster is still there


class BackendLost(ConfigError):
    """The Dask scheduler, or every worker, is gone; the run stops, its finished parts on disk."""


def cpu_count() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover
        return os.cpu_count() or 1


def connect(scheduler: str | None, workers: int | None, timeout_s: float) -> tuple[Any, Any, dict[str, Any]]:
    """``(client, cluster_or_None, info)`` for a Dask backend."""
    try:
        from distributed import Client, LocalCluster
    except ImportError:  # pragma: no cover
        raise ConfigError("the Dask backends need dask[distributed]: pip install 'gripforce[dask]'") from None
    if scheduler is not None:
        if not scheduler.startswith(("tcp://", "tls://", "inproc://", "ucx://")):
            raise ConfigError(f"--scheduler {scheduler!r}: expected tcp://HOST:PORT")
        try:
            client = Client(scheduler, timeout=timeout_s)
        except (OSError, TimeoutError) as exc:
            raise ConfigError(f"cannot reach the Dask scheduler {scheduler} within {timeout_s:g} s: {exc}") from None
        n_workers = len(client.scheduler_info().get("workers", {}))
        return client, None, {"backend": "dask", "scheduler": scheduler, "workers": n_workers}
    n = int(workers)  # type: ignore[arg-type]
    cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, host="127.0.0.1",
                           dashboard_address=None, silence_logs=40)
    client = Client(cluster, timeout=timeout_s)
    return client, cluster, {"backend": "dask-local", "workers": n}


def run_in_process(spec: SweepSpec, todo: Sequence[Chunk], traces_for: Callable[[Chunk], int],
                           on_done: Callable[[Chunk, Any, Any], None]) -> dict[str, Any]:
    """One chunk per core at a time, each on the serial kernel in its own thread; or, with fewer chunks than
    cores, one chunk at a time over all cores (numba's parallel loop).

    Per core, a chunk beats the parallel loop: a chunk's Python part (building, packing, tabulating) then
    overlaps the other threads' kernels, and no core waits for the slowest case of a split. Parts are
    written by this thread as chunks finish; an interruption cancels the chunks not started and keeps those
    running.
    """
    import numba

    n = max(1, min(cpu_count(), int(numba.get_num_threads())))  # honours numba.set_num_threads
    if n == 1 or len(todo) < n:
        for ch in todo:
            table, tr = run_chunk(spec, ch, traces_for(ch))
            on_done(ch, table, tr)
        return {"backend": "in-process", "threads": int(numba.get_num_threads()), "mode": "parallel loop"}
    from concurrent.futures import FIRST_COMPLETED, ThreadPoolExecutor, wait

    it = iter(todo)
    pending: dict[Any, Chunk] = {}
    with ThreadPoolExecutor(max_workers=n, thread_name_prefix="gripforce-chunk") as pool:
        try:
            for ch in itertools.islice(it, 2 * n):  # a bounded window: memory stays bounded
                pending[pool.submit(run_chunk, spec, ch, traces_for(ch), 1)] = ch
            while pending:
                finished, _ = wait(pending, return_when=FIRST_COMPLETED)
                for f in finished:
                    ch = pending[f]
                    table, tr = f.result()
                    on_done(ch, table, tr)
                    del pending[f]  # only once written: an interruption inside on_done writes it again below
                    nxt = next(it, None)
                    if nxt is not None:
                        pending[pool.submit(run_chunk, spec, nxt, traces_for(nxt), 1)] = nxt
        except BaseException:
            # Stop: drop the chunks not started, but keep those already running (a chunk's time at most).
            for f in pending:
                f.cancel()
            for f, ch in pending.items():
                if f.cancelled():
                    continue
                try:
                    table, tr = f.result()
                    on_done(ch, table, tr)
                except Exception:  # the first error is the one reported
                    pass
            raise
    return {"backend": "in-process", "threads": n, "mode": "chunk per thread"}


# ------------------------------------------------------------------------------------------------- Dask
_worker_specs: dict[str, SweepSpec] = {}  # on a worker: the spec of each payload seen, by its hash
_worker_source: list[str] = []


def _remote_chunk(payload: bytes, key: str, chunk: Chunk, n_traces: int, threads: int | None
                  ) -> tuple[Any, Any, str]:
    """A Dask task: the chunk's table and traces, and the source hash of the code that computed them."""
    spec = _worker_specs.get(key)
    if spec is None:
        spec = pickle.loads(payload)
        _worker_specs.clear()  # one sweep at a time is the common case; keep memory flat
        _worker_specs[key] = spec
    if not _worker_source:
        from gripforce import _cache

        _worker_source.append(_cache.source_hash())
    table, tr = run_chunk(spec, chunk, n_traces, threads)
    return table, tr, _worker_source[0]


def _lost(what: str) -> BackendLost:
    return BackendLost(f"{what}; every finished part is on disk: run the same command with --resume (on a working "
                       f"cluster, or in-process without --scheduler/--workers) to finish the sweep")


def _n_workers(client: Any) -> int:
    try:
        return len(client.scheduler_info().get("workers", {}))
    except Exception:  # the scheduler is unreachable: as good as no worker
        return 0


def run_dask(spec: SweepSpec, todo: Sequence[Chunk], traces_for: Callable[[Chunk], int],
             on_done: Callable[[Chunk, Any, Any], None], client: Any, info: dict[str, Any],
             source_hash: str, worker_timeout_s: float) -> dict[str, Any]:
    """Run ``todo`` on the cluster of ``client``, a bounded window of chunks in flight."""
    import distributed
    from distributed.scheduler import KilledWorker

    info = dict(info)
    n_workers = max(1, int(info.get("workers") or 1))
    threads = max(1, cpu_count() // n_workers) if info["backend"] == "dask-local" else None
    info["threads_per_worker"] = threads
    if not todo:
        return info
    payload = pickle.dumps(spec, protocol=pickle.HIGHEST_PROTOCOL)
    key = hashlib.sha256(payload).hexdigest()
    it = iter(todo)
    pending: dict[Any, Chunk] = {}
    tries: dict[int, int] = {}

    def submit(ch: Chunk) -> None:
        try:
            f = client.submit(_remote_chunk, payload, key, ch, traces_for(ch), threads, pure=False)
        except Exception as exc:  # the client has lost its scheduler
            raise _lost(f"cannot submit to the Dask scheduler ({type(exc).__name__})") from None
        pending[f] = ch

    for ch in itertools.islice(it, 2 * n_workers):  # a bounded window: memory stays bounded
        submit(ch)
    fetch_s = max(_POLL_S, worker_timeout_s)  # a result on a live worker comes in ms; one on a dead one never
    idle_since: float | None = None
    while pending:
        try:
            done, _ = distributed.wait(list(pending), timeout=_POLL_S, return_when="FIRST_COMPLETED")
        except TimeoutError:
            done = set()
        except CancelledError:  # futures cancelled under us: the scheduler is lost, or they were cancelled
            done = {f for f in pending if f.done()}
        if client.status != "running":
            raise _lost(f"lost the connection to the Dask scheduler {info.get('scheduler', '')}".rstrip())
        progressed = False
        for f in done:
            ch = pending.pop(f)
            got = None
            if f.status == "finished":
                try:
                    got = f.result(timeout=fetch_s)
                except TimeoutError:  # its data died with its worker and Dask computes it again: wait for that
                    pending[f] = ch
                    continue
                except (OSError, CancelledError):  # the result cannot be fetched: a worker or the scheduler died
                    got = None
                else:
                    f.release()
            elif f.status == "error":
                try:
                    exc = f.exception(timeout=fetch_s)
                except (OSError, CancelledError):
                    exc = None
                if exc is not None and not isinstance(exc, (KilledWorker, OSError)):
                    f.result()  # an error of the chunk itself (a bug, not a lost worker): raise it as it is
            if got is not None:
                table, tr, h = got
                if h != source_hash:
                    raise ConfigError(f"a Dask worker runs other gripforce code (source hash {h[:12]}, this "
                                      f"client {source_hash[:12]}); install the same version on every worker")
                on_done(ch, table, tr)
                progressed = True
                nxt = next(it, None)
                if nxt is not None:
                    submit(nxt)
                continue
            if client.status != "running":
                raise _lost(f"lost the connection to the Dask scheduler {info.get('scheduler', '')}".rstrip())
            tries[ch.id] = tries.get(ch.id, 0) + 1
            if tries[ch.id] > _RESUBMITS:
                raise _lost(f"chunk {ch.id} lost its Dask worker {tries[ch.id]} times")
            submit(ch)  # its workers died (KilledWorker), it was cancelled, or its result was lost: run it again
        if progressed or _n_workers(client) > 0:
            idle_since = None
        elif idle_since is None:
            idle_since = time.monotonic()
        elif time.monotonic() - idle_since > worker_timeout_s:
            raise _lost(f"no Dask worker left for {worker_timeout_s:g} s")
    return info


def run_chunks(spec: SweepSpec, todo: Sequence[Chunk], traces_for: Callable[[Chunk], int],
               on_done: Callable[[Chunk, Any, Any], None], client: Any, info: dict[str, Any],
               source_hash: str = "", worker_timeout_s: float = 10.0) -> dict[str, Any]:
    """Run ``todo`` in-process (``client`` None) or on Dask; ``on_done(chunk, table, traces)`` per chunk, in this
    thread, as chunks finish."""
    if client is None:
        return run_in_process(spec, todo, traces_for, on_done)
    return run_dask(spec, todo, traces_for, on_done, client, info, source_hash, worker_timeout_s)
