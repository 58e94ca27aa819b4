"""Tests of gripforce.metrics against independent references.

References used: python-control's ``step_info`` (step metrics), closed-form step-response results, analytic
values of synthetic signals, and ``numpy.fft.rfft`` (high-frequency RMS). No test compares the module with
its own output, except the explicitly labelled compiled-caller consistency check.
"""

from __future__ import annotations

import math

import control
import numba
import numpy as np
import pytest

from gripforce.errors import ParameterError
from gripforce.metrics import (
    METRIC_NAMES,
    N_METRICS,
    force_metrics,
    force_metrics_into,
    hf_rms,
    steady_window_start,
)

STEP_KEYS = {"overshoot_pct": "Overshoot", "rise_time_s": "RiseTime", "settling_time_s": "SettlingTime"}
Y_KEYS = ("overshoot_pct", "rise_time_s", "settling_time_s", "steady_state_error_N", "ripple_N")
U_KEYS = ("u_hf_rms_V", "u_tv_V_per_s", "u_reversals_per_s", "u_max_abs_V")


def _step_info_ref(y: np.ndarray, y_start: float, y_final: float, Ts: float, thr: float = 0.02) -> dict:
    """python-control's step_info on the step increment, time origin at the step (the spec's definition)."""
    t = np.arange(y.size) * Ts
    return control.step_info(y - y_start, t, final_output=y_final - y_start, SettlingTimeThreshold=thr)


def _assert_matches_step_info(m: dict[str, float], ref: dict) -> None:
    # Same index arithmetic as step_info, so agreement is to rounding (far inside one sample Ts and the
    # requested rtol 5e-3).
    for ours, theirs in STEP_KEYS.items():
        np.testing.assert_allclose(m[ours], ref[theirs], rtol=1e-12, atol=1e-12, err_msg=ours)


def _second_order(K: float, wn: float, zeta: float, Ts: float, n: int) -> np.ndarray:
    t = np.arange(n) * Ts
    sys = control.tf([K * wn**2], [1.0, 2.0 * zeta * wn, wn**2])
    return np.asarray(control.step_response(sys, t).outputs, dtype=float)


# ----------------------------------------------------------------------------------------------------------
# step metrics
# ----------------------------------------------------------------------------------------------------------
def test_first_order_vs_step_info_and_closed_form():
    Ts, tau, y0, A = 1e-3, 0.05, 2.0, 10.0
    t = np.arange(1000) * Ts
    y = y0 + A * (1.0 - np.exp(-t / tau))
    m = force_metrics(y, np.zeros_like(y), y_ref_final=y0 + A, Ts=Ts)
    _assert_matches_step_info(m, _step_info_ref(y, y0, y0 + A, Ts))
    # Closed forms of a first-order step: 10 %->90 % rise time tau*ln(9); 2 % settling time tau*ln(50);
    # no overshoot. Sampling puts each crossing at most one sample late.
    assert abs(m["rise_time_s"] - tau * math.log(9.0)) < Ts
    assert 0.0 <= m["settling_time_s"] - tau * math.log(50.0) < Ts
    assert m["overshoot_pct"] == 0.0


def test_second_order_with_offset_vs_step_info_and_closed_form():
    Ts, K, wn, zeta, offset = 1e-3, 8.0, 2.0 * np.pi * 5.0, 0.3, 3.0
    y = offset + _second_order(K, wn, zeta, Ts, 2000)
    # y_start defaults to y[0] == offset (step response starts at 0).
    m = force_metrics(y, np.zeros_like(y), y_ref_final=offset + K, Ts=Ts)
    _assert_matches_step_info(m, _step_info_ref(y, offset, offset + K, Ts))
    # Closed form: overshoot of an underdamped 2nd-order step = 100 exp(-zeta pi / sqrt(1 - zeta^2)) %;
    # sampling at Ts misses the true peak by O((wn Ts)^2), well inside rtol 5e-3.
    os_ref = 100.0 * math.exp(-zeta * math.pi / math.sqrt(1.0 - zeta**2))
    np.testing.assert_allclose(m["overshoot_pct"], os_ref, rtol=5e-3)


