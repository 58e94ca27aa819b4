"""Compiled radix-2 FFT and chirp-z transform: the O(n log n) path of :func:`gripforce.metrics.hf_rms`.

:func:`gripforce.metrics.hf_rms` is defined through the length-``n`` DFT of the window (any ``n``, not only
powers of two). Its exact path costs ``O(n * min(n_low, n_high))``; above the work threshold of
:func:`hf_uses_fft` it calls :func:`hf_rms_czt`, which gets the needed DFT bins in ``O(n log n)`` from a
chirp-z (Bluestein) transform, itself three or five power-of-two FFTs. Everything here is ``numba.njit`` so
that the compiled engine can call it; numpy.fft cannot be called there.

Method of :func:`hf_rms_czt`
    With ``d_j = x_j - mean`` (the same bits as the exact path) and ``W = exp(-2 pi i / n)``:

    1. Pack: ``z_j = d_{2j} + i d_{2j+1}``, ``j < m = ceil(n/2)`` (``d_n = 0`` if ``n`` is odd), and
       ``Z_k = sum_j z_j V^{jk}`` with ``V = W^2``. Then ``X_k = E_k + W^k O_k`` with
       ``E_k = (Z_k + conj Z_{-k}) / 2`` and ``O_k = (Z_k - conj Z_{-k}) / (2i)``, because ``d`` is real.
       This halves the transform length against a complex DFT of ``d``.
    2. Chirp-z: ``V^{jk} = c(j) c(k) conj(c(k - j))`` with ``c(l) = W^{(l^2 mod n)}``, exact in integers, so
       ``Z_k`` for a contiguous range of ``K`` values of ``k`` is one cyclic convolution of length
       ``L >= m + K - 1``, ``L`` a power of two.
    3. If ``n_high <= n_low`` the range is the high band (``k = n_low + 1 .. n - n_low - 1``, which holds each
       high bin and its mirror ``n - k``) and the result is ``sqrt(sum w_k |X_k|^2) / n``. Otherwise the
       range is ``k = -n_low .. n_low``; the low-pass part ``x_low`` is rebuilt at all ``n`` samples by the
       inverse chirp-z transform (whose kernel spectrum is the conjugate of the forward one, so it is not
       recomputed) and the result is ``sqrt(sum (d - x_low)^2 / n)``. These are the two formulas, and the
       same branch, as the exact path, so both paths round alike at the DC bin and the mean.

Accuracy
    Twiddles and chirps come from two-level tables of directly evaluated roots (``W^m = hi[m >> s] lo[m & S-1]``:
    2-3 ulp, no recurrence) and the FFT is the textbook radix-2, so every DFT bin has an absolute error of
    about ``eps log2(L)`` times ``||d||_2`` and the result one of about ``eps log2(L)`` times ``rms(d)``
    (energies are summed in blocks, so the final sum adds ``~(4096 + n / 4096) eps`` relative, not ``n eps``).
    The exact path's errors have the same normwise form, with a running sum over ``n`` terms: ``~sqrt(n) eps``
    in practice. So the two paths differ by a small multiple of ``eps * rms(d)``, which is a bound relative to
    the result only where the result is not tiny against ``rms(d)``. Documented, and tested on 1,000 traces
    (``tests/test_spectral.py``)::

        |hf_czt - hf_exact| <= 1e-12 * max(hf_exact, 1e-2 * rms(d))

    i.e. 1e-12 relative whenever at least 1 % of the AC RMS lies above the cutoff, else ``1e-14 rms(d)``
    absolute. Measured: at most ``4e-14`` of that scale (n <= 2e4), ``5e-15`` relative at n = 9e5; against
    numpy.fft.rfft the chirp-z path is the closer of the two at large n (``3e-16`` against ``3e-14`` at 1e6).

    Both paths share one rounding effect: ``mean`` is a running sum, off by ``delta ~ sqrt(n) eps |mean|``.
    The high-bin form drops ``delta`` with the DC bin; the residual form keeps it, and returns
    ``sqrt(hf^2 + delta^2)``. That moves the result by more than 1e-12 relative only where ``|mean|`` exceeds
    about ``1e-6 / (sqrt(n) eps)`` times it (6e7 at n = 1e4, 6e6 at n = 1e6; the engine's u: about 1e3).
    Removing it would change the exact path's bits, so it is kept, and tested, as it is.

Memory
    Two complex arrays of ``L`` and a quarter-wave twiddle table, ``4.5 L`` doubles, plus ``2 n_low`` on the
    low path; ``L < 2 (ceil(n/2) + K - 1)``. That is ``2.3 n .. 4.6 n`` doubles for the spec's 50 Hz at 10 kHz
    (measured: 2.3, 3.8 and 3.0 at n = 1e6, 1e7, 1e8), and at most about ``9.5 n`` with the cutoff at half
    the Nyquist frequency.
"""

