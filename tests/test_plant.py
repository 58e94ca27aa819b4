"""The plant of spec §2: matrices, transfer function, poles/zeros, gains, ZOH/FOH discretisation.

Every expected value is computed independently in the test (``ref`` fixture, tests/conftest.py) or is a
number printed in the spec; the code is never compared with its own output.
"""

from __future__ import annotations

import control
import numpy as np
import pytest
import scipy.linalg
import scipy.signal
from scipy.integrate import solve_ivp

from gripforce.errors import ParameterError
from gripforce.params import HARD, SOFT, Gripper, Workpiece
from gripforce.plant import Plant, expm, hold_weights, zoh, zoh_foh

SEEDS = range(8)
# Complex test points for frequency responses: on the imaginary axis from 0.1 to 1e5 rad/s, plus a few
# points off it.
S_POINTS = [1j * w for w in np.logspace(-1, 5, 13)] + [3.0 + 40j, -7.0 + 900j, 250.0, -100.0 + 1e4j]


def _rel(a, b):
    a = np.asarray(a, dtype=complex)
    b = np.asarray(b, dtype=complex)
    return float(np.max(np.abs(a - b)) / np.max(np.abs(b)))


# ------------------------------------------------------------------------------------------ matrices
@pytest.mark.parametrize("seed", SEEDS)
def test_matrices_entry_by_entry(ref, make_case, seed):
    g, w = make_case(seed)
    A, B, C = Plant(gripper=g, workpiece=w).matrices
    A_ref, B_ref, C_ref = ref.matrices(g, w)
    assert A.shape == (4, 4)
    assert B.shape == (4,)
    assert C.shape == (4,)
    np.testing.assert_allclose(A, A_ref, rtol=1e-13, atol=0)
    np.testing.assert_allclose(B, B_ref, rtol=1e-13, atol=0)
    np.testing.assert_allclose(C, C_ref, rtol=1e-13, atol=0)


def test_matrices_reference_soft_values():
    # Hand-evaluated from spec §2–§3: a0 = n^2 J_m + r^2 m_r = 100*1.13e-6 + 1e-4*0.3 = 1.43e-4;
    # a1 = -r^2 k_s/a0 = -5/1.43e-4; a5 = k_s/m_w = 5e5; a6 = -(5e4+500)/0.1; a8 = -(20+100)/0.1;
    # b = A_m r n k_t/(R_a a0) = 0.00234/(2.32*1.43e-4).
    p = Plant(gripper=Gripper(), workpiece=SOFT)
    assert p.A[2, 0] == pytest.approx(-5.0 / 1.43e-4, rel=1e-12)
    assert p.A[3, 0] == pytest.approx(5e5, rel=1e-12)
    assert p.A[3, 1] == pytest.approx(-505000.0, rel=1e-12)
    assert p.A[3, 3] == pytest.approx(-1200.0, rel=1e-12)
    assert p.B[2] == pytest.approx(0.00234 / (2.32 * 1.43e-4), rel=1e-12)
    np.testing.assert_array_equal(p.C, [5e4, -5e4, 20.0, -20.0])


def test_matrices_read_only():
    p = Plant()
    for arr in p.matrices:
        with pytest.raises(ValueError):
            arr[0] = 1.0


def test_default_plant_is_reference_soft():
    p = Plant()
    assert p.gripper == Gripper()
    assert p.workpiece == SOFT


# ------------------------------------------------------------------------------------ transfer fn
@pytest.mark.parametrize("seed", SEEDS)
def test_tf_against_impedance_formula(ref, make_case, seed):
    g, w = make_case(seed)
    num, den = Plant(gripper=g, workpiece=w).tf
    num_ref, den_ref = ref.tf(g, w)
    assert len(num) == 4  # degree-3 numerator (spec §2)
    assert len(den) == 5  # 4th order
    assert den[0] == 1.0  # monic
    np.testing.assert_allclose(num, num_ref, rtol=1e-12, atol=0)
    np.testing.assert_allclose(den, den_ref, rtol=1e-12, atol=0)


