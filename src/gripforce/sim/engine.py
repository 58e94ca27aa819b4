"""The compiled sampled-data loop: sensor, estimator, controller, saturation, exact ZOH plant.

At every sample ``k Ts`` the loop (1) reads the force: the true force plus seeded Gaussian noise, then optional
quantisation, then an optional delay of ``d`` samples; (2) updates the estimator; (3) computes ``u``; (4)
saturates it to ``+-u_max``; (5) holds it while the plant is propagated exactly. It runs a batch of cases in one
call; a single simulation is a batch of one.

A batch travels as one typed structure, :class:`Batch`, from packing (:mod:`gripforce.sim.case`) into the
kernel. Its record arrays select, by their numba types, the estimator and controller steps that are compiled in
(:mod:`gripforce.registry`): a batch compiles only the algorithms it uses, and the loop has no branch on them.
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import numba
import numpy as np
from numba import types
from numba.extending import intrinsic, overload

from gripforce.layout import record
from gripforce.metrics import N_METRICS, force_metrics_exact_into, force_metrics_into
from gripforce.sim.noise import NORMAL_BLOCK, NORMAL_ORDER, case_seed, fill_normals
from gripforce.sim.plants import plant_current, plant_encoder, plant_force, plant_start, plant_step
from gripforce.sim.sample import controller_sample

__all__ = ["TERMINATIONS", "TRACE_SIGNALS", "Batch", "Outputs", "run_batch", "run_batch_serial"]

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
    "current_A",  # armature current at t_k (NaN on the linear plant)
    "encoder_count",  # the encoder count at t_k (0 without an encoder)
    "phase",  # the grasp supervisor's phase (gripforce.sim.supervisor.PHASES); NaN in the reference protocol
)
N_SIG = len(TRACE_SIGNALS)
N_SIG_REFERENCE = 18  # the signals of the paper's model (the plant extras and the phase come after them)

METRIC_OPTIONS = (0.3, 50.0, 0.02)  # steady fraction, HF cutoff [Hz], settling band (spec §7)


# The metrics of a batch's force window, chosen by type when the kernel compiles: the exact hf RMS alone (every
# window up to a few seconds), or with its chirp-z path for long windows (compiled only when a batch needs it).
WINDOW_EXACT = record("metrics-window:exact", ("unused", 1))
WINDOW_FFT = record("metrics-window:fft", ("unused", 1))


def window_metrics(mode, y, u, y_ref_final, y_start, Ts, steady_fraction, hf_cutoff_Hz, settling_threshold, out):
    """The force-window metrics into ``out`` (plain Python: the chirp-z capable version)."""
    force_metrics_into(y, u, y_ref_final, y_start, Ts, steady_fraction, hf_cutoff_Hz, settling_threshold, out)


@overload(window_metrics)
def _window_metrics(mode, y, u, y_ref_final, y_start, Ts, steady_fraction, hf_cutoff_Hz, settling_threshold, out):
    fn = force_metrics_exact_into if mode == numba.from_dtype(WINDOW_EXACT) else force_metrics_into

    def impl(mode, y, u, y_ref_final, y_start, Ts, steady_fraction, hf_cutoff_Hz, settling_threshold, out):
        fn(y, u, y_ref_final, y_start, Ts, steady_fraction, hf_cutoff_Hz, settling_threshold, out)

    return impl


class Batch(NamedTuple):
    """Everything a batch of cases needs, packed (see :func:`gripforce.sim.case.pack_batch`).

    Per-case fields have a leading case axis ``nc``; the protocol arrays have ``n`` samples. The state and
    output records are updated in place: after a run they hold each case's final state.
    """

    plant: np.ndarray  # (nc,) plant parameter records (gripforce.sim.plants: linear or hybrid)
    plant_state: np.ndarray  # (nc,) plant state records (in/out)
    ep: np.ndarray  # (nc,) estimator parameter records
    es: np.ndarray  # (nc,) estimator state records (in/out)
    eo: np.ndarray  # (nc,) estimator output records (in/out)
    cp: np.ndarray  # (nc,) controller parameter records
    cs: np.ndarray  # (nc,) controller state records (in/out)
    co: np.ndarray  # (nc,) controller output records (in/out)
    force_N: np.ndarray  # (nc,) reference force level [N]
    noise_std: np.ndarray  # (nc,) sensor noise [N]
    quant: np.ndarray  # (nc,) ADC step [N] (0: none)
    delay: np.ndarray  # (nc,) int64 measurement delay [samples]
    u_max: np.ndarray  # (nc,) command saturation [V]
    case_index: np.ndarray  # (nc,) int64: the noise stream of each case is (seed, case_index)
    mode: np.ndarray  # (n,) int8: 0 open loop, 1 closed loop
    u_open: np.ndarray  # (n,) open-loop input [V]
    shape: np.ndarray  # (n,) reference shape in [0, 1]
    shape_dot: np.ndarray  # (n,) its slope [1/s]
    adapt: np.ndarray  # (n,) int8: the estimator adapts at this sample
    seed: int  # noise seed of the run
    Ts: float  # sample period [s]
    force_limit: float  # a case ends as force_limit above this true force [N]
    sat_steps: int  # a case ends as saturated after this many samples at the limit
    k_force: int  # first sample of the force phase (metrics window)
    window: np.ndarray  # (1,) WINDOW_EXACT or WINDOW_FFT record: which metrics code the kernel compiles


class Outputs(NamedTuple):
    """What a run writes: traces of the first cases, metrics, terminations and the samples run."""

    trace: np.ndarray  # (n_trace, n, N_SIG)
    metrics: np.ndarray  # (nc, N_METRICS)
    termination: np.ndarray  # (nc,) int8 index into TERMINATIONS
    steps: np.ndarray  # (nc,) int64


@intrinsic
def _data_pointer(typingctx, arr):
    """The data pointer of an array, as a typed C pointer (no reference taken)."""
    sig = types.CPointer(arr.dtype)(arr)

    def codegen(context, builder, signature, args):
        return context.make_array(signature.args[0])(context, builder, args[0]).data

    return sig, codegen


def _borrow(a: np.ndarray) -> np.ndarray:
    """A view of ``a`` that is not reference-counted; valid only while ``a`` is alive in the caller.

    Every array used inside the time loop through a call costs an atomic increment and a non-inlined atomic
    decrement of its reference count, which numba's pruning pass fails to remove in the branchy loop. A view
    with no owner makes those a null test. Borrow only arguments (their caller owns them for the whole call),
    never a local array: numba frees a local after its last direct use, which may come before the view's last
    use. In plain Python (``NUMBA_DISABLE_JIT=1``) it is ``a`` itself.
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
def quantize(y: float, step: float) -> float:
    """``y`` rounded to the nearest multiple of ``step`` (half up).

    Where ``|y / step| >= 2^52`` the doubles near ``y`` are already coarser than ``step``: ``y`` is returned as it
    is (and math.floor's int64 cannot overflow). Written as a branch rather than with np.floor on purpose: LLVM
    then keeps the division off the path of a sample without quantisation (with np.floor it computes the division
    on every sample and selects its result, which lengthens every closed-loop step by its latency).
    """
    q = y / step + 0.5
    if abs(q) < 4503599627370496.0:
        return step * math.floor(q)
    return y


