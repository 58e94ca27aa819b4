"""The three estimators (spec §4): observer identity, discretisation order, identification accuracy.

Where the references come from:
- the plant matrices, transfer function and true canonical parameters are the independent implementations
  in tests/conftest.py (``Ref``, typed in again from the spec), never gripforce's plant.py / canonical.py;
- the plant trajectory and the exact filter values are computed here with ``scipy.linalg.expm`` of the
  (augmented) continuous system: u is held between samples, so the sampled response is exact;
- the thresholds (1e-4 for rls, 0.1 % and 1 % for physical, "3 s" for the paper's law) are the issue's
  acceptance criteria (issue #3), the expected orders (4 for the corrected hold, 2 for the plain first-order
  hold) come from the hold's design (estimators/bank.py docstring; spec §4.3 "Discretisation bias").
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import scipy.linalg

from gripforce.canonical import tf_from_canonical, workpiece_from_tf
from gripforce.estimators import Estimator, PaperConfig, PhysicalConfig, build_estimator
from gripforce.identify import _time_to_tol, identify, workpieces_from_thetas
from gripforce.params import HARD, SOFT, Gripper, Workpiece
from gripforce.simulate import Protocol, Scenario, Sensor, SimulationConfig, simulate_batch

LAM = np.array([200.0, 5.0, 50.0, 500.0])  # lambda_1..4, spec §4.1 defaults
F_HZ = (0.7, 2.3, 6.1, 15.7, 41.0, 107.0)  # spec §6


def multisine_ref(t: np.ndarray) -> np.ndarray:
    """Spec §6 identification input, typed in again."""
    return 0.5 + 0.12 * sum(np.sin(2 * np.pi * f * t + 0.9 * k**2) for k, f in enumerate(F_HZ))


def exact_zoh(A: np.ndarray, B: np.ndarray, Ts: float) -> tuple[np.ndarray, np.ndarray]:
    n = A.shape[0]
    big = np.zeros((n + 1, n + 1))
    big[:n, :n] = A * Ts
    big[:n, n] = B * Ts
    e = scipy.linalg.expm(big)
    return e[:n, :n], e[:n, n]


def theta_true(ref, wp: Workpiece, g: Gripper | None = None) -> np.ndarray:
    a, b = ref.canonical(*ref.tf(g or Gripper(), wp), LAM[1:])
    return np.concatenate([a, b])


def filtered_plant(ref, wp: Workpiece, Ts: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Plant augmented with v_j = y/(s + lambda_j), j = 1..4: exact ZOH matrices and the output row C_p."""
    A, B, C = ref.matrices(Gripper(), wp)
    Aa = np.zeros((8, 8))
    Aa[:4, :4] = A
    for j in range(4):
        Aa[4 + j, :4] = C
        Aa[4 + j, 4 + j] = -LAM[j]
    Ad, Bd = exact_zoh(Aa, np.concatenate([B, np.zeros(4)]), Ts)
    return Ad, Bd, C


def run_filters(ref, Ts: float, T: float, *, foh: bool = False, wp: Workpiece = SOFT) -> tuple[np.ndarray, ...]:
    """Estimator filter states against the exact continuous filters of the true y, sample by sample."""
    Ad, Bd, C = filtered_plant(ref, wp, Ts)
    spec = build_estimator("rls", sample_period_s=Ts)
    if foh:
        ep = spec.params.copy()
        ep["gc"] = 0.0  # no curvature correction: plain first-order hold on y
        spec = dataclasses.replace(spec, params=ep)
    est = Estimator(spec)
    n = int(round(T / Ts))
    u = multisine_ref(np.arange(n) * Ts)
    phi = np.exp(-LAM * Ts)
    # exact w_j = u/(s + lambda_j) under ZOH u, computed from the scalar closed form
    h = (1.0 - phi) / LAM
    x = np.zeros(8)
    w = np.zeros(4)
    ev = np.empty((n, 4))
    ew = np.empty((n, 4))
    v_scale = np.empty((n, 4))
    for k in range(n):
        est.update(float(C @ x[:4]), u[k], adapt=False)
        ev[k] = est.output["v"][0] - x[4:]
        ew[k] = est.output["w"][0] - w
        v_scale[k] = np.abs(x[4:])
        x = Ad @ x + Bd * u[k]
        w = phi * w + h * u[k]
    return ev, ew, v_scale, phi


