"""Force-step metrics of the sampled force-control loop (spec §7).

All metrics are computed on the *force phase* window only: the arrays passed in are that window, sampled
uniformly at period ``Ts`` [s], with time ``t_k = k * Ts``, ``k = 0 .. n-1`` (time origin at the step).

The core, :func:`force_metrics_into`, is a ``numba.njit`` function on 1-D float64 arrays so that it can be
called from compiled batch kernels; :func:`force_metrics` is a thin, validating Python wrapper returning a dict.

Steady window
    The last ``ns = clip(floor(steady_fraction * n + 0.5), 1, n)`` samples of the window, i.e. indices
    ``n - ns .. n-1`` (see :func:`steady_window_start`). Its duration is ``ns * Ts``.

Non-finite data
    Any non-finite sample of ``y`` makes every y-based metric NaN; any non-finite sample of ``u`` makes every
    u-based metric NaN. Nothing raises inside the compiled core except a wrong ``out`` length.
"""

from __future__ import annotations

import math

import numba
import numpy as np
import numpy.typing as npt

from gripforce.errors import ParameterError
from gripforce.spectral import hf_rms_czt, hf_uses_fft

__all__ = [
    "METRIC_NAMES",
    "N_METRICS",
    "U_REVERSAL_DEADBAND_V",
    "force_metrics",
    "force_metrics_into",
    "hf_rms",
    "reversal_count",
    "steady_window_start",
]

METRIC_NAMES: tuple[str, ...] = (
    "overshoot_pct",
    "rise_time_s",
    "settling_time_s",
    "steady_state_error_N",
    "ripple_N",
    "u_hf_rms_V",
    "u_tv_V_per_s",
    "u_reversals_per_s",
    "u_max_abs_V",
)
N_METRICS: int = 9  # == len(METRIC_NAMES); a plain int so compiled code can use it

U_REVERSAL_DEADBAND_V: float = 1e-3
"""Deadband of ``u_reversals_per_s`` [V]: a reversal counts once ``u`` has moved back by more than this from its
last extreme. 1 mV is about one step of a 16-bit converter over +-24 V; movements below it cannot reach the
motor, and without it floating-point round-off on a flat input (1e-11 V) counted as thousands of reversals."""

# Rise-time limits of python-control's step_info (RiseTimeLimits default).
_RISE_LO = 0.1
_RISE_HI = 0.9


# ----------------------------------------------------------------------------------------------------------
# helpers
# ----------------------------------------------------------------------------------------------------------
@numba.njit(cache=True)
def steady_window_start(n: int, steady_fraction: float) -> int:
    """First index of the steady window of an ``n``-sample window.

    Parameters
    ----------
    n : int
        Number of samples of the force window.
    steady_fraction : float
        Fraction of the window, in (0, 1], that forms the steady window.

    Returns
    -------
    int
        ``n - ns`` with ``ns = clip(floor(steady_fraction * n + 0.5), 1, n)`` (round half up, at least one
        sample); ``-1`` if ``n <= 0`` or ``steady_fraction`` is outside (0, 1] or NaN.
    """
    if n <= 0 or not (steady_fraction > 0.0 and steady_fraction <= 1.0):
        return -1
    ns = int(steady_fraction * n + 0.5)  # truncation == floor: the argument is > 0
    if ns < 1:
        ns = 1
    if ns > n:
        ns = n
    return n - ns


@numba.njit(cache=True)
def _all_finite(x: np.ndarray) -> bool:
    for k in range(x.size):
        if not math.isfinite(x[k]):
            return False
    return True


@numba.njit(cache=True)
def _overshoot_pct(y: np.ndarray, y_start: float, dinf: float) -> float:
    # step_info: y_os = max(sgn * dy); dy_os = |y_os| - |dInf|; overshoot = |100 dy_os / dInf| if dy_os > 0.
    # Here y_os - |dInf| is used: identical whenever y_os >= 0 (always when y_start == y[0], and whenever
    # step_info does not raise); it does not report a response that moved the wrong way as "overshoot".
    sgn = 1.0 if dinf > 0.0 else -1.0
    y_os = -np.inf
    for k in range(y.size):
        v = sgn * (y[k] - y_start)
        if v > y_os:
            y_os = v
    dy_os = y_os - abs(dinf)
    if dy_os > 0.0:
        return abs(100.0 * dy_os / dinf)
    return 0.0