@numba.njit(cache=True)
def run_case(b: Any, i: int, record: bool, trace: np.ndarray, metrics_out: np.ndarray) -> tuple[int, int]:
    """Simulate case ``i`` of batch ``b``; returns ``(termination, steps_done)``. ``trace`` is ``(n, N_SIG)``."""
    ep = b.ep[i]
    es = b.es[i]
    eo = b.eo[i]
    cp = b.cp[i]
    cs = b.cs[i]
    co = b.co[i]
    force_N = b.force_N[i]
    noise_std = b.noise_std[i]
    quant = b.quant[i]
    delay = b.delay[i]
    u_max = b.u_max[i]
    Ts = b.Ts
    force_limit = b.force_limit
    sat_steps = b.sat_steps
    k_m0 = b.k_force
    # The arrays the loop touches are used through borrowed views (see _borrow); the batch owns them.
    mode = _borrow(b.mode)
    u_ol = _borrow(b.u_open)
    shape = _borrow(b.shape)
    shape_dot = _borrow(b.shape_dot)
    adapt = _borrow(b.adapt)
    trace = _borrow(trace)
    n = mode.shape[0]
    # The plant state lives in scalar locals: with array state, LLVM must assume the trace and window stores alias
    # it and reloads every element each step (4x slower).
    pl = b.plant[i]
    ps = b.plant_state[i]
    x0, x1, x2, x3, x4, x5 = plant_start(pl, ps)
    # Scratch arrays owned here and indexed in this loop only (no call takes them but fill_normals, out of line and
    # once per NORMAL_BLOCK samples): no reference counting per step, so no need to borrow them. That is also why
    # the sensor model below is written out in each loop (grasp, MuJoCo) rather than shared: passed to an inlined
    # helper, these arrays are reference counted every step (measured: 10-20 % per step on the reference protocol).
    ring = np.zeros(delay + 1)
    rng = np.empty(1, dtype=np.uint64)
    rng[0] = case_seed(b.seed, b.case_index[i])
    zbuf = np.empty(2 * NORMAL_BLOCK)  # the stream's next draws (zbuf[jz:NORMAL_BLOCK]), drawn a block ahead
    zord = np.empty(NORMAL_ORDER, dtype=np.int64)
    jz = NORMAL_BLOCK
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
        y_true = plant_force(pl, ps, x0, x1, x2, x3, x4, x5)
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
        closed = mode[k] != 0
        if closed and not started:
            started = True
            y_start = y_m
        yd = y_start + (force_N - y_start) * shape[k]
        yd_dot = (force_N - y_start) * shape_dot[k]
        u_raw, u = controller_sample(ep, es, eo, cp, cs, co, y_m, closed, u_ol[k], yd, yd_dot, adapt[k] != 0,
                                     u_max)
        if record:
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
            trace[k, 18] = plant_current(pl, ps)
            trace[k, 19] = plant_encoder(pl, ps)
            trace[k, 20] = math.nan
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
        x0, x1, x2, x3, x4, x5 = plant_step(pl, ps, x0, x1, x2, x3, x4, x5, u)
        k += 1
    if record:
        for kk in range(k, n):
            for j in range(trace.shape[1]):
                trace[kk, j] = math.nan
    if term == COMPLETED and n_m > 0:
        # The metrics refer to where the reference ends: the step level, or for a trapezoid the start force.
        ref_final = force_N if shape[n - 1] == 1.0 else y_start + (force_N - y_start) * shape[n - 1]
        window_metrics(b.window[0], y_win[:n_m], u_win[:n_m], ref_final, y_win[0], Ts, METRIC_OPTIONS[0],
                       METRIC_OPTIONS[1], METRIC_OPTIONS[2], metrics_out)
    else:
        for j in range(metrics_out.shape[0]):
            metrics_out[j] = math.nan
        metrics_out[N_METRICS - 1] = u_max_seen
    return term, k


