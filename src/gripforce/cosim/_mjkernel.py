"""Compiled co-simulation loops: MuJoCo's C functions, called from numba, with gripforce's sample step between.

The loops take MuJoCo's functions as ctypes function pointers (``fns``, built by ``gripforce.cosim.mujoco``) and
the model and data as addresses, so nothing here imports ``mujoco`` and the compiled code can be cached.

Sampling. At every sample instant ``t_k`` MuJoCo's data holds a complete forward pass of the state at ``t_k``,
computed with the command held over the previous sample: the force read there is the force just before the new
command takes effect, as for the engine's exact plant. The new command then replaces the acceleration stage
(``mj_forwardSkip`` from the velocity stage), the integrator makes the first substep, ``mj_step`` the others,
and a forward pass at ``t_{k+1}`` restores the invariant.
"""

from __future__ import annotations

import math

import numba
import numpy as np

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
from gripforce.sim.noise import NORMAL_BLOCK, NORMAL_ORDER, fill_normals
from gripforce.sim.sample import controller_sample

# The int64 layout array: addresses, integrator, substeps and the indices the loops read and write.
L_MODEL, L_DATA, L_INTEGRATOR, L_NSUB, L_CTRL, L_SENSOR, L_RACK, L_WP, L_PAD, L_RACK_V, L_WP_V, L_PAD_V = range(12)
L_N = 12
# MuJoCo's enum values used here (gripforce.cosim.mujoco checks them against the bindings at import).
INT_EULER = 0
INT_RK4 = 1
STAGE_VEL = 2
WARN_BAD = (3, 4, 5)  # mjWARN_BADQPOS, mjWARN_BADQVEL, mjWARN_BADQACC: MuJoCo has reset the state

# Signals the co-simulation adds to the engine's trace signals, in column order.
EXTRA_SIGNALS = ("x_r_m", "x_w_m", "pad_gap_m")


@numba.njit(cache=True, inline="always")
def _bad(warn: np.ndarray) -> int:
    return warn[3] + warn[4] + warn[5]


@numba.njit(cache=True, inline="always")
def pad_gap(lay: np.ndarray, qpos: np.ndarray, gap: float) -> float:
    """Pad-workpiece distance of the built model [m] (negative: penetration); NaN without a pad joint."""
    if lay[L_PAD] < 0:
        return math.nan
    return gap + qpos[lay[L_WP]] - qpos[lay[L_RACK]] - qpos[lay[L_PAD]]


@numba.njit(cache=True, inline="always")
def closing_speed(lay: np.ndarray, qvel: np.ndarray) -> float:
    """Speed at which the pad approaches the workpiece [m/s] (built model)."""
    return qvel[lay[L_RACK_V]] + qvel[lay[L_PAD_V]] - qvel[lay[L_WP_V]]


@numba.njit(cache=True, inline="always")
def _track(lay: np.ndarray, qpos: np.ndarray, qvel: np.ndarray, gap: float, t: float, h: float,
           contact: np.ndarray) -> None:
    # contact = [touch time, distance and closing speed at the previous substep]. MuJoCo's contact force already
    # acts inside the substep that crosses, so the touch is extrapolated from the state before it, free of it:
    # the error is at most a h^2 / (2 v) for an approach at speed v and acceleration a.
    dist = pad_gap(lay, qpos, gap)
    if math.isnan(contact[0]) and dist <= 0.0:
        prev, v = contact[1], contact[2]
        contact[0] = t - h + (min(prev / v, h) if v > 0.0 else h)
    contact[1] = dist
    contact[2] = closing_speed(lay, qvel)


@numba.njit(cache=True, inline="always")
def advance_sample(fns: tuple, lay: np.ndarray, h: float, gap: float, qpos: np.ndarray, qvel: np.ndarray,
                   t0: float, contact: np.ndarray) -> None:
    """Advance from sample instant ``t0`` (forward done, new ``ctrl`` written) to the next one (module doc)."""
    fwd, fwd_skip, step, check_acc, euler, implicit, rk = fns
    m = lay[L_MODEL]
    d = lay[L_DATA]
    fwd_skip(m, d, STAGE_VEL, 1)  # positions and velocities are those of t0: only the new command changes
    check_acc(m, d)
    integ = lay[L_INTEGRATOR]
    if integ == INT_RK4:
        rk(m, d, 4)
    elif integ == INT_EULER:
        euler(m, d)
    else:
        implicit(m, d)
    track = lay[L_PAD] >= 0
    if track:
        _track(lay, qpos, qvel, gap, t0 + h, h, contact)
    for j in range(1, lay[L_NSUB]):
        step(m, d)
        if track:
            _track(lay, qpos, qvel, gap, t0 + (j + 1) * h, h, contact)
    fwd(m, d)


@numba.njit(cache=True, nogil=True)
def open_loop(fns: tuple, lay: np.ndarray, h: float, gap: float, ctrl: np.ndarray, sdata: np.ndarray,
              qpos: np.ndarray, qvel: np.ndarray, warn: np.ndarray, u: np.ndarray, Ts: float, out: np.ndarray,
              contact: np.ndarray) -> int:
    """Hold ``u[k]`` [V] over sample ``k``; ``out[k]`` = force, x_r, x_w, pad gap at ``t_k``. Returns samples run."""
    bad0 = _bad(warn)
    for k in range(u.shape[0]):
        out[k, 0] = sdata[lay[L_SENSOR]]
        out[k, 1] = qpos[lay[L_RACK]]
        out[k, 2] = qpos[lay[L_WP]]
        out[k, 3] = pad_gap(lay, qpos, gap)
        ctrl[lay[L_CTRL]] = u[k]
        advance_sample(fns, lay, h, gap, qpos, qvel, k * Ts, contact)
        if _bad(warn) != bad0:
            return k + 1
    return u.shape[0]


