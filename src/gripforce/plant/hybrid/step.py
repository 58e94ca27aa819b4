"""The compiled step of the hybrid plant: one sample period under a held voltage, events located inside.

``step(p, s, u)`` advances the state record ``s`` over ``Ts`` with the command ``u`` [V] held (clipped to
``+-u_max``). Fast path: every ``BLOCK`` periods a bound proves that no guard can cross in any of the next
``BLOCK`` periods while the guards stay above it (bounds.py); a period is then one exact ZOH product, its
guard values at the end and a comparison. Otherwise the slow path walks the dyadic sub-intervals of the
period, certifies each one with the same kind of bound or halves it, and on the finest level locates events
on the Taylor polynomial (fine.py). A period without an event always ends with the one-period ZOH product,
so both paths give the same bits; with ``L_a = 0`` and no limit, contact is exactly today's plant
(``x0' = b0*u + a00*x0 + a01*x1 + a02*x2 + a03*x3`` ...).
"""

from __future__ import annotations

import math

import numba
import numpy as np

from gripforce.plant.hybrid.fast import fast_generic
from gripforce.plant.hybrid.fine import (
    dip_bound,
    fine_interval,
    guards_into,
    modal_into,
    propagate,
    settle,
)
from gripforce.plant.hybrid.layout import BLOCK, CONTACT, FAST_GENERIC, FAST_NONE, FAST_SIMPLE, N_G, N_X

__all__ = ["step", "step_cached"]


@numba.njit(cache=True)
def _refresh(p, s, u: float) -> None:
    """The no-event bound for the next ``BLOCK`` periods from the current state, with ``u`` as reference.

    ``s.quiet`` becomes ``BLOCK`` (today's plant, force above the worst-case bound: one comparison per
    period), ``-BLOCK`` (the bound tracks the largest input change met: today's plant near its bound, and the
    generic fast path), or 0 (no fast path: the slow path next period) if the mode has none or a guard does
    not clear its bound already now. The fast path then checks the end of each period alone.
    """
    m = s.mode
    s.quiet = 0
    if p.simple != 0 and m == CONTACT:
        s.fast = FAST_SIMPLE
    elif p.U[m, 0] < math.inf:
        s.fast = FAST_GENERIC
    else:
        s.fast = FAST_NONE
        return
    guards_into(p, m, s.x, u, s.gv)  # from the state itself, in case it was set by hand
    modal_into(p, m, s.x, u, s.xi)
    s.u_ref = u
    s.du_max = 0.0
    for j in range(N_G):
        if p.g_on[m, j] != 0:
            s.bound_x[j] = 2.0 * p.tol[m, j] + dip_bound(p, m, 0, j, s.xi)
            s.bound[j] = p.U[m, j] + dip_bound(p, m, 0, j, s.xi)
            if not s.gv[j] > s.bound_x[j]:
                return
        else:
            s.bound_x[j] = 0.0
            s.bound[j] = 0.0
    # Today's plant takes the cheapest check (the worst-case input term) when its force clears it, and the
    # tracked one (input term for the largest input change met) otherwise; the generic path always tracks.
    s.quiet = BLOCK if s.fast == FAST_SIMPLE and s.gv[0] > s.bound[0] else -BLOCK


@numba.njit(cache=True)
def _zoh4(p, x: np.ndarray, u: float, out: np.ndarray) -> None:
    """Today's 4-state ZOH product, operation for operation (``out`` must not be ``x``)."""
    out[0] = (p.Bd[1, 0, 0] * u + p.Ad[1, 0, 0, 0] * x[0] + p.Ad[1, 0, 0, 1] * x[1] + p.Ad[1, 0, 0, 2] * x[2]
              + p.Ad[1, 0, 0, 3] * x[3])
    out[1] = (p.Bd[1, 0, 1] * u + p.Ad[1, 0, 1, 0] * x[0] + p.Ad[1, 0, 1, 1] * x[1] + p.Ad[1, 0, 1, 2] * x[2]
              + p.Ad[1, 0, 1, 3] * x[3])
    out[2] = (p.Bd[1, 0, 2] * u + p.Ad[1, 0, 2, 0] * x[0] + p.Ad[1, 0, 2, 1] * x[1] + p.Ad[1, 0, 2, 2] * x[2]
              + p.Ad[1, 0, 2, 3] * x[3])
    out[3] = (p.Bd[1, 0, 3] * u + p.Ad[1, 0, 3, 0] * x[0] + p.Ad[1, 0, 3, 1] * x[1] + p.Ad[1, 0, 3, 2] * x[2]
              + p.Ad[1, 0, 3, 3] * x[3])
    out[4] = x[4]
    out[5] = x[5]