@pytest.mark.parametrize("seed", SEEDS)
def test_tf_against_state_space(ref, make_case, seed):
    g, w = make_case(seed)
    num, den = Plant(gripper=g, workpiece=w).tf
    A, B, C = ref.matrices(g, w)
    # Route 1: scipy.signal.ss2tf on the independently built matrices.
    n_ss, d_ss = scipy.signal.ss2tf(A, B.reshape(4, 1), C.reshape(1, 4), np.zeros((1, 1)))
    n_ss = np.trim_zeros(n_ss[0], "f")
    np.testing.assert_allclose(den, d_ss / d_ss[0], rtol=1e-8)
    np.testing.assert_allclose(num, n_ss / d_ss[0], rtol=1e-8)
    # Route 2: C (sI - A)^-1 B at complex points, and the impedance formula evaluated directly.
    for s in S_POINTS:
        G_code = np.polyval(num, s) / np.polyval(den, s)
        assert G_code == pytest.approx(ref.G_ss(A, B, C, s), rel=1e-9)
        assert G_code == pytest.approx(ref.G_impedance(g, w, s), rel=1e-9)


@pytest.mark.parametrize("seed", SEEDS)
def test_python_control_ss2tf_and_poles(ref, make_case, seed):
    g, w = make_case(seed)
    plant = Plant(gripper=g, workpiece=w)
    sys = plant.to_statespace()
    assert isinstance(sys, control.StateSpace)
    assert sys.nstates == 4
    assert (sys.ninputs, sys.noutputs) == (1, 1)
    tf = control.ss2tf(sys)
    n_c = np.trim_zeros(np.asarray(tf.num[0][0], dtype=float), "f")
    d_c = np.asarray(tf.den[0][0], dtype=float)
    num_ref, den_ref = ref.tf(g, w)
    np.testing.assert_allclose(d_c / d_c[0], den_ref, rtol=1e-8)
    np.testing.assert_allclose(n_c / d_c[0], num_ref, rtol=1e-8)
    ref.match_roots(control.poles(sys), np.roots(den_ref), rtol=1e-8)
    ref.match_roots(plant.poles, np.roots(den_ref), rtol=1e-9)
    assert control.dcgain(sys) == pytest.approx(ref.lumped(g)[2], rel=1e-9)


@pytest.mark.parametrize("seed", SEEDS)
def test_zeros_are_sensor_and_workpiece_roots(ref, make_case, seed):
    # spec §2: the zeros are -k_s/b_s and the roots of Z_w = m_w s^2 + b_w s + k_w (quadratic formula).
    g, w = make_case(seed)
    disc = complex(w.b_w**2 - 4 * w.m_w * w.k_w)
    zw_roots = [(-w.b_w + np.sqrt(disc)) / (2 * w.m_w), (-w.b_w - np.sqrt(disc)) / (2 * w.m_w)]
    expected = [-g.k_s / g.b_s, *zw_roots]
    zeros = Plant(gripper=g, workpiece=w).zeros
    ref.match_roots(zeros, expected, rtol=1e-8)
    assert np.all(np.real(zeros) < 0)  # minimum phase


@pytest.mark.parametrize("seed", SEEDS)
def test_poles_stable_and_sorted(make_case, seed):
    g, w = make_case(seed)
    poles = Plant(gripper=g, workpiece=w).poles
    assert len(poles) == 4
    assert np.all(np.real(poles) < 0)  # spec §2: in contact, all poles are stable
    assert np.all(np.diff(np.real(poles)) <= 1e-9 * np.max(np.abs(poles)))  # real part, descending


@pytest.mark.parametrize("seed", SEEDS)
def test_dc_and_hf_gain(ref, make_case, seed):
    g, w = make_case(seed)
    plant = Plant(gripper=g, workpiece=w)
    M, _, K_u = ref.lumped(g)
    # spec §2: G(0) = K_u for every workpiece; C_p B_p = K_u b_s / M.
    assert plant.dc_gain == pytest.approx(K_u, rel=1e-10)
    assert plant.hf_gain == pytest.approx(K_u * g.b_s / M, rel=1e-12)
    assert g.hf_gain == pytest.approx(K_u * g.b_s / M, rel=1e-12)
    num, den = plant.tf
    assert num[-1] / den[-1] == pytest.approx(K_u, rel=1e-12)  # G(0) from the TF
    assert num[0] == pytest.approx(K_u * g.b_s / M, rel=1e-12)  # lim s G(s)
    s = 1e9j
    assert s * ref.G_impedance(g, w, s) == pytest.approx(K_u * g.b_s / M, rel=1e-5)


