"""Closed-loop engine: exactness, convergence, the paper's claims, the real-time runner, termination, I/O."""

from __future__ import annotations

import dataclasses
import json
import math
import subprocess
import sys

import numpy as np
import pytest
import scipy.integrate
import scipy.signal

from gripforce import HARD, SOFT, Plant, Workpiece
from gripforce.controllers import PIConfig, VSSBLConfig
from gripforce.errors import ConfigError, ParameterError
from gripforce.sim.noise import normal_sequence
from gripforce.simulate import (
    Protocol,
    Runner,
    Scenario,
    Sensor,
    SimulationConfig,
    load_scenario,
    multisine,
    simulate,
    simulate_batch,
)

TS = 1e-4


def _run_cli(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "gripforce.cli", *args], capture_output=True, text=True,
                          timeout=300)


# ------------------------------------------------------------------------------------------ exactness
@pytest.mark.parametrize("wp", [SOFT, HARD, Workpiece(m_w=0.23, k_w=2345.0, b_w=432.0)])
def test_pi_loop_equals_independent_discrete_computation(wp: Workpiece) -> None:
    """With the linear PI controller the engine equals scipy's dlsim on the discretised closed loop."""
    cfg = PIConfig(k_p=0.2, k_i=8.0)
    sc = Scenario(workpiece=wp, controller="pi", controller_config=cfg, estimator="none")
    res = simulate(scenario=sc)
    g = sc.gripper
    plant = Plant(gripper=g, workpiece=wp)
    # Reference: scipy's own ZOH discretisation (not the engine's expm code).
    Ad, Bd, Cd, Dd, _ = scipy.signal.cont2discrete((plant.A, plant.B.reshape(4, 1), plant.C.reshape(1, 4),
                                                    np.zeros((1, 1))), TS, method="zoh")
    n_id = 10_000
    t = np.arange(n_id) * TS
    u_id = multisine(t)  # spec §6 identification input
    _, y_id, x_id = scipy.signal.dlsim((Ad, Bd, Cd, Dd, TS), u_id, t=t)
    x_end = Ad @ x_id[-1] + Bd[:, 0] * u_id[-1]
    # Closed loop of the force phase: state [x; I], input F = 10 N.
    kp, ki, F = cfg.k_p, cfg.k_i, 10.0
    A_cl = np.block([[Ad - kp * Bd @ Cd, ki * Bd], [-TS * Cd, np.ones((1, 1))]])
    B_cl = np.vstack([kp * Bd, [[TS]]])
    C_cl = np.hstack([Cd, np.zeros((1, 1))])
    y0 = float((Cd @ x_end)[0])
    I0 = y0 / (g.K_u * ki)  # bumpless start (PIConfig docstring)
    t_f = np.arange(10_000) * TS
    _, y_f, _ = scipy.signal.dlsim((A_cl, B_cl, C_cl, np.zeros((1, 1)), TS), np.full(t_f.size, F), t=t_f,
                                   x0=np.concatenate([x_end, [I0]]))
    y_ref = np.concatenate([y_id[:, 0], y_f[:, 0]])
    np.testing.assert_allclose(res.signals["y_true_N"], y_ref, rtol=0, atol=1e-10 * np.max(np.abs(y_ref)))


# ----------------------------------------------------------------------------------------- convergence
def _vss_bl_continuous(wp: Workpiece, cfg: VSSBLConfig, F: float, T: float, t_eval: np.ndarray) -> np.ndarray:
    """The continuous closed loop of vss-bl from rest, integrated by Radau at rtol 1e-10."""
    plant = Plant(workpiece=wp)
    A, B, C = plant.matrices

    def rhs(_t: float, z: np.ndarray) -> np.ndarray:
        x, integ = z[:4], z[4]
        y = C @ x
        e0 = F - y
        s = cfg.c * integ + e0
        u = (cfg.psi1 * abs(y) + cfg.psi5 * abs(e0) + cfg.k_f) * min(1.0, max(-1.0, s / cfg.phi))
        return np.concatenate([A @ x + B * u, [e0]])

    z0 = np.zeros(5)
    z0[4] = -F / cfg.c  # integral started on the surface, s(0) = 0 (spec §5)
    sol = scipy.integrate.solve_ivp(rhs, (0.0, T), z0, method="Radau", rtol=1e-10, atol=1e-12, t_eval=t_eval)
    return sol.y[:4].T @ C