from __future__ import annotations

import math

import numba
import numpy as np

__all__ = [
    "HF_FFT_BINS_PER_LOG2",
    "HF_FFT_MIN_BINS",
    "fft_dif_inplace",
    "hf_rms_czt",
    "hf_uses_fft",
    "ifft_dit_inplace",
    "twiddle_table",
]

# Work threshold of hf_rms: the exact path costs about n * min(n_low, n_high) multiply-adds, the chirp-z path
# about n * log2(n) butterflies. The exact path is kept while min(n_low, n_high) <= HF_FFT_BINS_PER_LOG2 *
# log2(n), near the measured crossover (benchmarks/bench_metrics.py), or while it is <= HF_FFT_MIN_BINS: that
# covers every 1 s and 2 s force phase at 50 Hz (15 and 30 low bins at any Ts), so the results of the
# reference protocol, the sweeps and the docs keep their bits, and it bounds the exact path to O(n) work.
HF_FFT_BINS_PER_LOG2 = 3.0
HF_FFT_MIN_BINS = 32

# Stages whose butterfly blocks span at most this many points run block by block (depth first), so that a
# block stays in cache for all its stages; the arithmetic, and so the result, is the same as stage by stage.
_BLOCK = 1 << 13
# Energies are summed in blocks of this many terms, then the block sums: a rounding error of about
# (_SUM_BLOCK + n / _SUM_BLOCK) eps instead of n eps for one running sum (worst case 6e-12 at n = 1e8, not 2e-8).
_SUM_BLOCK = 4096


@numba.njit(cache=True)
def hf_uses_fft(n: int, n_low: int, n_high: int) -> bool:
    """Whether :func:`gripforce.metrics.hf_rms` takes the chirp-z path.

    Parameters
    ----------
    n : int
        Window length.
    n_low, n_high : int
        One-sided DFT bins ``1 .. n // 2`` at or below / above the cutoff.

    Returns
    -------
    bool
        ``m > HF_FFT_MIN_BINS and m > HF_FFT_BINS_PER_LOG2 * log2(n)`` with ``m = min(n_low, n_high)``, i.e.
        the exact path's work ``n m`` exceeds ``max(32 n, 3 n log2 n)``.
    """
    m = min(n_low, n_high)
    # A one-ulp difference of log2 between libms cannot flip this: 3 log2(n) is an exact integer for n a power of
    # two (where log2 is exact) and otherwise not an integer, so never within an ulp of the integer m in practice.
    return m > HF_FFT_MIN_BINS and m > HF_FFT_BINS_PER_LOG2 * math.log2(n)