@pytest.mark.parametrize("seed", SEEDS)
def test_lumped_quantities(ref, make_case, seed):
    g, w = make_case(seed)
    plant = Plant(gripper=g, workpiece=w)
    M, B, K_u = ref.lumped(g)
    assert plant.M == pytest.approx(M, rel=1e-14)
    assert plant.B_lumped == pytest.approx(B, rel=1e-14)
    assert plant.K_u == pytest.approx(K_u, rel=1e-14)
    assert (g.M, g.B, g.K_u) == pytest.approx((M, B, K_u), rel=1e-14)


@pytest.mark.parametrize("seed", SEEDS)
def test_tf_affine_in_workpiece(ref, make_case, seed):
    # spec §2: the unnormalised numerator and denominator are affine in (m_w, b_w, k_w); so the
    # unnormalised polynomial of the average of two workpieces is the average of the polynomials.
    g, w1 = make_case(seed)
    _, w2 = make_case(seed + 100)
    wm = Workpiece(m_w=(w1.m_w + w2.m_w) / 2, b_w=(w1.b_w + w2.b_w) / 2, k_w=(w1.k_w + w2.k_w) / 2)

    def raw(w):
        num, den = Plant(gripper=g, workpiece=w).tf
        lead = ref.lumped(g)[0] * w.m_w  # the leading coefficient of the raw denominator is M m_w
        return num * lead, den * lead

    (n1, d1), (n2, d2), (nm, dm) = raw(w1), raw(w2), raw(wm)
    np.testing.assert_allclose(nm, (n1 + n2) / 2, rtol=1e-11)
    np.testing.assert_allclose(dm, (d1 + d2) / 2, rtol=1e-11)


# ------------------------------------------------------------------------------ spec reference values
def test_spec_derived_values(ref):
    # spec §3 "Derived values": M = 1.43, B = 241, K_u = 10.086, C_p B_p = 141.066.
    plant = Plant(gripper=Gripper(), workpiece=SOFT)
    assert ref.spec_close(plant.M, "1.43")
    assert ref.spec_close(plant.B_lumped, "241")
    assert ref.spec_close(plant.K_u, "10.086")
    assert ref.spec_close(plant.hf_gain, "141.066")
    assert ref.spec_close(Plant(workpiece=HARD).hf_gain, "141.066")  # workpiece-independent


# spec §3 "Poles" and "Zeros", as printed.
SPEC_ROOTS = {
    "soft": (SOFT, ["-1.47", "-254.8", ("-563", "387"), ("-563", "-387")], ["-5.03", "-995", "-2500"]),
    "hard": (HARD, ["-15.0", "-221.4", ("-573", "446"), ("-573", "-446")], ["-52.8", "-947", "-2500"]),
}


def _check_spec_roots(ref, got, printed):
    got = sorted(got, key=lambda z: (round(z.real, 6), z.imag))
    want = []
    for p in printed:
        re, im = (p, "0") if isinstance(p, str) else p
        want.append((re, im))
    want.sort(key=lambda t: (float(t[0]), float(t[1])))
    assert len(got) == len(want)
    for z, (re, im) in zip(got, want, strict=True):
        assert ref.spec_close(z.real, re), (z, re, im)
        assert ref.spec_close(z.imag, im), (z, re, im)


@pytest.mark.parametrize("case", ["soft", "hard"])
def test_spec_poles_and_zeros(ref, case):
    w, poles, zeros = SPEC_ROOTS[case]
    plant = Plant(gripper=Gripper(), workpiece=w)
    _check_spec_roots(ref, plant.poles, poles)
    _check_spec_roots(ref, plant.zeros, zeros)
    # control.poles on the exported state space gives the same printed digits
    _check_spec_roots(ref, control.poles(plant.to_statespace()), poles)


@pytest.mark.parametrize("w", [SOFT, HARD], ids=["soft", "hard"])
def test_spec_dc_gain(ref, w):
    # spec §2: G(0) = K_u = 10.086 N/V (spec §3) for every workpiece.
    assert ref.spec_close(Plant(workpiece=w).dc_gain, "10.086")