def test_vss_bl_converges_to_continuous_loop_at_first_order() -> None:
    """As Ts -> 0 the sampled vss-bl trace converges to the continuous loop; ZOH + Euler integral: order 1."""
    wp = HARD
    cfg = VSSBLConfig()
    T = 0.2
    t_eval = np.linspace(0.0, T, 41)
    y_ct = _vss_bl_continuous(wp, cfg, 10.0, T, t_eval)
    errs = []
    tss = (2e-4, 1e-4, 5e-5, 2.5e-5)
    for ts in tss:
        sc = Scenario(workpiece=wp, controller="vss-bl", estimator="none",
                      protocol=Protocol(identification_s=0.0, force_phase_s=T),
                      simulation=SimulationConfig(sample_period_s=ts))
        res = simulate(scenario=sc)
        idx = np.round(t_eval[:-1] / ts).astype(int)
        errs.append(np.max(np.abs(res.signals["y_true_N"][idx] - y_ct[:-1])))
    orders = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    assert errs[-1] < 0.02, errs
    np.testing.assert_allclose(orders, 1.0, atol=0.1)


# ---------------------------------------------------------------------------------------- paper claims
@pytest.mark.parametrize("wp", [SOFT, HARD], ids=["soft", "hard"])
def test_paper_claims_reference_protocol(wp: Workpiece) -> None:
    """Spec §6: vss chatters without overshoot; vss-ao (physical) has neither; the chattering ratio > 20."""
    vss = simulate(scenario=Scenario(controller="vss", workpiece=wp))
    ao = simulate(scenario=Scenario(controller="vss-ao", estimator="physical", workpiece=wp))
    assert vss.termination == ao.termination == "completed"
    assert vss.metrics["overshoot_pct"] < 1.0
    assert abs(vss.metrics["steady_state_error_N"]) < 0.01
    assert vss.metrics["u_hf_rms_V"] > 1.0
    assert ao.metrics["overshoot_pct"] < 0.1
    assert ao.metrics["ripple_N"] < 5e-3
    assert ao.metrics["u_hf_rms_V"] < 0.1
    assert vss.metrics["u_hf_rms_V"] / ao.metrics["u_hf_rms_V"] > 20.0


def test_metrics_of_a_run_match_control_step_info() -> None:
    """The engine's step metrics equal python-control's step_info on the stored trace (increment form)."""
    control = pytest.importorskip("control")
    res = simulate(scenario=Scenario(controller="pi", estimator="none", workpiece=SOFT))
    y = res.signals["y_true_N"][res.k_force:]
    t = np.arange(y.size) * TS
    info = control.step_info(y - y[0], t, final_output=10.0 - y[0])
    assert res.metrics["overshoot_pct"] == pytest.approx(info["Overshoot"], rel=5e-3, abs=1e-9)
    assert abs(res.metrics["rise_time_s"] - info["RiseTime"]) <= TS
    assert abs(res.metrics["settling_time_s"] - info["SettlingTime"]) <= TS


# ------------------------------------------------------------------------------------------- runner
@pytest.mark.parametrize("ctrl,est", [("vss-ao", "physical"), ("vss-ao", "rls"), ("sta", "none"),
                                      ("vss", "none"), ("pi", "none")])
def test_runner_is_bit_equal_to_simulator(ctrl: str, est: str) -> None:
    """Driven by the simulator's measured samples, the real-time runner issues the same commands, bit for bit."""
    sc = Scenario(controller=ctrl, estimator=est, workpiece=HARD, sensor=Sensor(noise_std_N=0.01, seed=3))
    res = simulate(scenario=sc)
    runner = Runner(sc)
    y = res.signals["y_meas_N"]
    u_sim = res.signals["u_V"]
    k_f = res.k_force
    u = np.empty_like(u_sim)
    for k in range(k_f):
        u[k] = runner.observe(y[k], u_sim[k])
    runner.freeze()
    for k in range(k_f, y.size):
        u[k] = runner.step(y[k], 10.0)
    assert np.array_equal(u, u_sim)


