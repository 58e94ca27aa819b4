"""The observer canonical form of spec §4.1 and the maps TF <-> theta <-> workpiece.

Expected values come from the spec's §4.1 table or from the independent implementation in
tests/conftest.py (``ref``), never from gripforce's own output.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from gripforce.canonical import (
    DEFAULT_LAMBDAS,
    canonical_from_tf,
    canonical_from_tf_solve,
    canonical_from_workpiece,
    canonical_matrices,
    check_lambdas,
    tf_from_canonical,
    workpiece_from_tf,
)
from gripforce.errors import ParameterError
from gripforce.params import HARD, SOFT, Gripper
from gripforce.plant import Plant

SEEDS = range(8)
LAMBDA_SETS = [(5.0, 50.0, 500.0), (3.0, 30.0, 300.0), (1000.0, 7.0, 90.0), (12.5, 13.0, 2000.0)]
S_POINTS = [1j * w for w in np.logspace(-1, 5, 13)] + [3.0 + 40j, -7.0 + 900j, 250.0, -100.0 + 1e4j]

# spec §4.1 table, default lambdas (5, 50, 500).
SPEC_TABLE = {
    "soft": (
        SOFT,
        ["-827.53", "18280.1", "-202899.0", "-84555.5"],
        ["141.066", "395.0", "725357", "-310313"],
    ),
    "hard": (
        HARD,
        ["-827.53", "-50563.1", "-139924.4", "-123686.8"],
        ["141.066", "711424", "-42668", "-253317"],
    ),
}


def test_default_lambdas():
    # spec §4.1: (lambda2, lambda3, lambda4) = (5, 50, 500) 1/s.
    assert tuple(DEFAULT_LAMBDAS) == (5.0, 50.0, 500.0)


@pytest.mark.parametrize("case", ["soft", "hard"])
@pytest.mark.parametrize("method", [canonical_from_tf, canonical_from_tf_solve], ids=["closed", "solve"])
def test_spec_table(ref, case, method):
    w, a_txt, b_txt = SPEC_TABLE[case]
    a, b = method(*Plant(gripper=Gripper(), workpiece=w).tf)
    for got, txt in zip(a, a_txt, strict=True):
        assert ref.spec_close(got, txt), (got, txt)
    for got, txt in zip(b, b_txt, strict=True):
        assert ref.spec_close(got, txt), (got, txt)


@pytest.mark.parametrize("case", ["soft", "hard"])
def test_spec_table_from_workpiece(ref, case):
    w, a_txt, b_txt = SPEC_TABLE[case]
    a, b = canonical_from_workpiece(Gripper(), w)
    assert all(ref.spec_close(x, t) for x, t in zip(a, a_txt, strict=True))
    assert all(ref.spec_close(x, t) for x, t in zip(b, b_txt, strict=True))


@pytest.mark.parametrize("lam", LAMBDA_SETS)
@pytest.mark.parametrize("seed", SEEDS)
def test_closed_form_vs_independent_and_solve(ref, make_case, seed, lam):
    g, w = make_case(seed)
    num, den = ref.tf(g, w)
    a_ref, b_ref = ref.canonical(num, den, lam)
    a_c, b_c = canonical_from_tf(num, den, lam)
    a_s, b_s = canonical_from_tf_solve(num, den, lam)
    np.testing.assert_allclose(a_c, a_ref, rtol=1e-11)
    np.testing.assert_allclose(b_c, b_ref, rtol=1e-11)
    np.testing.assert_allclose(a_s, a_c, rtol=1e-8)
    np.testing.assert_allclose(b_s, b_c, rtol=1e-8)
    # canonical_from_workpiece is the same map applied to the plant
    a_w, b_w = canonical_from_workpiece(g, w, lam)
    np.testing.assert_allclose(a_w, a_ref, rtol=1e-11)
    np.testing.assert_allclose(b_w, b_ref, rtol=1e-11)
    # b1 is the Markov parameter C_p B_p = K_u b_s / M (spec §2)
    M, _, K_u = ref.lumped(g)
    assert b_c[0] == pytest.approx(K_u * g.b_s / M, rel=1e-12)


def test_unnormalised_and_short_tf_inputs(ref):
    num, den = ref.tf(Gripper(), HARD)
    a0, b0 = ref.canonical(num, den, DEFAULT_LAMBDAS)
    # scaling num and den together changes nothing
    for method in (canonical_from_tf, canonical_from_tf_solve):
        a, b = method(7.5 * num, 7.5 * den)
        np.testing.assert_allclose(a, a0, rtol=1e-9)
        np.testing.assert_allclose(b, b0, rtol=1e-9)
    # a numerator of lower degree is zero-padded on the left (b1 = n3 = 0)
    num2 = np.array([1.0, 2e3, 1e5])
    a, b = canonical_from_tf(num2, den)
    a_r, b_r = ref.canonical(np.concatenate([[0.0], num2]), den, DEFAULT_LAMBDAS)
    assert b[0] == 0.0
    np.testing.assert_allclose(b, b_r, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(a, a_r, rtol=1e-12)


@pytest.mark.parametrize("lam", LAMBDA_SETS)
@pytest.mark.parametrize("seed", SEEDS)
def test_canonical_state_space_has_plant_tf(ref, make_case, seed, lam):
    g, w = make_case(seed)
    a, b = canonical_from_tf(*Plant(gripper=g, workpiece=w).tf, lam)
    Ac, Bc, Cc = canonical_matrices(a, b, lam)
    # structure of spec §4.1
    A_hand, B_hand, C_hand = ref.canonical_ss(a, b, lam)
    np.testing.assert_array_equal(Ac, A_hand)
    np.testing.assert_array_equal(Bc, B_hand)
    np.testing.assert_array_equal(Cc, C_hand)
    # frequency response: canonical realisation vs the plant's physical state space vs the impedance formula
    Ap, Bp, Cp = ref.matrices(g, w)
    for s in S_POINTS:
        G_can = ref.G_ss(Ac, Bc, Cc, s)
        assert G_can == pytest.approx(ref.G_ss(Ap, Bp, Cp, s), rel=1e-8)
        assert G_can == pytest.approx(ref.G_impedance(g, w, s), rel=1e-8)
    # the canonical A has the plant's poles
    ref.match_roots(np.linalg.eigvals(Ac), np.roots(ref.tf(g, w)[1]), rtol=1e-8)


@pytest.mark.parametrize("lam", LAMBDA_SETS)
@pytest.mark.parametrize("seed", SEEDS)
def test_round_trip_theta_tf_theta(ref, make_case, seed, lam):
    g, w = make_case(seed)
    num_ref, den_ref = ref.tf(g, w)
    a0, b0 = ref.canonical(num_ref, den_ref, lam)
    num, den = tf_from_canonical(a0, b0, lam)
    assert len(num) == 4 and len(den) == 5 and den[0] == 1.0
    # theta -> TF gives back the plant TF
    np.testing.assert_allclose(num, num_ref, rtol=1e-9)
    np.testing.assert_allclose(den, den_ref, rtol=1e-9)
    # theta -> TF -> theta, 1e-9 relative, componentwise
    a1, b1 = canonical_from_tf(num, den, lam)
    np.testing.assert_allclose(a1, a0, rtol=1e-9, atol=0)
    np.testing.assert_allclose(b1, b0, rtol=1e-9, atol=0)
    a2, b2 = canonical_from_tf_solve(num, den, lam)
    np.testing.assert_allclose(a2, a0, rtol=1e-9, atol=0)
    np.testing.assert_allclose(b2, b0, rtol=1e-9, atol=0)


@pytest.mark.parametrize("seed", [*SEEDS, 100, 101, 102, 103])
def test_workpiece_recovery(ref, make_case, seed):
    g, w = make_case(seed)
    num, den = ref.tf(g, w)
    got = workpiece_from_tf(num, den, g)
    assert got.m_w == pytest.approx(w.m_w, rel=1e-9)
    assert got.b_w == pytest.approx(w.b_w, rel=1e-9)
    assert got.k_w == pytest.approx(w.k_w, rel=1e-9)
    # also from the canonical parameters, via tf_from_canonical, and from an unnormalised TF
    a, b = ref.canonical(num, den, (3.0, 30.0, 300.0))
    got2 = workpiece_from_tf(*tf_from_canonical(a, b, (3.0, 30.0, 300.0)), g)
    assert (got2.m_w, got2.b_w, got2.k_w) == pytest.approx((w.m_w, w.b_w, w.k_w), rel=1e-8)
    num_raw, den_raw = ref.tf_raw(g, w)
    got3 = workpiece_from_tf(num_raw, den_raw, g)
    assert (got3.m_w, got3.b_w, got3.k_w) == pytest.approx((w.m_w, w.b_w, w.k_w), rel=1e-9)


@pytest.mark.parametrize("case", ["soft", "hard"])
def test_workpiece_recovery_spec_cases(ref, case):
    w = SOFT if case == "soft" else HARD
    got = workpiece_from_tf(*ref.tf(Gripper(), w), Gripper())
    assert (got.m_w, got.b_w, got.k_w) == pytest.approx((w.m_w, w.b_w, w.k_w), rel=1e-9)


@pytest.mark.parametrize(
    "lam",
    [
        (5.0, 5.0, 500.0),  # not distinct
        (0.0, 50.0, 500.0),  # not positive
        (-5.0, 50.0, 500.0),
        (math.nan, 50.0, 500.0),
        (math.inf, 50.0, 500.0),
        (5.0, 50.0),  # wrong count
        (5.0, 50.0, 500.0, 5000.0),
        ("a", "b", "c"),
    ],
)
def test_bad_lambdas_rejected(lam):
    with pytest.raises(ParameterError) as info:
        check_lambdas(lam)
    assert "lambdas" in str(info.value)
    num, den = Plant().tf
    for f in (canonical_from_tf, canonical_from_tf_solve):
        with pytest.raises(ParameterError):
            f(num, den, lam)
    with pytest.raises(ParameterError):
        tf_from_canonical(np.ones(4), np.ones(4), lam)


def test_good_lambdas_accepted():
    lam = check_lambdas([3, 30.0, 300])
    np.testing.assert_array_equal(lam, [3.0, 30.0, 300.0])


@pytest.mark.parametrize(
    ("num", "den"),
    [
        ([1.0, 2.0], [1.0, 2.0, 3.0]),  # denominator not of degree 4
        ([1.0, 2.0, 3.0, 4.0, 5.0], [1.0, 2.0, 3.0, 4.0, 5.0]),  # numerator degree 4
        ([1.0, 2.0], [0.0, 1.0, 2.0, 3.0, 4.0]),  # zero leading coefficient
        ([math.nan, 2.0], [1.0, 1.0, 2.0, 3.0, 4.0]),
        ([1.0, 2.0], [1.0, math.inf, 2.0, 3.0, 4.0]),
    ],
)
def test_bad_tf_rejected(num, den):
    for f in (canonical_from_tf, canonical_from_tf_solve):
        with pytest.raises(ParameterError):
            f(num, den)
    with pytest.raises(ParameterError):
        workpiece_from_tf(num, den, Gripper())


def test_canonical_from_tf_runs_the_compiled_source_bit_for_bit():
    """canonical_from_tf runs the closed form's compiled source as plain Python: the compiled call gives the same
    bits (the estimators evaluate the compiled one inside their step)."""
    import numpy as np

    from gripforce.canonical import canonical_closed_form_at, canonical_from_tf

    rng = np.random.default_rng(2)
    for _ in range(500):
        num = rng.normal(size=4) * 10.0 ** rng.uniform(-2, 6, size=4)
        den = np.concatenate([[1.0], rng.uniform(1, 1e3, size=4) ** rng.uniform(1, 2.5, size=4)])
        lam = np.sort(rng.uniform(1, 1e3, size=3))
        a, b = canonical_from_tf(num, den, lam)
        out = np.empty(8)
        canonical_closed_form_at(num, 0, den, 0, lam, 0, out, 0, 4)
        assert np.concatenate([a, b]).tobytes() == out.tobytes()