def test_summary_keys_and_values(ref):
    plant = Plant(workpiece=HARD)
    s = plant.summary()
    assert set(s) == {"A", "B", "C", "num", "den", "poles", "zeros", "dc_gain", "hf_gain", "M", "B_lumped", "K_u"}
    A, B, C = ref.matrices(Gripper(), HARD)
    np.testing.assert_allclose(s["A"], A, rtol=1e-13)
    np.testing.assert_allclose(s["B"], B, rtol=1e-13)
    np.testing.assert_allclose(s["C"], C, rtol=1e-13)
    ref.match_roots([complex(*p) for p in s["poles"]], np.roots(ref.tf(Gripper(), HARD)[1]), rtol=1e-9)


# ---------------------------------------------------------------------------------- discretisation
def _integrate(A, B, x0, u_of_t, Ts):
    """x(Ts) from x(0) = x0 for dx/dt = A x + B u(t), by an explicit high-order integrator."""
    sol = solve_ivp(lambda t, x: A @ x + B * u_of_t(t), (0.0, Ts), x0, method="DOP853", rtol=1e-12, atol=1e-14)
    assert sol.success
    return sol.y[:, -1]


# ------------------------------------------------------------------------------------------ expm
def test_expm_closed_forms():
    # exp(0) = I; exp(diag(a)) = diag(exp(a)); exp([[0, 1], [0, 0]]) = [[1, 1], [0, 1]] (nilpotent);
    # exp([[0, -w], [w, 0]]) = rotation by w; exp([[a, 1], [0, a]]) = e^a [[1, 1], [0, 1]] (Jordan block).
    np.testing.assert_array_equal(expm(np.zeros((3, 3))), np.eye(3))
    a = np.array([-40.0, -3.0, 0.5, 2.0])
    # e^-40 after 4 squarings: a relative error of a few ulp per squaring
    np.testing.assert_allclose(expm(np.diag(a)), np.diag(np.exp(a)), rtol=2e-14, atol=0)
    np.testing.assert_allclose(expm(np.array([[0.0, 1.0], [0.0, 0.0]])), [[1.0, 1.0], [0.0, 1.0]], rtol=1e-15)
    for w in (0.3, 2.0, 25.0):
        R = expm(np.array([[0.0, -w], [w, 0.0]]))
        np.testing.assert_allclose(R, [[np.cos(w), -np.sin(w)], [np.sin(w), np.cos(w)]], rtol=0, atol=1e-13)
    for aa in (-30.0, -1.0, 4.0):
        jordan = np.exp(aa) * np.array([[1.0, 1.0], [0.0, 1.0]])
        np.testing.assert_allclose(expm(np.array([[aa, 1.0], [0.0, aa]])), jordan, rtol=1e-13, atol=0)


@pytest.mark.parametrize("seed", range(6))
def test_expm_vs_scipy_on_plant_matrices(make_case, seed):
    # The augmented ZOH matrix [[A Ts, B Ts], [0, 0]] of random plants, Ts from 1 us to 10 ms: far from normal
    # (||A Ts|| up to ~1e4), the case the scaling from ||M^k||^(1/k) is there for.
    g, w = make_case(seed)
    p = Plant(gripper=g, workpiece=w)
    for Ts in (1e-6, 1e-4, 1e-3, 1e-2):
        big = np.zeros((5, 5))
        big[:4, :4] = p.A * Ts
        big[:4, 4] = p.B * Ts
        want = scipy.linalg.expm(big)
        got = expm(big)
        assert np.max(np.abs(got - want)) <= 1e-12 * np.max(np.abs(want)), Ts


@pytest.mark.parametrize("Ts", [1e-4, 1e-3, 1e-2])
def test_expm_elementwise_on_a_stiff_plant(Ts):
    # A very stiff, heavily damped workpiece (k_w = 1e6 N/m, b_w = 1e4 N s/m): Ad and Bd have entries many orders
    # of magnitude apart, and each of them must be accurate, not just the largest (scipy as the reference).
    p = Plant(workpiece=Workpiece(m_w=0.1, k_w=1e6, b_w=1e4))
    big = np.zeros((5, 5))
    big[:4, :4] = p.A * Ts
    big[:4, 4] = p.B * Ts
    want = scipy.linalg.expm(big)
    np.testing.assert_allclose(expm(big), want, rtol=1e-11, atol=1e-15 * np.max(np.abs(want)))