# ----------------------------------------------------------------------------------- observer identity
def similarity_to_canonical(ref, wp: Workpiece) -> np.ndarray:
    """T with x_c = T x_p: T = O_c^-1 O_p (observability matrices of the plant and the canonical form)."""
    A, B, C = ref.matrices(Gripper(), wp)
    th = theta_true(ref, wp)
    Ac, Bc, Cc = ref.canonical_ss(th[:4], th[4:], LAM[1:])
    Op = np.vstack([C @ np.linalg.matrix_power(A, i) for i in range(4)])
    Oc = np.vstack([Cc @ np.linalg.matrix_power(Ac, i) for i in range(4)])
    T = np.linalg.solve(Oc, Op)
    # the transform maps the plant onto the canonical realisation (checks the reference itself)
    np.testing.assert_allclose(T @ A @ np.linalg.inv(T), Ac, rtol=1e-6, atol=1e-6 * np.abs(Ac).max())
    np.testing.assert_allclose(T @ B, Bc, rtol=1e-6, atol=1e-9 * np.abs(Bc).max())
    return T


@pytest.mark.parametrize("wp", [SOFT, HARD], ids=["soft", "hard"])
def test_observer_identity_decays_like_exp_lambda(ref, wp):
    """Spec §4.2: with any thetahat(t), xhat_i - x_i - phi_i v_i - varphi_i w_i = eps_i(0) exp(-lambda_i t)."""
    Ts = 1e-4
    T = similarity_to_canonical(ref, wp)
    A, B, C = ref.matrices(Gripper(), wp)
    Ad, Bd = exact_zoh(A, B, Ts)
    th = theta_true(ref, wp)
    est = Estimator.create("paper", sample_period_s=Ts)
    x_hat0 = np.array([2.0, 3000.0, -2000.0, 1500.0])  # nonzero initial estimate; the plant starts at rest
    est.reset(x_hat0=x_hat0)
    n = 3000  # 0.3 s: eps_2 (lambda = 5) is still large, eps_4 (lambda = 500) long gone
    u = multisine_ref(np.arange(n) * Ts)
    xp = np.zeros(4)
    worst = np.zeros(3)
    scale = np.zeros(3)
    theta_moved = 0.0
    for k in range(n):
        est.update(float(C @ xp), u[k])
        xc = T @ xp  # true canonical state (x_c(0) = 0, so eps_i(0) = xhat_i(0))
        xh = est.x_hat
        th_hat = est.theta
        v = est.output["v"][0]
        w = est.output["w"][0]
        resid = xh[1:] - xc[1:] - (th_hat[1:4] - th[1:4]) * v[1:] - (th_hat[5:] - th[5:]) * w[1:]
        expect = x_hat0[1:] * np.exp(-LAM[1:] * k * Ts)
        worst = np.maximum(worst, np.abs(resid - expect))
        scale = np.maximum(scale, np.abs(xc[1:]))
        theta_moved = max(theta_moved, float(np.max(np.abs(th_hat - est.built.params["thnom"][0])
                                                    / np.abs(th))))
        xp = Ad @ xp + Bd * u[k]
    assert theta_moved > 0.01  # the estimate really adapted (the identity must hold for any thetahat)
    # The only discrepancy left is abar_i (v_i - v_i,exact): the filters' discretisation error (mostly the
    # O(Ts^3) start-up transient, see below), about 1e-7 of the signals; measured <= 2.5e-3 here.
    assert np.all(worst <= 1e-6 * (scale + np.abs(x_hat0[1:]))), (worst, scale)


# ----------------------------------------------------------------------------------- discretisation order
def _accumulated(ev: np.ndarray, phi: np.ndarray, k0: int) -> float:
    """Error accumulated after sample k0: e_k - phi^(k-k0) e_k0 (removes the propagated start-up error)."""
    k = np.arange(ev.shape[0] - k0)[:, None]
    return float(np.max(np.abs(ev[k0:] - phi[None, :] ** k * ev[k0][None, :]), axis=0).max())