@numba.njit(cache=True)
def _rise_time(y: np.ndarray, y_start: float, dinf: float, Ts: float) -> float:
    # step_info: first index with sgn*(dy - 0.1 dInf) >= 0 and first with sgn*(dy - 0.9 dInf) >= 0.
    sgn = 1.0 if dinf > 0.0 else -1.0
    lo = -1
    for k in range(y.size):
        d = y[k] - y_start
        if lo < 0 and sgn * (d - _RISE_LO * dinf) >= 0.0:
            lo = k
        if sgn * (d - _RISE_HI * dinf) >= 0.0:
            # lo <= k here: fl(d - 0.1 dInf) and fl(d - 0.9 dInf) are ordered (rounding is monotone).
            return float(k) * Ts - float(lo) * Ts
    return np.nan


@numba.njit(cache=True)
def _settling_time(y: np.ndarray, y_start: float, dinf: float, Ts: float, threshold: float) -> float:
    # step_info: settled = last index with |dy/dInf - 1| >= threshold, plus one; T[settled] or NaN.
    n = y.size
    settled = 0
    for k in range(n - 1, -1, -1):
        if abs((y[k] - y_start) / dinf - 1.0) >= threshold:
            settled = k + 1
            break
    if settled < n:
        return float(settled) * Ts
    return np.nan


@numba.njit(cache=True, inline="always")
def _advance(m: int, step: int, n: int) -> int:
    # The next phase index (m + step) mod n, for 0 <= m, step < n.
    m += step
    return m - n if m >= n else m


@numba.njit(cache=True)
def _dft_bin(x: np.ndarray, mean: float, k: int, cos_t: np.ndarray, sin_t: np.ndarray) -> tuple[float, float]:
    # X_k of (x - mean), X_k = sum_j d_j exp(-2 pi i j k / n); phase index (j*k) mod n kept incrementally.
    n = x.size
    re = 0.0
    im = 0.0
    m = 0
    for j in range(n):
        d = x[j] - mean
        re += d * cos_t[m]
        im -= d * sin_t[m]
        m = _advance(m, k, n)
    return re, im


@numba.njit(cache=True)
def _dft_bins4(x: np.ndarray, mean: float, k: int, cos_t: np.ndarray, sin_t: np.ndarray
               ) -> tuple[float, float, float, float, float, float, float, float]:
    # Bins k .. k+3 in one pass, each summed exactly as _dft_bin sums it (same bits): four independent
    # accumulations keep the FP adders busy where one waits on its own latency.
    n = x.size
    r0 = r1 = r2 = r3 = 0.0
    i0 = i1 = i2 = i3 = 0.0
    m0 = m1 = m2 = m3 = 0
    for j in range(n):
        d = x[j] - mean
        r0 += d * cos_t[m0]
        i0 -= d * sin_t[m0]
        r1 += d * cos_t[m1]
        i1 -= d * sin_t[m1]
        r2 += d * cos_t[m2]
        i2 -= d * sin_t[m2]
        r3 += d * cos_t[m3]
        i3 -= d * sin_t[m3]
        m0 = _advance(m0, k, n)
        m1 = _advance(m1, k + 1, n)
        m2 = _advance(m2, k + 2, n)
        m3 = _advance(m3, k + 3, n)
    return r0, i0, r1, i1, r2, i2, r3, i3


@numba.njit(cache=True)
def _dft_bins(x: np.ndarray, mean: float, k0: int, nb: int, cos_t: np.ndarray, sin_t: np.ndarray,
              re: np.ndarray, im: np.ndarray) -> None:
    # Bins k0 .. k0+nb-1 into re[0:nb], im[0:nb].
    i = 0
    while i + 4 <= nb:
        re[i], im[i], re[i + 1], im[i + 1], re[i + 2], im[i + 2], re[i + 3], im[i + 3] = _dft_bins4(
            x, mean, k0 + i, cos_t, sin_t)
        i += 4
    while i < nb:
        re[i], im[i] = _dft_bin(x, mean, k0 + i, cos_t, sin_t)
        i += 1


