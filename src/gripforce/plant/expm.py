"""A compiled matrix exponential for the plant's small matrices, free of BLAS and LAPACK."""

from __future__ import annotations

import math
import types

import numba
import numpy as np

__all__ = ["expm"]

# Coefficients of the [13/13] Pade approximant of exp (Higham 2005, "The scaling and squaring method for the
# matrix exponential revisited", SIAM J. Matrix Anal. Appl. 26(4)), and the bound on the scaled matrix below
# which it is accurate to double precision.
_PADE13 = (64764752532480000.0, 32382376266240000.0, 7771770303897600.0, 1187353796428800.0, 129060195264000.0,
           10559470521600.0, 670442572800.0, 33522128640.0, 1323241920.0, 40840800.0, 960960.0, 16380.0, 182.0, 1.0)
_THETA13 = 4.25  # for the scaling from ||M^k||^(1/k) (Al-Mohy and Higham 2009)


@numba.njit(cache=True)
def _matmul(A: np.ndarray, B: np.ndarray, out: np.ndarray) -> None:
    # Explicit loops, not BLAS: see expm.
    n = A.shape[0]
    m = B.shape[1]
    for i in range(n):
        for j in range(m):
            acc = 0.0
            for k in range(n):
                acc += A[i, k] * B[k, j]
            out[i, j] = acc


@numba.njit(cache=True)
def _solve(P: np.ndarray, Q: np.ndarray) -> np.ndarray:
    """``P^-1 Q`` by Gaussian elimination with partial pivoting (P and Q are overwritten)."""
    n = P.shape[0]
    for c in range(n):
        piv = c
        for r in range(c + 1, n):
            if abs(P[r, c]) > abs(P[piv, c]):
                piv = r
        if piv != c:
            for j in range(n):
                P[c, j], P[piv, j] = P[piv, j], P[c, j]
                Q[c, j], Q[piv, j] = Q[piv, j], Q[c, j]
        for r in range(c + 1, n):
            f = P[r, c] / P[c, c]
            if f != 0.0:
                for j in range(c, n):
                    P[r, j] -= f * P[c, j]
                for j in range(n):
                    Q[r, j] -= f * Q[c, j]
    for c in range(n - 1, -1, -1):
        for j in range(n):
            acc = Q[c, j]
            for k in range(c + 1, n):
                acc -= P[c, k] * Q[k, j]
            Q[c, j] = acc / P[c, c]
    return Q


@numba.njit(cache=True)
def _norm1(A: np.ndarray) -> float:
    norm = 0.0
    for j in range(A.shape[1]):
        col = 0.0
        for i in range(A.shape[0]):
            col += abs(A[i, j])
        norm = max(norm, col)
    return norm


