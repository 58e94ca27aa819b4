"""Seeded Gaussian sensor noise, reproducible everywhere (compiled kernels, Python, generated C tests).

A counter-free splitmix64 stream per case, turned into standard normals by Box–Muller. Every case's seed
derives from ``(seed, case_index)`` only, so results do not depend on batch size, chunking or backend.
"""

from __future__ import annotations

import math

import numba
import numpy as np

__all__ = ["case_seed", "normal_sequence"]

_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_M1 = np.uint64(0xBF58476D1CE4E5B9)
_M2 = np.uint64(0x94D049BB133111EB)
_S30 = np.uint64(30)
_S27 = np.uint64(27)
_S31 = np.uint64(31)
_S11 = np.uint64(11)
_INV53 = 1.0 / 9007199254740992.0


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