def test_negative_steps_vs_step_info():
    Ts, tau = 1e-3, 0.04
    t = np.arange(800) * Ts
    # First-order release 10 N -> 4 N.
    y = 10.0 - 6.0 * (1.0 - np.exp(-t / tau))
    m = force_metrics(y, np.zeros_like(y), y_ref_final=4.0, Ts=Ts)
    _assert_matches_step_info(m, _step_info_ref(y, 10.0, 4.0, Ts))
    assert abs(m["rise_time_s"] - tau * math.log(9.0)) < Ts  # closed form, as for the positive step
    # Underdamped release 11 N -> 3 N (overshoots below 3 N).
    K, wn, zeta = 8.0, 2.0 * np.pi * 5.0, 0.3
    y2 = 11.0 - _second_order(K, wn, zeta, Ts, 2000)
    m2 = force_metrics(y2, np.zeros_like(y2), y_ref_final=3.0, Ts=Ts)
    _assert_matches_step_info(m2, _step_info_ref(y2, 11.0, 3.0, Ts))
    os_ref = 100.0 * math.exp(-zeta * math.pi / math.sqrt(1.0 - zeta**2))  # closed form (sign-free)
    np.testing.assert_allclose(m2["overshoot_pct"], os_ref, rtol=5e-3)


def test_explicit_y_start_vs_step_info():
    # The step is applied at 2.5 N but the first window sample is already 3 N.
    Ts = 1e-3
    y = 3.0 + _second_order(8.0, 2.0 * np.pi * 5.0, 0.5, Ts, 1500)
    m = force_metrics(y, np.zeros_like(y), y_ref_final=11.0, Ts=Ts, y_start=2.5)
    _assert_matches_step_info(m, _step_info_ref(y, 2.5, 11.0, Ts))


def test_settling_threshold_vs_step_info():
    Ts = 1e-3
    y = 1.0 + _second_order(5.0, 2.0 * np.pi * 3.0, 0.2, Ts, 3000)
    m = force_metrics(y, np.zeros_like(y), y_ref_final=6.0, Ts=Ts, settling_threshold=0.05)
    _assert_matches_step_info(m, _step_info_ref(y, 1.0, 6.0, Ts, thr=0.05))


def test_not_settled_in_window_is_nan_like_step_info():
    Ts = 1e-3
    y = _second_order(8.0, 2.0 * np.pi * 5.0, 0.3, Ts, 200)  # 0.2 s < settling time (~0.36 s)
    m = force_metrics(y, np.zeros_like(y), y_ref_final=8.0, Ts=Ts)
    ref = _step_info_ref(y, 0.0, 8.0, Ts)
    assert math.isnan(ref["SettlingTime"])  # step_info: settled index == len(T) -> NaN
    assert math.isnan(m["settling_time_s"])
    _assert_matches_step_info(m, ref)


def test_never_reaching_90_percent_gives_nan_rise_time():
    # Window shorter than tau*ln(10): 90 % never reached (step_info raises IndexError here).
    Ts, tau = 1e-3, 0.1
    t = np.arange(100) * Ts
    y = 1.0 - np.exp(-t / tau)
    m = force_metrics(y, np.zeros_like(y), y_ref_final=1.0, Ts=Ts)
    assert math.isnan(m["rise_time_s"])
    assert math.isnan(m["settling_time_s"])
    assert m["overshoot_pct"] == 0.0


def test_zero_step_gives_nan_step_metrics_only():
    y = np.full(100, 5.0)
    m = force_metrics(y, np.ones(100), y_ref_final=5.0, Ts=1e-3)
    for k in STEP_KEYS:
        assert math.isnan(m[k])
    assert m["steady_state_error_N"] == 0.0  # y_ref_final - y == 0 everywhere
    assert m["ripple_N"] == 0.0
    assert m["u_max_abs_V"] == 1.0