# --------------------------------------------------------------------------------------- termination
def test_vss_ao_at_1ms_ends_with_a_reason() -> None:
    """Spec §5: u_eq inverts the plant, so vss-ao is unstable at Ts = 1 ms; the run says so."""
    sc = Scenario(controller="vss-ao", simulation=SimulationConfig(sample_period_s=1e-3))
    res = simulate(scenario=sc)
    assert res.termination in ("saturated", "force_limit", "diverged")
    assert math.isnan(res.metrics["overshoot_pct"])
    out = _run_cli("simulate", "--ts", "1e-3", "--controller", "vss-ao", "--json")
    assert out.returncode == 0, out.stderr
    obj = json.loads(out.stdout)
    assert obj["termination"] in ("saturated", "force_limit", "diverged")
    assert obj["overshoot_pct"] is None


def test_divergent_case_does_not_stop_the_batch() -> None:
    """A case that runs away ends with its reason; the other cases of the same batch complete."""
    good = Scenario(controller="vss", workpiece=SOFT)
    # 500 V of authority and a 2 kN reference drive the true force past the 1 kN limit.
    bad = Scenario(controller="vss", workpiece=HARD, protocol=Protocol(force_N=2000.0),
                   simulation=SimulationConfig(u_max_V=500.0))
    res = simulate_batch([good, bad, good])
    assert res.termination_names() == ["completed", "force_limit", "completed"]
    assert np.isnan(res.metrics[1, 0]) and np.isfinite(res.metrics[0, 0])
    np.testing.assert_array_equal(res.metrics[0], res.metrics[2])


def test_serial_and_parallel_kernels_and_threads_agree() -> None:
    """parallel=False (the calling thread), the parallel loop, and two threads at once give the same bits.

    The batch mixes sensor delays (the ring buffer), noise (the generator state) and traces, the arrays the
    time loop uses through borrowed views.
    """
    from concurrent.futures import ThreadPoolExecutor

    wps = [SOFT, HARD, dataclasses.replace(SOFT, k_w=2500.0), dataclasses.replace(HARD, b_w=700.0)] * 2
    scs = [Scenario(controller="vss-ao", workpiece=wp,
                    sensor=Sensor(noise_std_N=0.01 * (i % 3), quantization_N=0.002 * (i % 2), delay_samples=i % 3,
                                  seed=3))
           for i, wp in enumerate(wps)]
    par = simulate_batch(scs, n_traces=3)
    ser = simulate_batch(scs, n_traces=3, parallel=False)
    with ThreadPoolExecutor(2) as ex:
        threaded = list(ex.map(lambda _: simulate_batch(scs, n_traces=3, parallel=False), range(2)))
    for r in (ser, *threaded):
        np.testing.assert_array_equal(r.metrics, par.metrics)
        assert r.estimates.tobytes() == par.estimates.tobytes()  # records, NaN fields included
        np.testing.assert_array_equal(r.traces, par.traces)
        assert r.termination_names() == par.termination_names()
    assert par.termination_names().count("completed") >= 6  # a delay may saturate vss-ao: that is a result too


def test_run_case_takes_strided_and_read_only_arrays() -> None:
    """The loop's borrowed views are only for C-contiguous, writable arrays; others are used as they are."""
    from gripforce.sim import engine
    from gripforce.simulate import pack_batch, protocol_arrays

    sc = Scenario(controller="vss-ao", sensor=Sensor(noise_std_N=0.01, seed=1))
    pa = protocol_arrays(sc.protocol, sc.sample_period_s)

    def run(**arrays):
        b = pack_batch([sc], pa)._replace(**arrays)
        out = engine.Outputs(trace=np.empty((1, pa.n, engine.N_SIG)), metrics=np.empty((1, 9)),
                             termination=np.empty(1, dtype=np.int8), steps=np.empty(1, dtype=np.int64))
        engine.run_batch_serial(b, out)
        return out.trace, out.metrics

    ref_trace, ref_metrics = run(shape=np.ascontiguousarray(pa.shape))
    strided_shape = np.repeat(pa.shape, 2)[::2]  # the same values, every other element of a buffer
    read_only_u = pa.u_open.copy()
    read_only_u.flags.writeable = False
    b0 = pack_batch([sc], pa)
    strided_plant = np.repeat(b0.plant, 2)[::2]  # the plant records, every other element of a buffer
    for arrays in ({"shape": strided_shape}, {"u_open": read_only_u}, {"plant": strided_plant}):
        trace, metrics = run(**arrays)
        np.testing.assert_array_equal(trace, ref_trace)
        np.testing.assert_array_equal(metrics, ref_metrics)