@numba.njit(cache=True)
def _low_part(re_l: np.ndarray, im_l: np.ndarray, j: int, n: int, cos_t: np.ndarray, sin_t: np.ndarray) -> float:
    # sum_i Re(X_{i+1} exp(2 pi i j (i+1) / n)) over the low bins, for sample j.
    s = 0.0
    m = 0
    for i in range(re_l.size):
        m = _advance(m, j, n)  # m = (j * (i + 1)) mod n
        s += re_l[i] * cos_t[m] - im_l[i] * sin_t[m]
    return s


# Paths of _hf_rms: the documented choice (hf_rms), or one forced (tests, benchmarks).
HF_AUTO = 0
HF_EXACT = 1
HF_CZT = 2


@numba.njit(cache=True)
def hf_rms(x: np.ndarray, Ts: float, cutoff_Hz: float) -> float:
    """RMS of the part of ``x`` above ``cutoff_Hz``, defined through its DFT, in ``O(n log n)``.

    With ``X = numpy.fft.rfft(x)`` and ``f_k = k / (n Ts)`` (as ``numpy.fft.rfftfreq``), by Parseval

        ``hf_rms = sqrt(sum_{k: f_k > cutoff_Hz} w_k |X_k|^2) / n``,

    ``w_k = 1`` for ``k = 0`` and for the Nyquist bin ``k = n/2`` (even ``n``), ``w_k = 2`` otherwise
    (two-sided count). This is the RMS of ``ifft`` of ``X`` with all bins ``|f| <= cutoff_Hz`` zeroed.

    ``n_low`` / ``n_high`` are the numbers of one-sided bins ``1 .. n // 2`` at or below / above the cutoff.
    If there are fewer high bins, their DFT sums are accumulated; otherwise the DC-plus-low-bin part is
    reconstructed in the time domain and the RMS of the residual ``x - x_low`` is returned (equal by
    orthogonality, and free of the cancellation of "total minus low" energy). Two paths compute this:

    - exact: the DFT sums directly, ``O(n * min(n_low, n_high))``, while
      :func:`gripforce.spectral.hf_uses_fft` is false, i.e. ``min(n_low, n_high)`` is at most
      ``max(32, 3 log2(n))``. This covers every force phase of up to 2 s at the spec's 50 Hz, at
      any ``Ts``, and gives the same bits as before the chirp-z path existed.
    - chirp-z: :func:`gripforce.spectral.hf_rms_czt`, ``O(n log n)`` time and ``2.3 n .. 4.6 n`` doubles
      at 50 Hz and 10 kHz (at most ``9.5 n``). It agrees with the exact path to
      ``1e-12 * max(result, 1e-2 * rms(x - mean(x)))``: both have rounding errors of a small multiple of
      ``eps * rms(x - mean(x))`` (details in :mod:`gripforce.spectral`).

    Parameters
    ----------
    x : ndarray of float64, shape (n,)
        Uniformly sampled signal.
    Ts : float
        Sampling period [s], > 0.
    cutoff_Hz : float
        Cutoff frequency [Hz], >= 0; bins with ``f_k > cutoff_Hz`` count. DC never counts.

    Returns
    -------
    float
        The RMS, in the unit of ``x``; ``0.0`` if no bin lies above the cutoff; NaN for empty or non-finite
        ``x``, or invalid ``Ts`` / ``cutoff_Hz``.
    """
    return _hf_rms(x, Ts, cutoff_Hz, HF_AUTO)


@numba.njit(cache=True)
def _hf_setup(x: np.ndarray, Ts: float, cutoff_Hz: float) -> tuple[float, int, int, float]:
    # (early result or -1 to go on, n_low, n_high, mean) of the hf RMS of x.
    n = x.size
    if n == 0 or not (Ts > 0.0 and math.isfinite(Ts)) or not (cutoff_Hz >= 0.0):
        return np.nan, 0, 0, 0.0
    if not _all_finite(x):
        return np.nan, 0, 0, 0.0
    kmax = n // 2
    df = 1.0 / (n * Ts)  # same expression as numpy.fft.rfftfreq: f_k = k * (1 / (n * d))
    klow = 0
    while klow < kmax and (klow + 1) * df <= cutoff_Hz:
        klow += 1
    nhigh = kmax - klow
    if nhigh == 0:
        return 0.0, klow, nhigh, 0.0
    mean = 0.0
    for j in range(n):
        mean += x[j]
    mean /= n
    return -1.0, klow, nhigh, mean