def test_filter_bank_corrected_hold_is_fourth_order(ref):
    errs = {}
    for Ts in (4e-4, 2e-4, 1e-4):
        ev, ew, v_scale, phi = run_filters(ref, Ts, 0.6)
        k0 = int(round(0.3 / Ts))
        errs[Ts] = _accumulated(ev, phi, k0)
        # the input filters are exact (ZOH input): rounding only
        assert np.abs(ew).max() <= 1e-12 * max(1.0, np.abs(ev).max() + 1.0)
        assert np.abs(ev).max() <= 1e-5 * v_scale.max()
    orders = [np.log2(errs[4e-4] / errs[2e-4]), np.log2(errs[2e-4] / errs[1e-4])]
    assert all(3.6 <= p <= 4.4 for p in orders), (errs, orders)


def test_filter_bank_plain_foh_is_second_order(ref):
    errs = {}
    for Ts in (4e-4, 2e-4, 1e-4):
        ev, _, _, phi = run_filters(ref, Ts, 0.6, foh=True)
        errs[Ts] = _accumulated(ev, phi, int(round(0.3 / Ts)))
    orders = [np.log2(errs[4e-4] / errs[2e-4]), np.log2(errs[2e-4] / errs[1e-4])]
    assert all(1.8 <= p <= 2.2 for p in orders), (errs, orders)


def test_filter_bank_startup_transient_is_third_order(ref):
    """Documented limitation: the first interval has no curvature estimate (only two samples exist), which
    leaves an O(Ts^3) error that then decays like exp(-lambda_j t). For lambda_2 = 5 1/s it dominates the
    whole-run error, so the whole-run order of v_2 is 3, not 4."""
    errs = {}
    for Ts in (2e-4, 1e-4):
        ev, _, _, _ = run_filters(ref, Ts, 0.3)
        errs[Ts] = np.abs(ev[:, 1]).max()
    order = np.log2(errs[2e-4] / errs[1e-4])
    assert 2.7 <= order <= 3.3, (errs, order)


def _rls_bias(ref, Ts: float, T: float, foh: bool, wp: Workpiece = SOFT) -> float:
    A, B, C = ref.matrices(Gripper(), wp)
    Ad, Bd = exact_zoh(A, B, Ts)
    spec = build_estimator("rls", sample_period_s=Ts)
    if foh:
        ep = spec.params.copy()
        ep["gc"] = 0.0
        spec = dataclasses.replace(spec, params=ep)
    est = Estimator(spec)
    n = int(round(T / Ts))
    u = multisine_ref(np.arange(n) * Ts)
    x = np.zeros(4)
    for k in range(n):
        est.update(float(C @ x), u[k])
        x = Ad @ x + Bd * u[k]
    th = theta_true(ref, wp)
    return float(np.max(np.abs(est.theta - th) / np.abs(th)))


def test_rls_bias_shrinks_with_ts(ref):
    """Noise-free RLS after 4 s (converged): the bias is the discretisation error of the filter bank.

    Measured: corrected hold 1.4e-3 at Ts = 4e-4 and 9.8e-5 at 2e-4 (order 3.9); plain FOH 7.2e-2 and 1.8e-2
    (order 2.0). Spec §4.3 reports ~10 % for a zero-order hold on y at Ts = 1e-4.
    """
    cor = [_rls_bias(ref, Ts, 4.0, False) for Ts in (4e-4, 2e-4)]
    foh = [_rls_bias(ref, Ts, 4.0, True) for Ts in (4e-4, 2e-4)]
    assert cor[1] < 2e-4
    assert np.log2(cor[0] / cor[1]) >= 3.3, cor
    assert 1.8 <= np.log2(foh[0] / foh[1]) <= 2.2, foh
    assert foh[1] > 50 * cor[1]


# ----------------------------------------------------------------------------------- identification
@pytest.mark.parametrize("wp", [SOFT, HARD], ids=["soft", "hard"])
def test_rls_noise_free_within_1e_4_in_1s(ref, wp):
    res = identify(estimator="rls", workpiece=wp, duration_s=1.0)
    th = theta_true(ref, wp)
    assert not res.diverged
    err = float(np.max(np.abs(res.theta_hat - th) / np.abs(th)))
    assert err < 1e-4, err  # measured: soft 1.2e-5, hard 9.6e-5 (the weakest direction converges like 1/t)
    assert res.theta_rel_error == pytest.approx(err, rel=1e-6)