def test_plain_python_mode_matches_the_compiled_loop() -> None:
    """With NUMBA_DISABLE_JIT=1 the same source runs as plain Python (for debugging): same u, to rounding."""
    import os

    code = ("import json; from gripforce.simulate import Scenario, Protocol, Sensor, simulate\n"
            "sc = Scenario(controller='vss-ao', protocol=Protocol(identification_s=0.02, force_phase_s=0.02),"
            " sensor=Sensor(noise_std_N=0.01, delay_samples=1, seed=2))\n"
            "print(json.dumps(simulate(scenario=sc).signals['u_V'].tolist()))\n")
    out = subprocess.run([sys.executable, "-W", "ignore", "-c", code], capture_output=True, text=True, timeout=600,
                         env={**os.environ, "NUMBA_DISABLE_JIT": "1"})
    assert out.returncode == 0, out.stderr
    u_py = np.array(json.loads(out.stdout))
    sc = Scenario(controller="vss-ao", protocol=Protocol(identification_s=0.02, force_phase_s=0.02),
                  sensor=Sensor(noise_std_N=0.01, delay_samples=1, seed=2))
    u_jit = simulate(scenario=sc).signals["u_V"]
    np.testing.assert_allclose(u_py, u_jit, rtol=1e-9, atol=1e-12)


# ---------------------------------------------------------------------------------------------- sensor
def test_noise_quantisation_delay_order() -> None:
    """Measured = delay_d(quantise(true + sigma n)), with n the case's documented noise stream."""
    sensor = Sensor(noise_std_N=0.02, quantization_N=0.005, delay_samples=3, seed=11)
    res = simulate(scenario=Scenario(controller="vss", estimator="none", sensor=sensor))
    y = res.signals["y_true_N"]
    n = normal_sequence(11, 0, y.size)
    expected = 0.005 * np.floor((y + 0.02 * n) / 0.005 + 0.5)
    np.testing.assert_array_equal(res.signals["y_meas_N"][3:], expected[:-3])
    np.testing.assert_array_equal(res.signals["y_meas_N"][:3], 0.0)


def test_same_seed_same_bits_other_seed_differs() -> None:
    a = simulate(scenario=Scenario(sensor=Sensor(noise_std_N=0.01, seed=5)))
    b = simulate(scenario=Scenario(sensor=Sensor(noise_std_N=0.01, seed=5)))
    c = simulate(scenario=Scenario(sensor=Sensor(noise_std_N=0.01, seed=6)))
    assert np.array_equal(a.signals["u_V"], b.signals["u_V"])
    assert not np.array_equal(a.signals["u_V"], c.signals["u_V"])


# ------------------------------------------------------------------------------------------------- I/O
def test_out_dir_round_trips(tmp_path) -> None:
    pd = pytest.importorskip("pandas")
    sc = Scenario(controller="sta", workpiece=Workpiece(k_w=3210.0, b_w=654.0), sensor=Sensor(noise_std_N=0.01))
    res = simulate(scenario=sc)
    res.save(tmp_path)
    assert load_scenario(tmp_path / "scenario.toml") == sc
    df = pd.read_parquet(tmp_path / "trace.parquet")
    np.testing.assert_array_equal(df["u_V"].to_numpy(), res.signals["u_V"])
    csv = pd.read_csv(tmp_path / "trace.csv", comment="#")
    np.testing.assert_allclose(csv["y_true_N"].to_numpy(), res.signals["y_true_N"], rtol=1e-15)
    meta = json.loads((tmp_path / "metrics.json").read_text())
    assert meta["termination"] == "completed"
    assert meta["gripforce_version"]


def test_reference_shapes() -> None:
    """Ramp reference: y_d rises linearly from the force at the step to F over ramp_s."""
    sc = Scenario(controller="vss-ao", protocol=Protocol(reference="ramp", ramp_s=0.2))
    res = simulate(scenario=sc)
    yd = res.signals["y_ref_N"][res.k_force:]
    y0 = res.signals["y_meas_N"][res.k_force]
    k = np.arange(yd.size)
    expected = y0 + (10.0 - y0) * np.clip(k * TS / 0.2, 0, 1)
    np.testing.assert_allclose(yd, expected, rtol=0, atol=1e-12)
    assert res.metrics["overshoot_pct"] < 0.1


