"""The grasp protocol (issue #13, "How it is checked"): every controller completes the grasp on the soft and the
hard workpiece and the four corners of the known box, with 0.01 N of noise, the armature inductance, a current
limit and an encoder: no contact lost during the hold, no false contact, the sensor force never negative.

The contact, hand-over and estimator start are checked against what the spec says they must be, from the plant's
own trace (the true force, the command) and closed forms typed in here, never from the supervisor's variables:
- the touch time against the closed-form free motion of the rack under the recorded piecewise-constant command
  (spec §2 lumped M, B, K_u; L_a = 0) and a root finder;
- the detection sample against the rule "contact_samples consecutive measured forces >= threshold, or one
  >= contact_jump_N";
- no false contact over 2e5 noise samples, and (so the check can fail) false contacts with a 2-sigma threshold;
- the estimator output unchanged before the detection (no pre-contact sample reaches it).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from scipy.optimize import brentq

from gripforce import registry
from gripforce.params import HARD, KNOWN_BOX, SOFT, Gripper, Workpiece
from gripforce.sim.grasp_engine import GRASP_METRICS
from gripforce.sim.supervisor import PHASES, RELEASE, SQUEEZE, STOPPED
from gripforce.simulate import Grasp, Protocol, Scenario, Sensor, SimulationConfig, simulate, simulate_batch

REALISTIC = Gripper(L_a=0.24e-3, i_max=5.0, counts_per_rev=2048)
_B = KNOWN_BOX
WORKPIECES = [SOFT, HARD] + [Workpiece(m_w=0.1, k_w=k, b_w=b) for k in (_B.k_w_min, _B.k_w_max)
                             for b in (_B.b_w_min, _B.b_w_max)]
CONTROLLERS = registry.names("controller")


def _grasp(**kw) -> Grasp:
    # a 0.2 m/s release: the softest corner (k_w = 100 N/m) is compressed 0.1 m at 10 N
    base = dict(gap_m=0.005, approach_speed_m_per_s=0.1, hold_s=0.3, release_speed_m_per_s=0.2, duration_s=1.4)
    return Grasp(**{**base, **kw})


# vss-ao runs the paper's identification phase at the contact first (Grasp.identify_s, 1.3 s), so its grasp is
# that much longer.
_IDENTIFY_S = Grasp().identify_s


def _identifies(controller: str) -> bool:
    return bool(getattr(registry.get("controller", controller).config, "grasp_identification", False))


@pytest.fixture(scope="module", params=CONTROLLERS)
def box_run(request):
    c = request.param
    scs = [Scenario(controller=c, workpiece=w, gripper=REALISTIC, sensor=Sensor(noise_std_N=0.01, seed=21),
                    grasp=_grasp(duration_s=1.4 + _IDENTIFY_S) if _identifies(c) else _grasp())
           for w in WORKPIECES]
    return c, simulate_batch(scs, n_traces=len(scs))


def test_grasp_completes_for_every_controller_on_the_box(box_run):
    c, r = box_run
    phase = r.traces[:, :, -1]
    for i, w in enumerate(WORKPIECES):
        gm = dict(zip(GRASP_METRICS, r.grasp[i], strict=True))
        where = f"{c} on k_w = {w.k_w:g}, b_w = {w.b_w:g}"
        assert r.termination_names()[i] == "completed", where
        # the release ended: the supervisor saw the contact lost and stopped
        assert PHASES[int(phase[i, r.steps[i] - 1])] == "stopped", where
        assert gm["contact_losses"] == 0.0, where  # the plant's own release events during approach..hold
        assert gm["false_contacts"] == 0.0, where
        assert np.any(phase[i] == RELEASE) and math.isfinite(gm["impact_peak_N"]), where
        assert gm["peak_current_A"] <= REALISTIC.i_max * (1.0 + 1e-12), where  # the amplifier's limit holds


def test_adaptation_starts_its_delay_after_the_contact(box_run):
    """The estimate first moves Grasp.identify_delay_s after the detection with an identification phase (vss-ao),
    Grasp.adapt_delay_s without (the field defaults, 0.3 s and 0.1 s); without an estimator there is none."""
    c, r = box_run
    est = r.traces[:, :, 7:10]  # m_w, b_w, k_w estimates (the estimator's published output)
    if not registry.get("controller", c).uses_estimator:
        assert np.all(np.isnan(est[:, :int(r.steps.min())])), c
        return
    delay = Grasp().identify_delay_s if _identifies(c) else Grasp().adapt_delay_s
    for i in range(len(WORKPIECES)):
        ph = r.traces[i, :, -1]
        k_det = int(np.argmax(ph != 0.0))  # the detection sample (first sample out of the approach)
        moved = np.any(est[i] != est[i, 0], axis=1)
        assert int(np.argmax(moved)) - k_det == round(delay / 1e-4), (c, i)


def test_sensor_force_never_negative_in_grasp(box_run):
    _, r = box_run
    y_true = r.traces[:, :, 0]
    assert np.nanmin(y_true) >= 0.0  # unilateral contact: the sensor only pushes (runs that stopped early too)
    done = r.termination == 0
    assert np.all(r.grasp[done, GRASP_METRICS.index("min_force_N")] >= 0.0)


def test_estimator_untouched_before_contact(box_run):
    c, r = box_run
    for i in range(len(WORKPIECES)):
        ph = r.traces[i, :, -1]
        k_det = int(np.argmax(ph != 0.0))  # first sample out of the approach = the detection sample
        assert k_det > 10
        est = r.traces[i, :k_det, 6:18]  # e1 and the estimates: the estimator's published output
        # before the detection the estimator is never called: its output stays at its initial value
        assert np.array_equal(est, np.broadcast_to(est[0], est.shape), equal_nan=True), c


def _lumped(g: Gripper) -> tuple[float, float, float]:
    # spec §2, typed in again: M = m_r + (n/r)^2 J_m, B = b_r + (n/r)^2 (B_m + k_t k_e / R_a), K_u = A_m n k_t/(r R_a)
    ratio2 = (g.n / g.r) ** 2
    return (g.m_r + ratio2 * g.J_m, g.b_r + ratio2 * (g.B_m + g.k_t * g.k_e / g.R_a),
            g.A_m * g.n * g.k_t / (g.r * g.R_a))


def _touch_from_free_motion(u_trace: np.ndarray, gap: float, g: Gripper, Ts: float) -> float:
    """The time [s] at which the rack, from rest, covers ``gap`` under the held commands ``u_trace`` [V]:
    per period v(t) = v_inf + (v0 - v_inf) e^(-t/tau), x(t) = x0 + v_inf t + (v0 - v_inf) tau (1 - e^(-t/tau))."""
    M, B, K_u = _lumped(g)
    tau = M / B
    x, v = 0.0, 0.0
    for k, u in enumerate(u_trace):
        v_inf = K_u * float(u) / B

        def pos(t: float, x0: float = x, v0: float = v, vi: float = v_inf) -> float:
            return x0 + vi * t + (v0 - vi) * tau * -math.expm1(-t / tau)

        if pos(Ts) >= gap:
            return k * Ts + brentq(lambda t: pos(t) - gap, 0.0, Ts, xtol=1e-16, rtol=1e-15)
        x, v = pos(Ts), v_inf + (v - v_inf) * math.exp(-Ts / tau)
    raise AssertionError("no touch in the trace")


@pytest.mark.parametrize("gap", [0.002, 0.005])
def test_touch_time_is_the_closed_form_free_motion(gap):
    # L_a = 0, no current limit: spec §2 free motion M dv/dt = K_u u - B v under the recorded held commands.
    g = Gripper()
    sc = Scenario(controller="sta", workpiece=HARD, gripper=g, grasp=_grasp(gap_m=gap, duration_s=0.3))
    res = simulate(scenario=sc)
    t_ref = _touch_from_free_motion(res.signals["u_V"], gap, g, sc.sample_period_s)
    assert 0.5 * gap / 0.1 < t_ref < 3.0 * gap / 0.1  # a guarded move near the set 0.1 m/s
    # the plant stores X_r - gap: rounding relative to the gap over a few thousand steps
    assert abs(res.grasp["contact_time_s"] - t_ref) <= 1e-9


@pytest.mark.parametrize("jump", [1e12, 1.0])
def test_detection_is_the_consecutive_threshold_rule_or_one_jump(jump):
    # noise-free: the detection is the contact_samples-th consecutive sample whose measured force reaches the
    # threshold, or the first sample that reaches contact_jump_N (1e12: the jump rule off), read off the plant's
    # force trace (measured = true here)
    for n_on in (1, 2, 5):
        gr = _grasp(contact_samples=n_on, contact_threshold_N=0.1, contact_jump_N=jump, duration_s=0.3)
        res = simulate(scenario=Scenario(controller="sta", workpiece=SOFT, gripper=REALISTIC, grasp=gr))
        y = res.signals["y_meas_N"]
        above = y >= 0.1
        run = 0
        k_rule = -1
        for k, a in enumerate(above):
            run = run + 1 if a else 0
            if run >= n_on or y[k] >= jump:
                k_rule = k
                break
        k_det = int(np.argmax(res.signals["phase"] != 0.0))
        assert k_det == k_rule
        Ts = res.scenario.sample_period_s
        delay = res.grasp["contact_delay_s"]
        assert abs(delay - (k_det * Ts - res.grasp["contact_time_s"])) <= 1e-12
        # the touch force jump b_s v (about 2 N at 0.1 m/s) passes 0.1 N, and 1 N, in the first sample after the
        # touch: the jump rule detects there whatever contact_samples is
        n_eff = n_on if jump > 2.0 else 1
        assert (n_eff - 1) * Ts <= delay < n_eff * Ts


def test_no_false_contact_under_noise_and_the_check_can_fail():
    # 20 seeds x a 0.1 s approach before the touch (gap 10 mm at 0.1 m/s): 2e4 noise samples of 0.01 N; the
    # defaults (0.1 N, 2 samples) give Q(10)^2 = 6e-47 per sample
    scs = [Scenario(controller="sta", workpiece=SOFT, gripper=REALISTIC, sensor=Sensor(noise_std_N=0.01, seed=s),
                    grasp=_grasp(gap_m=0.01, duration_s=0.15)) for s in range(20)]
    r = simulate_batch(scs)
    fc = r.grasp[:, GRASP_METRICS.index("false_contacts")]
    assert np.all(fc == 0.0)
    assert np.all(np.isfinite(r.grasp[:, GRASP_METRICS.index("contact_time_s")]))
    # a 2-sigma threshold on one sample (Q(2) = 0.023 per sample) fires in free space: the metric sees it
    bad = [sc.replace(grasp=_grasp(gap_m=0.01, duration_s=0.15, contact_threshold_N=0.02, contact_samples=1,
                                   release_threshold_N=0.01)) for sc in scs]
    rb = simulate_batch(bad)
    assert np.all(rb.grasp[:, GRASP_METRICS.index("false_contacts")] == 1.0)
    # so does the jump rule alone at 2 sigma (the consecutive rule made harmless: 1000 samples in a row)
    bad = [sc.replace(grasp=_grasp(gap_m=0.01, duration_s=0.15, contact_jump_N=0.02, contact_threshold_N=0.02,
                                   release_threshold_N=0.01, contact_samples=1000)) for sc in scs[:5]]
    rb = simulate_batch(bad)
    assert np.all(rb.grasp[:, GRASP_METRICS.index("false_contacts")] == 1.0)


@pytest.mark.parametrize("controller", ["sta", "vss-ao-online"])
def test_impact_peak_at_1ms_on_the_stiff_viscous_corner(controller):
    # Issue #13 item 4: at Ts = 1e-3 s the impact peak stays at or below 10.5 N (the target, not a value
    # measured here). The worst workpiece is the viscous corner (k_w = 1e4 N/m, b_w = 1000 N*s/m): its damper holds
    # the surface, so the sensor spring's force grows by k_s v_a = 5 N per ms after the touch. The worst gap is the
    # one whose touch falls just after a sample: gaps 5.00-5.09 mm step through one period of travel (0.1 mm at
    # 0.1 m/s). 20 seeds of 0.01 N noise each; the rest of the grasp as in examples/grasp_study.py.
    w = Workpiece(m_w=0.1, k_w=_B.k_w_max, b_w=_B.b_w_max)

    def peaks(**kw) -> np.ndarray:
        scs = [Scenario(controller=controller, workpiece=w, gripper=REALISTIC, sensor=Sensor(noise_std_N=0.01, seed=s),
                        simulation=SimulationConfig(sample_period_s=1e-3),
                        grasp=Grasp(gap_m=0.005 + 1e-5 * j, approach_speed_m_per_s=0.1, duration_s=1.2, **kw))
               for j in range(10) for s in range(20)]
        r = simulate_batch(scs, seed=0, case_index=np.arange(len(scs)))
        assert np.all(r.termination == 0) and np.all(r.grasp[:, GRASP_METRICS.index("false_contacts")] == 0.0)
        return r.grasp[:, GRASP_METRICS.index("impact_peak_N")]

    assert np.max(peaks()) <= 10.5
    # without the jump rule (two samples needed) the same cases miss the target: the check can fail
    assert np.max(peaks(contact_jump_N=1e12)) > 10.5


@pytest.mark.parametrize("controller", ["sta", "pi"])
def test_bumpless_transfer_and_reference_from_the_contact_force(controller):
    gr = _grasp(bumpless_tau_s=0.005, force_ramp_s=0.05)
    res = simulate(scenario=Scenario(controller=controller, workpiece=HARD, gripper=REALISTIC,
                                     sensor=Sensor(noise_std_N=0.01, seed=3), grasp=gr))
    ph, u, y_m, y_ref = (res.signals[k] for k in ("phase", "u_V", "y_meas_N", "y_ref_N"))
    k_h = int(np.argmax(ph == SQUEEZE))
    assert k_h > 0 and ph[k_h - 1] != SQUEEZE
    assert y_ref[k_h] == y_m[k_h]  # the force reference starts at the force measured at the hand-over
    # with the transfer term the first command equals the last one (u_prev + (u_c - u_c) up to rounding)
    assert abs(u[k_h] - u[k_h - 1]) <= 1e-12 * max(1.0, abs(u[k_h - 1]))
    assert ph[res.steps - 1] == STOPPED


# a switching law, a smooth one and an adaptive one with its estimator (the golden traces cover all: docs/grasp.md)
@pytest.mark.parametrize("controller", ["vss", "sta", "vss-ao-online"])
def test_hybrid_plant_without_gap_is_the_linear_plant_bit_for_bit(controller):
    # g = 0, L_a = 0, no limit, reference protocol: the hybrid plant computes the linear ZOH product exactly
    est = "physical" if registry.get("controller", controller).config.uses_estimator else None
    for ref, w in (("step", SOFT), ("ramp", HARD)):
        base = Scenario(controller=controller, estimator=est, workpiece=w, protocol=Protocol(reference=ref),
                        sensor=Sensor(noise_std_N=0.01, seed=4))
        a = simulate(scenario=base.replace(simulation=SimulationConfig(plant="hybrid")))
        b = simulate(scenario=base.replace(simulation=SimulationConfig(plant="linear")))
        # the hybrid plant also traces the armature current (algebraic with L_a = 0), which the linear plant has not
        assert a.signals.keys() - {"current_A"} == b.signals.keys()
        for k in b.signals:
            assert np.array_equal(a.signals[k], b.signals[k], equal_nan=True), (controller, ref, k)
        assert np.array_equal(np.array(list(a.metrics.values())), np.array(list(b.metrics.values())),
                              equal_nan=True)
        assert np.min(a.signals["y_true_N"]) >= 0.0  # and the sensor force is not negative on these traces


def test_grasp_section_validation():
    from gripforce.errors import ParameterError

    with pytest.raises(ParameterError, match="release_threshold_N"):
        Grasp(contact_threshold_N=0.1, release_threshold_N=0.2)
    with pytest.raises(ParameterError, match=r"contact_jump_N.*0\.05.*contact_threshold_N = 0\.1"):
        Grasp(contact_threshold_N=0.1, contact_jump_N=0.05)
    with pytest.raises(ParameterError, match="gap_m"):
        Grasp(gap_m=-0.001)
    with pytest.raises(ParameterError, match="approach_speed_m_per_s"):
        Grasp(approach_speed_m_per_s=0.0)
    # an identification phase that ends before adaptation starts would leave the nominal estimate: an error for
    # the controller that runs one (vss-ao), none for one that does not, or with the identification off
    from gripforce.sim.supervisor import pack_supervisor

    short = Grasp(identify_s=0.2)
    with pytest.raises(ParameterError, match=r"identify_delay_s = 0\.3.*\[0, identify_s = 0\.2\) s"):
        pack_supervisor(Scenario(controller="vss-ao", grasp=short))
    pack_supervisor(Scenario(controller="sta", grasp=short))
    pack_supervisor(Scenario(controller="vss-ao", grasp=dataclasses.replace(short, identification="off")))


def test_short_identification_grasp_is_reported(caplog):
    from gripforce.sim.supervisor import pack_supervisor

    # 5 mm at 0.1 m/s, a 10 ms brake, 1.3 s of identification and a 0.3 s hold: at least 1.66 s
    with caplog.at_level("WARNING", logger="gripforce.sim.supervisor"):
        pack_supervisor(Scenario(controller="vss-ao", grasp=Grasp(gap_m=0.005, approach_speed_m_per_s=0.1,
                                                                   duration_s=0.8)))
    assert "grasp.duration_s = 0.8 s ends before the hold" in caplog.text and "1.66 s" in caplog.text
    caplog.clear()
    with caplog.at_level("WARNING", logger="gripforce.sim.supervisor"):
        pack_supervisor(Scenario(controller="vss-ao", grasp=Grasp(gap_m=0.005, approach_speed_m_per_s=0.1,
                                                                   duration_s=1.7)))
        pack_supervisor(Scenario(controller="sta", grasp=Grasp(duration_s=0.8)))
    assert caplog.text == ""


def test_cli_grasp_json_and_usage_errors():
    import json

    from _cli import run

    r = run(["simulate", "--protocol", "grasp", "--gap", "0.005", "--approach-speed", "0.1", "--inductance",
             "0.24e-3", "--current-limit", "5", "--json"])
    assert r.rc == 0 and r.escaped is None, r.err
    out = json.loads(r.out)
    for key in ("contact_time_s", "impact_peak_N", "grasp_time_s", "min_hold_force_N", "contact_losses",
                "false_contacts", "release_time_s", "peak_current_A", "rms_current_A", "min_force_N",
                "overshoot_pct"):
        assert key in out
    assert out["termination"] == "completed" and out["contact_losses"] == 0 and out["false_contacts"] == 0
    # overshoot over the target force from the touch on: the impact peak above 10 N, in percent
    assert out["overshoot_pct"] == pytest.approx(max(0.0, 10.0 * (out["impact_peak_N"] - 10.0)), rel=1e-12)
    assert out["peak_current_A"] <= 5.0 * (1 + 1e-12)
    for bad in (["simulate", "--gap", "0.005"], ["simulate", "--protocol", "grasp", "--gap", "-1"],
                ["simulate", "--protocol", "grasp", "--approach-speed", "fast"]):
        r = run(bad)
        assert r.rc == 2 and r.escaped is None and len(r.err.strip().splitlines()) == 1, (bad, r.err)


def test_the_suite_wide_force_check_fires_on_a_negative_force():
    # tests/conftest.py checks every engine result made in the suite; here it must reject a made-up negative one
    from gripforce.sim.results import SimulationResult

    sc = Scenario()
    with pytest.raises(AssertionError, match="negative sensor force"):
        SimulationResult(scenario=sc, time_s=np.arange(3.0), signals={"y_true_N": np.array([0.0, -1e-3, 1.0])},
                         metrics={}, termination="completed", steps=3, identified={}, theta_hat=np.zeros(8),
                         k_force=0)
    lin = sc.replace(simulation=SimulationConfig(plant="linear"))  # the two-way spring may pull: not checked
    SimulationResult(scenario=lin, time_s=np.arange(3.0), signals={"y_true_N": np.array([0.0, -1e-3, 1.0])},
                     metrics={}, termination="completed", steps=3, identified={}, theta_hat=np.zeros(8), k_force=0)


def test_cli_sweep_takes_the_grasp_flags_and_gap_and_speed_axes(tmp_path):
    import pyarrow.parquet as pq

    from _cli import run
    from gripforce.cli import build_parser
    from gripforce.cli.sweep import build_spec

    args = build_parser().parse_args(["sweep", "--protocol", "grasp", "--gap", "0:0.01:3", "--approach-speed",
                                      "0.05:0.2:2", "--inductance", "0.24e-3", "--current-limit", "5",
                                      "--controller", "sta", "--out", str(tmp_path / "x")])
    spec = build_spec(args)
    axes = {a.path: a.values for a in spec.axes}
    assert axes["grasp.gap_m"] == pytest.approx((0.0, 0.005, 0.01))
    assert axes["grasp.approach_speed_m_per_s"] == pytest.approx((0.05, 0.2))
    assert spec.base.gripper.L_a == 0.24e-3 and spec.base.gripper.i_max == 5.0
    # a small grasp sweep through the CLI: the grasp metrics are columns of the results
    out = tmp_path / "s"
    cfg = tmp_path / "short.toml"
    cfg.write_text("[grasp]\nduration_s = 0.3\nhold_s = 0.05\n")
    r = run(["sweep", "--config", str(cfg), "--gap", "0.002:0.005:2", "--controller", "sta", "--k-w", "5000",
             "--b-w", "100", "--out", str(out)])
    assert r.rc == 0 and r.escaped is None, r.err
    df = pq.read_table(out / "results.parquet").to_pandas()
    assert len(df) == 2 and sorted(df["grasp.gap_m"]) == pytest.approx([0.002, 0.005])
    assert np.all(df["false_contacts"] == 0) and np.all(np.isfinite(df["impact_peak_N"]))
    # contact time grows with the gap (same speed)
    d = df.sort_values("grasp.gap_m")
    assert d["contact_time_s"].iloc[1] > d["contact_time_s"].iloc[0]