# ----------------------------------------------------------------------------------------------------------
# steady-window metrics of y
# ----------------------------------------------------------------------------------------------------------
def test_steady_state_error_and_ripple_of_known_signal():
    Ts, n = 1e-3, 1000  # steady window = last round(0.3*1000) = 300 samples = 0.3 s
    t = np.arange(n) * Ts
    y_ref, e0, r = 20.0, 0.4, 0.25
    y = y_ref - e0 + r * np.sin(2.0 * np.pi * 10.0 * t)
    y[:700] += 50.0 * np.exp(-t[:700] / 0.1)  # transient outside the steady window: must be ignored
    m = force_metrics(y, np.zeros(n), y_ref_final=y_ref, Ts=Ts)
    # 10 Hz over 0.3 s = 3 whole periods of 100 samples: the samples' mean of the sine is 0, so the mean
    # error is e0; the samples include phases 1/4 and 3/4 (k = 25, 75 mod 100), so peak-to-peak = 2 r.
    np.testing.assert_allclose(m["steady_state_error_N"], e0, rtol=0, atol=1e-12)
    np.testing.assert_allclose(m["ripple_N"], 2.0 * r, rtol=0, atol=1e-12)


def test_steady_window_boundary():
    # Definition: ns = floor(0.3 * 1000 + 0.5) = 300 -> steady window is indices 700..999.
    assert steady_window_start(1000, 0.3) == 700
    assert steady_window_start(10, 0.25) == 7  # ns = floor(2.5 + 0.5) = 3
    assert steady_window_start(5, 0.01) == 4  # at least one sample
    assert steady_window_start(5, 0.0) == -1  # invalid fraction
    y = np.zeros(1000)
    y[699] = 100.0  # last transient sample: excluded
    m = force_metrics(y, np.zeros(1000), y_ref_final=1.0, Ts=1e-3)
    assert m["ripple_N"] == 0.0
    y[700] = 3.0  # first steady sample: included
    m = force_metrics(y, np.zeros(1000), y_ref_final=1.0, Ts=1e-3)
    assert m["ripple_N"] == 3.0
    np.testing.assert_allclose(m["steady_state_error_N"], 1.0 - 3.0 / 300.0, rtol=1e-14)  # mean(1 - y)


# ----------------------------------------------------------------------------------------------------------
# chattering metrics of u
# ----------------------------------------------------------------------------------------------------------
TS_U, N_U = 1e-4, 10000  # 1 s at 10 kHz; steady window = last 3000 samples = 0.3 s


def _t_u() -> np.ndarray:
    return np.arange(N_U) * TS_U


def _metrics_u(u: np.ndarray) -> dict[str, float]:
    return force_metrics(np.linspace(0.0, 1.0, N_U), u, y_ref_final=1.0, Ts=TS_U)


def test_hf_rms_of_1kHz_sine_is_a_over_sqrt2():
    t, U0, a = _t_u(), 5.0, 0.3
    u = U0 + a * np.sin(2.0 * np.pi * 1000.0 * t + 0.7)
    u[:7000] += 2.0 * np.sin(2.0 * np.pi * 200.0 * t[:7000])  # outside the steady window: ignored
    # 1000 Hz = 300 whole periods in 0.3 s -> all AC energy in bins +-300 (f = 1000 Hz > 50 Hz), DC excluded:
    # RMS of a sinusoid = a / sqrt(2).
    np.testing.assert_allclose(_metrics_u(u)["u_hf_rms_V"], a / math.sqrt(2.0), rtol=1e-10)


def test_hf_rms_of_10Hz_sine_is_zero():
    t = _t_u()
    u = 5.0 + 0.3 * np.sin(2.0 * np.pi * 10.0 * t)
    # 10 Hz = 3 whole periods in 0.3 s -> energy only in bin 3 (10 Hz <= 50 Hz): nothing above the cutoff.
    assert _metrics_u(u)["u_hf_rms_V"] < 1e-12


def test_hf_rms_separates_low_and_high_components():
    t, a_hi = _t_u(), 0.05
    u = 2.0 + 1.0 * np.sin(2.0 * np.pi * 10.0 * t) + a_hi * np.sin(2.0 * np.pi * 2000.0 * t)
    # Bin 3 (10 Hz) is below the cutoff, bin 600 (2000 Hz) above it: RMS = a_hi / sqrt(2).
    np.testing.assert_allclose(_metrics_u(u)["u_hf_rms_V"], a_hi / math.sqrt(2.0), rtol=1e-10)