@numba.njit(cache=True)
def _hf_rms(x: np.ndarray, Ts: float, cutoff_Hz: float, path: int) -> float:
    # hf_rms on the path HF_AUTO (the documented choice), HF_EXACT or HF_CZT (forced, for tests and benchmarks).
    early, klow, nhigh, mean = _hf_setup(x, Ts, cutoff_Hz)
    if early >= 0.0 or math.isnan(early):
        return early
    if path == HF_CZT or (path == HF_AUTO and hf_uses_fft(x.size, klow, nhigh)):
        return hf_rms_czt(x, mean, klow, nhigh)
    return _hf_exact(x, klow, nhigh, mean)


@numba.njit(cache=True)
def hf_rms_exact(x: np.ndarray, Ts: float, cutoff_Hz: float) -> float:
    """:func:`hf_rms` by the exact DFT sums only (``O(n * min(n_low, n_high))``; it compiles without the chirp-z
    code, so that the engine compiles the latter only for windows that need it)."""
    early, klow, nhigh, mean = _hf_setup(x, Ts, cutoff_Hz)
    if early >= 0.0 or math.isnan(early):
        return early
    return _hf_exact(x, klow, nhigh, mean)


@numba.njit(cache=True)
def _hf_exact(x: np.ndarray, klow: int, nhigh: int, mean: float) -> float:
    # The exact path of hf_rms: DFT sums of the high bins, or the residual of the reconstructed low-pass part.
    n = x.size
    # Twiddle table by rotation, re-anchored on exact values every 64 entries: 3 % of the trigonometric
    # calls, and a rounding error of about 64 eps.
    cos_t = np.empty(n)
    sin_t = np.empty(n)
    cr = math.cos(2.0 * math.pi / n)
    sr = math.sin(2.0 * math.pi / n)
    c = 1.0
    sn = 0.0
    for m in range(n):
        if m % 64 == 0:
            a = 2.0 * math.pi * m / n
            c = math.cos(a)
            sn = math.sin(a)
        cos_t[m] = c
        sin_t[m] = sn
        c, sn = c * cr - sn * sr, sn * cr + c * sr

    if nhigh <= klow:
        re_h = np.empty(nhigh)
        im_h = np.empty(nhigh)
        _dft_bins(x, mean, klow + 1, nhigh, cos_t, sin_t, re_h, im_h)
        e = 0.0
        for i in range(nhigh):
            k = klow + 1 + i
            w = 1.0 if 2 * k == n else 2.0
            e += w * (re_h[i] * re_h[i] + im_h[i] * im_h[i])
        return math.sqrt(e) / n

    # Low-pass part: DC (the mean) plus bins 1..klow (all with w = 2, since klow < kmax <= n/2).
    re_l = np.empty(klow)
    im_l = np.empty(klow)
    _dft_bins(x, mean, 1, klow, cos_t, sin_t, re_l, im_l)
    e = 0.0
    j = 0
    while j + 4 <= n:  # four samples at a time, each summed as alone (same bits), for the same reason
        s0 = 0.0
        s1 = 0.0
        s2 = 0.0
        s3 = 0.0
        m0 = 0
        m1 = 0
        m2 = 0
        m3 = 0
        for i in range(klow):
            m0 = _advance(m0, j, n)
            m1 = _advance(m1, j + 1, n)
            m2 = _advance(m2, j + 2, n)
            m3 = _advance(m3, j + 3, n)
            s0 += re_l[i] * cos_t[m0] - im_l[i] * sin_t[m0]
            s1 += re_l[i] * cos_t[m1] - im_l[i] * sin_t[m1]
            s2 += re_l[i] * cos_t[m2] - im_l[i] * sin_t[m2]
            s3 += re_l[i] * cos_t[m3] - im_l[i] * sin_t[m3]
        r = (x[j] - mean) - 2.0 * s0 / n
        e += r * r
        r = (x[j + 1] - mean) - 2.0 * s1 / n
        e += r * r
        r = (x[j + 2] - mean) - 2.0 * s2 / n
        e += r * r
        r = (x[j + 3] - mean) - 2.0 * s3 / n
        e += r * r
        j += 4
    while j < n:
        r = (x[j] - mean) - 2.0 * _low_part(re_l, im_l, j, n, cos_t, sin_t) / n
        e += r * r
        j += 1
    return math.sqrt(e / n)


