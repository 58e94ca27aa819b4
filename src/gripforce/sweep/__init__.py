"""Robustness sweeps: many scenarios, chunked, resumable, in-process or on Dask.

A sweep is a :class:`SweepSpec`: a base :class:`~gripforce.simulate.Scenario`, one or more controllers, grid
axes over any scenario field (``"workpiece.k_w"``, ``"gripper.k_s"``, ``"controller.vss-ao.c"`` …), optional
Monte Carlo sampling of the workpiece over the known box, and an optional uniform gripper uncertainty.

Case numbering and seeds
    The cases of controller ``c`` are numbered ``sample = 0 .. n_c - 1`` (the grid in C order, the last axis
    fastest; with ``monte_carlo = N`` each grid point holds ``N`` consecutive samples). Everything random about a
    case, the Monte Carlo workpiece, the perturbed gripper and the sensor-noise stream, derives from
    ``(seed, sample)`` only. Two controllers therefore meet the same workpieces, grippers and noise (common random
    numbers), and results are bit-identical whatever the chunk size, the backend or the number of workers.

Execution
    Cases run in chunks; a chunk is one :func:`~gripforce.simulate.simulate_batch` call (one compiled kernel call)
    and is written as its own Parquet part ``parts/part-NNNNNN.parquet`` through a temporary file and an atomic
    rename, its row count, case ids and SHA-256 recorded. The output directory is locked for the run.
    ``resume=True`` keeps the parts on disk that verify against their records and recomputes the others, so a
    sweep killed at any moment (even by SIGKILL) or stopped by a full disk, and resumed, ends with the same
    results as an uninterrupted one. ``results.parquet`` is streamed from verified parts at the end, so memory
    stays bounded by one chunk whatever the number of cases.

Backends
    ``in-process`` (the default, and the fastest on one machine: one chunk per core at a time, each in a thread
    running the serial kernel without the GIL; numba's parallel loop over one chunk when there are fewer chunks
    than cores),
    ``workers=N`` (a Dask ``LocalCluster`` of ``N`` processes on 127.0.0.1, dashboard off) or
    ``scheduler="tcp://HOST:PORT"`` (an existing Dask cluster). Chunks are computed on the workers and written by
    the client, so workers need no shared file system.

Modules: :mod:`~gripforce.sweep.axes` (ranges, axis paths), :mod:`~gripforce.sweep.spec` (the spec, cases,
chunks), :mod:`~gripforce.sweep.config` (sweep TOML files), :mod:`~gripforce.sweep.identity` (what a sweep's
identity holds), :mod:`~gripforce.sweep.chunk` (one chunk to a table), :mod:`~gripforce.sweep.backends`
(in-process, Dask), :mod:`~gripforce.sweep.lock` and :mod:`~gripforce.sweep.storage` (the output directory),
:mod:`~gripforce.sweep.progress`, :mod:`~gripforce.sweep.summary` and :mod:`~gripforce.sweep.result`,
:mod:`~gripforce.sweep.run` (:func:`sweep`).

Nothing here imports matplotlib; :meth:`SweepResult.heatmap` imports :mod:`gripforce.plotting.sweep` on use.
"""

from gripforce.sweep.axes import Axis, make_range, parse_range
from gripforce.sweep.backends import BackendLost
from gripforce.sweep.chunk import run_chunk
from gripforce.sweep.config import load_sweep_config
from gripforce.sweep.identity import identity_diff, kernel_identity
from gripforce.sweep.lock import DirectoryLocked, OutputLock
from gripforce.sweep.progress import Progress
from gripforce.sweep.result import SweepResult
from gripforce.sweep.run import sweep
from gripforce.sweep.spec import DEFAULT_CHUNK_SIZE, UNCERTAIN_GRIPPER_FIELDS, Chunk, SweepSpec
from gripforce.sweep.storage import IntegrityError, OutputError
from gripforce.sweep.summary import KEY_METRICS, format_summary, summarize

__all__ = [
    "DEFAULT_CHUNK_SIZE",
    "KEY_METRICS",
    "UNCERTAIN_GRIPPER_FIELDS",
    "Axis",
    "BackendLost",
    "Chunk",
    "DirectoryLocked",
    "IntegrityError",
    "OutputError",
    "OutputLock",
    "Progress",
    "SweepResult",
    "SweepSpec",
    "format_summary",
    "identity_diff",
    "kernel_identity",
    "load_sweep_config",
    "make_range",
    "parse_range",
    "run_chunk",
    "summarize",
    "sweep",
]