def test_expm_vs_scipy_random_and_bad_input():
    rng = np.random.default_rng(5)
    for _ in range(200):
        n = int(rng.integers(1, 8))
        M = rng.standard_normal((n, n)) * 10 ** rng.uniform(-3, 1)
        want = scipy.linalg.expm(M)
        assert np.max(np.abs(expm(M) - want)) <= 1e-12 * np.max(np.abs(want))
    with pytest.raises(ValueError, match="square"):
        expm(np.zeros((2, 3)))
    with pytest.raises(ValueError, match="finite"):
        expm(np.array([[np.nan]]))
    with pytest.raises(ValueError, match="overflow"):  # its powers overflow: an error, not an endless loop
        expm(np.array([[1e40]]))
    with pytest.raises(ValueError, match="overflow"):  # e^800 is beyond double precision
        expm(np.array([[800.0]]))
    with pytest.raises(ValueError, match="real"):
        expm(np.array([[1j]]))


@pytest.mark.parametrize("Ts", [1e-4, 1e-3])
@pytest.mark.parametrize("seed", [0, 3])
def test_discretize_zoh_vs_scipy(ref, make_case, seed, Ts):
    g, w = make_case(seed)
    Ad, Bd = Plant(gripper=g, workpiece=w).discretize(Ts)
    A, B, C = ref.matrices(g, w)
    Ad_s, Bd_s, *_ = scipy.signal.cont2discrete((A, B.reshape(4, 1), C.reshape(1, 4), np.zeros((1, 1))), Ts, "zoh")
    assert Bd.shape == (4,)
    np.testing.assert_allclose(Ad, Ad_s, rtol=1e-10, atol=1e-13 * np.max(np.abs(Ad_s)))
    np.testing.assert_allclose(Bd, Bd_s[:, 0], rtol=1e-10, atol=1e-13 * np.max(np.abs(Bd_s)))


@pytest.mark.parametrize("Ts", [1e-4, 1e-3])
@pytest.mark.parametrize("seed", [0, 3])
def test_discretize_zoh_vs_ode(ref, make_case, seed, Ts):
    g, w = make_case(seed)
    Ad, Bd = Plant(gripper=g, workpiece=w).discretize(Ts)
    A, B, _ = ref.matrices(g, w)
    rng = np.random.default_rng(seed)
    x0 = rng.normal(size=4) * np.array([1e-3, 1e-3, 1e-1, 1e-1])
    u0 = 2.7
    x1 = _integrate(A, B, x0, lambda t: u0, Ts)
    np.testing.assert_allclose(Ad @ x0 + Bd * u0, x1, rtol=1e-8, atol=1e-10 * np.max(np.abs(x1)))


