"""The observer canonical form of spec §4.1 and its maps to and from the transfer function.

The canonical form is::

    dx1/dt = a1 x1 + x2 + x3 + x4 + b1 u
    dxi/dt = ai x1 - lambda_i xi + bi u      (i = 2, 3, 4)
    y = x1

with known, distinct ``lambda_2..4 > 0`` [1/s]. ``theta = (a, b)`` are the parameters an adaptive observer
identifies.
"""

from __future__ import annotations

from collections.abc import Sequence

import numba
import numpy as np

from gripforce.errors import ParameterError
from gripforce.params import MAX_MAGNITUDE, MIN_MAGNITUDE, Gripper, Workpiece
from gripforce.plant import impedance_tf

__all__ = [
    "DEFAULT_LAMBDAS",
    "canonical_from_tf",
    "canonical_from_tf_solve",
    "canonical_from_workpiece",
    "canonical_matrices",
    "check_lambdas",
    "tf_from_canonical",
    "workpiece_from_tf",
]

DEFAULT_LAMBDAS: tuple[float, float, float] = (5.0, 50.0, 500.0)
"""Default ``(lambda_2, lambda_3, lambda_4)`` [1/s] (spec §4.1)."""


_LAMBDA_SEPARATION = 1e-9  # the closed form divides by the pairwise differences: keep them resolvable
_LAMBDA_DOMAIN = (f"three distinct numbers in [{MIN_MAGNITUDE:g}, {MAX_MAGNITUDE:g}] 1/s, pairwise apart by at least "
                  f"{_LAMBDA_SEPARATION:g} of the largest")


def check_lambdas(lambdas: Sequence[float]) -> np.ndarray:
    """Validate ``(lambda_2, lambda_3, lambda_4)``: three distinct values in the parameter magnitude band [1/s].

    The closed form of spec §4.1 divides by products of the pairwise differences, so the values must also be
    apart by a relative ``1e-9`` (``1e-300, 2e-300, 3e-300`` would divide by zero).
    """
    try:
        lam = np.asarray([float(v) for v in lambdas], dtype=float)
    except (TypeError, ValueError, OverflowError):
        raise ParameterError("lambdas", lambdas, _LAMBDA_DOMAIN) from None
    if lam.shape != (3,) or not np.all(np.isfinite(lam)) or np.any(lam < MIN_MAGNITUDE) or np.any(lam > MAX_MAGNITUDE):
        raise ParameterError("lambdas", list(lambdas), _LAMBDA_DOMAIN)
    gap = min(abs(lam[0] - lam[1]), abs(lam[0] - lam[2]), abs(lam[1] - lam[2]))
    if gap < _LAMBDA_SEPARATION * float(lam.max()):
        raise ParameterError("lambdas", list(lambdas), _LAMBDA_DOMAIN, "must be distinct")
    return lam


@numba.njit(cache=True, inline="always")
def _polyval_at(c: np.ndarray, off: int, deg: int, x: float) -> float:
    acc = 0.0
    for i in range(deg + 1):
        acc = acc * x + c[off + i]
    return acc


@numba.njit(cache=True, inline="always")
def canonical_closed_form_at(nb: np.ndarray, o_num: int, db: np.ndarray, o_den: int, lb: np.ndarray, o_lam: int,
                             out: np.ndarray, o_a: int, o_b: int) -> None:
    """Closed form of spec §4.1 on buffers at offsets: ``num`` (4), monic ``den`` (5), ``lambda_2..4`` (3).

    Writes ``a`` and ``b`` (4 each) into ``out`` at ``o_a`` and ``o_b``. Offsets instead of array views keep
    the compiled step code free of per-call array objects.
    """
    out[o_a] = lb[o_lam] + lb[o_lam + 1] + lb[o_lam + 2] - db[o_den + 1]
    out[o_b] = nb[o_num]
    for i in range(3):
        li = lb[o_lam + i]
        prod = 1.0
        for j in range(3):
            if j != i:
                prod *= lb[o_lam + j] - li
        ip = 1.0 / prod
        out[o_a + 1 + i] = -_polyval_at(db, o_den, 4, -li) * ip
        out[o_b + 1 + i] = _polyval_at(nb, o_num, 3, -li) * ip


