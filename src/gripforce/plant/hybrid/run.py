"""Run the hybrid plant over a whole input sequence (for studies, tests and benchmarks)."""

from __future__ import annotations

from typing import Any

import numba
import numpy as np

from gripforce.errors import ConfigError
from gripforce.plant.hybrid.build import initial_state
from gripforce.plant.hybrid.layout import N_EV_REC, N_X, PARAM_DTYPE, STATE_DTYPE
from gripforce.plant.hybrid.outputs import current, encoder_count, force
from gripforce.plant.hybrid.step import step

__all__ = ["simulate"]


@numba.njit(cache=True)
def _run(p, s, u: np.ndarray, f_out: np.ndarray, i_out: np.ndarray, c_out: np.ndarray,
         x_out: np.ndarray, m_out: np.ndarray, ev_t: np.ndarray, ev_kind: np.ndarray) -> tuple[int, int]:
    n = u.shape[0]
    f_out[0] = force(p, s)
    i_out[0] = current(p, s)
    c_out[0] = encoder_count(p, s)
    m_out[0] = s.mode
    for i in range(N_X):
        x_out[0, i] = s.x[i]
    n_ev = 0
    lost = 0
    for k in range(n):
        step(p, s, u[k])
        for e in range(min(s.n_ev, N_EV_REC)):
            if n_ev < ev_t.shape[0]:
                ev_t[n_ev] = k * p.Ts + s.ev_t[e]
                ev_kind[n_ev] = s.ev_kind[e]
                n_ev += 1
            else:
                lost += 1
        lost += max(s.n_ev - N_EV_REC, 0)
        f_out[k + 1] = force(p, s)
        i_out[k + 1] = current(p, s)
        c_out[k + 1] = encoder_count(p, s)
        m_out[k + 1] = s.mode
        for i in range(N_X):
            x_out[k + 1, i] = s.x[i]
    return n_ev, lost


def simulate(p: np.void, u_V: np.ndarray, state: np.void | None = None, *, max_events: int = 100_000
             ) -> dict[str, Any]:
    """Apply the held commands ``u_V[k]`` [V] for one sample period each, from ``state`` (default: at rest).

    Returns a dict of arrays with ``len(u_V) + 1`` samples (sample 0 is the start): ``t_s``, ``force_N``,
    ``current_A``, ``encoder_count``, ``x`` (the state vector, ``n x 6``), ``mode``; and the events:
    ``event_t_s`` (absolute times), ``event_kind`` (``EV_*``), ``events_lost`` (beyond ``max_events`` or
    ``N_EV_REC`` per period), and the final ``state`` record (``status`` in it flags a period with more
    than ``MAX_EVENTS`` events).
    """
    if not isinstance(p, np.void) or p.dtype != PARAM_DTYPE:
        raise ConfigError("simulate(p, ...) takes a record built by gripforce.plant.hybrid.build")
    s = initial_state(p) if state is None else state
    if not isinstance(s, np.void) or s.dtype != STATE_DTYPE:
        raise ConfigError("simulate(..., state=...) takes a record from gripforce.plant.hybrid.initial_state")
    u = np.ascontiguousarray(u_V, dtype=np.float64).reshape(-1)
    n = u.shape[0]
    f = np.empty(n + 1)
    i_a = np.empty(n + 1)
    cnt = np.empty(n + 1, dtype=np.int64)
    x = np.empty((n + 1, N_X))
    mode = np.empty(n + 1, dtype=np.int64)
    ev_t = np.empty(max_events)
    ev_k = np.empty(max_events, dtype=np.int64)
    n_ev, lost = _run(p, s, u, f, i_a, cnt, x, mode, ev_t, ev_k)
    return {"t_s": np.arange(n + 1) * float(p["Ts"]), "force_N": f, "current_A": i_a, "encoder_count": cnt,
            "x": x, "mode": mode, "event_t_s": ev_t[:n_ev].copy(), "event_kind": ev_k[:n_ev].copy(),
            "events_lost": int(lost), "state": s}