# ----------------------------------------------------------------------------------------------------------
# core
# ----------------------------------------------------------------------------------------------------------
@numba.njit(cache=True)
def _y_metrics(y: np.ndarray, y_ref_final: float, y_start: float, Ts: float, steady_fraction: float,
               settling_threshold: float, out: np.ndarray) -> None:
    # The force metrics (step response, steady error, ripple) into out[0:5].
    ny = y.size
    ky = steady_window_start(ny, steady_fraction)
    if ky >= 0 and _all_finite(y):
        dinf = y_ref_final - y_start
        if math.isfinite(dinf) and dinf != 0.0:
            out[0] = _overshoot_pct(y, y_start, dinf)
            out[1] = _rise_time(y, y_start, dinf, Ts)
            if settling_threshold > 0.0:
                out[2] = _settling_time(y, y_start, dinf, Ts, settling_threshold)
        ns = ny - ky
        if math.isfinite(y_ref_final):
            s = 0.0
            for k in range(ky, ny):
                s += y_ref_final - y[k]
            out[3] = s / ns
        ymin = y[ky]
        ymax = y[ky]
        for k in range(ky + 1, ny):
            if y[k] < ymin:
                ymin = y[k]
            if y[k] > ymax:
                ymax = y[k]
        out[4] = ymax - ymin


@numba.njit(cache=True)
def force_metrics_into(
    y: np.ndarray,
    u: np.ndarray,
    y_ref_final: float,
    y_start: float,
    Ts: float,
    steady_fraction: float,
    hf_cutoff_Hz: float,
    settling_threshold: float,
    out: np.ndarray,
) -> None:
    """Compute the force-step metrics into ``out`` (compiled core; see :func:`force_metrics`).

    Parameters
    ----------
    y : ndarray of float64, shape (n,)
        Measured force over the force window [N].
    u : ndarray of float64, shape (n,)
        Control voltage over the same window [V].
    y_ref_final : float
        Final force reference y_d [N].
    y_start : float
        Force at which the step starts [N] (the wrapper's default is ``y[0]``).
    Ts : float
        Sampling period [s], > 0.
    steady_fraction : float
        Fraction in (0, 1] of the window that forms the steady window (spec: 0.3).
    hf_cutoff_Hz : float
        Cutoff [Hz], >= 0, of ``u_hf_rms_V`` (spec: 50).
    settling_threshold : float
        Relative settling band, > 0 (spec: 0.02).
    out : ndarray of float64, shape (9,)
        Output, in :data:`METRIC_NAMES` order. Entries that cannot be computed are NaN.

    Raises
    ------
    ValueError
        If ``out`` does not have length 9.
    """
    if out.size != N_METRICS:
        raise ValueError("out must have length 9")
    for i in range(N_METRICS):
        out[i] = np.nan
    if not (Ts > 0.0 and math.isfinite(Ts)):
        return

    _y_metrics(y, y_ref_final, y_start, Ts, steady_fraction, settling_threshold, out)

    nu = u.size
    ku = steady_window_start(nu, steady_fraction)
    if ku >= 0 and _all_finite(u):
        duration = (nu - ku) * Ts
        out[5] = hf_rms(u[ku:], Ts, hf_cutoff_Hz)
        _u_metrics(u, ku, duration, out)


