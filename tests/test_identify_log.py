"""Identification from a recorded log (issue #15 item 2) and the logs the simulator, the Runner and MuJoCo write.

References: the simulator's own estimator run (identify(), the same samples) for bit-for-bit equality; the true
workpiece of a simulated experiment for the coverage of the standard errors; white noise of known RMS for the
noise estimate.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from gripforce.conformance import _drive, _replay_inputs
from gripforce.identify import from_log, identify
from gripforce.identify.from_log import noise_level
from gripforce.logs import Log, read_log
from gripforce.params import Workpiece
from gripforce.simulate import Runner, Scenario, Sensor, simulate

WP = Workpiece(k_w=2345.0, b_w=432.0)


def _log(res, workpiece=None) -> Log:
    return Log.from_samples(u_V=res.signals["u_V"], force_N=res.signals["y_meas_N"],
                            sample_period_s=res.sample_period_s, workpiece=workpiece, gripper=res.scenario.gripper)


@pytest.mark.parametrize("estimator", ["physical", "rls", "paper"])
def test_equals_the_simulators_estimator_bit_for_bit(estimator, tmp_path):
    res = identify(estimator=estimator, noise_std_N=0.01, seed=4, workpiece=WP)
    _log(res, WP).write(tmp_path / "x.parquet")
    got = from_log(tmp_path / "x.parquet", estimator=estimator, bootstrap=0)
    assert got.theta_hat.tobytes() == res.theta_hat.tobytes()
    if estimator == "physical":
        assert got.estimate["workpiece"][0].tobytes() == res.workpiece_hat.tobytes()
    s = got.summary()
    assert set(res.summary()) - set(s) == set()  # every key of today's identify report
    assert {"k_w_stderr", "b_w_stderr", "m_w_stderr"} <= set(s)


def test_standard_errors_cover_the_truth():
    """Over 20 noise seeds the estimate lies within 3 standard errors of the truth (measured: every seed; the
    bootstrap's |z| has a standard deviation of 0.7-0.9 on three workpieces, i.e. it errs on the safe side)."""
    z = []
    for seed in range(20):
        res = identify(noise_std_N=0.01, seed=seed, workpiece=WP)
        s = from_log(_log(res, WP)).summary()
        z += [(s["k_w"] - WP.k_w) / s["k_w_stderr"], (s["b_w"] - WP.b_w) / s["b_w_stderr"]]
    z = np.abs(np.array(z))
    assert np.mean(z < 3.0) >= 0.95
    assert np.median(z) > 0.1  # not vacuous: the standard errors are not huge


def test_noise_level_of_white_noise():
    rng = np.random.default_rng(1)
    t = np.arange(20000) * 1e-4
    y = 10.0 + np.sin(2 * np.pi * 3.0 * t) + 0.01 * rng.normal(size=t.size)  # smooth signal + 0.01 N RMS
    assert noise_level(y) == pytest.approx(0.01, rel=0.03)


def test_flags_pre_contact_samples_and_a_pinned_estimate(tmp_path):
    outside = Workpiece(k_w=500.0, b_w=40.0)  # b_w below the known box: its estimate is clipped at 100 N*s/m
    res = identify(noise_std_N=0.01, seed=1, workpiece=outside)
    log = _log(res, outside)
    lead = 500  # an approach in free space: force 0, the fingers moving
    approach = Log.from_samples(u_V=np.concatenate([np.full(lead, 1.0), log.u_V]),
                                force_N=np.concatenate([np.zeros(lead), log.force_N]), sample_period_s=1e-4)
    s = from_log(approach, bootstrap=0).summary()
    assert s["pre_contact_samples"] >= lead
    s = from_log(approach, start_s=lead * 1e-4, bootstrap=0).summary()
    assert s["pre_contact_samples"] < 20 and s["window_s"][0] == pytest.approx(0.05)
    assert from_log(log, bootstrap=0).summary()["pinned_at_box_edge"] == ["b_w"]


def test_unknown_truth_gives_null_truth_keys():
    s = from_log(_log(identify(seed=2, workpiece=WP)), bootstrap=0).summary()
    assert s["workpiece_true"] is None and s["k_w_rel_error"] is None and s["a_true"] is None
    assert s["converged"] is None and s["k_w"] == pytest.approx(WP.k_w, rel=1e-3)


def test_cli(tmp_path, capsys):
    from gripforce.cli import main

    _log(identify(noise_std_N=0.01, seed=3, workpiece=WP), WP).write(tmp_path / "run.csv")
    assert main(["identify", "--log", str(tmp_path / "run.csv"), "--json"]) == 0
    s = json.loads(capsys.readouterr().out)
    assert s["k_w"] == pytest.approx(WP.k_w, rel=2e-3) and s["k_w_stderr"] > 0
    assert main(["identify", "--log", str(tmp_path / "missing.csv")]) == 2
    assert "Traceback" not in capsys.readouterr().err
    assert main(["identify", "--log", str(tmp_path / "run.csv"), "--estimator", "none"]) == 2


def test_simulate_out_and_runner_write_the_log_format(tmp_path):
    sc = Scenario(controller="vss-ao-online", sensor=Sensor(noise_std_N=0.01, seed=5))
    res = simulate(scenario=sc)
    res.save(tmp_path)
    log = read_log(tmp_path / "log.parquet")
    assert np.array_equal(log.u_V, res.signals["u_V"]) and np.array_equal(log.force_N, res.signals["y_meas_N"])
    assert log.workpiece == sc.workpiece and log.gripper == sc.gripper
    # The Runner driven with the simulator's samples records the same log.
    run = Runner(sc, record=True)
    _drive(run, sc, *_replay_inputs(sc)[1:])
    rl = run.log()
    assert np.array_equal(rl.u_V, log.u_V) and np.array_equal(rl.force_N, log.force_N)
