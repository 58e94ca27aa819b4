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
from numba import types
from numba.extending import intrinsic, overload

from gripforce.controllers._kernel import CS_S, CS_UEQ, ctrl_step
from gripforce.estimators._kernel import (
    S_E1,
    S_STATUS,
    S_THETA,
    S_WP,
    est_set_input,
    est_update,
)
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
TRACE_SIGNALS = (
    "y_true_N",
    "y_meas_N",
    "u_V",
    "y_ref_N",
    "s_N",
    "u_eq_V",
    "e1_N",
    "m_w_hat_kg",
    "b_w_hat_N_s_per_m",
    "k_w_hat_N_per_m",
    "a1_hat",
    "a2_hat",
    "a3_hat",
    "a4_hat",
    "b1_hat",
    "b2_hat",
    "b3_hat",
    "b4_hat",
)
N_SIG = len(TRACE_SIGNALS)
N_EST_OUT = 11  # m_w, b_w, k_w, then theta (8)

METRIC_OPTIONS = (0.3, 50.0, 0.02)  # steady fraction, HF cutoff [Hz], settling band (spec §7)


@intrinsic
def _data_pointer(typingctx, arr):
    """The data pointer of an array, as a typed C pointer (no reference taken)."""
    sig = types.CPointer(arr.dtype)(arr)

    def codegen(context, builder, signature, args):
        return context.make_array(signature.args[0])(context, builder, args[0]).data

    return sig, codegen


def _borrow(a: np.ndarray) -> np.ndarray:
    """A view of ``a`` that is not reference-counted; valid only while ``a`` is alive in the caller.

    Every array passed to an inlined step function inside the time loop costs an atomic increment and a
    non-inlined atomic decrement of its reference count per call, which numba's pruning pass fails to remove
    in the branchy loop: half of the step time of vss-ao, two thirds of that of pi. A view with no owner
    makes those a null test. Borrow only arguments (their caller owns them for the whole call), never a local
    array: numba frees a local after its last direct use, which may come before the view's last use. In plain
    Python (``NUMBA_DISABLE_JIT=1``) it is ``a`` itself.
    """
    return a


@overload(_borrow, inline="always")
def _borrow_compiled(a):
    if isinstance(a, types.Array) and a.layout == "C" and a.mutable:
        def impl(a):
            return numba.carray(_data_pointer(a), a.shape)
    else:  # carray assumes C order and makes a writable view: anything else is used as it is
        def impl(a):
            return a

    return impl


