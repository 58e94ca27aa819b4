"""Tests of the O(n log n) high-frequency RMS: gripforce.spectral and the chirp-z path of metrics.hf_rms.

References: numpy.fft (the FFT kernels; the hf RMS by Parseval over numpy.fft.rfft bins), closed forms of
pure tones, and the exact path of hf_rms. The exact path is a different algorithm (direct DFT sums with a
rotation-built twiddle table, no FFT), kept unchanged from before the chirp-z path; the chirp-z path must
match it to the documented bound ``|czt - exact| <= 1e-12 * max(exact, 1e-2 * rms(x - mean))``.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from gripforce.metrics import HF_CZT, HF_EXACT, _hf_rms, hf_rms
from gripforce.simulate import Protocol, Scenario, simulate
from gripforce.spectral import (
    HF_FFT_BINS_PER_LOG2,
    HF_FFT_MIN_BINS,
    _sqmod,
    fft_dif_inplace,
    hf_uses_fft,
    ifft_dit_inplace,
    twiddle_table,
)

EPS = np.finfo(float).eps
TS = 1e-4  # the reference rate (10 kHz); with 50 Hz, n_low = floor(n / 200)


def _bins(n: int, Ts: float, fc: float) -> tuple[int, int]:
    """(n_low, n_high) from numpy.fft.rfftfreq: one-sided bins 1 .. n // 2 with f <= fc / f > fc."""
    f = np.fft.rfftfreq(n, Ts)[1:]
    n_low = int(np.count_nonzero(f <= fc))
    return n_low, f.size - n_low


def _rule(n: int, n_low: int, n_high: int) -> bool:
    """The documented work threshold, written out: chirp-z iff min(n_low, n_high) > max(32, 3 log2(n))."""
    return min(n_low, n_high) > max(32.0, 3.0 * math.log2(n))


def _refs(x: np.ndarray, Ts: float, fcs: tuple[float, ...]) -> list[float]:
    """Parseval over numpy.fft.rfft bins with f > fc, both sides counted (DC, Nyquist once), of x - mean."""
    d = x - math.fsum(x) / x.size  # exactly rounded mean; the DC bin is excluded anyway
    X = np.fft.rfft(d)
    f = np.fft.rfftfreq(x.size, Ts)
    w = np.full(X.size, 2.0)
    w[0] = 1.0
    if x.size % 2 == 0:
        w[-1] = 1.0
    e = w * np.abs(X) ** 2
    return [float(np.sqrt(np.sum(e[f > fc])) / x.size) for fc in fcs]


def _ref(x: np.ndarray, Ts: float, fc: float) -> float:
    return _refs(x, Ts, (fc,))[0]


def _rms_ac(x: np.ndarray) -> float:
    d = x - math.fsum(x) / x.size
    return math.sqrt(math.fsum(d * d) / x.size)


def _bitrev(L: int) -> np.ndarray:
    bits = L.bit_length() - 1
    return np.array([int(format(i, f"0{bits}b")[::-1], 2) for i in range(L)])


