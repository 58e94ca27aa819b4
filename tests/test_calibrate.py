"""Gripper calibration from logs (issue #15 item 3): models, round trips, identifiability, excitation, CLI.

Synthetic logs come from tests/calib_reference.py: plants typed in again from spec §2/§8 in physical
parameters and simulated by scipy (``cont2discrete`` + ``dlsim``), which ``solve_ivp`` confirms; one test uses
gripforce's own simulator instead. The fit shares no model code with either generator.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

import calib_reference as ref
from gripforce.calibration import CalibrationProblem, calibrate
from gripforce.calibration.excitation import calibration_excitation, mls, write_excitation
from gripforce.calibration.model import contact_model, free_model, ljung_box
from gripforce.cli import main
from gripforce.errors import ConfigError
from gripforce.logs import Log, write_log
from gripforce.params import HARD, Gripper, Workpiece

TS = 1e-4
DURATION = 2.0
NOISE_N = 0.01
ENCODER_NOISE_M = 1e-6
# Reference objects as docs/calibration.md recommends (heavy or lightly damped; see the study there).
REFERENCES = (Workpiece(k_w=2000.0, b_w=50.0, m_w=0.5), HARD, Workpiece(k_w=1e4, b_w=100.0, m_w=0.5))
U_CONTACT = calibration_excitation(TS, DURATION)[0]
U_FREE = calibration_excitation(TS, DURATION, experiment="free")[0]


def contact_log(g: Gripper, w: Workpiece, rng: np.random.Generator, L_a: float = 0.0, **kw) -> Log:
    A, B, C = ref.contact(g, w, L_a)
    y = ref.simulate(A, B, C, U_CONTACT, TS, ref.at_rest(A, B, U_CONTACT[0]))
    return Log.from_samples(u_V=U_CONTACT, force_N=y + NOISE_N * rng.standard_normal(y.size), sample_period_s=TS,
                            source="contact.csv", **kw)


def free_log(g: Gripper, rng: np.random.Generator, L_a: float = 0.0) -> Log:
    A, B, C = ref.free(g, L_a)
    x0 = np.zeros(A.shape[0])
    x0[0] = 3e-4  # the encoder's zero is not the start
    x = ref.simulate(A, B, C, U_FREE, TS, x0)
    return Log.from_samples(u_V=U_FREE, force_N=np.zeros(x.size), position_m=x + ENCODER_NOISE_M
                            * rng.standard_normal(x.size), sample_period_s=TS, source="free.csv")


def truth(g: Gripper, L_a: float = 0.0, R_a_given: float = Gripper().R_a) -> dict[str, float]:
    out = ref.lumped(g)
    # Only tau_e = L_a / R_a is identifiable; the fit writes it as L_a with the given R_a (docs/calibration.md).
    out["L_a"] = L_a / g.R_a * R_a_given
    return out


# ------------------------------------------------------------------------------------------ the generator
@pytest.mark.parametrize("L_a", [0.0, ref.SPEC_L_A])
def test_generator_matches_solve_ivp(L_a):
    g = ref.perturbed(np.random.default_rng(3))
    u = U_CONTACT[:300]
    for A, B, C in (ref.contact(g, HARD, L_a), ref.free(g, L_a)):
        x0 = np.linspace(1e-4, 2e-4, A.shape[0])
        exact = ref.simulate(A, B, C, u, TS, x0)
        ivp = ref.integrate_ivp(A, B, C, u, TS, x0)
        assert np.max(np.abs(exact - ivp)) <= 1e-8 * max(1.0, np.max(np.abs(ivp)))


# ------------------------------------------------------------------------------------- the fitted models
@pytest.mark.parametrize("L_a", [0.0, ref.SPEC_L_A])
def test_lumped_models_equal_the_physical_ones(L_a):
    """The lumped-parameter models have the transfer function of spec §2/§8's physical models."""
    rng = np.random.default_rng(11)
    for _ in range(3):
        g, w = ref.perturbed(rng), Workpiece(k_w=float(rng.uniform(100, 1e4)), b_w=float(rng.uniform(100, 1e3)),
                                             m_w=float(rng.uniform(0.01, 1)))
        lp = ref.lumped(g)
        phi = (g.n / g.r) ** 2 * g.k_t * g.k_e / g.R_a / lp["B"]
        tau = L_a / g.R_a
        pairs = [(contact_model(lp["M"], lp["B"], lp["K_u"], g.k_s, g.b_s, w.k_w, w.b_w, w.m_w, tau, phi),
                  ref.contact(g, w, L_a)),
                 (free_model(lp["M"], lp["B"], lp["K_u"], tau, phi), ref.free(g, L_a))]
        for mine, theirs in pairs:
            for s in (1j * 0.3, 2.0 + 5j, 40j, 300j, 2500 + 10j, 1e4j):
                G = [C @ np.linalg.solve(s * np.eye(A.shape[0]) - A, B) for A, B, C in (mine, theirs)]
                assert abs(G[0] - G[1]) <= 1e-10 * abs(G[1])