def test_square_wave_tv_reversals_hf_rms():
    U0, a, f = 1.5, 0.2, 500.0
    P = round(1.0 / (f * TS_U))  # 20 samples per period, half-period 10
    k = np.arange(N_U)
    # Level switches between samples k and k+1 whenever (k+1-5) % 10 == 0, so the steady window
    # (samples 7000..9999, N = 3000 = m*P with m = 150 periods) starts mid half-period.
    u = np.where(((k - 5) // (P // 2)) % 2 == 0, U0 + a, U0 - a)
    u[123] = -12.0  # spike in the transient part: only u_max_abs_V sees it
    m = _metrics_u(u)
    N, m_per = 3000, 150
    dur = N * TS_U  # 0.3 s
    # Exact discrete counts: the N-1 differences in the window contain one jump of 2a at each
    # k+1 = 7005, 7015, ..., 9995, i.e. 2m = 300 jumps -> TV = 2m * 2a, and TV / (N Ts) = 2a * 2f exactly.
    np.testing.assert_allclose(m["u_tv_V_per_s"], 2.0 * a * 2.0 * f, rtol=1e-12)
    np.testing.assert_allclose(m["u_tv_V_per_s"], 2 * m_per * 2.0 * a / dur, rtol=1e-12)
    # The 2m non-zero du alternate in sign (zeros in between are skipped): 2m - 1 = 299 reversals,
    # i.e. (2m - 1)/(N Ts) = 2f - 1/(N Ts) per second.
    np.testing.assert_allclose(m["u_reversals_per_s"], (2 * m_per - 1) / dur, rtol=1e-12)
    # Every harmonic of a 500 Hz wave with whole periods in the window lies at a multiple of 500 Hz > 50 Hz,
    # and the window mean is U0 (equal time at +a and -a): HF RMS = RMS of u - U0 = a.
    np.testing.assert_allclose(m["u_hf_rms_V"], a, rtol=1e-10)
    assert m["u_max_abs_V"] == 12.0  # the spike, over the whole window


@pytest.mark.parametrize(
    ("u", "n_rev"),
    [
        ([0.0, 1.0, 1.0, 1.0, 0.0], 1),  # du = +1, 0, 0, -1: one change of the last non-zero sign
        ([0.0, 1.0, 1.0, 2.0], 0),  # du = +1, 0, +1: a zero does not create a reversal
        ([0.0, 1.0, 0.0, 1.0, 0.0], 3),  # du = +1, -1, +1, -1
        ([2.0, 2.0, 2.0], 0),  # du all zero
        ([3.0], 0),  # no difference at all
    ],
)
def test_reversal_counting_rule(u, n_rev):
    u = np.asarray(u)
    n, Ts = u.size, 0.5
    m = force_metrics(np.zeros(n), u, y_ref_final=1.0, Ts=Ts, steady_fraction=1.0)
    assert m["u_reversals_per_s"] == n_rev / (n * Ts)  # definition: count / window duration N*Ts
    # TV over the same window: sum |du| / (N Ts), hand-computed from the listed du.
    assert m["u_tv_V_per_s"] == pytest.approx(np.sum(np.abs(np.diff(u))) / (n * Ts), rel=1e-15)


def test_round_off_on_a_flat_input_is_not_a_reversal():
    """A PI output flat to 1e-11 V (round-off) has no reversal: every movement is below the 1 mV deadband."""
    rng = np.random.default_rng(3)
    u = 1.234 + 1e-11 * rng.standard_normal(N_U)
    assert np.count_nonzero(np.diff(np.sign(np.diff(u[7000:])))) > 1000  # what the rule without deadband counted
    assert _metrics_u(u)["u_reversals_per_s"] == 0.0


@pytest.mark.parametrize(("amp_V", "expected"), [(0.4e-3, 0), (10e-3, 30)])
def test_reversals_of_a_sine_against_its_extrema(amp_V, expected):
    """A sine of 15 whole periods over the 0.3 s steady window, starting at phase 0.

    Peak-to-peak 0.8 mV never moves back by more than the 1 mV deadband: no reversal. At 10 mV each of the
    2 x 15 extrema inside the window (peaks at (j/2 + 1/4)/f) is followed by a move back of more than 1 mV
    before the next one: 30 reversals, 100 per second.
    """
    f = 50.0
    t = (np.arange(N_U) - 7000) * TS_U
    u = 3.0 + amp_V * np.sin(2.0 * np.pi * f * t)
    assert _metrics_u(u)["u_reversals_per_s"] == pytest.approx(expected / 0.3, rel=1e-12)


def test_reversal_deadband_is_a_hysteresis():
    """Jitter of +-0.4 mV (0.8 mV peak to peak) riding on steps of 5 mV: only the big direction changes count.

    The sequence rises 3 steps, falls 3, rises 3 (with the jitter between steps): two reversals above
    the deadband; without it the jitter gives a reversal at nearly every sample.
    """
    from gripforce.metrics import U_REVERSAL_DEADBAND_V, reversal_count

    levels = np.array([0, 1, 2, 3, 2, 1, 0, 1, 2, 3], dtype=float) * 5e-3
    jitter = np.array([0.0, 0.4e-3, 0.0, -0.4e-3])
    u = (levels[:, None] + jitter[None, :]).ravel()
    assert reversal_count(u, U_REVERSAL_DEADBAND_V) == 2
    assert reversal_count(u, 0.0) == np.count_nonzero(np.diff(np.sign(np.diff(u))[np.diff(u) != 0]))


# ----------------------------------------------------------------------------------------------------------
# FFT-free HF RMS vs numpy.fft.rfft
# ----------------------------------------------------------------------------------------------------------
def _hf_rms_rfft(x: np.ndarray, Ts: float, fc: float) -> float:
    """Reference: Parseval over rfft bins with f > fc, counting both sides (DC and Nyquist once)."""
    X = np.fft.rfft(x)
    f = np.fft.rfftfreq(x.size, Ts)
    w = np.full(X.size, 2.0)
    w[0] = 1.0
    if x.size % 2 == 0:
        w[-1] = 1.0
    return float(np.sqrt(np.sum((w * np.abs(X) ** 2)[f > fc])) / x.size)


@pytest.mark.parametrize("n", [1, 2, 3, 7, 8, 64, 299, 300, 301, 3000, 3001])
def test_hf_rms_equals_rfft_on_random_signals(n):
    rng = np.random.default_rng(n)
    Ts = 1e-4
    df = 1.0 / (n * Ts)
    nyq = (n // 2) * df
    # Includes a cutoff exactly on a bin (3 df: that bin is excluded, f > fc) and the Nyquist bin in/out.
    cutoffs = [0.0, 50.0, 3.0 * df, 0.5 * nyq, max(0.0, nyq - 1e-6 * df), nyq, 2.0 * nyq, 0.9 * nyq]
    for fc in cutoffs:
        x = 3.0 + rng.standard_normal(n) + 0.5 * np.cumsum(rng.standard_normal(n)) / math.sqrt(n)
        ref = _hf_rms_rfft(x, Ts, fc)
        got = hf_rms(x, Ts, fc)
        np.testing.assert_allclose(got, ref, rtol=1e-10, atol=1e-13, err_msg=f"n={n} fc={fc}")


def test_hf_rms_nyquist_bin_only():
    # Even n, cutoff just below Nyquist: only the Nyquist bin (weight 1) counts.
    n, Ts = 300, 1e-4
    x = np.random.default_rng(1).standard_normal(n)
    fc = (n // 2) / (n * Ts) * (1.0 - 1e-9)
    alt = np.sum(x * (-1.0) ** np.arange(n))  # X_{n/2} = sum_j x_j (-1)^j (real)
    np.testing.assert_allclose(hf_rms(x, Ts, fc), abs(alt) / n, rtol=1e-12)  # sqrt(|X_{n/2}|^2) / n
    np.testing.assert_allclose(hf_rms(x, Ts, fc), _hf_rms_rfft(x, Ts, fc), rtol=1e-10)


# ----------------------------------------------------------------------------------------------------------
# non-finite data, validation, compiled use
# ----------------------------------------------------------------------------------------------------------
def test_nan_in_y_or_u_gives_nan_metrics_without_crash():
    n, Ts = 200, 1e-3
    y = np.linspace(0.0, 1.0, n)
    u = np.sin(np.arange(n))
    y_bad = y.copy()
    y_bad[10] = np.nan
    m = force_metrics(y_bad, u, y_ref_final=1.0, Ts=Ts)
    assert all(math.isnan(m[k]) for k in Y_KEYS)
    assert all(math.isfinite(m[k]) for k in U_KEYS)
    u_bad = u.copy()
    u_bad[5] = np.inf
    m = force_metrics(y, u_bad, y_ref_final=1.0, Ts=Ts)
    assert all(math.isnan(m[k]) for k in U_KEYS)
    assert all(math.isfinite(m[k]) for k in Y_KEYS)
    m = force_metrics(y, u, y_ref_final=np.nan, Ts=Ts)
    assert all(math.isnan(m[k]) for k in (*STEP_KEYS, "steady_state_error_N"))
    assert math.isfinite(m["ripple_N"])
    m = force_metrics(y, u, y_ref_final=1.0, Ts=Ts, y_start=np.inf)
    assert all(math.isnan(m[k]) for k in STEP_KEYS)


def test_core_nan_on_invalid_parameters():
    out = np.zeros(N_METRICS)
    force_metrics_into(np.ones(10), np.ones(10), 2.0, 1.0, 0.0, 0.3, 50.0, 0.02, out)  # Ts = 0
    assert np.all(np.isnan(out))
    force_metrics_into(np.ones(10), np.ones(10), 2.0, 1.0, 1e-3, 0.0, 50.0, 0.02, out)  # bad fraction
    assert np.all(np.isnan(out))
    with pytest.raises(ValueError, match="length 9"):
        force_metrics_into(np.ones(10), np.ones(10), 2.0, 1.0, 1e-3, 0.3, 50.0, 0.02, np.zeros(3))


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"y": np.zeros((2, 3)), "u": np.zeros((2, 3))}, "y"),
        ({"y": np.zeros(0), "u": np.zeros(0)}, "y"),
        ({"u": np.zeros(9)}, "u"),
        ({"Ts": 0.0}, "Ts"),
        ({"Ts": np.nan}, "Ts"),
        ({"steady_fraction": 0.0}, "steady_fraction"),
        ({"steady_fraction": 1.5}, "steady_fraction"),
        ({"hf_cutoff_Hz": -1.0}, "hf_cutoff_Hz"),
        ({"settling_threshold": 0.0}, "settling_threshold"),
    ],
)
def test_wrapper_validation(kwargs, field):
    args = {"y": np.zeros(10), "u": np.zeros(10), "y_ref_final": 1.0, "Ts": 1e-3, **kwargs}
    y, u = args.pop("y"), args.pop("u")
    with pytest.raises(ParameterError) as exc:
        force_metrics(y, u, **args)
    assert exc.value.field == field