@numba.njit(cache=True)
def force_metrics_exact_into(y: np.ndarray, u: np.ndarray, y_ref_final: float, y_start: float, Ts: float,
                             steady_fraction: float, hf_cutoff_Hz: float, settling_threshold: float,
                             out: np.ndarray) -> None:
    """:func:`force_metrics_into` with :func:`hf_rms_exact`: for windows whose hf RMS takes the exact path (see
    :func:`hf_window_needs_fft`); it compiles without the chirp-z code."""
    if out.size != N_METRICS:
        raise ValueError("out must have length 9")
    for i in range(N_METRICS):
        out[i] = np.nan
    if not (Ts > 0.0 and math.isfinite(Ts)):
        return
    _y_metrics(y, y_ref_final, y_start, Ts, steady_fraction, settling_threshold, out)
    nu = u.size
    ku = steady_window_start(nu, steady_fraction)
    if ku >= 0 and _all_finite(u):
        out[5] = hf_rms_exact(u[ku:], Ts, hf_cutoff_Hz)
        _u_metrics(u, ku, (nu - ku) * Ts, out)


@numba.njit(cache=True)
def _u_metrics(u: np.ndarray, ku: int, duration: float, out: np.ndarray) -> None:
    # Total variation, reversals (steady window) and the largest |u| (whole window) into out[6:9].
    nu = u.size
    tv = 0.0
    for k in range(ku, nu - 1):
        tv += abs(u[k + 1] - u[k])
    out[6] = tv / duration
    out[7] = reversal_count(u[ku:], U_REVERSAL_DEADBAND_V) / duration
    umax = 0.0
    for k in range(nu):
        a = abs(u[k])
        if a > umax:
            umax = a
    out[8] = umax


@numba.njit(cache=True)
def reversal_count(u: np.ndarray, deadband: float) -> int:
    """Direction changes of ``u`` that exceed ``deadband`` [V] (hysteresis on the running extreme).

    The direction is set by the first move of more than ``deadband`` from ``u[0]``; afterwards the running
    extreme in that direction is tracked and a reversal counts when ``u`` comes back from it by more than
    ``deadband``. With ``deadband = 0`` this is the number of sign changes of the non-zero ``du``.
    """
    n = u.size
    if n == 0:
        return 0
    extreme = u[0]
    direction = 0
    count = 0
    for k in range(1, n):
        x = u[k]
        if direction > 0:
            if x > extreme:
                extreme = x
            elif extreme - x > deadband:
                count += 1
                direction = -1
                extreme = x
        elif direction < 0:
            if x < extreme:
                extreme = x
            elif x - extreme > deadband:
                count += 1
                direction = 1
                extreme = x
        elif x - extreme > deadband:
            direction = 1
            extreme = x
        elif extreme - x > deadband:
            direction = -1
            extreme = x
    return count


def hf_window_needs_fft(n: int, Ts: float, steady_fraction: float, cutoff_Hz: float) -> bool:
    """Whether the hf RMS of the steady window of an ``n``-sample force window takes the chirp-z path."""
    if n <= 0:
        return False
    ns = n - getattr(steady_window_start, "py_func", steady_window_start)(n, steady_fraction)  # plain: no JIT
    kmax = ns // 2
    df = 1.0 / (ns * Ts)
    klow = 0
    while klow < kmax and (klow + 1) * df <= cutoff_Hz:
        klow += 1
    return bool(getattr(hf_uses_fft, "py_func", hf_uses_fft)(ns, klow, kmax - klow))