def test_residual_vanishes_at_the_truth_from_any_initial_state():
    """Noise-free, the exact model with the eliminated initial state reproduces the log (sampling convention)."""
    rng = np.random.default_rng(5)
    g = ref.perturbed(rng)
    A, B, C = ref.contact(g, HARD)
    x0 = ref.at_rest(A, B, 0.3) + np.array([1e-5, -2e-5, 1e-3, 0.0])  # not at rest
    y = ref.simulate(A, B, C, U_CONTACT, TS, x0)
    prob = CalibrationProblem([Log.from_samples(u_V=U_CONTACT, force_N=y, sample_period_s=TS)], reference=HARD)
    r = prob.residual(prob.theta_of(truth(g)))
    assert np.max(np.abs(r)) < 1e-9 * np.max(np.abs(y))
    assert np.max(np.abs(prob.residual(np.zeros(5)))) > 0.1  # and the given gripper does not


# ------------------------------------------------------------------------------------------ round trips
def _check(res, want: dict[str, float], names, rel: float = 0.01, z_max: float = 3.0) -> list[float]:
    zs = []
    for n in names:
        v, s = res.values[n], res.stderr[n]
        assert abs(v / want[n] - 1) < rel, (n, v, want[n])
        z = (v - want[n]) / s
        assert abs(z) < z_max, (n, v, want[n], s)
        zs.append(z)
    return zs


def test_round_trip_force_logs_on_a_reference(capsys):
    """Eight perturbed grippers (+-30 %), 0.01 N noise, 2 s: every lumped parameter within 1 % and 3 stderr."""
    names = ("M", "B", "K_u", "k_s", "b_s")
    zs = []
    for seed in range(8):
        rng = np.random.default_rng(seed)
        g = ref.perturbed(rng)
        w = REFERENCES[seed % 3]
        res = calibrate([contact_log(g, w, rng)], reference=w)
        assert res.converged, res.converged_reason
        assert abs(res.residual_rms_N / NOISE_N - 1) < 0.05
        zs += _check(res, truth(g), names)
    z = np.array(zs)
    # The standard errors are honest: the errors scatter like them (40 draws: sd(z) within about +-25 % of 1).
    assert 0.7 < np.std(z) < 1.3, np.std(z)
    with capsys.disabled():
        print(f"\n  calibration coverage over {z.size} estimates: |z|<1 {np.mean(abs(z) < 1):.0%}, "
              f"|z|<2 {np.mean(abs(z) < 2):.0%}, |z|<3 {np.mean(abs(z) < 3):.0%}; sd(z) = {np.std(z):.2f}")


def test_round_trip_with_armature_inductance():
    """L_a = 0.24 mH: M, B, K_u, k_s, b_s within 1 %; L_a (really tau_e = L_a/R_a) within 3 stderr of about 1-2 %."""
    for seed in range(3):
        rng = np.random.default_rng(100 + seed)
        g = ref.perturbed(rng)
        w = REFERENCES[seed % 3]
        res = calibrate([contact_log(g, w, rng, L_a=ref.SPEC_L_A)], reference=w, inductance_H=ref.SPEC_L_A)
        assert res.converged and res.has_inductance
        _check(res, truth(g, ref.SPEC_L_A), ("M", "B", "K_u", "k_s", "b_s"))
        _check(res, truth(g, ref.SPEC_L_A), ("L_a",), rel=0.06)
        assert res.stderr["L_a"] / res.values["L_a"] < 0.03


