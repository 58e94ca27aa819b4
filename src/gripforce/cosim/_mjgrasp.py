"""The grasp protocol closed through MuJoCo: the supervisor of the simulator, the Runner and the C in the loop.

This is the grasp supervisor in the place that ``gripforce.cosim._mjkernel.protocol_sample`` marks: the same
sensor model and the same :func:`gripforce.sim.supervisor.grasp_sample` as the simulator's grasp loop
(``gripforce.sim.grasp_engine.run_grasp_case``), with MuJoCo as the plant. The encoder count is the rack joint's
position quantised like the hybrid plant's encoder; the contact time is MuJoCo's pad-workpiece touch,
interpolated inside the substep (``_mjkernel._track``). Contact losses and the release are read at the sample
instants from the pad-workpiece distance (the hybrid plant locates them inside the period).
"""

from __future__ import annotations

import math

import numba
import numpy as np

from gripforce.cosim._mjkernel import L_CTRL, L_PAD, L_RACK, L_RACK_V, L_SENSOR, L_WP, _bad, advance_sample, pad_gap
from gripforce.metrics import N_METRICS
from gripforce.sim.engine import (
    COMPLETED,
    DIVERGED,
    ESTIMATOR_DIVERGED,
    FORCE_LIMIT,
    METRIC_OPTIONS,
    SATURATED,
    quantize,
    window_metrics,
)
from gripforce.sim.grasp_engine import _grasp_metrics
from gripforce.sim.noise import NORMAL_BLOCK, NORMAL_ORDER, fill_normals
from gripforce.sim.supervisor import HOLD, SQUEEZE, grasp_sample

__all__ = ["grasp_loop"]


@numba.njit(cache=True, nogil=True)
def grasp_loop(fns: tuple, lay: np.ndarray, h: float, gap: float, ctrl: np.ndarray, sdata: np.ndarray,
               qpos: np.ndarray, qvel: np.ndarray, warn: np.ndarray, ep_a: np.ndarray, es_a: np.ndarray,
               eo_a: np.ndarray, cp_a: np.ndarray, cs_a: np.ndarray, co_a: np.ndarray, gp_a: np.ndarray,
               gs_a: np.ndarray, n: int, force_N: float, noise_std: float, quant: float, delay: int, seed: np.uint64,
               u_max: float, Ts: float, force_limit: float, sat_steps: int, counts_per_m: float, amp: np.ndarray,
               window: np.ndarray, trace: np.ndarray, extra: np.ndarray, metrics_out: np.ndarray,
               grasp_out: np.ndarray, contact: np.ndarray) -> tuple[int, int]:
    """``run_grasp_case`` with MuJoCo as the plant; ``amp = [A_m, k_e n / r, R_a]`` for the traced current.

    Returns ``(termination, steps_done)``; ``trace`` is ``(n, N_SIG)``, ``extra`` ``(n, 3)``.
    """
    ep, es, eo = ep_a[0], es_a[0], eo_a[0]
    cp, cs, co = cp_a[0], cs_a[0], co_a[0]
    gp, gs = gp_a[0], gs_a[0]
    ring = np.zeros(delay + 1)
    rng = np.empty(1, dtype=np.uint64)
    rng[0] = seed
    zbuf = np.empty(2 * NORMAL_BLOCK)  # the stream's next draws (zbuf[jz:NORMAL_BLOCK]), drawn a block ahead
    zord = np.empty(NORMAL_ORDER, dtype=np.int64)
    jz = NORMAL_BLOCK
    y_all = np.empty(max(n, 1))
    u_all = np.empty(max(n, 1))
    i_all = np.empty(max(n, 1))
    bad0 = _bad(warn)
    term = COMPLETED
    touching = lay[L_PAD] >= 0 and pad_gap(lay, qpos, gap) <= 0.0
    losses = 0
    false_c = 0
    t_lost = -1.0
    k_detect = -1
    k_hand = -1
    k_rel = -1
    sat_run = 0
    u_max_seen = 0.0
    u_prev = 0.0
    k = 0
    while k < n:
        y_true = sdata[lay[L_SENSOR]]
        if not math.isfinite(y_true):
            term = DIVERGED
            break
        if abs(y_true) > force_limit:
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
        x_r = qpos[lay[L_RACK]]
        count = int(math.floor(counts_per_m * x_r + 0.5))
        u_raw, u = grasp_sample(gp, gs, ep, es, eo, cp, cs, co, y_m, count, u_max, True)
        phase = int(gs.phase)
        controlling = phase == SQUEEZE or phase == HOLD
        i_now = (amp[0] * u_prev - amp[1] * qvel[lay[L_RACK_V]]) / amp[2]  # L_a = 0: the current is algebraic
        dist = pad_gap(lay, qpos, gap)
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
        extra[k, 0] = x_r
        extra[k, 1] = qpos[lay[L_WP]]
        extra[k, 2] = dist
        # the pad-workpiece contact at the sample instants: losses before the release, the loss after it
        if touching and dist > 0.0:
            touching = False
            if k_rel < 0:
                losses += 1
            elif t_lost < 0.0:
                t_lost = k * Ts
        elif not touching and dist <= 0.0:
            touching = True
        if k_detect < 0 and gs.k_contact >= 0.0:
            k_detect = k
            if not (touching or not math.isnan(contact[0])):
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
            if sat_run >= sat_steps:
                term = SATURATED
                break
        else:
            sat_run = 0
        if abs(u) > u_max_seen and controlling:
            u_max_seen = abs(u)
        y_all[k] = y_true
        u_all[k] = u
        i_all[k] = i_now
        ctrl[lay[L_CTRL]] = u
        u_prev = u
        advance_sample(fns, lay, h, gap, qpos, qvel, k * Ts, contact)
        k += 1
        if _bad(warn) != bad0:
            term = DIVERGED
            break
    for kk in range(k, n):
        for j in range(trace.shape[1]):
            trace[kk, j] = math.nan
        for j in range(extra.shape[1]):
            extra[kk, j] = math.nan
    for j in range(metrics_out.shape[0]):
        metrics_out[j] = math.nan
    for j in range(grasp_out.shape[0]):
        grasp_out[j] = math.nan
    if term == COMPLETED:
        t_touch = contact[0] if math.isfinite(contact[0]) else -1.0
        _grasp_metrics(y_all, i_all, n, Ts, force_N, t_touch, k_detect, k_rel, losses, false_c, t_lost, grasp_out)
        k_end = k_rel if k_rel >= 0 else n
        if k_hand >= 0 and k_end > k_hand:
            window_metrics(window[0], y_all[k_hand:k_end], u_all[k_hand:k_end], force_N, y_all[k_hand], Ts,
                           METRIC_OPTIONS[0], METRIC_OPTIONS[1], METRIC_OPTIONS[2], metrics_out)
            metrics_out[0] = (max(0.0, 100.0 * (grasp_out[2] - force_N) / force_N) if math.isfinite(grasp_out[2])
                              else math.nan)
    if not term == COMPLETED or k_hand < 0:
        metrics_out[N_METRICS - 1] = u_max_seen
    return term, k