@numba.njit(cache=True)
def _one_period(p, m: int, x: np.ndarray, u: float, out: np.ndarray) -> None:
    if p.simple != 0 and m == CONTACT:
        _zoh4(p, x, u, out)
    else:
        propagate(p, m, 0, x, u, out)


@numba.njit(cache=True)
def _aligned_level(pos: int, n_lev: int) -> int:
    """The coarsest dyadic level whose grid contains ``pos`` (in units of the finest level)."""
    lev = n_lev
    q = pos
    while lev > 0 and (q & 1) == 0:
        q >>= 1
        lev -= 1
    return lev


@numba.njit(cache=True)
def _slow(p, s, u: float) -> None:
    x = s.x
    for i in range(N_X):
        s.x0[i] = x[i]
    m0 = s.mode
    settle(p, s, u, 0.0)  # the new input may put the plant past a current-limit guard at once
    n_lev = p.n_lev
    total = 1 << n_lev
    pos = 0
    lev = 0
    guards_into(p, s.mode, x, u, s.gv)
    while pos < total:
        m = s.mode
        propagate(p, m, lev, x, u, s.xn)
        guards_into(p, m, s.xn, u, s.gn)
        crossed = False
        for j in range(N_G):
            if p.g_on[m, j] != 0 and s.gn[j] < -p.tol[m, j]:
                crossed = True
        proved = False
        if not crossed:
            modal_into(p, m, x, u, s.xi)
            proved = True
            for j in range(N_G):
                if p.g_on[m, j] != 0:
                    if not min(s.gv[j], s.gn[j]) > dip_bound(p, m, lev, j, s.xi):
                        proved = False
        if proved:
            for i in range(N_X):
                x[i] = s.xn[i]
            for j in range(N_G):
                s.gv[j] = s.gn[j]
            pos += 1 << (n_lev - lev)
            lev = _aligned_level(pos, n_lev)
        elif lev < n_lev:
            lev += 1
        else:
            fine_interval(p, s, u, p.h[n_lev], pos * p.h[n_lev])
            guards_into(p, s.mode, x, u, s.gv)
            pos += 1
            lev = _aligned_level(pos, n_lev)
    if s.n_ev == 0:
        # No event: the one-period product from the start, the same bits as the fast path.
        _one_period(p, m0, s.x0, u, x)
        guards_into(p, m0, x, u, s.gv)


@numba.njit(cache=True)
def _finish_slow(p, s, u: float) -> None:
    """The slow path and its bookkeeping (out of line: callers inline only the fast path)."""
    _slow(p, s, u)
    s.F = s.gv[0] if (s.mode & 1) == 1 and s.gv[0] > 0.0 else 0.0
    s.u = u
    _refresh(p, s, u)


@numba.njit(cache=True, inline="always")
def _zoh4_regs(p, x0: float, x1: float, x2: float, x3: float, u: float
               ) -> tuple[float, float, float, float, float]:
    """Today's plant (engine.run_case) operation for operation: the ZOH product and the force ``C x'``."""
    n0 = p.Bd[1, 0, 0] * u + p.Ad[1, 0, 0, 0] * x0 + p.Ad[1, 0, 0, 1] * x1 + p.Ad[1, 0, 0, 2] * x2 + \
        p.Ad[1, 0, 0, 3] * x3
    n1 = p.Bd[1, 0, 1] * u + p.Ad[1, 0, 1, 0] * x0 + p.Ad[1, 0, 1, 1] * x1 + p.Ad[1, 0, 1, 2] * x2 + \
        p.Ad[1, 0, 1, 3] * x3
    n2 = p.Bd[1, 0, 2] * u + p.Ad[1, 0, 2, 0] * x0 + p.Ad[1, 0, 2, 1] * x1 + p.Ad[1, 0, 2, 2] * x2 + \
        p.Ad[1, 0, 2, 3] * x3
    n3 = p.Bd[1, 0, 3] * u + p.Ad[1, 0, 3, 0] * x0 + p.Ad[1, 0, 3, 1] * x1 + p.Ad[1, 0, 3, 2] * x2 + \
        p.Ad[1, 0, 3, 3] * x3
    return n0, n1, n2, n3, p.C[0] * n0 + p.C[1] * n1 + p.C[2] * n2 + p.C[3] * n3


@numba.njit(cache=True, inline="always")
def _store4(s, n0: float, n1: float, n2: float, n3: float, f1: float, u: float) -> None:
    """Record a period of today's plant without an event: the new state, its force ``f1`` [N] and the input [V]."""
    x = s.x
    x[0] = n0
    x[1] = n1
    x[2] = n2
    x[3] = n3
    s.F = f1
    s.u = u