def test_whiteness_flags_a_missing_inductance():
    """A plant with L_a = 0.24 mH fitted without it: b_s comes out about 20 % low, and Ljung-Box says so."""
    rng = np.random.default_rng(0)
    g = ref.perturbed(rng)
    res = calibrate([contact_log(g, HARD, rng, L_a=ref.SPEC_L_A)], reference=HARD)
    assert res.values["b_s"] / g.b_s - 1 < -0.1
    assert res.logs[0]["whiteness"]["p_value"] < 1e-6 and not res.white


def test_round_trip_encoder_and_force_without_reference():
    """No reference object: a free-space encoder log fixes the scale that force alone leaves open."""
    for seed in range(2):
        rng = np.random.default_rng(200 + seed)
        g = ref.perturbed(rng)
        w = REFERENCES[seed % 3]
        res = calibrate([contact_log(g, w, rng)], free_logs=[free_log(g, rng)])
        assert res.converged, res.converged_reason
        _check(res, truth(g), ("M", "B", "K_u", "k_s", "b_s"))
        fitted_wp = res.workpieces[0]
        for key in ("k_w", "b_w"):
            assert abs(fitted_wp[key] / getattr(w, key) - 1) < 0.01
            assert abs(fitted_wp[key] - getattr(w, key)) < 3 * fitted_wp[f"{key}_stderr"]


def test_round_trip_on_gripforce_simulator_log():
    """A log from gripforce's own simulator (open loop with the recommended input) calibrates as well."""
    from gripforce.simulate import Protocol, Scenario, Sensor, simulate_batch

    g = ref.perturbed(np.random.default_rng(7))
    sc = Scenario(gripper=g, workpiece=HARD, controller="vss", estimator="none",
                  protocol=Protocol(identification_s=DURATION, force_phase_s=0.0),
                  sensor=Sensor(noise_std_N=NOISE_N, seed=3))
    tr = simulate_batch([sc], n_traces=1, excitation=U_CONTACT).traces[0]
    log = Log.from_samples(u_V=tr[:, 2], force_N=tr[:, 1], sample_period_s=TS, workpiece=HARD)
    res = calibrate([log])  # the reference workpiece comes from the log's metadata
    assert res.logs[0]["reference_source"] == "log metadata"
    _check(res, truth(g), ("M", "B", "K_u", "k_s", "b_s"))


def test_second_minimum_is_escaped():
    """On a light, damped reference block the cost has a second minimum, M, k_s, b_s about 13 % high.

    Found by examples/calibration_study.py (gripper 36 of 40). A fit started in it stays there; calibrate
    restarts along (M, k_s, b_s) and returns the lower minimum, at the truth.
    """
    from gripforce.calibration.fit import _solve

    rng = np.random.default_rng(10_036)
    g = ref.perturbed(rng)
    w = Workpiece(k_w=2000.0, b_w=200.0, m_w=0.2)
    log = contact_log(g, w, rng)
    t = truth(g)
    costs = {}
    for label, f in (("truth", 1.0), ("high", 1.137)):
        start = {n: v * (f if n in ("M", "k_s", "b_s") else 1.0) for n, v in t.items() if n != "L_a"}
        prob = CalibrationProblem([log], reference=w, start=start)
        fit = _solve(prob, 200)
        v = prob.values(fit.theta)[0]
        r = prob.residual(fit.theta)
        costs[label] = (float(r @ r), v["M"] / t["M"] - 1)
    assert abs(costs["truth"][1]) < 0.01 and costs["high"][1] > 0.1  # two distinct minima ...
    assert costs["high"][0] > costs["truth"][0]  # ... and the one at the truth is lower
    res = calibrate([log], reference=w)
    _check(res, t, ("M", "B", "K_u", "k_s", "b_s"))