# ----------------------------------------------------------------------------------------------------------
# roots of unity
# ----------------------------------------------------------------------------------------------------------
@numba.njit(cache=True)
def _root_tables(N: int) -> tuple[np.ndarray, np.ndarray, int]:
    # W_N^m = hi[m >> s] * lo[m & (2^s - 1)] for 0 <= m < N, 4^s >= N: 2 sqrt(N) direct evaluations. Angles are
    # reduced to [-pi, pi] first (m - N for m > N/2), where libm's cos and sin are good to an ulp.
    s = 0
    while (1 << (2 * s)) < N:
        s += 1
    S = 1 << s
    lo = np.empty(S, dtype=np.complex128)
    for r in range(S):
        m = r % N
        if 2 * m > N:
            m -= N
        a = -2.0 * math.pi * m / N
        lo[r] = complex(math.cos(a), math.sin(a))
    hi = np.empty((N - 1) // S + 1, dtype=np.complex128)
    for q in range(hi.size):
        m = q * S
        if 2 * m > N:
            m -= N
        a = -2.0 * math.pi * m / N
        hi[q] = complex(math.cos(a), math.sin(a))
    return lo, hi, s


@numba.njit(cache=True, inline="always")
def _root(lo: np.ndarray, hi: np.ndarray, s: int, m: int) -> complex:
    # W_N^m for 0 <= m < N.
    return hi[m >> s] * lo[m & ((1 << s) - 1)]


@numba.njit(cache=True)
def _sqmod(l: int, n: int) -> int:
    # l^2 mod n, exact in int64 for any n < 2^62 (a plain square would overflow from n ~ 3e9 on).
    a = abs(l) % n
    if a < 3037000499:
        return (a * a) % n
    r = 0
    b = a
    e = a
    while e > 0:  # double-and-add; every partial result stays below 2n
        if e & 1:
            r = (r + b) % n
        b = (b + b) % n
        e >>= 1
    return r


@numba.njit(cache=True, inline="always")
def _sq_start(l: int, n: int) -> tuple[int, int]:
    # (l^2 mod n, (2 l + 1) mod n): the chirp exponent of l and its increment to l + 1.
    return _sqmod(l, n), (2 * l + 1) % n


@numba.njit(cache=True, inline="always")
def _sq_next(q: int, d: int, n: int) -> tuple[int, int]:
    # From (l^2, 2l + 1) mod n to ((l+1)^2, 2l + 3) mod n with two additions: the same integers as _sqmod,
    # without its two 64-bit divisions per sample (which cost as much as the FFTs).
    q += d
    if q >= n:
        q -= n
    d += 2
    if d >= n:
        d -= n
    return q, d


@numba.njit(cache=True)
def twiddle_table(L: int) -> np.ndarray:
    """Quarter-wave twiddles of a power-of-two FFT.

    Parameters
    ----------
    L : int
        Transform length, a power of two >= 4.

    Returns
    -------
    ndarray of complex128, shape (L // 4,)
        ``exp(-2 pi i k / L)`` for ``k < L / 4``; the next quarter is ``-i`` times these, exactly.
    """
    lo, hi, s = _root_tables(L)
    tw = np.empty(L // 4, dtype=np.complex128)
    for k in range(L // 4):
        tw[k] = _root(lo, hi, s, k)
    return tw


# ----------------------------------------------------------------------------------------------------------
# radix-2 FFT without bit reversal: DIF forward (natural -> bit-reversed), DIT inverse (bit-reversed -> natural)
# ----------------------------------------------------------------------------------------------------------
@numba.njit(cache=True)
def _dif_pass(a: np.ndarray, tw: np.ndarray, lo: int, hi: int, h: int, stride: int) -> None:
    # One Gentleman-Sande stage of half-span h on a[lo:hi]: (x, y) -> (x + y, (x - y) W^(j stride)).
    if h == 1:
        for b in range(lo, hi, 2):
            x = a[b]
            y = a[b + 1]
            a[b] = x + y
            a[b + 1] = x - y
        return
    h2 = h // 2
    for b in range(lo, hi, 2 * h):
        for j in range(h2):
            x = a[b + j]
            y = a[b + j + h]
            a[b + j] = x + y
            a[b + j + h] = (x - y) * tw[j * stride]
        for j in range(h2):  # twiddle index j*stride + L/4: W^(L/4) = -i
            x = a[b + h2 + j]
            y = a[b + h2 + j + h]
            a[b + h2 + j] = x + y
            t = x - y
            a[b + h2 + j + h] = complex(t.imag, -t.real) * tw[j * stride]


@numba.njit(cache=True)
def _dit_pass(a: np.ndarray, tw: np.ndarray, lo: int, hi: int, h: int, stride: int) -> None:
    # One Cooley-Tukey stage of half-span h on a[lo:hi] with conjugate twiddles: (x, y W^-(j stride)) -> sum, diff.
    if h == 1:
        for b in range(lo, hi, 2):
            x = a[b]
            y = a[b + 1]
            a[b] = x + y
            a[b + 1] = x - y
        return
    h2 = h // 2
    for b in range(lo, hi, 2 * h):
        for j in range(h2):
            x = a[b + j]
            y = a[b + j + h] * tw[j * stride].conjugate()
            a[b + j] = x + y
            a[b + j + h] = x - y
        for j in range(h2):  # conj(-i w) = i conj(w)
            w = tw[j * stride]
            x = a[b + h2 + j]
            y = a[b + h2 + j + h] * complex(w.imag, w.real)
            a[b + h2 + j] = x + y
            a[b + h2 + j + h] = x - y


@numba.njit(cache=True)
def fft_dif_inplace(a: np.ndarray, tw: np.ndarray) -> None:
    """Forward DFT ``A_q = sum_j a_j exp(-2 pi i j q / L)`` in place, output in bit-reversed order.

    Parameters
    ----------
    a : ndarray of complex128, shape (L,)
        Input in natural order, ``L`` a power of two >= 4; overwritten by ``A[bitrev(p)]`` at position ``p``.
    tw : ndarray of complex128, shape (L // 4,)
        :func:`twiddle_table` ``(L)``.
    """
    L = a.size
    h = L // 2
    stride = 1
    while 2 * h > _BLOCK:
        _dif_pass(a, tw, 0, L, h, stride)
        h //= 2
        stride *= 2
    for b in range(0, L, 2 * h):
        hh = h
        st = stride
        while hh >= 1:
            _dif_pass(a, tw, b, b + 2 * h, hh, st)
            hh //= 2
            st *= 2


@numba.njit(cache=True)
def ifft_dit_inplace(a: np.ndarray, tw: np.ndarray) -> None:
    """Unnormalised inverse DFT ``a_j = sum_q A_q exp(+2 pi i j q / L)`` in place, from bit-reversed order.

    Parameters
    ----------
    a : ndarray of complex128, shape (L,)
        ``A`` in bit-reversed order (as left by :func:`fft_dif_inplace`); overwritten by ``a`` in natural
        order, ``L`` times the inverse DFT.
    tw : ndarray of complex128, shape (L // 4,)
        :func:`twiddle_table` ``(L)``.
    """
    L = a.size
    B = min(L, _BLOCK)
    for b in range(0, L, B):
        h = 1
        stride = L // 2
        while 2 * h <= B:
            _dit_pass(a, tw, b, b + B, h, stride)
            h *= 2
            stride //= 2
    h = B
    stride = L // (2 * B)
    while h < L:
        _dit_pass(a, tw, 0, L, h, stride)
        h *= 2
        stride //= 2


# ----------------------------------------------------------------------------------------------------------
# the chirp-z path of hf_rms
# ----------------------------------------------------------------------------------------------------------
@numba.njit(cache=True)
def hf_rms_czt(x: np.ndarray, mean: float, n_low: int, n_high: int) -> float:
    """High-frequency RMS of ``x`` by a chirp-z transform, in ``O(n log n)`` (see the module docstring).

    Parameters
    ----------
    x : ndarray of float64, shape (n,)
        Finite samples, ``n >= 2``.
    mean : float
        ``mean(x)`` as :func:`gripforce.metrics.hf_rms` computes it (subtracted before the transform).
    n_low, n_high : int
        One-sided bins ``1 .. n // 2`` at or below / above the cutoff, ``n_low + n_high == n // 2``,
        ``n_high >= 1``.

    Returns
    -------
    float
        ``sqrt(sum_{k > n_low} w_k |X_k|^2) / n`` (``w_k = 1`` at Nyquist, else 2), ``X = DFT(x - mean)``.
    """
    n = x.size
    kmax = n // 2
    m = (n + 1) // 2
    low = n_high > n_low  # the exact path's branch: fewer high bins -> sum them; else subtract the low part
    if low:
        k0 = -n_low
        K = 2 * n_low + 1
    else:
        k0 = n_low + 1
        K = n - 2 * n_low - 1
    L = 4
    while L < m + K - 1:
        L *= 2
    tw = twiddle_table(L)
    rlo, rhi, rs = _root_tables(n)
    inv_L = 1.0 / L  # exact: L is a power of two

    # Kernel G[s mod L] = conj(c(k0 + s)) for the lags s = k - j in [-(m - 1), K - 1]; zero elsewhere.
    # c(l) = V^(l^2 / 2) = W^(l^2 mod n), V = W^2; c(-l) = c(l) = c(n - l).
    G = np.zeros(L, dtype=np.complex128)
    q, dq = _sq_start(k0 - (m - 1), n)
    for sl in range(-(m - 1), K):
        G[sl % L] = _root(rlo, rhi, rs, q).conjugate()
        q, dq = _sq_next(q, dq, n)
    fft_dif_inplace(G, tw)

    A = np.zeros(L, dtype=np.complex128)
    q, dq = 0, 1
    for j in range(m):
        re = x[2 * j] - mean
        im = x[2 * j + 1] - mean if 2 * j + 1 < n else 0.0
        A[j] = complex(re, im) * _root(rlo, rhi, rs, q)
        q, dq = _sq_next(q, dq, n)
    fft_dif_inplace(A, tw)
    for p in range(L):
        A[p] *= G[p]
    ifft_dit_inplace(A, tw)
    # Now Z_(k0 + p) = c(k0 + p) A[p] / L for p < K.

    if not low:
        e = 0.0
        part = 0.0
        q, dq = _sq_start(n_low + 1, n)
        for k in range(n_low + 1, kmax + 1):
            ck = _root(rlo, rhi, rs, q) * inv_L  # c(k) = c(n - k)
            zk = ck * A[k - k0]
            zm = (ck * A[n - k - k0]).conjugate()
            ek = 0.5 * (zk + zm)
            ok = 0.5 * (zk - zm)
            ok = complex(ok.imag, -ok.real)  # divided by i
            X = ek + _root(rlo, rhi, rs, k) * ok
            w = 1.0 if 2 * k == n else 2.0
            part += w * (X.real * X.real + X.imag * X.imag)
            if (k - n_low) % _SUM_BLOCK == 0:
                e += part
                part = 0.0
            q, dq = _sq_next(q, dq, n)
        return math.sqrt(e + part) / n

    # Low bins X_1 .. X_M (M = n_low), then the inverse transform of the packed low-pass part
    # R_j = x_low(2j) + i x_low(2j+1) = (1/n) sum_{k=-M..M} c'_k V^(-jk), c'_k = X_k (1 + i W^-k) for k > 0,
    # c'_-k = conj(X_k) (1 + i W^k), c'_0 = 0 (the mean is already out).
    M = n_low
    Xl = np.empty(M, dtype=np.complex128)
    q, dq = 1 % n, 3 % n
    for k in range(1, M + 1):
        ck = _root(rlo, rhi, rs, q) * inv_L  # c(k) = c(-k)
        zk = ck * A[k - k0]
        zm = (ck * A[-k - k0]).conjugate()
        ek = 0.5 * (zk + zm)
        ok = 0.5 * (zk - zm)
        ok = complex(ok.imag, -ok.real)
        Xl[k - 1] = ek + _root(rlo, rhi, rs, k) * ok
        q, dq = _sq_next(q, dq, n)
    for p in range(L):
        A[p] = 0.0
    q, dq = 1 % n, 3 % n
    for k in range(1, M + 1):
        wk = _root(rlo, rhi, rs, k)  # W^k; W^-k = conj(W^k)
        cm = complex(-wk.imag, wk.real)  # i W^k
        cp = complex(wk.imag, wk.real)  # i conj(W^k)
        ck = _root(rlo, rhi, rs, q).conjugate()  # conj(c(+-k))
        A[k - k0] = Xl[k - 1] * complex(1.0 + cp.real, cp.imag) * ck
        A[-k - k0] = Xl[k - 1].conjugate() * complex(1.0 + cm.real, cm.imag) * ck
        q, dq = _sq_next(q, dq, n)
    fft_dif_inplace(A, tw)
    for p in range(L):
        A[p] *= G[p].conjugate()  # spectrum of the inverse kernel H[t] = conj(G[-t])
    ifft_dit_inplace(A, tw)
    scale = 1.0 / (float(n) * float(L))
    e = 0.0
    part = 0.0
    q, dq = 0, 1
    for j in range(m):
        R = _root(rlo, rhi, rs, q).conjugate() * A[j] * scale
        r = (x[2 * j] - mean) - R.real
        part += r * r
        if 2 * j + 1 < n:
            r = (x[2 * j + 1] - mean) - R.imag
            part += r * r
        if (j + 1) % _SUM_BLOCK == 0:
            e += part
            part = 0.0
        q, dq = _sq_next(q, dq, n)
    return math.sqrt((e + part) / n)