@numba.njit(cache=True)
def canonical_closed_form(num: np.ndarray, den: np.ndarray, lam: np.ndarray, a: np.ndarray, b: np.ndarray) -> None:
    """Closed form of spec §4.1, written into ``a`` and ``b`` (each length 4). ``den`` is monic, degree 4."""
    tmp = np.empty(8)
    canonical_closed_form_at(num, 0, den, 0, lam, 0, tmp, 0, 4)
    a[:] = tmp[:4]
    b[:] = tmp[4:]


def _basis(lam: np.ndarray) -> tuple[np.ndarray, list[np.ndarray]]:
    """``Pi = prod(s + lambda_j)`` (degree 3) and ``Pi_i = prod_{j != i}(s + lambda_j)`` (degree 2)."""
    pi = np.poly(-lam)
    pis = [np.poly(-np.delete(lam, i)) for i in range(3)]
    return pi, pis


def _normalise_tf(num: Sequence[float], den: Sequence[float]) -> tuple[np.ndarray, np.ndarray]:
    num_a = np.atleast_1d(np.asarray(num, dtype=float))
    den_a = np.atleast_1d(np.asarray(den, dtype=float))
    if den_a.shape != (5,) or num_a.size > 4 or not (np.all(np.isfinite(num_a)) and np.all(np.isfinite(den_a))):
        raise ParameterError("tf", (num_a.tolist(), den_a.tolist()), "finite num of degree <= 3, den of degree 4")
    if den_a[0] == 0:
        raise ParameterError("tf.den[0]", 0.0, "non-zero leading coefficient")
    num_a = np.concatenate([np.zeros(4 - num_a.size), num_a]) / den_a[0]
    return num_a, den_a / den_a[0]


def canonical_from_tf(
    num: Sequence[float], den: Sequence[float], lambdas: Sequence[float] = DEFAULT_LAMBDAS
) -> tuple[np.ndarray, np.ndarray]:
    """Canonical ``(a, b)`` of ``G = num/den`` by the closed form of spec §4.1."""
    n, d = _normalise_tf(num, den)
    lam = check_lambdas(lambdas)
    out = np.empty(8)
    # The compiled closed form's source run as plain Python: the same operations, bit for bit, without compiling
    # it for a call made once per set-up.
    canonical_closed_form_at.py_func(n, 0, d, 0, lam, 0, out, 0, 4)
    return out[:4].copy(), out[4:].copy()


def canonical_from_tf_solve(
    num: Sequence[float], den: Sequence[float], lambdas: Sequence[float] = DEFAULT_LAMBDAS
) -> tuple[np.ndarray, np.ndarray]:
    """Canonical ``(a, b)`` by a 4x4 linear solve on polynomial coefficients (independent of the closed form).

    ``D = (s - a1) Pi - sum a_i Pi_i`` and ``N = b1 Pi + sum b_i Pi_i``.
    """
    n, d = _normalise_tf(num, den)
    lam = check_lambdas(lambdas)
    pi, pis = _basis(lam)
    # Columns are the coefficient vectors (s^3..s^0) multiplying each unknown.
    basis = np.column_stack([pi] + [np.concatenate([[0.0], p]) for p in pis])
    s_pi = np.concatenate([pi, [0.0]])  # s * Pi, degree 4
    # D - s*Pi (degree <= 3) = -a1 Pi - sum a_i Pi_i
    rhs_d = (d - s_pi)[1:]
    a = -np.linalg.solve(basis, rhs_d)
    b = np.linalg.solve(basis, n)
    return a, b