@numba.njit(cache=True)
def _tracked_simple(p, s, u: float) -> bool:
    """Today's plant under the tracked bound (out of line: it serves the rare periods near the bound)."""
    x = s.x
    n0, n1, n2, n3, f1 = _zoh4_regs(p, x[0], x[1], x[2], x[3], u)
    du_max = max(s.du_max, abs(u - s.u_ref))
    b = s.bound_x[0] + p.Uv[1, 0] * du_max
    if not (f1 > b and s.F > b):  # this bound grows with du_max, so the start is checked again
        return False
    _store4(s, n0, n1, n2, n3, f1, u)
    s.du_max = du_max
    s.quiet += 1
    if s.quiet == 0:
        _refresh(p, s, u)
    return True


@numba.njit(cache=True)
def _step_other(p, s, x0: float, x1: float, x2: float, x3: float, x4: float, x5: float, q: int,
                u: float) -> tuple[float, float, float, float, float, float]:
    """:func:`step_cached` past its first branch: the tracked and generic bounds, then the slow path.

    Out of line, so that callers inline (and numba types, once per resolution) only the common quiet period.
    """
    if q < 0 and s.fast == FAST_SIMPLE:
        if _tracked_simple(p, s, u):
            x = s.x
            return x[0], x[1], x[2], x[3], x4, x5
    elif q < 0:
        m = s.mode
        proved, n0, n1, n2, n3, n4, n5, g0, g1, g2 = fast_generic(p, s, m, x0, x1, x2, x3, x4, x5, u)
        if proved:
            x = s.x
            x[0] = n0
            x[1] = n1
            x[2] = n2
            x[3] = n3
            x[4] = n4
            x[5] = n5
            s.gv[0] = g0
            s.gv[1] = g1
            s.gv[2] = g2
            s.F = g0 if (m & 1) == 1 and g0 > 0.0 else 0.0
            s.u = u
            s.du_max = max(s.du_max, abs(u - s.u_ref))
            s.quiet = q + 1
            if q == -1:
                _refresh(p, s, u)
            return n0, n1, n2, n3, n4, n5
    _finish_slow(p, s, u)
    x = s.x
    return x[0], x[1], x[2], x[3], x[4], x[5]


@numba.njit(cache=True, inline="always")
def step_cached(p, s, x0: float, x1: float, x2: float, x3: float, x4: float, x5: float,
                u: float) -> tuple[float, float, float, float, float, float]:
    """:func:`step` for loops that keep the state ``s.x`` in scalar locals; returns the new ``s.x``.

    ``x0..x5`` must equal ``s.x``; the record is kept up to date as well. On the fast path the new state is
    computed from the arguments, so it stays in registers across periods: a state read back from memory
    every period costs about 25 % more than today's plant (store-to-load latency on the recurrence). Only the
    quiet period of today's plant is inlined into the caller; the rest is one call (:func:`_step_other`), which
    keeps the inlined code small: numba copies and types an inlined body once per call resolution, and inlining
    all of it cost about a third of the first run's compile time.
    """
    if not abs(u) <= p.u_max:  # a test, not min/max on the data path: the common case costs one compare
        u = min(max(u, p.u_min), p.u_max)
    s.n_ev = 0
    q = s.quiet
    if q > 0:
        n0, n1, n2, n3, f1 = _zoh4_regs(p, x0, x1, x2, x3, u)
        if f1 > s.bound[0]:  # the start cleared it too (the previous period, or _refresh)
            _store4(s, n0, n1, n2, n3, f1, u)
            s.quiet = q - 1
            if q == 1:
                _refresh(p, s, u)
            return n0, n1, n2, n3, x4, x5
    return _step_other(p, s, x0, x1, x2, x3, x4, x5, q, u)


@numba.njit(cache=True, inline="always")
def step(p, s, u: float) -> None:
    """Advance the hybrid plant ``s`` over one sample period with the command ``u`` [V] held.

    Parameters
    ----------
    p : numpy.void
        Parameter record from :func:`gripforce.plant.hybrid.build`.
    s : numpy.void
        State record (:func:`gripforce.plant.hybrid.initial_state`), updated in place. After the call
        ``s.n_ev`` holds the number of events in the period, ``s.ev_t`` and ``s.ev_kind`` the first
        ``N_EV_REC`` of them (times from the start of the period [s]).
    u : float
        Amplifier command [V], held over the period and clipped to ``+-p.u_max``.
    """
    x = s.x
    step_cached(p, s, x[0], x[1], x[2], x[3], x[4], x[5], u)
