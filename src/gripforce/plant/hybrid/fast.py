"""The fast path of the modes other than today's plant: one exact ZOH product over six states and the guard
values at the end, written out so that it inlines into the caller's loop without calls, loops or branches
(the slots a mode does not use hold the constant guard 1, and a zero bound)."""

from __future__ import annotations

import numba

__all__ = ["fast_generic"]


@numba.njit(cache=True, inline="always")
def fast_generic(p, s, m: int, x0: float, x1: float, x2: float, x3: float, x4: float,
                 x5: float, u: float) -> tuple[bool, float, float, float, float, float, float]:
    """``(proved, x')``: the state after one period in mode ``m``, and whether the bound proves no event.

    The guard values at the end go to ``s.gn``. A guard that depends on the input is also checked at the
    start of the period under the new input (the held input changed there). The bound's input term is
    ``Uv`` times the largest ``|u - u_ref|`` met in the block so far (the history term sums at most that
    per lag), so slowly varying inputs keep the fast path where the worst case ``2 u_max`` would not.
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
    G = p.G
    du = u - s.u
    # the input term for the largest input change met since the bound was computed, not the worst case
    du_max = max(s.du_max, abs(u - s.u_ref))
    proved = True
    for j in range(3):
        gj = (p.g0[m, j] + p.gu[m, j] * u + G[m, j, 0] * n0 + G[m, j, 1] * n1 + G[m, j, 2] * n2 + G[m, j, 3] * n3
              + G[m, j, 4] * n4 + G[m, j, 5] * n5)
        b = s.bound_x[j] + p.Uv[m, j] * du_max
        proved = proved and gj > b and s.gv[j] + p.gu[m, j] * du > b
        s.gn[j] = gj
    return proved, n0, n1, n2, n3, n4, n5
