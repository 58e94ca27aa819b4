"""Shared, independent reference computations for the plant-model tests.

Nothing in :class:`Ref` calls gripforce's model code (plant.py, canonical.py): every formula is typed in
again from /work/shared/spec/model.md (§2 plant, §4.1 canonical form), so the tests compare the code
with a second, independent implementation and never with its own output. Only the parameter
containers (``Gripper``, ``Workpiece``) are used, to read field values.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import numpy as np
import pytest

from gripforce.params import Gripper, Workpiece


class Ref:
    """Independent implementations of the spec formulas (a namespace of static functions)."""

    @staticmethod
    def lumped(g: Gripper) -> tuple[float, float, float]:
        """``(M, B, K_u)`` of spec §2."""
        ratio2 = (g.n / g.r) ** 2
        M = g.m_r + ratio2 * g.J_m
        B = g.b_r + ratio2 * (g.B_m + g.k_t * g.k_e / g.R_a)
        K_u = g.A_m * g.n * g.k_t / (g.r * g.R_a)
        return M, B, K_u

    @staticmethod
    def matrices(g: Gripper, w: Workpiece) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(A_p, B_p, C_p)`` built entry by entry from spec §2 (B_p, C_p as 1-D arrays)."""
        a0 = g.n**2 * g.J_m + g.r**2 * g.m_r
        A = np.zeros((4, 4))
        A[0, 2] = 1.0
        A[1, 3] = 1.0
        A[2, 0] = -(g.r**2) * g.k_s / a0  # a1
        A[2, 1] = g.r**2 * g.k_s / a0  # a2
        A[2, 2] = -(g.n**2 * g.k_e * g.k_t + g.R_a * g.n**2 * g.B_m + g.R_a * g.r**2 * (g.b_r + g.b_s)) / (
            g.R_a * a0
        )  # a3
        A[2, 3] = g.r**2 * g.b_s / a0  # a4
        A[3, 0] = g.k_s / w.m_w  # a5
        A[3, 1] = -(g.k_s + w.k_w) / w.m_w  # a6
        A[3, 2] = g.b_s / w.m_w  # a7
        A[3, 3] = -(g.b_s + w.b_w) / w.m_w  # a8
        B = np.zeros(4)
        B[2] = g.A_m * g.r * g.n * g.k_t / (g.R_a * a0)  # b
        C = np.array([g.k_s, -g.k_s, g.b_s, -g.b_s])
        return A, B, C

    @staticmethod
    def tf_raw(g: Gripper, w: Workpiece) -> tuple[np.ndarray, np.ndarray]:
        """Unnormalised ``K_u Z_w Z_s`` and ``(M s^2 + B s)(Z_w + Z_s) + Z_w Z_s`` (spec §2), via polymul."""
        M, B, K_u = Ref.lumped(g)
        zs = [g.b_s, g.k_s]
        zw = [w.m_w, w.b_w, w.k_w]
        zsum = [w.m_w, w.b_w + g.b_s, w.k_w + g.k_s]  # Z_w + Z_s, written out by hand
        prod = np.polymul(zw, zs)  # degree 3
        den = np.polymul([M, B, 0.0], zsum)  # degree 4
        den = den + np.concatenate([[0.0], prod])
        return K_u * prod, den

    @staticmethod
    def tf(g: Gripper, w: Workpiece) -> tuple[np.ndarray, np.ndarray]:
        """Monic-denominator ``(num[4], den[5])`` of the impedance formula."""
        num, den = Ref.tf_raw(g, w)
        return num / den[0], den / den[0]

    @staticmethod
    def G_impedance(g: Gripper, w: Workpiece, s: complex) -> complex:
        """G(s) evaluated straight from the impedance formula at a complex point (no polynomials)."""
        M, B, K_u = Ref.lumped(g)
        zs = g.b_s * s + g.k_s
        zw = w.m_w * s**2 + w.b_w * s + w.k_w
        return K_u * zw * zs / ((M * s**2 + B * s) * (zw + zs) + zw * zs)

    @staticmethod
    def G_ss(A: np.ndarray, B: np.ndarray, C: np.ndarray, s: complex) -> complex:
        """``C (sI - A)^-1 B`` at a complex point."""
        A = np.asarray(A, dtype=float)
        n = A.shape[0]
        x = np.linalg.solve(s * np.eye(n) - A, np.asarray(B, dtype=complex).reshape(n))
        return complex(np.asarray(C, dtype=float).reshape(n) @ x)

    @staticmethod
    def G_poly(num: Sequence[float], den: Sequence[float], s: complex) -> complex:
        return complex(np.polyval(num, s) / np.polyval(den, s))

    @staticmethod
    def canonical(num: Sequence[float], den: Sequence[float], lam: Sequence[float]) -> tuple[np.ndarray, np.ndarray]:
        """Closed form of spec §4.1, written from scratch: D monic degree 4, N degree 3."""
        num = np.asarray(num, dtype=float)
        den = np.asarray(den, dtype=float)
        num, den = num / den[0], den / den[0]
        lam = [float(v) for v in lam]
        a = np.empty(4)
        b = np.empty(4)
        a[0] = sum(lam) - den[1]
        b[0] = num[0]
        for i, li in enumerate(lam):
            prod = math.prod(lj - li for j, lj in enumerate(lam) if j != i)
            a[i + 1] = -np.polyval(den, -li) / prod
            b[i + 1] = np.polyval(num, -li) / prod
        return a, b

    @staticmethod
    def canonical_ss(a: Sequence[float], b: Sequence[float], lam: Sequence[float]):
        """The canonical-form state space of spec §4.1, built by hand."""
        A = np.array(
            [
                [a[0], 1.0, 1.0, 1.0],
                [a[1], -lam[0], 0.0, 0.0],
                [a[2], 0.0, -lam[1], 0.0],
                [a[3], 0.0, 0.0, -lam[2]],
            ]
        )
        return A, np.asarray(b, dtype=float), np.array([1.0, 0.0, 0.0, 0.0])

    @staticmethod
    def spec_close(value: float, text: str) -> bool:
        """True if ``value`` rounds to the spec's printed ``text`` (half a unit in its last digit, + 1 %
        slack on that half unit for binary rounding)."""
        ref = float(text)
        mantissa = text.lower().split("e")[0]
        decimals = len(mantissa.split(".")[1]) if "." in mantissa else 0
        exp = int(text.lower().split("e")[1]) if "e" in text.lower() else 0
        half_unit = 0.5 * 10.0 ** (exp - decimals)
        return abs(value - ref) <= 1.01 * half_unit

    @staticmethod
    def match_roots(got: Sequence[complex], want: Sequence[complex], rtol: float) -> None:
        """Assert that two root sets agree (order-free), each root to ``rtol`` relative to its modulus."""
        got = list(np.asarray(got, dtype=complex))
        want = list(np.asarray(want, dtype=complex))
        assert len(got) == len(want), (got, want)
        for w in want:
            k = int(np.argmin([abs(g - w) for g in got]))
            assert abs(got[k] - w) <= rtol * abs(w), (got, want)
            got.pop(k)


