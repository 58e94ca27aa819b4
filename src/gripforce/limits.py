"""Documented upper bounds on sizes, checked before anything is allocated.

Every size a user can ask for (samples of a protocol, cases of a sweep, values of an axis, bytes of an input file,
worker processes) is bounded here, so that a typo such as ``--force-phase-s 1e6`` or ``--monte-carlo 1000000000``
is a one-line error naming the input instead of an exhausted memory. The bounds are generous for the experiments
the toolkit models (a grasp lasts seconds; the reference protocol has 20,000 samples and a robustness study a few
thousand cases) and keep the largest allocation of one command to a few GB on a 24 GB machine:

=========================  =============  =====================================================================
bound                      value          why
=========================  =============  =====================================================================
``MAX_PROTOCOL_SAMPLES``   10,000,000     1,000 s at Ts = 0.1 ms; a traced run holds 18 float64 signals per
                                          sample, about 1.4 GB, and ``simulate --out`` two more copies
``MAX_CASES``              1,000,000      cases of one sweep (all controllers); results.parquet ~0.5 GB in memory
``MAX_CHUNK_SIZE``         100,000        cases per kernel call: one Python scenario per case is built per chunk
``MAX_TRACE_SAMPLES``      10,000,000     saved-trace samples one sweep chunk holds at once (K x samples)
``MAX_INPUT_FILE_BYTES``   4 MiB          a scenario or sweep TOML file (the reference scenario is ~2 kB)
``MAX_EXCITATION_BYTES``   256 MiB        an excitation text file (one number per sample, ~25 bytes each)
``MAX_WORKERS``            256            processes of a Dask LocalCluster started by ``--workers``
``MAX_SCHEDULER_TIMEOUT``  3,600 s        how long ``--scheduler-timeout`` may wait for a scheduler
=========================  =============  =====================================================================
"""

from __future__ import annotations

import math
import numbers

from gripforce.errors import ParameterError

__all__ = [
    "MAX_CASES",
    "MAX_CHUNK_SIZE",
    "MAX_EXCITATION_BYTES",
    "MAX_INPUT_FILE_BYTES",
    "MAX_PROTOCOL_SAMPLES",
    "MAX_SCHEDULER_TIMEOUT_S",
    "MAX_TRACE_SAMPLES",
    "MAX_WORKERS",
    "check_count",
    "protocol_samples",
]

MAX_PROTOCOL_SAMPLES = 10_000_000
MAX_CASES = 1_000_000
MAX_CHUNK_SIZE = 100_000
MAX_TRACE_SAMPLES = 10_000_000
MAX_INPUT_FILE_BYTES = 4 * 2**20
MAX_EXCITATION_BYTES = 256 * 2**20
MAX_WORKERS = 256
MAX_SCHEDULER_TIMEOUT_S = 3600.0


def check_count(name: str, value: object, lo: int = 0, hi: int = MAX_CASES) -> int:
    """``value`` as an ``int`` if it is an integer (not a bool, not a float) in ``[lo, hi]``, else ParameterError.

    A float such as ``2.7`` or even ``3.0`` is refused rather than rounded: a count that arrives as a float is a
    mistake upstream, and silently rounding it hides it.
    """
    domain = f"an integer in [{lo:,}, {hi:,}]"
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise ParameterError(name, value, domain, "not an integer")
    v = int(value)
    if not lo <= v <= hi:
        raise ParameterError(name, value, domain)
    return v


def protocol_samples(duration_s: float, Ts: float) -> float:
    """Samples of a phase of ``duration_s`` at period ``Ts``, as a float (``inf`` when it overflows).

    A float so that absurd durations (``1e308 / 1e-6``) compare with :data:`MAX_PROTOCOL_SAMPLES` instead of
    overflowing an integer conversion.
    """
    n = duration_s / Ts
    return n if math.isfinite(n) else math.inf