@pytest.mark.parametrize("wp", [SOFT, HARD], ids=["soft", "hard"])
def test_physical_noise_free_within_0p1pct_in_1s(wp):
    res = identify(estimator="physical", workpiece=wp, duration_s=1.0)
    _, b_w, k_w = res.workpiece_hat
    assert abs(k_w / wp.k_w - 1) < 1e-3 and abs(b_w / wp.b_w - 1) < 1e-3, (k_w, b_w)
    t1 = res.time_to_1pct_s
    assert t1 is not None and t1 < 0.2  # measured ~0.03 s noise-free
    assert res.converged


def test_physical_with_noise_whole_box_one_batch():
    """0.01 N RMS noise, 5x5 grid over the known box (paper §2, spec §3), one compiled simulate_batch call."""
    ks = np.geomspace(100.0, 1e4, 5)
    bs = np.geomspace(100.0, 1000.0, 5)
    wps = [Workpiece(k_w=float(k), b_w=float(b)) for k in ks for b in bs]
    # 1 s of open-loop excitation, estimator adapting, no force phase: an identification-only run.
    proto = Protocol(identification_s=1.0, force_phase_s=0.0)
    scs = [Scenario(controller="vss", estimator="physical", workpiece=w, protocol=proto,
                    sensor=Sensor(noise_std_N=0.01, seed=0)) for w in wps]
    batch = simulate_batch(scs)
    k_err = np.abs(batch.estimates["workpiece"][:, 2] / np.array([w.k_w for w in wps]) - 1)
    b_err = np.abs(batch.estimates["workpiece"][:, 1] / np.array([w.b_w for w in wps]) - 1)
    assert np.all(batch.termination == 0)
    assert k_err.max() < 0.01 and b_err.max() < 0.01, (k_err.max(), b_err.max())


