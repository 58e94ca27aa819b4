"""The compiled sampled-data loop: sensor, estimator, controller, saturation, exact ZOH plant.

At every sample ``k Ts`` the loop (1) reads the force: the true force plus seeded Gaussian noise, then
optional quantisation, then an optional delay of ``d`` samples; (2) updates the estimator; (3) computes
``u``; (4) saturates it to ``+-u_max``; (5) holds it while the plant is propagated exactly. It runs a batch
of cases in one call (``prange`` over cases); a single simulation is a batch of one.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from gripforce.controllers._kernel import CS_S, CS_UEQ, ctrl_step
from gripforce.estimators._kernel import S_E1, S_STATUS, S_THETA, S_WP, est_set_input, est_update
from gripforce.metrics import N_METRICS, force_metrics_into
from gripforce.noise import case_seed, next_normal

# Termination reasons (index into TERMINATIONS).
COMPLETED = 0
DIVERGED = 1
FORCE_LIMIT = 2
SATURATED = 3
ESTIMATOR_DIVERGED = 4
TERMINATIONS = ("completed", "diverged", "force_limit", "saturated", "estimator_diverged")

# Trace signals, in column order.
TRACE_SIGNALS = ("y_true_N", "y_meas_N", "u_V", "y_ref_N", "s_N", "u_eq_V", "e1_N", "m_w_hat_kg",
                 "b_w_hat_N_s_per_m", "k_w_hat_N_per_m", "a1_hat", "a2_hat", "a3_hat", "a4_hat", "b1_hat",
                 "b2_hat", "b3_hat", "b4_hat")
N_SIG = len(TRACE_SIGNALS)
N_EST_OUT = 11  # m_w, b_w, k_w, then theta (8)

METRIC_OPTIONS = (0.3, 50.0, 0.02)  # steady fraction, HF cutoff [Hz], settling band (spec §7)


@numba.njit(cache=True)
def controller_sample(est_kind: int, ep: np.ndarray, es: np.ndarray, ctrl_kind: int, cp: np.ndarray,
                      cs: np.ndarray, y_meas: float, closed: bool, u_open: float, yd: float, yd_dot: float,
                      adapt: bool, u_max: float) -> tuple[float, float]:
    """One sample of the discrete-time controller side; returns ``(u_unsaturated, u_applied)`` [V].

    This is the code both the simulator and the real-time runner execute.
    """
    est_update(est_kind, ep, es, y_meas, adapt)
    if closed:
        u_raw = ctrl_step(ctrl_kind, cp, cs, es, y_meas, yd, yd_dot)
    else:
        u_raw = u_open
    if math.isfinite(u_raw):
        u = min(max(u_raw, -u_max), u_max)
    else:
        u = 0.0  # a non-finite command is never applied; the simulator ends the case
    est_set_input(es, u)
    return u_raw, u


@numba.njit(cache=True)
def run_case(Ad: np.ndarray, Bd: np.ndarray, C: np.ndarray, est_kind: int, ep: np.ndarray, es: np.ndarray,
             ctrl_kind: int, cp: np.ndarray, cs: np.ndarray, mode: np.ndarray, u_ol: np.ndarray,
             shape: np.ndarray, shape_dot: np.ndarray, adapt: np.ndarray, force_N: float, noise_std: float,
             quant: float, delay: int, seed: np.uint64, u_max: float, Ts: float,
             force_limit: float, sat_steps: int, k_m0: int, record: bool, trace: np.ndarray,
             metrics_out: np.ndarray, est_out: np.ndarray) -> tuple[int, int]:
    """Simulate one case; returns ``(termination, steps_done)``. ``trace`` is ``(N, N_SIG)`` if ``record``."""
    n = mode.shape[0]
    x = np.zeros(4)
    xn = np.zeros(4)
    ring = np.zeros(delay + 1)
    rng = np.empty(1, dtype=np.uint64)
    rng[0] = seed
    n_m = n - k_m0
    y_win = np.empty(max(n_m, 1))
    u_win = np.empty(max(n_m, 1))
    y_start = 0.0
    started = False
    sat_run = 0
    u_max_seen = 0.0
    term = COMPLETED
    k = 0
    while k < n:
        y_true = C[0] * x[0] + C[1] * x[1] + C[2] * x[2] + C[3] * x[3]
        if not math.isfinite(y_true):
            term = DIVERGED
            break
        if abs(y_true) > force_limit:
            term = FORCE_LIMIT
            break
        y_s = y_true
        if noise_std > 0.0:
            y_s += noise_std * next_normal(rng)
        if quant > 0.0:
            y_s = quant * math.floor(y_s / quant + 0.5)
        if delay > 0:
            ring[k % (delay + 1)] = y_s
            y_m = ring[(k + 1) % (delay + 1)] if k >= delay else 0.0
        else:
            y_m = y_s
        closed = mode[k] != 0
        if closed and not started:
            started = True
            y_start = y_m
        yd = y_start + (force_N - y_start) * shape[k]
        yd_dot = (force_N - y_start) * shape_dot[k]
        u_raw, u = controller_sample(est_kind, ep, es, ctrl_kind, cp, cs, y_m, closed, u_ol[k], yd, yd_dot,
                                     adapt[k] != 0, u_max)
        if record:
            trace[k, 0] = y_true
            trace[k, 1] = y_m
            trace[k, 2] = u
            trace[k, 3] = yd if closed else math.nan
            trace[k, 4] = cs[CS_S] if closed else math.nan
            trace[k, 5] = cs[CS_UEQ] if closed else math.nan
            trace[k, 6] = es[S_E1]
            for j in range(3):
                trace[k, 7 + j] = es[S_WP + j]
            for j in range(8):
                trace[k, 10 + j] = es[S_THETA + j]
        if not math.isfinite(u_raw):
            term = DIVERGED
            break
        if es[S_STATUS] != 0.0:
            term = ESTIMATOR_DIVERGED
            break
        if closed and abs(u_raw) >= u_max:
            sat_run += 1
            if sat_run >= sat_steps:
                term = SATURATED
                break
        else:
            sat_run = 0
        if abs(u) > u_max_seen and k >= k_m0:
            u_max_seen = abs(u)
        if k >= k_m0:
            y_win[k - k_m0] = y_true
            u_win[k - k_m0] = u
        for i in range(4):
            acc = Bd[i] * u
            for j in range(4):
                acc += Ad[i, j] * x[j]
            xn[i] = acc
        for i in range(4):
            x[i] = xn[i]
        k += 1
    if record:
        for kk in range(k, n):
            for j in range(trace.shape[1]):
                trace[kk, j] = math.nan
    if term == COMPLETED and n_m > 0:
        force_metrics_into(y_win[:n_m], u_win[:n_m], force_N, y_win[0], Ts, METRIC_OPTIONS[0],
                           METRIC_OPTIONS[1], METRIC_OPTIONS[2], metrics_out)
    else:
        for j in range(metrics_out.shape[0]):
            metrics_out[j] = math.nan
        metrics_out[N_METRICS - 1] = u_max_seen
    for j in range(3):
        est_out[j] = es[S_WP + j]
    for j in range(8):
        est_out[3 + j] = es[S_THETA + j]
    return term, k


@numba.njit(cache=True, parallel=True)
def run_batch(Ad: np.ndarray, Bd: np.ndarray, C: np.ndarray, est_kind: int, ep: np.ndarray, es0: np.ndarray,
              ctrl_kind: int, cp: np.ndarray, cs0: np.ndarray, mode: np.ndarray, u_ol: np.ndarray,
              shape: np.ndarray, shape_dot: np.ndarray, adapt: np.ndarray, force_N: np.ndarray,
              noise_std: np.ndarray, quant: np.ndarray, delay: np.ndarray, seed: int, case_index: np.ndarray,
              u_max: np.ndarray, Ts: float, force_limit: float, sat_steps: int, k_m0: int, trace: np.ndarray,
              metrics: np.ndarray, est_out: np.ndarray, termination: np.ndarray, steps: np.ndarray) -> None:
    """Simulate ``nc`` cases. Per-case arrays have a leading case axis; ``trace`` holds the first cases."""
    nc = Ad.shape[0]
    n_tr = trace.shape[0]
    dummy = np.zeros((1, trace.shape[2]))
    for i in numba.prange(nc):
        es = es0[i].copy()
        cs = cs0[i].copy()
        tr = trace[i] if i < n_tr else dummy
        t, kk = run_case(Ad[i], Bd[i], C[i], est_kind, ep[i], es, ctrl_kind, cp[i], cs, mode, u_ol, shape,
                         shape_dot, adapt, force_N[i], noise_std[i], quant[i], delay[i],
                         case_seed(seed, case_index[i]), u_max[i], Ts, force_limit, sat_steps, k_m0,
                         i < n_tr, tr, metrics[i], est_out[i])
        termination[i] = t
        steps[i] = kk