def tf_from_canonical(
    a: Sequence[float], b: Sequence[float], lambdas: Sequence[float] = DEFAULT_LAMBDAS
) -> tuple[np.ndarray, np.ndarray]:
    """Inverse map ``theta -> (num, den)``: num has 4 coefficients, den 5 and is monic."""
    a_ = np.asarray(a, dtype=float)
    b_ = np.asarray(b, dtype=float)
    lam = check_lambdas(lambdas)
    pi, pis = _basis(lam)
    den = np.concatenate([pi, [0.0]]) - a_[0] * np.concatenate([[0.0], pi])
    num = b_[0] * pi
    for i in range(3):
        den = den - a_[i + 1] * np.concatenate([[0.0, 0.0], pis[i]])
        num = num + b_[i + 1] * np.concatenate([[0.0], pis[i]])
    return num, den


def canonical_matrices(
    a: Sequence[float], b: Sequence[float], lambdas: Sequence[float] = DEFAULT_LAMBDAS
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """State-space ``(A_c, B_c, C_c)`` of the canonical form (C_c selects x1)."""
    lam = check_lambdas(lambdas)
    A = np.zeros((4, 4))
    A[0, :] = [a[0], 1.0, 1.0, 1.0]
    for i in range(3):
        A[i + 1, 0] = a[i + 1]
        A[i + 1, i + 1] = -lam[i]
    return A, np.asarray(b, dtype=float).copy(), np.array([1.0, 0.0, 0.0, 0.0])


def canonical_from_workpiece(
    gripper: Gripper, workpiece: Workpiece, lambdas: Sequence[float] = DEFAULT_LAMBDAS
) -> tuple[np.ndarray, np.ndarray]:
    """True canonical ``(a, b)`` for a gripper and a workpiece."""
    return canonical_from_tf(*impedance_tf(gripper, workpiece), lambdas)


def workpiece_from_tf(num: Sequence[float], den: Sequence[float], gripper: Gripper) -> Workpiece:
    """Recover ``(m_w, b_w, k_w)`` from a transfer function by linear least squares, the gripper known.

    The unnormalised numerator and denominator are affine in the workpiece, ``P = P0 + m_w Pm + b_w Pb +
    k_w Pk``, and the monic ``(N, D)`` equal them divided by their unknown leading coefficient ``M m_w``. So
    ``M m_w (N, D) = (P0 + ...)`` is linear in the three unknowns, and is solved in the least-squares sense
    over all nine coefficients.
    """
    n, d = _normalise_tf(num, den)
    target = np.concatenate([n, d])

    def raw(mw: float, bw: float, kw: float) -> np.ndarray:
        # Workpiece validation is bypassed: the basis uses zero parameters.
        zs = np.array([gripper.b_s, gripper.k_s])
        zw = np.array([mw, bw, kw])
        robot = np.array([gripper.M, gripper.B, 0.0])
        zwzs = np.polymul(zw, zs)
        zwzs = np.concatenate([np.zeros(4 - zwzs.size), zwzs])
        den_raw = np.polyadd(np.polymul(robot, np.polyadd(zw, zs)), zwzs)
        den_raw = np.concatenate([np.zeros(5 - den_raw.size), den_raw])
        return np.concatenate([gripper.K_u * zwzs, den_raw])

    p0 = raw(0.0, 0.0, 0.0)
    cols = [raw(1.0, 0.0, 0.0) - p0, raw(0.0, 1.0, 0.0) - p0, raw(0.0, 0.0, 1.0) - p0]
    # Unknown leading coefficient is M * m_w, so m_w multiplies (Pm - M * target).
    mat = np.column_stack([cols[0] - gripper.M * target, cols[1], cols[2]])
    # Scale rows so that each coefficient counts relative to its own magnitude.
    w = 1.0 / np.maximum(np.abs(target) * gripper.M, np.abs(p0) + 1e-300)
    w = np.where(np.isfinite(w), w, 1.0)
    sol, *_ = np.linalg.lstsq(mat * w[:, None], -p0 * w, rcond=None)
    mw, bw, kw = (float(v) for v in sol)
    return Workpiece(m_w=mw, b_w=bw, k_w=kw)