@numba.njit(cache=True, inline="always")
def protocol_sample(k: int, y_m: float, ps: np.ndarray, mode: np.ndarray, u_ol: np.ndarray, shape: np.ndarray,
                    shape_dot: np.ndarray, adapt: np.ndarray, force_N: float) -> tuple[bool, float, float, float, bool]:
    """The protocol's decision at sample ``k``: ``(closed, u_open, y_d, dy_d/dt, adapt)``.

    As in the engine, the reference starts from the first closed-loop measurement (``ps = [started, y_start]``).
    This is the place of the grasp supervisor (issue 13): a state machine on the measured signals, its phase in
    ``ps``, deciding the same five outputs.
    """
    closed = mode[k] != 0
    if closed and ps[0] == 0.0:
        ps[0] = 1.0
        ps[1] = y_m
    y_start = ps[1]
    yd = y_start + (force_N - y_start) * shape[k]
    yd_dot = (force_N - y_start) * shape_dot[k]
    return closed, u_ol[k], yd, yd_dot, adapt[k] != 0


@numba.njit(cache=True, nogil=True)
def closed_loop(fns: tuple, lay: np.ndarray, h: float, gap: float, ctrl: np.ndarray, sdata: np.ndarray,
                qpos: np.ndarray, qvel: np.ndarray, warn: np.ndarray, ep_a: np.ndarray, es_a: np.ndarray,
                eo_a: np.ndarray, cp_a: np.ndarray, cs_a: np.ndarray, co_a: np.ndarray, mode: np.ndarray,
                u_ol: np.ndarray, shape: np.ndarray, shape_dot: np.ndarray, adapt: np.ndarray, force_N: float,
                noise_std: float, quant: float, delay: int, seed: np.uint64, u_max: float, Ts: float,
                force_limit: float, sat_steps: int, k_m0: int, window: np.ndarray, trace: np.ndarray,
                extra: np.ndarray, metrics_out: np.ndarray, contact: np.ndarray) -> tuple[int, int]:
    """``sim.engine.run_case`` with MuJoCo as the plant: the same sensor model, step, terminations and metrics.

    The estimator and controller come as one-element record arrays (updated in place). Returns
    ``(termination, steps_done)``; ``trace`` is ``(N, N_SIG)`` and ``extra`` is ``(N, 3)``.
    """
    ep, es, eo = ep_a[0], es_a[0], eo_a[0]
    cp, cs, co = cp_a[0], cs_a[0], co_a[0]
    n = mode.shape[0]
    ring = np.zeros(delay + 1)
    rng = np.empty(1, dtype=np.uint64)
    rng[0] = seed
    zbuf = np.empty(2 * NORMAL_BLOCK)  # the stream's next draws (zbuf[jz:NORMAL_BLOCK]), drawn a block ahead
    zord = np.empty(NORMAL_ORDER, dtype=np.int64)
    jz = NORMAL_BLOCK
    n_m = n - k_m0
    y_win = np.empty(max(n_m, 1))
    u_win = np.empty(max(n_m, 1))
    ps = np.zeros(2)
    sat_run = 0
    u_max_seen = 0.0
    bad0 = _bad(warn)
    term = COMPLETED
    k = 0
    while k < n:
        y_true = sdata[lay[L_SENSOR]]
        if not math.isfinite(y_true):
            term = DIVERGED
            break
        if abs(y_true) > force_limit:
            term = FORCE_LIMIT
            break
        # The sensor model of engine.run_case: noise, then quantisation, then delay.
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
        closed, u_open, yd, yd_dot, adapt_k = protocol_sample(k, y_m, ps, mode, u_ol, shape, shape_dot, adapt,
                                                              force_N)
        u_raw, u = controller_sample(ep, es, eo, cp, cs, co, y_m, closed, u_open, yd, yd_dot, adapt_k, u_max)
        trace[k, 0] = y_true
        trace[k, 1] = y_m
        trace[k, 2] = u
        trace[k, 3] = yd if closed else math.nan
        trace[k, 4] = co.s if closed else math.nan
        trace[k, 5] = co.u_eq if closed else math.nan
        trace[k, 6] = eo.e1
        for j in range(3):
            trace[k, 7 + j] = eo.workpiece[j]
        for j in range(8):
            trace[k, 10 + j] = eo.theta[j]
        extra[k, 0] = qpos[lay[L_RACK]]
        extra[k, 1] = qpos[lay[L_WP]]
        extra[k, 2] = pad_gap(lay, qpos, gap)
        if not math.isfinite(u_raw):
            term = DIVERGED
            break
        if eo.status != 0.0:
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
        ctrl[lay[L_CTRL]] = u
        advance_sample(fns, lay, h, gap, qpos, qvel, k * Ts, contact)
        k += 1
        if _bad(warn) != bad0:  # MuJoCo met a non-finite or huge state and reset it
            term = DIVERGED
            break
    for kk in range(k, n):
        for j in range(trace.shape[1]):
            trace[kk, j] = math.nan
        for j in range(extra.shape[1]):
            extra[kk, j] = math.nan
    if term == COMPLETED and n_m > 0:
        ref_final = force_N if shape[n - 1] == 1.0 else ps[1] + (force_N - ps[1]) * shape[n - 1]
        window_metrics(window[0], y_win[:n_m], u_win[:n_m], ref_final, y_win[0], Ts, METRIC_OPTIONS[0],
                       METRIC_OPTIONS[1], METRIC_OPTIONS[2], metrics_out)
    else:
        for j in range(metrics_out.shape[0]):
            metrics_out[j] = math.nan
        metrics_out[N_METRICS - 1] = u_max_seen
    return term, k