@numba.njit(cache=True)
def _one_case(b: Any, i: int, trace: np.ndarray, metrics: np.ndarray, termination: np.ndarray, steps: np.ndarray,
              dummy: np.ndarray) -> None:
    n_tr = trace.shape[0]
    tr = trace[i] if i < n_tr else dummy
    t, kk = run_case(b, i, i < n_tr, tr, metrics[i])
    termination[i] = t
    steps[i] = kk


@numba.njit(cache=True, parallel=True, nogil=True)
def run_batch(b: Any, out: Any) -> None:
    """Simulate every case of the :class:`Batch` ``b`` on all cores, into the :class:`Outputs` ``out``."""
    trace, metrics, termination, steps = out.trace, out.metrics, out.termination, out.steps
    dummy = np.zeros((1, trace.shape[2]))
    for i in numba.prange(b.force_N.shape[0]):
        _one_case(b, i, trace, metrics, termination, steps, dummy)


@numba.njit(cache=True, nogil=True)
def run_batch_serial(b: Any, out: Any) -> None:
    """:func:`run_batch` on the calling thread, without the GIL: several threads may each run a batch at once
    (and a single case needs no thread pool, whose start costs more than the case)."""
    trace, metrics, termination, steps = out.trace, out.metrics, out.termination, out.steps
    dummy = np.zeros((1, trace.shape[2]))
    n_tr = trace.shape[0]
    for i in range(b.force_N.shape[0]):
        # _one_case written out: one compiled function fewer for a single simulation's cold start.
        tr = trace[i] if i < n_tr else dummy
        t, kk = run_case(b, i, i < n_tr, tr, metrics[i])
        termination[i] = t
        steps[i] = kk
