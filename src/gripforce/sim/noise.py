"""Seeded Gaussian sensor noise, reproducible everywhere (compiled kernels, Python, generated C tests).

A counter-free splitmix64 stream per case, turned into standard normals by Box–Muller. Every case's seed
derives from ``(seed, case_index)`` only, so results do not depend on batch size, chunking or backend.

:func:`next_normal` is the definition (the C translator reads it). The simulation loops draw the same values a
block at a time with :func:`fill_normals`, a third cheaper per draw (docs/performance.md).
"""

from __future__ import annotations

import math

import numba
import numpy as np

__all__ = ["NORMAL_BLOCK", "NORMAL_ORDER", "case_seed", "fill_normals", "normal_sequence"]

_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_M1 = np.uint64(0xBF58476D1CE4E5B9)
_M2 = np.uint64(0x94D049BB133111EB)
_S30 = np.uint64(30)
_S27 = np.uint64(27)
_S31 = np.uint64(31)
_S11 = np.uint64(11)
_INV53 = 1.0 / 9007199254740992.0

NORMAL_BLOCK = 128  # draws per refill of a loop's buffer (measured: 64 costs ~1 ns a draw more)
_BUCKETS = 32  # classes of the cosine's argument (by 32nds of a turn) whose calls are made together
NORMAL_ORDER = NORMAL_BLOCK + _BUCKETS + 1  # the length of fill_normals' int64 scratch


@numba.njit(cache=True)
def _mix(z: np.uint64) -> np.uint64:
    z = (z ^ (z >> _S30)) * _M1
    z = (z ^ (z >> _S27)) * _M2
    return z ^ (z >> _S31)


@numba.njit(cache=True)
def case_seed(seed: int, case_index: int) -> np.uint64:
    """The noise-stream seed of case ``case_index`` of a run seeded with ``seed``."""
    return _mix(_mix(np.uint64(seed) + _GOLDEN) ^ (np.uint64(case_index) * _GOLDEN + _M2))


@numba.njit(cache=True)
def next_normal(state: np.ndarray) -> float:
    """Draw one standard normal; ``state`` is a length-1 uint64 array, advanced in place."""
    state[0] += _GOLDEN
    u1 = (float(_mix(state[0]) >> _S11) + 0.5) * _INV53
    state[0] += _GOLDEN
    u2 = (float(_mix(state[0]) >> _S11) + 0.5) * _INV53
    return math.sqrt(-2.0 * math.log(u1)) * math.cos(2.0 * math.pi * u2)


@numba.njit(cache=True)
def _fill(state: np.ndarray, out: np.ndarray) -> None:
    for i in range(out.shape[0]):
        out[i] = next_normal(state)


def normal_sequence(seed: int, case_index: int, n: int) -> np.ndarray:
    """The first ``n`` standard normals of case ``case_index``'s stream (what the simulator draws)."""
    state = np.array([case_seed(int(seed), int(case_index))], dtype=np.uint64)
    out = np.empty(int(n))
    _fill(state, out)
    return out


@numba.njit(cache=True)
def fill_normals(state: np.ndarray, buf: np.ndarray, order: np.ndarray) -> None:
    """The next ``NORMAL_BLOCK`` draws of :func:`next_normal` into ``buf[:NORMAL_BLOCK]``, bit for bit.

    ``state`` advances as by ``NORMAL_BLOCK`` calls of :func:`next_normal`. ``buf`` is float64
    ``(2 NORMAL_BLOCK,)``, its second half scratch; ``order`` is int64 ``(NORMAL_ORDER,)``, scratch.
    """
    nb = NORMAL_BLOCK
    u2 = buf[nb:]
    cnt = order[nb:]
    s0 = state[0]
    # Draw i uses the counters s0 + (2i + 1) G and s0 + (2i + 2) G (mod 2^64): written so, the mixing has no
    # loop-carried dependency and compiles to vector code.
    for i in range(nb):
        buf[i] = (float(_mix(s0 + np.uint64(2 * i + 1) * _GOLDEN) >> _S11) + 0.5) * _INV53
        u2[i] = (float(_mix(s0 + np.uint64(2 * i + 2) * _GOLDEN) >> _S11) + 0.5) * _INV53
    state[0] = s0 + np.uint64(2 * nb) * _GOLDEN
    for i in range(nb):
        buf[i] = math.log(buf[i])
    for i in range(nb):
        buf[i] = math.sqrt(-2.0 * buf[i])
    # The C library's cos branches on the range of its argument: on random arguments the mispredictions are
    # half its cost. A counting sort by 32nds of a turn makes consecutive calls take the same branches. It
    # changes no bit: each draw is still sqrt(-2 log u1) * cos(2 pi u2), only the order of the calls differs.
    # u2 is 1.0 exactly when the mix's top 53 bits are all ones (2^53 - 0.5 rounds to 2^53): that draw joins the
    # last class, or its count would land one element past ``order``.
    for j in range(_BUCKETS + 1):
        cnt[j] = 0
    for i in range(nb):
        cnt[min(int(u2[i] * _BUCKETS), _BUCKETS - 1) + 1] += 1
    for j in range(_BUCKETS):
        cnt[j + 1] += cnt[j]
    for i in range(nb):
        j = min(int(u2[i] * _BUCKETS), _BUCKETS - 1)
        order[cnt[j]] = i
        cnt[j] += 1
    for j in range(nb):
        i = order[j]
        buf[i] = buf[i] * math.cos(2.0 * math.pi * u2[i])