@pytest.fixture
def ref() -> type[Ref]:
    return Ref


def random_gripper(rng: np.random.Generator) -> Gripper:
    """A gripper not in the spec: every reference value scaled by a random factor in [0.5, 2]."""

    def f() -> float:
        return float(np.exp(rng.uniform(np.log(0.5), np.log(2.0))))

    return Gripper(
        A_m=1.0 * f(),
        R_a=2.32 * f(),
        k_t=0.0234 * f(),
        k_e=0.0234 * f(),
        J_m=1.13e-6 * f(),
        B_m=float(rng.uniform(0.0, 2e-5)),
        n=10.0 * f(),
        r=0.01 * f(),
        m_r=0.3 * f(),
        b_r=float(rng.uniform(0.0, 10.0)),
        k_s=5e4 * f(),
        b_s=20.0 * f(),
    )


def random_workpiece(rng: np.random.Generator) -> Workpiece:
    """A workpiece not in the spec: k_w log-uniform on [50, 2e4], b_w on [10, 1500], m_w on [0.02, 1]."""
    return Workpiece(
        k_w=float(np.exp(rng.uniform(np.log(50.0), np.log(2e4)))),
        b_w=float(rng.uniform(10.0, 1500.0)),
        m_w=float(np.exp(rng.uniform(np.log(0.02), np.log(1.0)))),
    )


@pytest.fixture
def make_case() -> Callable[[int], tuple[Gripper, Workpiece]]:
    """``seed -> (gripper, workpiece)``; seed 0 keeps the reference gripper with a random workpiece."""

    def make(seed: int) -> tuple[Gripper, Workpiece]:
        rng = np.random.default_rng(1000 + seed)
        g = Gripper() if seed == 0 else random_gripper(rng)
        return g, random_workpiece(rng)

    return make


# Hypothesis profiles for the fuzz suite (tests/test_cli_fuzz.py): "ci" (the default) is bounded for `make test`
# on 2 cores; HYPOTHESIS_PROFILE=long runs many more examples locally. No example database: nothing is written
# into the repository, and every run draws afresh from its seed.
try:
    import os as _os

    from hypothesis import HealthCheck, settings

    _common = dict(database=None, deadline=None, suppress_health_check=[HealthCheck.too_slow],
                   print_blob=True)
    settings.register_profile("ci", max_examples=150, **_common)
    settings.register_profile("long", max_examples=3000, **_common)
    settings.load_profile(_os.environ.get("HYPOTHESIS_PROFILE", "ci"))
except ImportError:  # pragma: no cover - hypothesis is in the test extra
    pass