@numba.njit(cache=True, inline="always")
def controller_sample(
    est_kind: int,
    ep: np.ndarray,
    es: np.ndarray,
    ctrl_kind: int,
    cp: np.ndarray,
    cs: np.ndarray,
    y_meas: float,
    closed: bool,
    u_open: float,
    yd: float,
    yd_dot: float,
    adapt: bool,
    u_max: float,
) -> tuple[float, float]:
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
def run_case(
    Ad: np.ndarray,
    Bd: np.ndarray,
    C: np.ndarray,
    est_kind: int,
    ep: np.ndarray,
    es: np.ndarray,
    ctrl_kind: int,
    cp: np.ndarray,
    cs: np.ndarray,
    mode: np.ndarray,
    u_ol: np.ndarray,
    shape: np.ndarray,
    shape_dot: np.ndarray,
    adapt: np.ndarray,
    force_N: float,
    noise_std: float,
    quant: float,
    delay: int,
    seed: np.uint64,
    u_max: float,
    Ts: float,
    force_limit: float,
    sat_steps: int,
    k_m0: int,
    record: bool,
    trace: np.ndarray,
    metrics_out: np.ndarray,
    est_out: np.ndarray,
) -> tuple[int, int]:
    """Simulate one case; returns ``(termination, steps_done)``. ``trace`` is ``(N, N_SIG)`` if ``record``."""
    n = mode.shape[0]
    # All arrays the loop touches are used through borrowed views (see _borrow); the arguments own them.
    ep = _borrow(ep)
    es = _borrow(es)
    cp = _borrow(cp)
    cs = _borrow(cs)
    mode = _borrow(mode)
    u_ol = _borrow(u_ol)
    shape = _borrow(shape)
    shape_dot = _borrow(shape_dot)
    adapt = _borrow(adapt)
    trace = _borrow(trace)
    # The plant lives in scalar locals: with array state, LLVM must assume the trace and window stores alias
    # it and reloads every element each step (4x slower).
    a00, a01, a02, a03 = Ad[0, 0], Ad[0, 1], Ad[0, 2], Ad[0, 3]
    a10, a11, a12, a13 = Ad[1, 0], Ad[1, 1], Ad[1, 2], Ad[1, 3]
    a20, a21, a22, a23 = Ad[2, 0], Ad[2, 1], Ad[2, 2], Ad[2, 3]
    a30, a31, a32, a33 = Ad[3, 0], Ad[3, 1], Ad[3, 2], Ad[3, 3]
    b0, b1, b2, b3 = Bd[0], Bd[1], Bd[2], Bd[3]
    c0, c1, c2, c3 = C[0], C[1], C[2], C[3]
    x0 = 0.0
    x1 = 0.0
    x2 = 0.0
    x3 = 0.0
    # Scratch arrays owned here and indexed in this loop only (no call takes them but next_normal, which is not
    # inlined): no reference counting per step, so no need to borrow them.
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
        y_true = c0 * x0 + c1 * x1 + c2 * x2 + c3 * x3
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
        u_raw, u = controller_sample(
            est_kind, ep, es, ctrl_kind, cp, cs, y_m, closed, u_ol[k], yd, yd_dot, adapt[k] != 0, u_max
        )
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
        x0, x1, x2, x3 = (
            b0 * u + a00 * x0 + a01 * x1 + a02 * x2 + a03 * x3,
            b1 * u + a10 * x0 + a11 * x1 + a12 * x2 + a13 * x3,
            b2 * u + a20 * x0 + a21 * x1 + a22 * x2 + a23 * x3,
            b3 * u + a30 * x0 + a31 * x1 + a32 * x2 + a33 * x3,
        )
        k += 1
    if record:
        for kk in range(k, n):
            for j in range(trace.shape[1]):
                trace[kk, j] = math.nan
    if term == COMPLETED and n_m > 0:
        # The metrics refer to where the reference ends: the step level, or for a trapezoid the start force.
        ref_final = force_N if shape[n - 1] == 1.0 else y_start + (force_N - y_start) * shape[n - 1]
        force_metrics_into(
            y_win[:n_m],
            u_win[:n_m],
            ref_final,
            y_win[0],
            Ts,
            METRIC_OPTIONS[0],
            METRIC_OPTIONS[1],
            METRIC_OPTIONS[2],
            metrics_out,
        )
    else:
        for j in range(metrics_out.shape[0]):
            metrics_out[j] = math.nan
        metrics_out[N_METRICS - 1] = u_max_seen
    for j in range(3):
        est_out[j] = es[S_WP + j]
    for j in range(8):
        est_out[3 + j] = es[S_THETA + j]
    return term, k


@numba.njit(cache=True)
def _one_case(
    i: int,
    Ad: np.ndarray,
    Bd: np.ndarray,
    C: np.ndarray,
    est_kind: int,
    ep: np.ndarray,
    es0: np.ndarray,
    ctrl_kind: int,
    cp: np.ndarray,
    cs0: np.ndarray,
    mode: np.ndarray,
    u_ol: np.ndarray,
    shape: np.ndarray,
    shape_dot: np.ndarray,
    adapt: np.ndarray,
    force_N: np.ndarray,
    noise_std: np.ndarray,
    quant: np.ndarray,
    delay: np.ndarray,
    seed: int,
    case_index: np.ndarray,
    u_max: np.ndarray,
    Ts: float,
    force_limit: float,
    sat_steps: int,
    k_m0: int,
    trace: np.ndarray,
    metrics: np.ndarray,
    est_out: np.ndarray,
    termination: np.ndarray,
    steps: np.ndarray,
    dummy: np.ndarray,
) -> None:
    n_tr = trace.shape[0]
    es = es0[i].copy()
    cs = cs0[i].copy()
    tr = trace[i] if i < n_tr else dummy
    t, kk = run_case(
        Ad[i],
        Bd[i],
        C[i],
        est_kind,
        ep[i],
        es,
        ctrl_kind,
        cp[i],
        cs,
        mode,
        u_ol,
        shape,
        shape_dot,
        adapt,
        force_N[i],
        noise_std[i],
        quant[i],
        delay[i],
        case_seed(seed, case_index[i]),
        u_max[i],
        Ts,
        force_limit,
        sat_steps,
        k_m0,
        i < n_tr,
        tr,
        metrics[i],
        est_out[i],
    )
    termination[i] = t
    steps[i] = kk


