"""The fast path of the modes other than today's plant: one exact ZOH product over six states and the guard
values at the end, written out so that it inlines into the caller's loop without calls, loops or branches
(the slots a mode does not use hold the constant guard 1, and a zero bound)."""

from __future__ import annotations

import numba

__all__ = ["fast_generic"]


@numba.njit(cache=True, inline="always")
def _guard(p, s, m: int, j: int, n0: float, n1: float, n2: float, n3: float, n4: float,
           n5: float, u: float, du: float, du_max: float) -> tuple[float, bool]:
    """Guard ``j`` at the end of the period, and whether the bound clears it there and at the start."""
    G = p.G
    gj = (p.g0[m, j] + p.gu[m, j] * u + G[m, j, 0] * n0 + G[m, j, 1] * n1 + G[m, j, 2] * n2 + G[m, j, 3] * n3
          + G[m, j, 4] * n4 + G[m, j, 5] * n5)
    b = s.bound_x[j] + p.Uv[m, j] * du_max
    return gj, gj > b and s.gv[j] + p.gu[m, j] * du > b


@numba.njit(cache=True, inline="always")
def fast_generic(p, s, m: int, x0: float, x1: float, x2: float, x3: float, x4: float,
                 x5: float, u: float) -> tuple[bool, float, float, float, float, float, float, float, float, float]:
    """``(proved, x', g')``: the state after one period in mode ``m``, whether the bound proves no event, and the
    three guard values at the end.

    A guard that depends on the input is also checked at the start of the period under the new input (the held
    input changed there). The bound's input term is ``Uv`` times the largest ``|u - u_ref|`` met in the block so
    far (the history term sums at most that per lag), so slowly varying inputs keep the fast path where the worst
    case ``2 u_max`` would not. Nothing is stored: the guard values are returned rather than written to the state
    record, because numba's dead-code elimination dropped such a store (``s.gn[j] = ...`` in a loop) once this
    function was inlined into a loop that also inlines an ``_borrow``-style overload (the guard values then went
    stale and the force output froze).
    """
    A = p.Ad
    B = p.Bd
    n0 = (B[m, 0, 0] * u + A[m, 0, 0, 0] * x0 + A[m, 0, 0, 1] * x1 + A[m, 0, 0, 2] * x2 + A[m, 0, 0, 3] * x3
          + A[m, 0, 0, 4] * x4 + A[m, 0, 0, 5] * x5)
    n1 = (B[m, 0, 1] * u + A[m, 0, 1, 0] * x0 + A[m, 0, 1, 1] * x1 + A[m, 0, 1, 2] * x2 + A[m, 0, 1, 3] * x3
          + A[m, 0, 1, 4] * x4 + A[m, 0, 1, 5] * x5)
    n2 = (B[m, 0, 2] * u + A[m, 0, 2, 0] * x0 + A[m, 0, 2, 1] * x1 + A[m, 0, 2, 2] * x2 + A[m, 0, 2, 3] * x3
          + A[m, 0, 2, 4] * x4 + A[m, 0, 2, 5] * x5)
    n3 = (B[m, 0, 3] * u + A[m, 0, 3, 0] * x0 + A[m, 0, 3, 1] * x1 + A[m, 0, 3, 2] * x2 + A[m, 0, 3, 3] * x3
          + A[m, 0, 3, 4] * x4 + A[m, 0, 3, 5] * x5)
    n4 = (B[m, 0, 4] * u + A[m, 0, 4, 0] * x0 + A[m, 0, 4, 1] * x1 + A[m, 0, 4, 2] * x2 + A[m, 0, 4, 3] * x3
          + A[m, 0, 4, 4] * x4 + A[m, 0, 4, 5] * x5)
    n5 = (B[m, 0, 5] * u + A[m, 0, 5, 0] * x0 + A[m, 0, 5, 1] * x1 + A[m, 0, 5, 2] * x2 + A[m, 0, 5, 3] * x3
          + A[m, 0, 5, 4] * x4 + A[m, 0, 5, 5] * x5)
    du = u - s.u
    # the input term for the largest input change met since the bound was computed, not the worst case
    du_max = max(s.du_max, abs(u - s.u_ref))
    g0, ok0 = _guard(p, s, m, 0, n0, n1, n2, n3, n4, n5, u, du, du_max)
    g1, ok1 = _guard(p, s, m, 1, n0, n1, n2, n3, n4, n5, u, du, du_max)
    g2, ok2 = _guard(p, s, m, 2, n0, n1, n2, n3, n4, n5, u, du, du_max)
    return ok0 and ok1 and ok2, n0, n1, n2, n3, n4, n5, g0, g1, g2