# ------------------------------------------------------------------------------------- identifiability
def test_force_alone_scales_with_the_gripper_as_a_whole():
    """Independent proof: scaling every impedance (gripper and workpiece) by one factor leaves the force as is."""
    g = ref.perturbed(np.random.default_rng(1))
    a = 1.7
    g2 = Gripper(**{**g.to_dict(), **{k: getattr(g, k) * a for k in ("m_r", "J_m", "b_r", "B_m", "k_e", "k_s", "b_s")}})
    w2 = Workpiece(k_w=HARD.k_w * a, b_w=HARD.b_w * a, m_w=HARD.m_w * a)
    assert ref.lumped(g2)["K_u"] == pytest.approx(ref.lumped(g)["K_u"], rel=1e-15)  # K_u is not scaled
    y1 = ref.simulate(*ref.contact(g, HARD), U_CONTACT, TS, np.zeros(4))
    y2 = ref.simulate(*ref.contact(g2, w2), U_CONTACT, TS, np.zeros(4))
    assert np.max(np.abs(y1 - y2)) < 1e-11 * np.max(np.abs(y1))


def _normalised_singular_values(J: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    Jn = J / np.linalg.norm(J, axis=0)
    _, s, vt = np.linalg.svd(Jn, full_matrices=False)
    return s / s[0], vt[-1]


def test_jacobian_is_rank_deficient_without_the_reference():
    rng = np.random.default_rng(2)
    g = ref.perturbed(rng)
    log = contact_log(g, HARD, rng)
    known = CalibrationProblem([log], reference=HARD, gripper=g)
    s, _ = _normalised_singular_values(known.jacobian(np.zeros(5)))
    assert s[-1] > 1e-4  # full rank with the reference
    unknown = CalibrationProblem([log], gripper=g, check=False)
    th = unknown.theta_of(truth(g), {0: (HARD.k_w, HARD.b_w, HARD.m_w)})
    s, v = _normalised_singular_values(unknown.jacobian(th))
    assert s[-1] < 1e-7 < s[-2] * 1e-3  # exactly one direction is lost
    # ... and it is the common scale of M, B, k_s, b_s, k_w, b_w, m_w (with K_u fixed), as the proof above says.
    names = unknown.theta_names
    J = unknown.jacobian(th)
    direction = np.array([0.0 if n == "K_u" else 1.0 for n in names])
    cos = abs(v @ (direction * np.linalg.norm(J, axis=0))) / np.linalg.norm(direction * np.linalg.norm(J, axis=0))
    assert cos > 0.999
    assert unknown.invariant_directions().shape[0] == 1
    with pytest.raises(ConfigError, match="force alone scales with the gripper as a whole"):
        calibrate([log])


def test_bad_arguments():
    from gripforce.errors import ParameterError

    log = contact_log(Gripper(), HARD, np.random.default_rng(0))
    with pytest.raises(ParameterError, match="lags"):
        calibrate([log], reference=HARD, lags=0)
    with pytest.raises(ConfigError, match="cannot hold x"):
        calibrate([log], reference=HARD, hold=("x",))
    with pytest.raises(ConfigError, match="cannot hold L_a"):
        calibrate([log], reference=HARD, hold="L_a")
    with pytest.raises(ParameterError, match="inductance_H"):
        calibrate([log], reference=HARD, inductance_H=-1.0)
    with pytest.raises(ConfigError, match="at least one log"):
        calibrate()
    with pytest.raises(ConfigError, match="position_m is missing"):
        calibrate(free_logs=[log], hold=("k_s", "b_s", "M"))


def test_encoder_alone_gives_only_ratios():
    rng = np.random.default_rng(4)
    g = ref.perturbed(rng)
    log = free_log(g, rng)
    with pytest.raises(ConfigError, match="k_s, b_s"):  # a free-space log does not load the sensor
        calibrate(free_logs=[log])
    with pytest.raises(ConfigError, match="K_u/M and B/M"):
        calibrate(free_logs=[log], hold=("k_s", "b_s"))
    res = calibrate(free_logs=[log], hold=("k_s", "b_s", "M"))  # M from elsewhere: then B and K_u follow
    t = truth(g)
    assert res.values["M"] == Gripper().M
    for n in ("B", "K_u"):
        assert res.values[n] / res.values["M"] == pytest.approx(t[n] / t["M"], rel=1e-3)
    assert abs(res.residual_rms_m / ENCODER_NOISE_M - 1) < 0.05


@pytest.mark.parametrize(("kwargs", "lost"), [
    ({"kind": ["contact"], "ref": [True]}, 0),
    ({"kind": ["contact"], "ref": [False]}, 1),
    ({"kind": ["contact"], "ref": [False], "hold": ("b_s",)}, 0),
    ({"kind": ["contact", "contact"], "ref": [False, False]}, 1),
    ({"kind": ["contact", "contact"], "ref": [True, False]}, 0),
    ({"kind": ["contact", "free"], "ref": [False, None]}, 0),
    ({"kind": ["free"], "ref": [None], "hold": ("k_s", "b_s")}, 1),
    ({"kind": ["free"], "ref": [None], "hold": ("k_s", "b_s", "K_u")}, 0),
])
def test_structural_identifiability_table(kwargs, lost):
    rng = np.random.default_rng(0)
    n = 600
    logs = {"contact": [], "free": []}
    refs = []
    for kind, has_ref in zip(kwargs["kind"], kwargs["ref"], strict=True):
        logs[kind].append(Log.from_samples(u_V=rng.standard_normal(n), force_N=5 + rng.random(n),
                                           position_m=rng.random(n), sample_period_s=TS))
        if kind == "contact":
            refs.append(HARD if has_ref else None)
    prob = CalibrationProblem(logs["contact"], free_logs=logs["free"], reference=refs, hold=kwargs.get("hold", ()),
                              check=False)
    assert prob.invariant_directions().shape[0] == lost


# ------------------------------------------------------------------------------------- the gripper TOML
def test_written_gripper_has_the_fitted_lumped_values(tmp_path, capsys):
    from gripforce.simulate import load_scenario

    rng = np.random.default_rng(9)
    g = ref.perturbed(rng, 0.3)
    given = Gripper(B_m=2e-6)  # a given gripper with motor friction: B_m is scaled too
    res = calibrate([contact_log(g, HARD, rng)], reference=HARD, gripper=given)
    p = tmp_path / "gripper.toml"
    p.write_text(res.to_toml())
    loaded = load_scenario(p).gripper
    for n, v in ref.lumped(loaded).items():
        assert v == pytest.approx(res.values[n], rel=1e-12)
    for name in ("R_a", "k_t", "n", "r"):
        assert getattr(loaded, name) == getattr(given, name)
    assert main(["plant", "--config", str(p), "--json"]) == 0  # the commands take it
    assert json.loads(capsys.readouterr().out)["B_lumped"] == pytest.approx(res.values["B"], rel=1e-12)


def test_cli_calibrate_json_and_toml(tmp_path, capsys):
    rng = np.random.default_rng(12)
    g = ref.perturbed(rng)
    w = REFERENCES[0]
    path = tmp_path / "run.csv"
    write_log(contact_log(g, w, rng, gripper=Gripper()), path)
    toml = tmp_path / "g.toml"
    argv = ["calibrate", "--log", str(path), "--reference-workpiece", f"{w.k_w},{w.b_w},{w.m_w}", "--out", str(toml),
            "--json"]
    assert main(argv) == 0
    out = json.loads(capsys.readouterr().out)
    keys = ("M_kg", "B_N_s_per_m", "K_u_N_per_V", "k_s_N_per_m", "b_s_N_s_per_m")
    for key, n in zip(keys, ("M", "B", "K_u", "k_s", "b_s"), strict=True):
        assert abs(out[key] / truth(g)[n] - 1) < 0.01
        assert out[key + "_stderr"] > 0
    assert "L_a_H" not in out
    assert out["converged"] is True and abs(out["residual_rms_N"] / NOISE_N - 1) < 0.05
    assert main(["plant", "--config", str(toml), "--json"]) == 0
    plant = json.loads(capsys.readouterr().out)
    assert plant["M"] == pytest.approx(out["M_kg"], rel=1e-12)
    assert plant["K_u"] == pytest.approx(out["K_u_N_per_V"], rel=1e-12)


def test_cli_calibrate_fits_inductance(tmp_path, capsys):
    rng = np.random.default_rng(13)
    g = ref.perturbed(rng)
    path = tmp_path / "run.parquet"
    write_log(contact_log(g, HARD, rng, L_a=ref.SPEC_L_A), path)
    assert main(["calibrate", "--log", str(path), "--reference-workpiece", "5000,100,0.1", "--inductance",
                 "3e-4", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert abs(out["L_a_H"] - truth(g, ref.SPEC_L_A)["L_a"]) < 3 * out["L_a_H_stderr"]


# ----------------------------------------------------------------------------------------- excitation
@pytest.mark.parametrize("degree", [5, 9, 11, 16, 20])
def test_mls_is_maximal(degree):
    """A +-1 sequence of period N = 2^d - 1 is maximal iff its circular autocorrelation is -1 at every lag != 0."""
    s = mls(degree)
    assert s.size == 2**degree - 1
    ac = np.fft.ifft(np.abs(np.fft.fft(s)) ** 2).real
    assert ac[0] == pytest.approx(s.size)
    assert np.max(np.abs(ac[1:] + 1.0)) < 1e-6


def test_excitation_keeps_the_grasp_and_sizes_to_the_gripper(tmp_path):
    g = Gripper(k_t=0.03, R_a=2.0)
    u, info = calibration_excitation(2e-4, 1.0, gripper=g, force_N=8.0)
    K_u = ref.lumped(g)["K_u"]
    assert sorted(set(np.round(u, 12))) == pytest.approx([0.2 * 8 / K_u, 1.8 * 8 / K_u])
    assert u.size == 5000 and info["bit_samples"] == 5
    # The force stays positive on every perturbed gripper and box corner (independent simulation).
    u, _ = calibration_excitation(TS, DURATION)
    rng = np.random.default_rng(0)
    for w in [Workpiece(k_w=k, b_w=b) for k in (100.0, 1e4) for b in (100.0, 1000.0)]:
        gp = ref.perturbed(rng)
        A, B, C = ref.contact(gp, w)
        assert np.min(ref.simulate(A, B, C, u, TS, ref.at_rest(A, B, u[0]))) > 1.0
    p = write_excitation(tmp_path / "u.txt", u, info)
    assert np.array_equal(np.loadtxt(p), u)
    assert main(["calibrate", "--write-excitation", str(tmp_path / "v.txt"), "--ts", "1e-4"]) == 0
    assert np.array_equal(np.loadtxt(tmp_path / "v.txt"), u)


# ------------------------------------------------------------------------------------------ Ljung-Box
def test_ljung_box_formula_and_behaviour():
    e = np.array([1.0, -2.0, 0.5, 3.0, -1.0, 0.0, 2.0, -0.5])
    d = e - e.mean()
    n = d.size
    q = n * (n + 2) * sum((np.sum(d[k:] * d[:-k]) / np.sum(d * d)) ** 2 / (n - k) for k in (1, 2, 3))
    from scipy.stats import chi2

    got = ljung_box(e, 3)
    assert got[0] == pytest.approx(q, rel=1e-12)
    assert got[1] == pytest.approx(chi2.sf(q, 3), rel=1e-12)
    rng = np.random.default_rng(0)
    w = rng.standard_normal(20000)
    ar = np.empty_like(w)
    ar[0] = w[0]
    for k in range(1, w.size):
        ar[k] = 0.3 * ar[k - 1] + w[k]
    assert ljung_box(w)[1] > 0.01
    assert ljung_box(ar)[1] < 1e-12
    assert math.isclose(ljung_box(np.ones(50))[1], 1.0)
