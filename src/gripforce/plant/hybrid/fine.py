"""Compiled helpers of the hybrid step: guards, transitions, and events inside the finest dyadic interval.

On the finest level (length ``h = Ts / 2^n_lev``, ``|A h| <= 1/4``) the state is its Taylor series,
``x(d) = sum_k tay[k] d^k`` with ``TAYLOR_ORDER`` terms, exact to rounding. Each guard is then a polynomial
in ``d``, whose first crossing of ``-tol`` is found by dyadic subdivision with a rigorous curvature bound
(so a graze that dips below ``-tol`` and comes back inside the interval is found) and bisection to the last
representable time. Every function here is allocation-free: scalars, record fields and their sub-arrays.
"""

from __future__ import annotations

import numba
import numpy as np

from gripforce.plant.hybrid.layout import (
    EV_LIMIT_NEG,
    EV_LIMIT_OFF,
    EV_LIMIT_POS,
    EV_RELEASE,
    EV_TOUCH,
    MAX_EVENTS,
    N_EV_REC,
    N_G,
    N_X,
    STATUS_TOO_MANY_EVENTS,
    TAYLOR_ORDER,
)

_DEPTH = 40  # halvings of the finest interval in the polynomial search (1e-6 s / 2^40 ~ 1e-18 s)


@numba.njit(cache=True)
def force_of(p, x: np.ndarray) -> float:
    """Contact force ``C x`` in today's operation order (``y = c0*x0 + c1*x1 + c2*x2 + c3*x3``)."""
    return p.C[0] * x[0] + p.C[1] * x[1] + p.C[2] * x[2] + p.C[3] * x[3]


@numba.njit(cache=True)
def guards_into(p, m: int, x: np.ndarray, u: float, out: np.ndarray) -> None:
    """Values of the guards of mode ``m`` at state ``x`` under input ``u`` (unused slots: the constant 1)."""
    for j in range(N_G):
        if j == 0 and (m & 1) == 1:
            out[j] = force_of(p, x)
        else:
            acc = p.g0[m, j] + p.gu[m, j] * u
            for i in range(N_X):
                acc += p.G[m, j, i] * x[i]
            out[j] = acc


@numba.njit(cache=True)
def propagate(p, m: int, lev: int, x: np.ndarray, u: float, out: np.ndarray) -> None:
    """``out = Ad x + Bd u`` over ``h[lev]`` in mode ``m`` (``out`` must not be ``x``)."""
    for i in range(N_X):
        acc = p.Bd[m, lev, i] * u
        for j in range(N_X):
            acc += p.Ad[m, lev, i, j] * x[j]
        out[i] = acc


@numba.njit(cache=True)
def modal_into(p, m: int, x: np.ndarray, u: float, xi: np.ndarray) -> None:
    """Modal coordinates of the deviation from the mode's equilibrium, ``xi = Mx x - mu u``."""
    for c in range(N_X):
        acc = -p.mu[m, c] * u
        for i in range(N_X):
            acc += p.Mx[m, c, i] * x[i]
        xi[c] = acc


@numba.njit(cache=True)
def dip_bound(p, m: int, lev: int, j: int, xi: np.ndarray) -> float:
    """Bound on how far guard ``j`` can leave its chord over an interval of level ``lev``."""
    acc = 0.0
    for c in range(N_X):
        acc += p.W[m, lev, j, c] * abs(xi[c])
    return acc


@numba.njit(cache=True)
def record_event(s, kind: int, t: float) -> None:
    n = s.n_ev
    if n < N_EV_REC:
        s.ev_t[n] = t
        s.ev_kind[n] = kind
    s.n_ev = n + 1
    s.ev_total += 1
    if s.n_ev > MAX_EVENTS:
        s.status = STATUS_TOO_MANY_EVENTS


@numba.njit(cache=True)
def apply_event(p, s, kind: int, t: float) -> None:
    """The mode change and the reset of a transition (see docs/contact.md)."""
    m = s.mode
    c = m & 1
    if kind == EV_TOUCH:
        s.mode = m | 1  # q, the velocities and the positions are continuous; F jumps to b_s * (gap closing rate)
    elif kind == EV_RELEASE:
        s.x[4] = s.x[0] - s.x[1]  # q leaves contact continuous (and so does dq/dt, since F = 0)
        s.mode = m - 1
    elif kind == EV_LIMIT_POS:
        s.x[5] = p.i_max
        s.mode = c + 2
    elif kind == EV_LIMIT_NEG:
        s.x[5] = -p.i_max
        s.mode = c + 4
    elif kind == EV_LIMIT_OFF:
        s.mode = c  # with L_a > 0 the current continues from +-i_max
    record_event(s, kind, t)