# ---------------------------------------------------------------------------------------------- bad input
def test_scenario_rejects_bad_combinations() -> None:
    with pytest.raises(ConfigError, match="valid controllers"):
        Scenario(controller="lqr")
    with pytest.raises(ConfigError, match="valid estimators"):
        Scenario(controller="vss-ao", estimator="kalman")
    with pytest.raises(ConfigError, match="needs an estimator"):
        Scenario(controller="vss-ao", estimator="none")
    with pytest.raises(ParameterError, match="whole multiple"):
        Scenario(simulation=SimulationConfig(sample_period_s=3e-4))
    with pytest.raises(ParameterError, match=r"protocol\.force_N"):
        Protocol(force_N=-1.0)


@pytest.mark.parametrize("args,needle", [
    (["--controller", "lqr"], "valid controllers: vss, vss-ao"),
    (["--estimator", "kalman"], "valid estimators: none, paper, rls, physical"),
    (["--ts", "0"], "simulation.sample_period_s"),
    (["--ts=-1e-4"], "simulation.sample_period_s"),
    (["--ts", "3e-4"], "whole multiple"),
    (["--force", "-5"], "--force"),
    (["--force", "nan"], "--force"),
    (["--k-w", "nan"], "workpiece.k_w"),
    (["--noise-std", "-0.1"], "sensor.noise_std_N"),
    (["--ts", "abc"], "not a number"),
])
def test_cli_bad_input_exits_2(args: list[str], needle: str) -> None:
    out = _run_cli("simulate", *args)
    assert out.returncode == 2, (out.stdout, out.stderr)
    assert needle in out.stderr
    assert "Traceback" not in out.stderr


def test_cli_simulate_json_keys() -> None:
    out = _run_cli("simulate", "--json", "--k-w", "777", "--b-w", "555")
    assert out.returncode == 0, out.stderr
    obj = json.loads(out.stdout)
    keys = {"controller", "estimator", "termination", "overshoot_pct", "rise_time_s", "settling_time_s",
            "steady_state_error_N", "ripple_N", "u_hf_rms_V", "u_tv_V_per_s", "u_reversals_per_s",
            "u_max_abs_V", "k_w", "b_w", "m_w"}
    assert keys <= set(obj)
    assert obj["k_w"] == pytest.approx(777.0, rel=1e-3)
    assert obj["b_w"] == pytest.approx(555.0, rel=1e-3)
    assert obj["overshoot_pct"] < 0.1


def test_cli_protocol_flags() -> None:
    """Reference shape, phase durations and adaptation are configurable on the command line."""
    out = _run_cli("simulate", "--json", "--controller", "vss-ao-online", "--identification-s", "0",
                   "--force-phase-s", "0.5", "--keep-adapting", "--reference", "ramp", "--ramp-s", "0.2")
    assert out.returncode == 0, out.stderr
    obj = json.loads(out.stdout)
    assert obj["termination"] == "completed"
    assert obj["overshoot_pct"] < 1.0
    bad = _run_cli("simulate", "--force-phase-s", "0.00015")
    assert bad.returncode == 2 and "whole multiple" in bad.stderr
    bad = _run_cli("simulate", "--reference", "sine")
    assert bad.returncode == 2 and "invalid choice" in bad.stderr


@pytest.mark.parametrize("args,needle", [
    (["--plot", "/nonexistent-dir/f.png"], "does not exist"),
    (["--plot", "f.txt"], "unknown image format"),
    (["--ts", "1e-8"], "simulation.sample_period_s"),
])
def test_cli_more_bad_input(args: list[str], needle: str) -> None:
    out = _run_cli("simulate", *args)
    assert out.returncode == 2 and needle in out.stderr and "Traceback" not in out.stderr


def test_non_utf8_config_is_a_clear_error(tmp_path) -> None:
    p = tmp_path / "b.toml"
    p.write_bytes(b"\xff\xfe")
    out = _run_cli("simulate", "--config", str(p))
    assert out.returncode == 2 and "not UTF-8" in out.stderr and "Traceback" not in out.stderr


def test_scenario_rejects_wrong_types() -> None:
    with pytest.raises(ConfigError, match=r"Scenario\.workpiece must be a Workpiece"):
        simulate(workpiece="hard")
    with pytest.raises(ConfigError, match=r"Scenario\.gripper must be a Gripper"):
        Scenario(gripper=HARD)


def test_trapezoid_metrics_refer_to_where_the_reference_ends() -> None:
    """A trapezoid returns to the start force: the steady-state error is measured against that."""
    res = simulate(scenario=Scenario(protocol=Protocol(reference="trapezoid")))
    assert abs(res.metrics["steady_state_error_N"]) < 1e-3
