"""The compiled loop of the grasp protocol: sensor, supervisor (with estimator and controller), hybrid plant.

At every sample ``k Ts`` the loop reads the true force and the encoder count, applies the sensor model of the
reference loop (:func:`gripforce.sim.engine.run_case`: seeded noise, quantisation, delay), runs one sample of the
grasp supervisor (:func:`gripforce.sim.supervisor.grasp_sample`), and holds the command while the hybrid plant
is propagated exactly, events located inside the period. It keeps the grasp metrics (:data:`GRASP_METRICS`) from
the plant's own events, which the supervisor never sees.
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import numba
import numpy as np

from gripforce.metrics import N_METRICS
from gripforce.plant.hybrid.layout import EV_RELEASE, EV_TOUCH, N_EV_REC
from gripforce.sim.engine import (
    COMPLETED,
    DIVERGED,
    ESTIMATOR_DIVERGED,
    FORCE_LIMIT,
    METRIC_OPTIONS,
    SATURATED,
    _borrow,
    quantize,
    window_metrics,
)
from gripforce.sim.noise import NORMAL_BLOCK, NORMAL_ORDER, case_seed, fill_normals
from gripforce.sim.plants import (
    plant_current,
    plant_encoder,
    plant_event,
    plant_force,
    plant_n_events,
    plant_start,
    plant_step,
)
from gripforce.sim.supervisor import HOLD, SQUEEZE, grasp_sample

__all__ = ["GRASP_METRICS", "N_GRASP", "GraspBatch", "GraspOutputs", "run_grasp_batch", "run_grasp_batch_serial"]

GRASP_METRICS = (
    "contact_time_s",  # first touch of the plant [s] (its located event; 0 with no gap)
    "contact_delay_s",  # from the touch to the supervisor's detection [s]
    "impact_peak_N",  # largest true force from the touch to the start of the release [N]
    "grasp_time_s",  # from the start until the force stays in the 2 % band of force_N (until the release) [s]
    "min_hold_force_N",  # smallest true force from its first entry into that band to the release [N]
    "contact_losses",  # releases of the plant between the first touch and the start of the release
    "false_contacts",  # contact detections while the plant was not in contact
    "release_time_s",  # from the start of the release to the plant's loss of contact [s]
    "peak_current_A",  # largest |armature current| at the sample instants [A]
    "rms_current_A",  # RMS of the current at the sample instants [A]
    "min_force_N",  # smallest true force over the run [N]
)
N_GRASP = len(GRASP_METRICS)
BAND = METRIC_OPTIONS[2]


class GraspBatch(NamedTuple):
    """A batch of grasp cases, packed (:func:`gripforce.sim.grasp_case.pack_grasp_batch`); state records in/out."""

    plant: np.ndarray  # (nc,) hybrid plant parameter records
    plant_state: np.ndarray  # (nc,) hybrid plant states
    ep: np.ndarray
    es: np.ndarray
    eo: np.ndarray
    cp: np.ndarray
    cs: np.ndarray
    co: np.ndarray
    gp: np.ndarray  # (nc,) supervisor parameter records
    gs: np.ndarray  # (nc,) supervisor states
    force_N: np.ndarray  # (nc,) target force [N]
    noise_std: np.ndarray
    quant: np.ndarray
    delay: np.ndarray
    u_max: np.ndarray
    case_index: np.ndarray
    seed: int
    Ts: float
    n: int  # samples per case
    force_limit: float
    sat_steps: int
    window: np.ndarray  # (1,) metrics-window record (gripforce.sim.engine.WINDOW_EXACT or WINDOW_FFT)


class GraspOutputs(NamedTuple):
    trace: np.ndarray  # (n_trace, n, N_SIG)
    metrics: np.ndarray  # (nc, N_METRICS): force metrics from the hand-over to the release
    grasp: np.ndarray  # (nc, N_GRASP)
    termination: np.ndarray
    steps: np.ndarray


@numba.njit(cache=True)
def _grasp_metrics(y: np.ndarray, i_a: np.ndarray, n: int, Ts: float, F: float, t_touch: float, k_detect: int,
                   k_rel: int, losses: int, false_c: int, t_lost: float, out: np.ndarray) -> None:
    """The grasp metrics of ``n`` samples of true force ``y`` and current ``i_a`` into ``out``."""
    k_end = k_rel if k_rel >= 0 else n
    k0 = int(math.ceil(t_touch / Ts - 1e-9)) if t_touch >= 0.0 else k_end
    peak = math.nan
    for k in range(k0, k_end):
        if not y[k] <= peak:
            peak = y[k]
    # grasp time: the first sample after the last one outside the band, if the band is reached before the release
    band = BAND * F
    last_out = -1
    for k in range(k_end - 1, -1, -1):
        if abs(y[k] - F) > band:
            last_out = k
            break
    t_grasp = (last_out + 1) * Ts if k_end > 0 and last_out < k_end - 1 else math.nan
    first_in = -1
    for k in range(k0, k_end):
        if abs(y[k] - F) <= band:
            first_in = k
            break
    hold_min = math.nan
    if first_in >= 0:
        hold_min = y[first_in]
        for k in range(first_in, k_end):
            hold_min = min(hold_min, y[k])
    ipk = 0.0
    isq = 0.0
    fmin = math.inf
    for k in range(n):
        ipk = max(ipk, abs(i_a[k]))
        isq += i_a[k] * i_a[k]
        fmin = min(fmin, y[k])
    out[0] = t_touch if t_touch >= 0.0 else math.nan
    out[1] = k_detect * Ts - t_touch if (k_detect >= 0 and t_touch >= 0.0) else math.nan
    out[2] = peak
    out[3] = t_grasp
    out[4] = hold_min
    out[5] = losses
    out[6] = false_c
    out[7] = t_lost - k_rel * Ts if (k_rel >= 0 and t_lost >= 0.0) else math.nan
    out[8] = ipk if n > 0 else math.nan
    out[9] = math.sqrt(isq / n) if n > 0 else math.nan
    out[10] = fmin if n > 0 else math.nan


@numba.njit(cache=True)
def run_grasp_case(b: Any, i: int, record: bool, trace: np.ndarray, metrics_out: np.ndarray,
                   grasp_out: np.ndarray) -> tuple[int, int]:
    """Simulate grasp case ``i`` of ``b``; returns ``(termination, steps_done)``. ``trace`` is ``(n, N_SIG)``."""
    ep = b.ep[i]
    es = b.es[i]
    eo = b.eo[i]
    cp = b.cp[i]
    cs = b.cs[i]
    co = b.co[i]
    gp = b.gp[i]
    gs = b.gs[i]
    F = b.force_N[i]
    noise_std = b.noise_std[i]
    quant = b.quant[i]
    delay = b.delay[i]
    u_max = b.u_max[i]
    Ts = b.Ts
    n = b.n
    trace = _borrow(trace)
    pl = b.plant[i]
    ps = b.plant_state[i]
    x0, x1, x2, x3, x4, x5 = plant_start(pl, ps)
    ring = np.zeros(delay + 1)
    rng = np.empty(1, dtype=np.uint64)
    rng[0] = case_seed(b.seed, b.case_index[i])
    zbuf = np.empty(2 * NORMAL_BLOCK)  # the stream's next draws (zbuf[jz:NORMAL_BLOCK]), drawn a block ahead
    zord = np.empty(NORMAL_ORDER, dtype=np.int64)
    jz = NORMAL_BLOCK
    y_all = np.empty(max(n, 1))
    u_all = np.empty(max(n, 1))
    i_all = np.empty(max(n, 1))
    in_contact = (ps.mode & 1) == 1
    t_touch = 0.0 if in_contact else -1.0
    t_lost = -1.0
    losses = 0
    false_c = 0
    k_detect = -1
    k_hand = -1
    k_rel = -1
    sat_run = 0
    u_max_seen = 0.0
    term = COMPLETED
    k = 0
    while k < n:
        y_true = plant_force(pl, ps, x0, x1, x2, x3, x4, x5)
        if not math.isfinite(y_true):
            term = DIVERGED
            break
        if abs(y_true) > b.force_limit:
            term = FORCE_LIMIT
            break
        y_s = y_true
        if noise_std > 0.0:
            if jz == NORMAL_BLOCK:
                fill_normals(rng, zbuf, zord)
                jz = 0
            y_s += noise_std * zbuf[jz]
            jz += 1
        if quant > 0.0:
            y_s = quantize(y_s, quant)
        if delay > 0:
            ring[k % (delay + 1)] = y_s
            y_m = ring[(k + 1) % (delay + 1)] if k >= delay else 0.0
        else:
            y_m = y_s
        count = plant_encoder(pl, ps)
        u_raw, u = grasp_sample(gp, gs, ep, es, eo, cp, cs, co, y_m, count, u_max, True)
        phase = int(gs.phase)
        controlling = phase == SQUEEZE or phase == HOLD
        i_now = plant_current(pl, ps)
        if record:
            trace[k, 0] = y_true
            trace[k, 1] = y_m
            trace[k, 2] = u
            trace[k, 3] = gs.yd if controlling else math.nan
            trace[k, 4] = co.s if controlling else math.nan
            trace[k, 5] = co.u_eq if controlling else math.nan
            trace[k, 6] = eo.e1
            for j in range(3):
                trace[k, 7 + j] = eo.workpiece[j]
            for j in range(8):
                trace[k, 10 + j] = eo.theta[j]
            trace[k, 18] = i_now
            trace[k, 19] = count
            trace[k, 20] = phase
        if k_detect < 0 and gs.k_contact >= 0.0:
            k_detect = k
            if not in_contact:
                false_c += 1
        if k_hand < 0 and controlling:
            k_hand = k
        if k_rel < 0 and gs.k_release >= 0.0:
            k_rel = k
        if not math.isfinite(u_raw):
            term = DIVERGED
            break
        if eo.status != 0.0:
            term = ESTIMATOR_DIVERGED
            break
        if controlling and abs(u_raw) >= u_max:
            sat_run += 1
            if sat_run >= b.sat_steps:
                term = SATURATED
                break
        else:
            sat_run = 0
        if abs(u) > u_max_seen and controlling:
            u_max_seen = abs(u)
        y_all[k] = y_true
        u_all[k] = u
        i_all[k] = i_now
        x0, x1, x2, x3, x4, x5 = plant_step(pl, ps, x0, x1, x2, x3, x4, x5, u)
        # The plant's events of this period (the supervisor sees none of this): touches and releases.
        n_ev = plant_n_events(pl, ps)
        for j in range(min(n_ev, N_EV_REC)):
            kind, t_ev = plant_event(pl, ps, j)
            if kind == EV_TOUCH:
                in_contact = True
                if t_touch < 0.0:
                    t_touch = k * Ts + t_ev
            elif kind == EV_RELEASE:
                in_contact = False
                if k_rel < 0:
                    losses += 1
                elif t_lost < 0.0:
                    t_lost = k * Ts + t_ev
        k += 1
    if record:
        for kk in range(k, n):
            for j in range(trace.shape[1]):
                trace[kk, j] = math.nan
    for j in range(metrics_out.shape[0]):
        metrics_out[j] = math.nan
    for j in range(grasp_out.shape[0]):
        grasp_out[j] = math.nan
    if term == COMPLETED:
        _grasp_metrics(y_all, i_all, n, Ts, F, t_touch, k_detect, k_rel, losses, false_c, t_lost, grasp_out)
        k_end = k_rel if k_rel >= 0 else n
        if k_hand >= 0 and k_end > k_hand:
            window_metrics(b.window[0], y_all[k_hand:k_end], u_all[k_hand:k_end], F, y_all[k_hand], Ts,
                           METRIC_OPTIONS[0], METRIC_OPTIONS[1], METRIC_OPTIONS[2], metrics_out)
            # the overshoot of a grasp is taken over the target force, from the touch on (impact included)
            metrics_out[0] = max(0.0, 100.0 * (grasp_out[2] - F) / F) if math.isfinite(grasp_out[2]) else math.nan
    if not term == COMPLETED or k_hand < 0:
        metrics_out[N_METRICS - 1] = u_max_seen
    return term, k


@numba.njit(cache=True)
def _one_case(b: Any, i: int, trace: np.ndarray, metrics: np.ndarray, grasp: np.ndarray, termination: np.ndarray,
              steps: np.ndarray, dummy: np.ndarray) -> None:
    n_tr = trace.shape[0]
    tr = trace[i] if i < n_tr else dummy
    t, kk = run_grasp_case(b, i, i < n_tr, tr, metrics[i], grasp[i])
    termination[i] = t
    steps[i] = kk


@numba.njit(cache=True, parallel=True, nogil=True)
def run_grasp_batch(b: Any, out: Any) -> None:
    """Simulate every grasp case of ``b`` on all cores, into the :class:`GraspOutputs` ``out``."""
    trace, metrics, grasp, termination, steps = out.trace, out.metrics, out.grasp, out.termination, out.steps
    dummy = np.zeros((1, trace.shape[2]))
    for i in numba.prange(b.force_N.shape[0]):
        _one_case(b, i, trace, metrics, grasp, termination, steps, dummy)


@numba.njit(cache=True, nogil=True)
def run_grasp_batch_serial(b: Any, out: Any) -> None:
    """:func:`run_grasp_batch` on the calling thread, without the GIL."""
    trace, metrics, grasp, termination, steps = out.trace, out.metrics, out.grasp, out.termination, out.steps
    dummy = np.zeros((1, trace.shape[2]))
    for i in range(b.force_N.shape[0]):
        _one_case(b, i, trace, metrics, grasp, termination, steps, dummy)