def test_dict_order_and_list_input():
    m = force_metrics([0.0, 0.5, 1.0, 1.0], [0.0, 1.0, 0.0, 1.0], y_ref_final=1.0, Ts=0.1)
    assert tuple(m) == METRIC_NAMES
    assert len(METRIC_NAMES) == N_METRICS
    assert all(type(v) is float for v in m.values())


@numba.njit(cache=False)
def _batch_kernel(Y, U, y_ref, Ts):
    out = np.empty((Y.shape[0], N_METRICS))
    for i in range(Y.shape[0]):
        force_metrics_into(Y[i], U[i], y_ref, Y[i, 0], Ts, 0.3, 50.0, 0.02, out[i])
    return out


def test_callable_from_compiled_kernel():
    # Consistency check (not a reference test): the njit core inside a compiled loop gives what the wrapper
    # gives for the same data.
    rng = np.random.default_rng(3)
    t = np.arange(500) * 1e-3
    Y = np.stack([1.0 - np.exp(-t / tau) + 0.01 * rng.standard_normal(t.size) for tau in (0.02, 0.05)])
    U = rng.standard_normal(Y.shape)
    out = _batch_kernel(Y, U, 1.0, 1e-3)
    for i in range(2):
        ref = force_metrics(Y[i], U[i], y_ref_final=1.0, Ts=1e-3)
        np.testing.assert_allclose(out[i], [ref[k] for k in METRIC_NAMES], rtol=1e-14, equal_nan=True)