@numba.njit(cache=True)
def settle(p, s, u: float, t: float) -> None:
    """Take every transition whose guard is already below ``-tol`` at the current state (at time ``t``)."""
    while s.status == 0:
        m = s.mode
        guards_into(p, m, s.x, u, s.gn)
        fired = -1
        for j in range(N_G):
            if p.g_on[m, j] != 0 and s.gn[j] < -p.tol[m, j]:
                fired = j
                break
        if fired < 0:
            return
        apply_event(p, s, p.g_kind[m, fired], t)


@numba.njit(cache=True)
def _poly(c: np.ndarray, j: int, d: float) -> float:
    acc = c[j, TAYLOR_ORDER]
    for k in range(TAYLOR_ORDER - 1, -1, -1):
        acc = acc * d + c[j, k]
    return acc


@numba.njit(cache=True)
def _curvature(c: np.ndarray, j: int, b: float) -> float:
    """``sum_{k>=2} k (k-1) |c_k| b^(k-2)``: a bound on ``|g''|`` on ``[0, b]``."""
    acc = TAYLOR_ORDER * (TAYLOR_ORDER - 1) * abs(c[j, TAYLOR_ORDER])
    for k in range(TAYLOR_ORDER - 1, 1, -1):
        acc = acc * b + k * (k - 1) * abs(c[j, k])
    return acc


@numba.njit(cache=True)
def first_crossing(c: np.ndarray, j: int, tol: float, rem: float) -> float:
    """First ``d`` in ``[0, rem]`` with ``g_j(d) < -tol`` for the polynomial ``c[j]``; ``-1`` if there is none.

    Returns the first representable time past the crossing, so the new mode starts on its own side.
    """
    ga = c[j, 0] + tol
    if ga < 0.0:
        return 0.0
    total = 1 << _DEPTH
    pos = 0
    lev = 0
    while pos < total:
        span = 1 << (_DEPTH - lev)
        a = rem * (pos / total)
        b = rem * ((pos + span) / total)
        gb = _poly(c, j, b) + tol
        if gb < 0.0:
            # bisection on the bracket [a, b] down to adjacent doubles
            for _ in range(200):
                mid = 0.5 * (a + b)
                if mid <= a or mid >= b:
                    break
                if _poly(c, j, mid) + tol < 0.0:
                    b = mid
                else:
                    a = mid
            return b
        chord_err = 0.125 * (b - a) * (b - a) * _curvature(c, j, b)
        if min(ga, gb) > chord_err or lev == _DEPTH:
            ga = gb
            pos += span
            lev = _DEPTH
            q = pos
            while lev > 0 and (q & 1) == 0:
                q >>= 1
                lev -= 1
        else:
            lev += 1
    return -1.0


@numba.njit(cache=True)
def _taylor(p, m: int, s, u: float) -> None:
    """Taylor coefficients of ``x`` (into ``s.tay``) and of the active guards (into ``s.gc``)."""
    tay = s.tay
    for i in range(N_X):
        tay[0, i] = s.x[i]
    for i in range(N_X):
        acc = p.bc[m, i] * u
        for k in range(N_X):
            acc += p.Ac[m, i, k] * tay[0, k]
        tay[1, i] = acc
    for n in range(2, TAYLOR_ORDER + 1):
        inv = 1.0 / n
        for i in range(N_X):
            acc = 0.0
            for k in range(N_X):
                acc += p.Ac[m, i, k] * tay[n - 1, k]
            tay[n, i] = acc * inv
    guards_into(p, m, s.x, u, s.gn)
    for j in range(N_G):
        s.gc[j, 0] = s.gn[j]
        for n in range(1, TAYLOR_ORDER + 1):
            acc = 0.0
            if p.g_on[m, j] != 0:
                for i in range(N_X):
                    acc += p.G[m, j, i] * tay[n, i]
            s.gc[j, n] = acc


@numba.njit(cache=True)
def _taylor_state(s, d: float) -> None:
    for i in range(N_X):
        acc = s.tay[TAYLOR_ORDER, i]
        for k in range(TAYLOR_ORDER - 1, -1, -1):
            acc = acc * d + s.tay[k, i]
        s.x[i] = acc


@numba.njit(cache=True)
def fine_interval(p, s, u: float, dt: float, t0: float) -> None:
    """Advance ``s.x`` by ``dt`` (at most the finest level), taking every event on the way.

    ``t0`` is the time of the interval's start from the start of the period (for the event record).
    """
    rem = dt
    t = t0
    while True:
        m = s.mode
        _taylor(p, m, s, u)
        first = -1.0
        which = -1
        if s.status == 0:
            for j in range(N_G):
                if p.g_on[m, j] != 0:
                    d = first_crossing(s.gc, j, p.tol[m, j], rem)
                    if d >= 0.0 and (which < 0 or d < first):
                        first = d
                        which = j
        if which < 0:
            _taylor_state(s, rem)
            return
        _taylor_state(s, first)
        apply_event(p, s, p.g_kind[m, which], t + first)
        settle(p, s, u, t + first)
        t += first
        rem -= first
        if rem <= 0.0:
            return