# ----------------------------------------------------------------------------------------------------------
# wrapper
# ----------------------------------------------------------------------------------------------------------
def force_metrics(
    y: npt.ArrayLike,
    u: npt.ArrayLike,
    *,
    y_ref_final: float,
    Ts: float,
    y_start: float | None = None,
    steady_fraction: float = 0.3,
    hf_cutoff_Hz: float = 50.0,
    settling_threshold: float = 0.02,
) -> dict[str, float]:
    """Force-step metrics of one force-phase window (spec §7).

    Step metrics are python-control's ``step_info`` applied to the step increment ``dy = y - y_start`` with
    final value ``dInf = y_ref_final - y_start`` and ``t_k = k Ts``, i.e. they equal
    ``control.step_info(dy, t, final_output=dInf, SettlingTimeThreshold=settling_threshold)`` wherever that
    call does not raise. With ``sgn = sign(dInf)``:

    - ``overshoot_pct``: ``100 (max_k sgn dy_k - |dInf|) / |dInf|`` if positive, else 0 [%].
    - ``rise_time_s``: ``t_hi - t_lo``, the first samples with ``sgn (dy - 0.9 dInf) >= 0`` and
      ``sgn (dy - 0.1 dInf) >= 0`` [s]; NaN if 90 % is never reached (``step_info`` raises there).
    - ``settling_time_s``: ``t_m``, ``m`` = (last ``k`` with ``|dy_k / dInf - 1| >= settling_threshold``) + 1,
      0 if none; NaN if ``m == n`` (not settled inside the window) [s].

    All three are NaN if ``dInf`` is 0 or non-finite. On the steady window (last ``steady_fraction`` of the
    samples, ``ns`` of them, duration ``ns Ts``; see :func:`steady_window_start`):

    - ``steady_state_error_N``: ``mean(y_ref_final - y)`` [N].
    - ``ripple_N``: ``max(y) - min(y)`` [N].
    - ``u_hf_rms_V``: RMS of the DFT content of ``u`` above ``hf_cutoff_Hz`` (see :func:`hf_rms`) [V].
    - ``u_tv_V_per_s``: ``sum_k |u[k+1] - u[k]|`` over the ``ns - 1`` differences, divided by ``ns Ts``
      [V/s].
    - ``u_reversals_per_s``: direction changes of ``u`` larger than :data:`U_REVERSAL_DEADBAND_V` (1 mV),
      divided by ``ns Ts`` [1/s] (see :func:`reversal_count`): once ``u`` has moved one way by more than the
      deadband, the running extreme is tracked and a reversal counts when ``u`` comes back from it by more than
      the deadband. Steps above the deadband count as the sign changes of the non-zero ``du``.

    On the whole window: ``u_max_abs_V`` = ``max |u|`` [V].

    Parameters
    ----------
    y, u : array_like, shape (n,)
        Force [N] and control voltage [V] over the force window, same length ``n >= 1``.
    y_ref_final : float
        Final force reference [N].
    Ts : float
        Sampling period [s], finite and > 0.
    y_start : float, optional
        Force when the step is applied [N]; default ``y[0]``.
    steady_fraction : float
        Steady-window fraction in (0, 1].
    hf_cutoff_Hz : float
        High-frequency cutoff [Hz], finite and >= 0.
    settling_threshold : float
        Relative settling band, finite and > 0.

    Returns
    -------
    dict of str to float
        Metric values keyed by :data:`METRIC_NAMES`, in that order. Non-finite samples give NaN metrics
        (per signal), as do non-finite ``y_ref_final`` / ``y_start``.

    Raises
    ------
    ParameterError
        For non-1-D or empty arrays, different lengths, or a parameter outside its domain.
    """
    y_arr = np.ascontiguousarray(y, dtype=np.float64)
    u_arr = np.ascontiguousarray(u, dtype=np.float64)
    if y_arr.ndim != 1 or y_arr.size == 0:
        raise ParameterError("y", y_arr.shape, "non-empty 1-D array")
    if u_arr.ndim != 1 or u_arr.shape != y_arr.shape:
        raise ParameterError("u", u_arr.shape, f"1-D array of the length of y ({y_arr.size})")
    Ts = float(Ts)
    if not (math.isfinite(Ts) and Ts > 0.0):
        raise ParameterError("Ts", Ts, "finite, > 0 [s]")
    steady_fraction = float(steady_fraction)
    if not (0.0 < steady_fraction <= 1.0):
        raise ParameterError("steady_fraction", steady_fraction, "(0, 1]")
    hf_cutoff_Hz = float(hf_cutoff_Hz)
    if not (math.isfinite(hf_cutoff_Hz) and hf_cutoff_Hz >= 0.0):
        raise ParameterError("hf_cutoff_Hz", hf_cutoff_Hz, "finite, >= 0 [Hz]")
    settling_threshold = float(settling_threshold)
    if not (math.isfinite(settling_threshold) and settling_threshold > 0.0):
        raise ParameterError("settling_threshold", settling_threshold, "finite, > 0")
    y0 = float(y_arr[0]) if y_start is None else float(y_start)
    y_ref = float(y_ref_final)
    out = np.empty(N_METRICS, dtype=np.float64)
    force_metrics_into(y_arr, u_arr, y_ref, y0, Ts, steady_fraction, hf_cutoff_Hz, settling_threshold, out)
    return {name: float(v) for name, v in zip(METRIC_NAMES, out, strict=True)}