def test_paper_law_reduces_e1_but_theta_does_not_converge_in_3s(ref):
    """The paper's gradient law (20): e1 drops by orders of magnitude, thetahat stalls (spec §4.3)."""
    adapt = identify(estimator="paper", workpiece=SOFT, duration_s=3.0)
    # The same observer with (almost) no adaptation: e1 of the nominal initial model.
    frozen = identify(estimator="paper", workpiece=SOFT, duration_s=3.0,
                      estimator_config=PaperConfig(gamma=1e-12))
    n = adapt.signals["e1_N"].shape[0]

    def rms(x: np.ndarray) -> float:
        return float(np.sqrt(np.mean(x[2 * n // 3:] ** 2)))

    ratio = rms(frozen.signals["e1_N"]) / rms(adapt.signals["e1_N"])
    assert not adapt.diverged
    assert ratio > 100, ratio  # measured ~900 with the default gamma = 1000
    th = theta_true(ref, SOFT)
    err = float(np.max(np.abs(adapt.theta_hat - th) / np.abs(th)))
    assert err > 1.0, err  # measured ~170: no convergence in 3 s (the regressor's condition number is ~1e8)
    assert not adapt.converged


def test_paper_default_gain_does_not_diverge_on_box_corners():
    proto = Protocol(identification_s=2.0, force_phase_s=0.0)
    corners = [Workpiece(k_w=k, b_w=b) for k in (100.0, 1e4) for b in (100.0, 1000.0)]
    scs = [Scenario(controller="vss", estimator="paper", workpiece=w, protocol=proto,
                    sensor=Sensor(noise_std_N=0.01)) for w in corners]
    batch = simulate_batch(scs)
    assert np.all(batch.termination == 0)
    assert np.all(np.isfinite(batch.estimates["theta"]))


def test_divergence_is_reported_not_printed():
    res = identify(estimator="paper", estimator_config=PaperConfig(gamma=1e9), duration_s=0.2)
    assert res.diverged
    s = res.summary()
    assert s["diverged"] is True and s["converged"] is False
    assert s["theta_rel_error"] is None and s["time_to_1pct_s"] is None
    assert s["a"] == [None] * 4 and s["b"] == [None] * 4


def test_determinism_bit_identical():
    kw = dict(estimator="physical", workpiece=HARD, duration_s=0.5, noise_std_N=0.01, seed=7)
    r1, r2 = identify(**kw), identify(**kw)
    for name, sig in r1.signals.items():
        assert np.array_equal(sig, r2.signals[name], equal_nan=True), name
    assert r1.summary() == r2.summary()
    r3 = identify(**{**kw, "seed": 8})
    assert not np.array_equal(r1.signals["y_meas_N"], r3.signals["y_meas_N"])


def test_workpieces_from_thetas_matches_library_scalar_path(ref):
    g = Gripper()
    rng = np.random.default_rng(3)
    rows = []
    for wp in (SOFT, HARD, Workpiece(k_w=2000.0, b_w=700.0, m_w=0.3)):
        th = theta_true(ref, wp)
        rows.append(th)
        rows.append(th * (1 + 1e-3 * rng.standard_normal(8)))
    got = workpieces_from_thetas(np.array(rows), g, tuple(LAM[1:]))
    for th, row in zip(rows, got, strict=True):
        w = workpiece_from_tf(*tf_from_canonical(th[:4], th[4:], LAM[1:]), g)
        np.testing.assert_allclose(row, [w.m_w, w.b_w, w.k_w], rtol=1e-8)
    np.testing.assert_allclose(got[0], [SOFT.m_w, SOFT.b_w, SOFT.k_w], rtol=1e-8)
    assert np.all(np.isnan(workpieces_from_thetas(np.full((1, 8), np.nan), g, tuple(LAM[1:]))))


def test_time_to_tol_definition():
    Ts = 0.5
    assert _time_to_tol(np.array([0.5, 0.02, 0.001, 0.001]), Ts) == 1.0  # last violation at k = 1 -> t_2
    assert _time_to_tol(np.array([0.001, 0.001]), Ts) == 0.0
    assert _time_to_tol(np.array([0.001, 0.5]), Ts) is None
    assert _time_to_tol(np.array([0.001, np.nan, 0.001]), Ts) == 1.0


def test_result_dataframe_and_library_errors():
    res = identify(estimator="rls", duration_s=0.05)
    df = res.to_dataframe()
    assert len(df) == 500 and df.index[1] == pytest.approx(1e-4)
    for col in ("y_meas_N", "u_V", "e1_N", "k_w_tracked_N_per_m", "k_w_rel_error", "theta_rel_error"):
        assert col in df.columns
    assert df["theta_rel_error"].iloc[-1] == pytest.approx(res.theta_rel_error, rel=1e-12)
    from gripforce.errors import ConfigError, ParameterError

    with pytest.raises(ParameterError):
        identify(duration_s=0.0)
    with pytest.raises(ParameterError):
        identify(duration_s=1e-4, sample_period_s=1e-3)
    with pytest.raises(ParameterError):
        identify(duration_s=0.01, excitation=np.zeros(5))
    with pytest.raises(ConfigError):
        identify(excitation="chirp")


def test_physical_identifies_through_the_armature_lag():
    """With L_a = 0.24 mH (spec §3) the regression takes the lagged input and ``M - tau_e B_e`` (physical.py).

    Reference values: the simulated workpieces themselves (m_w = 0.1 kg; two viscous corners of the box and three
    points inside it). Noise-free, 1 s of the reference multisine on the hybrid plant (the armature current a
    state, propagated exactly). Measured: m_w within 0.32 %, b_w and k_w within 2.1e-5 (inside the box). With
    ``armature_lag = False`` (the paper's regression) the same data put m_w on its lower bound (0.01 kg) wherever
    b_w >= 700 N*s/m, so the check can fail.
    """
    grip = Gripper(L_a=0.24e-3)
    wps = [Workpiece(m_w=0.1, k_w=k, b_w=b)
           for k, b in ((100.0, 1000.0), (1e4, 1000.0), (2000.0, 700.0), (150.0, 900.0), (500.0, 100.0))]
    proto = Protocol(identification_s=1.0, force_phase_s=0.0)

    def estimates(lag: bool) -> np.ndarray:
        scs = [Scenario(controller="vss", estimator="physical", workpiece=w, gripper=grip, protocol=proto,
                        estimator_config=PhysicalConfig(armature_lag=lag), simulation=SimulationConfig(plant="hybrid"))
               for w in wps]
        batch = simulate_batch(scs)
        assert np.all(batch.termination == 0)
        return batch.estimates["workpiece"]

    true = np.array([[w.m_w, w.b_w, w.k_w] for w in wps])
    rel = np.abs(estimates(True) / true - 1.0)
    assert rel[:, 0].max() < 0.01 and rel[:, 1:].max() < 1e-4, rel
    blind = estimates(False)
    assert np.all(blind[:4, 0] == 0.01), blind  # b_w >= 700: m_w pinned at the projection bound