@pytest.mark.parametrize("Ts", [1e-4, 1e-3])
@pytest.mark.parametrize("seed", [0, 5])
def test_zoh_foh_vs_ode(ref, make_case, seed, Ts):
    g, w = make_case(seed)
    A, B, _ = ref.matrices(g, w)
    Ad, G0, G1 = zoh_foh(A, B, Ts)
    rng = np.random.default_rng(10 + seed)
    x0 = rng.normal(size=4) * np.array([1e-3, 1e-3, 1e-1, 1e-1])
    u0, u1 = 1.3, -4.1
    x1 = _integrate(A, B, x0, lambda t: u0 + (u1 - u0) * t / Ts, Ts)
    np.testing.assert_allclose(Ad @ x0 + G0 * u0 + G1 * u1, x1, rtol=1e-8, atol=1e-10 * np.max(np.abs(x1)))
    # The transition matrix is the ZOH one, and G0 + G1 is the ZOH input matrix (constant input u0 = u1).
    Ad_z, Bd_z = Plant(gripper=g, workpiece=w).discretize(Ts)
    np.testing.assert_allclose(Ad, Ad_z, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(G0 + G1, Bd_z, rtol=1e-10, atol=1e-13 * np.max(np.abs(Bd_z)))


def test_zoh_with_matrix_input(ref):
    # zoh() accepts B as a 4x2 matrix: each column discretised like a separate input; shape preserved.
    A, b, _ = ref.matrices(Gripper(), HARD)
    B2 = np.column_stack([b, np.array([0.0, 0.0, 1.0, -2.0])])
    Ts = 5e-4
    Ad, Bd = zoh(A, B2, Ts)
    assert Bd.shape == (4, 2)
    Ad_s, Bd_s, *_ = scipy.signal.cont2discrete((A, B2, np.eye(4), np.zeros((4, 2))), Ts, "zoh")
    np.testing.assert_allclose(Ad, Ad_s, rtol=1e-10, atol=1e-14)
    np.testing.assert_allclose(Bd, Bd_s, rtol=1e-10, atol=1e-14)
    x0 = np.array([1e-4, -2e-4, 3e-2, 1e-2])
    u = np.array([1.0, -0.5])
    x1 = _integrate(A, B2 @ u, x0, lambda t: 1.0, Ts)
    np.testing.assert_allclose(Ad @ x0 + Bd @ u, x1, rtol=1e-8, atol=1e-10 * np.max(np.abs(x1)))


@pytest.mark.parametrize("Ts", [1e-4, 1e-3])
@pytest.mark.parametrize("seed", [0, 6])
def test_hold_weights_vs_ode(ref, make_case, seed, Ts):
    # u(tau) = u0 + (u1 - u0) tau/Ts - c tau (Ts - tau)/2 over one period (plant.hold_weights docstring).
    g, w = make_case(seed)
    A, B, _ = ref.matrices(g, w)
    Ad, G0, G1, Gc = hold_weights(A, B, Ts)
    rng = np.random.default_rng(20 + seed)
    x0 = rng.normal(size=4) * np.array([1e-3, 1e-3, 1e-1, 1e-1])
    u0, u1, c = 0.7, 2.9, 3.0e6 * (1e-4 / Ts) ** 2  # curvature large enough to matter
    x1 = _integrate(A, B, x0, lambda t: u0 + (u1 - u0) * t / Ts - c * t * (Ts - t) / 2, Ts)
    np.testing.assert_allclose(Ad @ x0 + G0 * u0 + G1 * u1 + Gc * c, x1, rtol=1e-8, atol=1e-10 * np.max(np.abs(x1)))
    # with c = 0 it is the first-order hold
    Ad_f, G0_f, G1_f = zoh_foh(A, B, Ts)
    np.testing.assert_allclose(Ad_f, Ad, rtol=1e-13, atol=1e-16)
    np.testing.assert_allclose(G0_f, G0, rtol=1e-12, atol=1e-16)
    np.testing.assert_allclose(G1_f, G1, rtol=1e-12, atol=1e-16)


@pytest.mark.parametrize("Ts", [0.0, -1e-3, float("nan"), float("inf"), "1e-3", None, True])
def test_discretize_rejects_bad_period(Ts):
    # A bool is not a period (the package rejects bools for every parameter, params.check_value).
    with pytest.raises(ParameterError) as info:
        Plant().discretize(Ts)
    assert "Ts" in str(info.value)


def test_plain_and_compiled_expm_are_bit_identical():
    """The first calls of expm run its compiled source as plain Python (no compilation for one simulation); the
    results must be the compiled ones bit for bit, so that nothing depends on which path a call took."""
    import importlib

    E = importlib.import_module("gripforce.plant.expm")  # the module (the package re-exports the function)

    rng = np.random.default_rng(11)
    mats = []
    for _ in range(200):
        g = Gripper(k_s=float(rng.uniform(2e4, 1e5)), b_s=float(rng.uniform(5, 50)))
        w = Workpiece(k_w=float(np.exp(rng.uniform(np.log(100), np.log(1e4)))), b_w=float(rng.uniform(100, 1000)),
                      m_w=float(rng.uniform(0.01, 1)))
        p = Plant(gripper=g, workpiece=w)
        for Ts in (1e-4, 1e-3):
            big = np.zeros((5, 5))
            big[:4, :4] = p.A * Ts
            big[:4, 4] = p.B * Ts
            mats.append(big)
    mats += [rng.normal(size=(n, n)) * 10.0 ** rng.uniform(-3, 1) for n in (1, 2, 3, 6, 8) for _ in range(20)]
    for M in mats:
        assert E._expm_plain(M.copy()).tobytes() == E._expm(M.copy()).tobytes()
