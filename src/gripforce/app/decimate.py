"""Traces reduced to what a plot's pixels show (M4 aggregation), so that an update sends kilobytes, not megabytes.

A plot ``w`` pixels wide draws at most ``w`` columns; in each, a line through many samples covers the span from
their minimum to their maximum, entering at the first sample and leaving at the last. Keeping those four samples
per column (Jugel et al., "M4: a visualization-oriented time series data aggregation", PVLDB 7(10), 2014) draws the
same picture as the whole trace. When the visible window holds at most four samples per column the samples are
sent as they are, so a zoomed-in input is drawn as its true steps.
"""

from __future__ import annotations

import math

import numba
import numpy as np

__all__ = ["m4_indices", "m4_union", "window"]


@numba.njit(cache=True)
def _m4(y: np.ndarray, i0: int, i1: int, n_buckets: int, out: np.ndarray) -> int:
    """Write the kept indices of ``y[i0:i1]`` into ``out`` in increasing order; return how many.

    Bucket ``b`` holds ``i0 + floor(b n / n_buckets) .. i0 + floor((b + 1) n / n_buckets) - 1`` (``n = i1 - i0``).
    From each it keeps the first, smallest, largest and last finite sample (each once); a bucket without a finite
    sample keeps its first sample, a NaN, which breaks the drawn line as the whole trace would.
    """
    n = i1 - i0
    m = 0
    sel = np.empty(4, dtype=np.int64)
    for b in range(n_buckets):
        a = i0 + (b * n) // n_buckets
        e = i0 + ((b + 1) * n) // n_buckets
        if e <= a:
            continue
        first = -1
        last = -1
        imin = -1
        imax = -1
        for i in range(a, e):
            v = y[i]
            if not math.isfinite(v):
                continue
            if first < 0:
                first = i
                imin = i
                imax = i
            elif v < y[imin]:
                imin = i
            elif v > y[imax]:
                imax = i
            last = i
        if first < 0:
            out[m] = a
            m += 1
            continue
        sel[0] = first
        sel[1] = imin
        sel[2] = imax
        sel[3] = last
        # four values: an insertion sort, then drop repeats
        for j in range(1, 4):
            x = sel[j]
            k = j - 1
            while k >= 0 and sel[k] > x:
                sel[k + 1] = sel[k]
                k -= 1
            sel[k + 1] = x
        for j in range(4):
            if j == 0 or sel[j] != sel[j - 1]:
                out[m] = sel[j]
                m += 1
    return m


def m4_indices(y: np.ndarray, i0: int, i1: int, n_buckets: int) -> np.ndarray:
    """The indices of ``y[i0:i1]`` that draw it on ``n_buckets`` pixel columns: all of them if there are at most
    four per column, else the M4 samples of each column."""
    i0 = max(0, int(i0))
    i1 = min(len(y), int(i1))
    if i1 <= i0:
        return np.empty(0, dtype=np.int64)
    if i1 - i0 <= 4 * n_buckets:
        return np.arange(i0, i1, dtype=np.int64)
    out = np.empty(4 * n_buckets, dtype=np.int64)
    m = _m4(np.ascontiguousarray(y, dtype=np.float64), i0, i1, int(n_buckets), out)
    return out[:m]


def m4_union(ys: list[np.ndarray], i0: int, i1: int, n_buckets: int) -> np.ndarray:
    """The sorted union of :func:`m4_indices` over the traces ``ys`` (one time axis): every trace drawn through
    these samples shows what its own M4 samples show.

    In each column the union holds the trace's first and last sample, its minimum and its maximum, and other
    samples between them in time, whose values lie between that minimum and maximum: the drawn line still enters
    and leaves the column where the trace does and covers the same pixels. (A NaN sample a trace has where another
    trace's pick falls breaks its line there, as the whole trace would.) So the lines can share one time column.
    """
    picks = [m4_indices(y, i0, i1, n_buckets) for y in ys]
    if not picks:
        return np.empty(0, dtype=np.int64)
    return np.unique(np.concatenate(picks))


def window(t: np.ndarray, t0: float, t1: float, margin: float = 0.5) -> tuple[int, int]:
    """The sample range ``[i0, i1)`` to draw for the visible times ``[t0, t1]`` of uniformly sampled ``t``.

    It reaches ``margin`` times the window's width beyond each side (a short pan needs no new data) and one sample
    further, so that lines run to the edges and the last step is held.
    """
    w = max(t1 - t0, 0.0)
    lo = np.searchsorted(t, t0 - margin * w, side="right") - 1
    hi = np.searchsorted(t, t1 + margin * w, side="left") + 1
    return max(0, int(lo)), min(len(t), int(hi))