@numba.njit(cache=True, parallel=True, nogil=True)
def run_batch(
    Ad: np.ndarray,
    Bd: np.ndarray,
    C: np.ndarray,
    est_kind: int,
    ep: np.ndarray,
    es0: np.ndarray,
    ctrl_kind: int,
    cp: np.ndarray,
    cs0: np.ndarray,
    mode: np.ndarray,
    u_ol: np.ndarray,
    shape: np.ndarray,
    shape_dot: np.ndarray,
    adapt: np.ndarray,
    force_N: np.ndarray,
    noise_std: np.ndarray,
    quant: np.ndarray,
    delay: np.ndarray,
    seed: int,
    case_index: np.ndarray,
    u_max: np.ndarray,
    Ts: float,
    force_limit: float,
    sat_steps: int,
    k_m0: int,
    trace: np.ndarray,
    metrics: np.ndarray,
    est_out: np.ndarray,
    termination: np.ndarray,
    steps: np.ndarray,
) -> None:
    """Simulate ``nc`` cases on all cores. Per-case arrays have a leading case axis; ``trace`` holds the first
    cases. ``run_batch_serial`` takes the same arguments and runs on the calling thread (no thread-pool start,
    which costs more than a single case)."""
    dummy = np.zeros((1, trace.shape[2]))
    for i in numba.prange(Ad.shape[0]):
        _one_case(
            i,
            Ad,
            Bd,
            C,
            est_kind,
            ep,
            es0,
            ctrl_kind,
            cp,
            cs0,
            mode,
            u_ol,
            shape,
            shape_dot,
            adapt,
            force_N,
            noise_std,
            quant,
            delay,
            seed,
            case_index,
            u_max,
            Ts,
            force_limit,
            sat_steps,
            k_m0,
            trace,
            metrics,
            est_out,
            termination,
            steps,
            dummy,
        )


@numba.njit(cache=True, nogil=True)
def run_batch_serial(
    Ad: np.ndarray,
    Bd: np.ndarray,
    C: np.ndarray,
    est_kind: int,
    ep: np.ndarray,
    es0: np.ndarray,
    ctrl_kind: int,
    cp: np.ndarray,
    cs0: np.ndarray,
    mode: np.ndarray,
    u_ol: np.ndarray,
    shape: np.ndarray,
    shape_dot: np.ndarray,
    adapt: np.ndarray,
    force_N: np.ndarray,
    noise_std: np.ndarray,
    quant: np.ndarray,
    delay: np.ndarray,
    seed: int,
    case_index: np.ndarray,
    u_max: np.ndarray,
    Ts: float,
    force_limit: float,
    sat_steps: int,
    k_m0: int,
    trace: np.ndarray,
    metrics: np.ndarray,
    est_out: np.ndarray,
    termination: np.ndarray,
    steps: np.ndarray,
) -> None:
    """:func:`run_batch` on the calling thread, without the GIL: several threads may each run a batch at once."""
    dummy = np.zeros((1, trace.shape[2]))
    for i in range(Ad.shape[0]):
        _one_case(
            i,
            Ad,
            Bd,
            C,
            est_kind,
            ep,
            es0,
            ctrl_kind,
            cp,
            cs0,
            mode,
            u_ol,
            shape,
            shape_dot,
            adapt,
            force_N,
            noise_std,
            quant,
            delay,
            seed,
            case_index,
            u_max,
            Ts,
            force_limit,
            sat_steps,
            k_m0,
            trace,
            metrics,
            est_out,
            termination,
            steps,
            dummy,
        )