@numba.njit(cache=True)
def _expm(M: np.ndarray) -> np.ndarray:
    n = M.shape[0]
    M2 = np.empty((n, n))
    M4 = np.empty((n, n))
    M6 = np.empty((n, n))
    M8 = np.empty((n, n))
    M10 = np.empty((n, n))
    _matmul(M, M, M2)
    _matmul(M2, M2, M4)
    _matmul(M2, M4, M6)
    _matmul(M4, M4, M8)
    _matmul(M4, M6, M10)
    # Scaling from ||M^k||^(1/k) rather than ||M||: the plant's matrices are far from normal (||M|| overstates
    # their growth by orders of magnitude), and every needless squaring doubles the rounding error
    # (Al-Mohy and Higham 2009, "A new scaling and squaring algorithm for the matrix exponential").
    d6 = _norm1(M6) ** (1.0 / 6.0)
    d8 = _norm1(M8) ** (1.0 / 8.0)
    d10 = _norm1(M10) ** (1.0 / 10.0)
    eta = min(max(d6, d8), max(d8, d10))
    if not math.isfinite(eta):  # the powers overflowed: beyond double range (the wrapper raises)
        return np.full((n, n), np.nan)
    s = 0
    while eta > _THETA13:
        eta *= 0.5
        s += 1
    # Scaled powers; 2^-s is exact.
    c = 0.5**s
    A = M * c
    A2 = M2 * c**2
    A4 = M4 * c**4
    A6 = M6 * c**6
    b = _PADE13
    W = np.empty((n, n))  # the odd part before the last multiplication by A
    Z = np.empty((n, n))
    V = np.empty((n, n))
    for i in range(n):
        for j in range(n):
            W[i, j] = b[13] * A6[i, j] + b[11] * A4[i, j] + b[9] * A2[i, j]
            Z[i, j] = b[12] * A6[i, j] + b[10] * A4[i, j] + b[8] * A2[i, j]
    T = np.empty((n, n))
    _matmul(A6, W, T)
    for i in range(n):
        for j in range(n):
            W[i, j] = T[i, j] + b[7] * A6[i, j] + b[5] * A4[i, j] + b[3] * A2[i, j] + (b[1] if i == j else 0.0)
    U = np.empty((n, n))
    _matmul(A, W, U)
    _matmul(A6, Z, V)
    for i in range(n):
        for j in range(n):
            V[i, j] += b[6] * A6[i, j] + b[4] * A4[i, j] + b[2] * A2[i, j] + (b[0] if i == j else 0.0)
    # E = (V - U)^-1 (V + U); the two commute, so solve the transposed system: row pivoting on (V - U)^T (a
    # division from the right) keeps the small entries of the plant's E accurate where pivoting on V - U
    # lost up to 1e-7 of them relative to scipy.
    E = _solve((V - U).T.copy(), (V + U).T.copy()).T.copy()
    for _ in range(s):
        _matmul(E, E, T)
        E, T = T, E
    return E


_PLAIN_CALLS = 64
"""The first calls in a process run :func:`_expm`'s source as plain Python (NumPy scalars and arrays): the same
IEEE operations in the same order, so bit for bit the compiled result (tested), at about 0.2 ms a call. A
single simulation then needs no compilation of expm; a sweep, which discretises thousands of plants, switches
to the compiled code."""
_calls = 0


def _plain(fn: object) -> object:
    """``fn``'s source as plain Python, calling its compiled helpers' sources as plain Python too."""
    if not hasattr(fn, "py_func"):  # NUMBA_DISABLE_JIT=1: numba.njit returned the plain function itself
        return fn
    helpers = {name: f.py_func for name, f in globals().items() if hasattr(f, "py_func") and name != "_expm"}
    return types.FunctionType(fn.py_func.__code__, {**globals(), **helpers})


_expm_plain = _plain(_expm)


def expm(M: np.ndarray) -> np.ndarray:
    """Matrix exponential of a small square matrix: [13/13] Pade approximant with scaling and squaring.

    For the plant's few-state matrices, compiled and free of BLAS and LAPACK: ``scipy.linalg.expm`` enters
    OpenBLAS, whose worker threads then wake and busy-wait on the cores the simulation kernels run on (a
    256-case batch run next to another thread's set-up took up to 1.9x as long).
    """
    global _calls
    if np.iscomplexobj(M):
        raise ValueError("expm takes a real matrix")
    M = np.ascontiguousarray(M, dtype=np.float64)
    if M.ndim != 2 or M.shape[0] != M.shape[1]:
        raise ValueError(f"expm needs a square matrix, got shape {M.shape}")
    if not np.all(np.isfinite(M)):
        raise ValueError("expm needs a finite matrix")
    _calls += 1
    plain = _calls <= _PLAIN_CALLS and not _expm.signatures
    with np.errstate(over="ignore", invalid="ignore"):  # overflow is detected below, as in the compiled code
        E = _expm_plain(M) if plain else _expm(M)
    if not np.all(np.isfinite(E)):
        raise ValueError(f"expm failed for this matrix (1-norm {np.abs(M).sum(axis=0).max():.3g}): its powers or "
                         "its exponential overflow double precision")
    return E