# ----------------------------------------------------------------------------------------------------------
# FFT kernels
# ----------------------------------------------------------------------------------------------------------
def test_twiddle_table_vs_numpy_exp():
    for L in (4, 8, 1024, 1 << 17):
        tw = twiddle_table(L)
        ref = np.exp(-2j * np.pi * np.arange(L // 4) / L)
        # Two-level table: a product of two directly evaluated roots, a few ulp of 1.
        assert np.max(np.abs(tw - ref)) < 4 * EPS, L


@pytest.mark.parametrize("L", [4, 8, 64, 1 << 12, 1 << 13, 1 << 14, 1 << 16])
def test_fft_kernels_vs_numpy_fft(L):
    # L = 2^14, 2^16 exceed the cache block (2^13): they run the stage-by-stage and the blocked schedule.
    rng = np.random.default_rng(L)
    a = rng.standard_normal(L) + 1j * rng.standard_normal(L)
    A = a.copy()
    tw = twiddle_table(L)
    fft_dif_inplace(A, tw)
    F = np.fft.fft(a)
    # Normwise bound of a radix-2 FFT with accurate twiddles (Higham, Thm 24.2): about log2(L) eps ||F||.
    bound = 2.0 * math.log2(L) * EPS * np.linalg.norm(F)
    assert np.linalg.norm(A - F[_bitrev(L)]) < bound
    ifft_dit_inplace(A, tw)
    assert np.linalg.norm(A / L - a) < 4.0 * math.log2(L) * EPS * np.linalg.norm(a)


def test_chirp_exponent_vs_python_integers():
    # l^2 mod n, including the double-and-add branch for n beyond 3e9 (where a plain int64 square overflows);
    # reference: Python's arbitrary-precision integers.
    rng = np.random.default_rng(3)
    for n in (2, 3, 7, 3000, 2**31 - 1, 3037000499, 3037000500, 2**40 + 15, 2**61 - 1):
        for l in [0, 1, -1, n - 1, -(n - 1), n, 3 * n + 5, *(int(v) for v in rng.integers(-(2**62), 2**62, 20))]:
            assert _sqmod(l, n) == (l * l) % n, (l, n)


# ----------------------------------------------------------------------------------------------------------
# the work threshold
# ----------------------------------------------------------------------------------------------------------
def test_threshold_rule_values():
    assert (HF_FFT_BINS_PER_LOG2, HF_FFT_MIN_BINS) == (3.0, 32)  # the documented constants
    # n = 3000 (the reference protocol's steady window): 3 log2(3000) = 34.65; 15 low bins.
    assert not hf_uses_fft(3000, 15, 1485)
    assert not hf_uses_fft(3000, 34, 1466)
    assert hf_uses_fft(3000, 35, 1465)
    assert hf_uses_fft(3000, 1465, 35)  # min() of the two sides
    assert not hf_uses_fft(3000, 1466, 34)
    # n = 1000: 3 log2(1000) = 29.9, so the floor of 32 bins decides.
    assert not hf_uses_fft(1000, 32, 468)
    assert hf_uses_fft(1000, 33, 467)
    # n = 2^20: 3 log2(n) = 60 exactly; strictly more bins are needed.
    assert not hf_uses_fft(1 << 20, 60, (1 << 19) - 60)
    assert hf_uses_fft(1 << 20, 61, (1 << 19) - 61)


def test_existing_protocols_keep_the_exact_path():
    # Every force phase of 1 s or 2 s at 50 Hz (steady window 0.3 s / 0.6 s: 15 / 30 low bins) takes the exact
    # path at every sample period of the docs' ladder (0.1 ms .. 5 ms) and finer, so those results keep their bits.
    for T in (1.0, 2.0):
        for Ts in (1e-5, 2e-5, 5e-5, 1e-4, 2e-4, 3.125e-4, 5e-4, 6.25e-4, 8e-4, 1e-3, 1.25e-3, 2.5e-3, 5e-3):
            n = int(0.3 * round(T / Ts) + 0.5)
            n_low, n_high = _bins(n, Ts, 50.0)
            assert n_low <= 30
            assert not hf_uses_fft(n, n_low, n_high), (T, Ts)


def _flip_length() -> int:
    # First n at which the rule switches to chirp-z at 50 Hz / 10 kHz (then it stays there: n_low = floor(n / 200)
    # grows faster than 3 log2(n)).
    n = 2
    while not _rule(n, *_bins(n, TS, 50.0)):
        n += 1
    return n


def test_dispatch_around_the_threshold():
    flip = _flip_length()
    assert flip == 7800  # n_low = floor(n / 200) = 39 > 3 log2(7800) = 38.79; at 7799: 38 < 38.79
    rng = np.random.default_rng(7)
    for n in range(flip - 40, flip + 41):
        x = 2.0 + rng.standard_normal(n)
        n_low, n_high = _bins(n, TS, 50.0)
        assert hf_uses_fft(n, n_low, n_high) == _rule(n, n_low, n_high) == (n >= flip)
        got = hf_rms(x, TS, 50.0)
        path = HF_CZT if n >= flip else HF_EXACT
        assert got == _hf_rms(x, TS, 50.0, path)  # bit for bit: the documented path was taken
        np.testing.assert_allclose(got, _ref(x, TS, 50.0), rtol=1e-12)


# ----------------------------------------------------------------------------------------------------------
# chirp-z vs exact vs numpy.fft.rfft on 1,000 traces
# ----------------------------------------------------------------------------------------------------------
def _primes(hi: int) -> np.ndarray:
    """The primes below ``hi`` (sieve of Eratosthenes)."""
    sieve = np.ones(hi, dtype=bool)
    sieve[:2] = False
    for p in range(2, int(hi**0.5) + 1):
        if sieve[p]:
            sieve[p * p :: p] = False
    return np.nonzero(sieve)[0]


def _lengths(rng: np.random.Generator) -> list[int]:
    flip = _flip_length()
    primes = _primes(20000)
    out = [int(n) for n in rng.integers(flip - 100, flip + 100, 200)]  # at and around the threshold
    out += [int(p) for p in rng.choice(primes[primes > 2], 200)]  # primes 3 .. 19997
    out += [2**k + d for k in range(1, 15) for d in (-1, 0, 1) if 2**k + d >= 2] * 3  # powers of two and +-1
    out += [int(np.exp(v)) for v in rng.uniform(math.log(2), math.log(20000), 1000 - len(out))]
    return out


def _tone(k: float, n: int, ph: float = 0.0) -> np.ndarray:
    """cos(2 pi k t / n + ph) for t = 0 .. n-1; for integer k the phase is reduced exactly (k t mod n) first,
    so the samples are a pure bin-k tone to rounding, not phase noise of eps * 2 pi k."""
    t = np.arange(n)
    if float(k).is_integer():
        return np.cos(2.0 * np.pi * ((int(k) * t) % n) / n + ph)
    return np.cos(2.0 * np.pi * k * t / n + ph)


def _signal(kind: int, n: int, n_low: int, rng: np.random.Generator) -> np.ndarray:
    t = np.arange(n)
    ph = rng.uniform(0.0, 2.0 * np.pi)
    dc = 10.0 ** rng.uniform(0.0, 4.0)  # strong DC: up to 1e4 times the AC amplitude
    if kind == 0:
        return dc + rng.standard_normal(n)
    if kind == 1:
        return np.cumsum(rng.standard_normal(n))  # random walk: most energy at the lowest bins
    if kind == 2:  # pure tone on the last low bin (closed form: nothing above the cutoff) + a little noise
        return dc + _tone(n_low, n, ph) + 1e-3 * rng.standard_normal(n)
    if kind == 3:  # pure tone on the first high bin
        return dc + _tone(n_low + 1, n, ph)
    if kind == 4:  # tone between the two bins at the cutoff: leakage to both sides
        return dc + _tone(n_low + rng.uniform(0.0, 1.0), n, ph)
    if kind == 5:  # a large low tone and a 100x smaller high one: hf / rms_ac ~ 1e-2
        k_hi = min(n // 2, n_low + 1 + int(rng.integers(0, 5)))
        return dc + _tone(0.3 * n_low, n) + 1e-2 * _tone(k_hi, n, ph)
    if kind == 6:  # the Nyquist bin (even n) over noise
        return dc + (-1.0) ** t + 0.1 * rng.standard_normal(n)
    return dc + np.sign(np.sin(2.0 * np.pi * rng.uniform(0.5, max(1.0, n / 4.0)) * t / n + ph))  # square wave


def test_czt_matches_exact_and_rfft_on_1000_traces():
    rng = np.random.default_rng(20240611)
    lengths = _lengths(rng)
    assert len(lengths) == 1000
    flip = _flip_length()
    worst_ce = worst_cr = worst_er = 0.0
    n_czt_auto = 0
    for i, n in enumerate(lengths):
        if abs(n - flip) <= 100:
            Ts, fc = TS, 50.0  # the spec's metric: the documented path flips inside this range
        else:
            # A random cutoff: on a bin (that bin then does not count), between bins, or above Nyquist (result 0).
            Ts = TS
            df = 1.0 / (n * Ts)
            k = rng.uniform(0.0, n // 2 + 1)
            fc = float(np.floor(k) * df) if i % 3 == 0 else k * df
        n_low, n_high = _bins(n, Ts, fc)
        x = _signal(i % 8, n, n_low, rng)
        c = _hf_rms(x, Ts, fc, HF_CZT)
        e = _hf_rms(x, Ts, fc, HF_EXACT)
        a = hf_rms(x, Ts, fc)
        r = _ref(x, Ts, fc)
        s = max(1e-2 * _rms_ac(x), 1e-300)
        uses = _rule(n, n_low, n_high)
        n_czt_auto += uses
        assert a == (c if uses else e), (i, n)  # the documented path, bit for bit
        assert abs(c - e) <= 1e-12 * max(e, s), (i, n, fc, c, e)
        assert abs(c - r) <= 1e-12 * max(r, s), (i, n, fc, c, r)
        assert abs(e - r) <= 1e-12 * max(r, s), (i, n, fc, e, r)
        worst_ce = max(worst_ce, abs(c - e) / max(e, s))
        worst_cr = max(worst_cr, abs(c - r) / max(r, s))
        worst_er = max(worst_er, abs(e - r) / max(r, s))
    assert 150 < n_czt_auto < 850  # both paths are exercised by hf_rms itself
    print(f"worst |czt-exact| {worst_ce:.1e}, |czt-rfft| {worst_cr:.1e}, |exact-rfft| {worst_er:.1e} (scaled)")


# ----------------------------------------------------------------------------------------------------------
# closed forms on the chirp-z path, long windows
# ----------------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("n", [1 << 17, 100003, 300000])  # power of two, prime, the 100 s force phase
def test_pure_tones_closed_form_on_long_windows(n):
    t = np.arange(n)
    n_low, n_high = _bins(n, TS, 50.0)
    assert n_low == n // 200 and hf_uses_fft(n, n_low, n_high)
    a1, a2, a3 = 0.7, 0.05, 0.02
    # A tone on the last bin at or below 50 Hz contributes nothing (closed form 0). What remains: the rounding of
    # the samples and of the transform (~1e-15), and the rounding delta of the running-sum mean, which the
    # residual form keeps (see test_strong_dc_mean_rounding_is_shared_by_both_paths) ...
    x = 5.0 + a1 * _tone(n_low, n, 0.4)
    delta = np.cumsum(x)[-1] / n - math.fsum(x) / n
    assert hf_rms(x, TS, 50.0) <= abs(delta) + 1e-14 * a1
    assert hf_rms(x - 5.0, TS, 50.0) <= 1e-14 * a1  # without the DC the partial sums, and delta, stay small
    # ... tones on the first high bin and near Nyquist count fully: RMS of sinusoids = sqrt(a2^2 + a3^2) / sqrt(2).
    x += a2 * _tone(n_low + 1, n, -0.5 * np.pi) + a3 * _tone(n // 2 - 3, n, 1.1)
    np.testing.assert_allclose(hf_rms(x, TS, 50.0), math.hypot(a2, a3) / math.sqrt(2.0), rtol=1e-12)
    if n % 2 == 0:
        # The Nyquist bin alone: X_{n/2} = n b for b (-1)^j, weight 1 -> RMS |b|.
        b = -0.3
        np.testing.assert_allclose(hf_rms(2.0 + b * (-1.0) ** t, TS, 50.0), abs(b), rtol=1e-12)


def test_two_million_samples_prime_length_vs_rfft():
    # A 2e6-sample window of prime length (Bluestein in numpy's pocketfft too), both bands: the chirp-z path
    # on the 50 Hz metric (low path) and with a cutoff near Nyquist (high path).
    n = 2000003
    rng = np.random.default_rng(11)
    t = np.arange(n)
    x = 3.0 + 0.5 * np.cos(2.0 * np.pi * 31.0 * t / n) + 0.01 * rng.standard_normal(n)
    s = 1e-2 * _rms_ac(x)
    fcs = (50.0, 4900.0)
    for fc, ref in zip(fcs, _refs(x, TS, fcs), strict=True):
        n_low, n_high = _bins(n, TS, fc)
        assert hf_uses_fft(n, n_low, n_high) and (n_high > n_low) == (fc == 50.0)
        got = hf_rms(x, TS, fc)
        assert abs(got - ref) <= 1e-12 * max(ref, s), (fc, got, ref)


def test_strong_dc_mean_rounding_is_shared_by_both_paths():
    # With DC / AC = 1e9 the running-sum mean (both paths use the same one) is off by delta ~ 1e-9 of the AC
    # amplitude. The residual form (fewer low bins) keeps delta as a constant: its result is
    # sqrt(hf^2 + delta^2), not hf; the high-bin form drops it with the DC bin. Both paths agree with each other
    # and with that formula, where delta = (running-sum mean) - (exactly rounded mean) comes from numpy's
    # sequential cumsum and math.fsum, independently of the code under test.
    n = 20011
    x = 1e6 + 1e-3 * np.random.default_rng(5).standard_normal(n)
    delta = np.cumsum(x)[-1] / n - math.fsum(x) / n
    assert abs(delta) > 1e-10  # large enough to matter at 1e-12
    for fc, residual_form in ((50.0, True), (4000.0, False)):
        n_low, n_high = _bins(n, TS, fc)
        assert (n_high > n_low) == residual_form
        c, e = _hf_rms(x, TS, fc, HF_CZT), _hf_rms(x, TS, fc, HF_EXACT)
        r = _ref(x, TS, fc)
        expected = math.hypot(r, delta) if residual_form else r
        np.testing.assert_allclose(c, expected, rtol=1e-12)
        np.testing.assert_allclose(e, expected, rtol=1e-12)
        np.testing.assert_allclose(c, e, rtol=1e-12)


# ----------------------------------------------------------------------------------------------------------
# inside the compiled engine
# ----------------------------------------------------------------------------------------------------------
def test_engine_long_force_phase_uses_czt_and_matches_rfft_of_its_trace():
    # A 10 s force phase: steady window of 30000 samples, 150 low bins -> the chirp-z path, called from the
    # compiled kernel. Its u_hf_rms_V must equal the rfft reference on the recorded u of that window.
    sc = Scenario(controller="vss", estimator="none", protocol=Protocol(identification_s=0.0, force_phase_s=10.0))
    res = simulate(scenario=sc)
    assert res.termination == "completed"
    u = np.asarray(res.signals["u_V"])
    n = u.size
    win = u[n - int(0.3 * n + 0.5) :]
    assert win.size == 30000 and hf_uses_fft(win.size, *_bins(win.size, TS, 50.0))
    ref = _ref(win, TS, 50.0)
    assert ref > 1.0  # vss chatters: a real signal above 50 Hz, not rounding noise
    np.testing.assert_allclose(res.metrics["u_hf_rms_V"], ref, rtol=1e-12)
