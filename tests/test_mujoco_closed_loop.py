"""MuJoCo as a second plant (issue #14), closed loop through the Runner: every controller against the exact
engine, the identified workpiece, and the compiled loop against a plain-Python loop of Runner steps.

The exact engine (``gripforce.simulate.simulate``, the exact ZOH plant) is the reference; MuJoCo is an
independent integration of the same physics plus a 1 g pad (docs/mujoco.md), so agreement is a check of both.
"""

from __future__ import annotations

import functools
import math

import numpy as np
import pytest

mujoco = pytest.importorskip("mujoco")

from gripforce.controllers import CONTROLLERS  # noqa: E402
from gripforce.cosim.mujoco import MujocoPlant, simulate_mujoco  # noqa: E402
from gripforce.params import HARD, SOFT, Workpiece  # noqa: E402
from gripforce.sim.noise import normal_sequence  # noqa: E402
from gripforce.simulate import (  # noqa: E402
    Protocol,
    Runner,
    Scenario,
    Sensor,
    SimulationResult,
    protocol_arrays,
    simulate,
)

TOL_N = 0.02  # issue #14: 0.2 % of 10 N, RMS and maximum, over the whole protocol
PAD_TOL_N = 1e-4  # against the pad model: MuJoCo's integration error (observed: 5e-7 N at most)
MID = Workpiece(k_w=1234.0, b_w=345.0)  # inside the known box: the identified b_w is not clipped to its edge
WORKPIECES = {"soft": SOFT, "hard": HARD, "mid": MID}


def pad_model(wp: Workpiece) -> Workpiece:
    """What MuJoCo's faithful model is: the 1 g pad rides on the workpiece and adds its mass to m_w."""
    return Workpiece(m_w=wp.m_w + 1e-3, k_w=wp.k_w, b_w=wp.b_w)


@functools.cache
def runs(controller: str, wp: str, reference: str = "step") -> dict[str, SimulationResult]:
    """The exact engine on the spec's plant and on the pad model, and MuJoCo, on the reference protocol."""
    sc = Scenario(controller=controller, workpiece=WORKPIECES[wp], protocol=Protocol(reference=reference))
    return {"exact": simulate(scenario=sc), "pad": simulate(scenario=sc.replace(workpiece=pad_model(sc.workpiece))),
            "mujoco": simulate_mujoco(scenario=sc)}


def diff(r: dict[str, SimulationResult], ref: str) -> np.ndarray:
    return r["mujoco"].signals["y_true_N"] - r[ref].signals["y_true_N"]


SMOOTH = [c for c in CONTROLLERS if c != "vss"]
CASES = [(c, "soft", "step") for c in CONTROLLERS] + [("vss-ao", "hard", "step"), ("vss", "hard", "step"),
                                                       ("sta", "hard", "ramp"), ("vss-ao-online", "hard", "trapezoid"),
                                                       ("vss-ao", "mid", "step")]


@pytest.mark.slow
@pytest.mark.parametrize("controller,wp,reference", CASES)
def test_closed_loop_is_the_pad_model(controller: str, wp: str, reference: str) -> None:
    """MuJoCo's loop is the exact engine's loop on the pad model: the only difference to the spec's plant is the
    pad's mass. Within 0.1 mN at every sample for commands continuous in the measured force; vss and vss-ao
    switch on sgn(s), and a sub-uN difference can flip one sample's sign near s = 0 (vss-ao: 1.5 mN once on the
    soft workpiece), so for them 0.1 mN holds in the open-loop phase and 5 mN over the run."""
    r = runs(controller, wp, reference)
    assert r["mujoco"].termination == r["pad"].termination == "completed"
    d = np.abs(diff(r, "pad"))
    k_f = r["mujoco"].k_force
    assert np.max(d[:k_f]) < PAD_TOL_N
    assert np.max(d) < (5e-3 if controller in ("vss", "vss-ao") else PAD_TOL_N)
    # every signal of the paper's model, plus MuJoCo's positions (its lumped motor traces no armature current,
    # which the engine's hybrid plant does)
    assert set(r["exact"].signals) - {"current_A"} < set(r["mujoco"].signals)
    assert np.max(r["mujoco"].signals["pad_gap_m"]) <= 0.0  # permanent contact at gap 0


@pytest.mark.slow
@pytest.mark.parametrize("controller,wp,reference", [c for c in CASES if c[0] != "vss"])
def test_closed_loop_force_agrees_with_exact_engine(controller: str, wp: str, reference: str) -> None:
    """Issue #14's target: the true force is within 20 mN (0.2 % of 10 N) of the exact engine's on the spec's
    plant, RMS and maximum, over the identification and force phases."""
    r = runs(controller, wp, reference)
    assert r["exact"].termination == r["mujoco"].termination == "completed"
    d = diff(r, "exact")
    assert np.sqrt(np.mean(d**2)) < TOL_N and np.max(np.abs(d)) < TOL_N
    ex, mj = r["exact"].metrics, r["mujoco"].metrics
    assert mj["steady_state_error_N"] == pytest.approx(ex["steady_state_error_N"], abs=1e-3, nan_ok=True)
    assert mj["settling_time_s"] == pytest.approx(ex["settling_time_s"], abs=2e-3, nan_ok=True)  # NaN: not settled


@pytest.mark.slow
@pytest.mark.parametrize("wp", ["soft", "hard"])
def test_vss_misses_the_trace_target_by_its_chattering_phase(wp: str) -> None:
    """Not met for vss: its switching makes a 0.08 N limit cycle whose phase the pad's 1 g shifts, so the traces
    part by up to that ripple (RMS 9 mN soft, 26 mN hard). The exact engine itself parts from the spec's plant by
    the same amount when given the pad; the 10 ms means and the metrics agree."""
    r = runs("vss", wp)
    d = diff(r, "exact")
    d_pad = r["pad"].signals["y_true_N"] - r["exact"].signals["y_true_N"]
    ripple = r["exact"].metrics["ripple_N"]
    assert 0.05 < ripple < 0.1
    assert np.max(np.abs(d)) <= ripple + 5e-3
    assert np.max(np.abs(d)) == pytest.approx(np.max(np.abs(d_pad)), rel=1e-3)
    mean10 = np.convolve(d, np.ones(100) / 100, mode="valid")
    assert np.max(np.abs(mean10)) < 5e-3
    ex, mj = r["exact"].metrics, r["mujoco"].metrics
    assert mj["overshoot_pct"] == pytest.approx(ex["overshoot_pct"], abs=0.01)
    assert mj["ripple_N"] == pytest.approx(ex["ripple_N"], abs=1e-3)


@pytest.mark.slow
@pytest.mark.parametrize("wp", ["mid", "hard"])
def test_identified_workpiece_agrees(wp: str) -> None:
    """The physical estimator run on MuJoCo's force identifies k_w and b_w within 0.5 % of what it identifies on
    the exact engine, and of the true values; m_w comes out near m_w + m_pad, the mass MuJoCo really moves."""
    r = runs("vss-ao", wp)
    ex, mj = r["exact"].identified, r["mujoco"].identified
    true = WORKPIECES[wp]
    for key in ("k_w", "b_w"):
        assert mj[key] == pytest.approx(ex[key], rel=5e-3)
        assert mj[key] == pytest.approx(getattr(true, key), rel=5e-3)
    assert mj["m_w"] == pytest.approx(true.m_w + 1e-3, rel=0.02)


def python_loop(sc: Scenario, plant: MujocoPlant) -> tuple[np.ndarray, np.ndarray]:
    """The co-simulation written out in plain Python with MuJoCo's bindings and Runner.observe/step, and the
    sensor model of engine.run_case (noise from the case's stream, then quantisation, then delay)."""
    Ts = sc.sample_period_s
    pa = protocol_arrays(sc.protocol, Ts)
    m, d = plant.model, plant.data
    plant.reset()
    nsub = plant.substeps(Ts)
    runner = Runner(sc)
    s = sc.sensor
    z = normal_sequence(s.seed, 0, pa.n)
    ring = [0.0] * (s.delay_samples + 1)
    y_true = np.empty(pa.n)
    u = np.empty(pa.n)
    y_start = math.nan
    for k in range(pa.n):
        y_true[k] = d.sensordata[2]
        y_s = y_true[k] + s.noise_std_N * z[k]
        y_s = s.quantization_N * math.floor(y_s / s.quantization_N + 0.5)  # |y/step| << 2^52 here
        ring[k % len(ring)] = y_s
        y_m = ring[(k + 1) % len(ring)] if k >= s.delay_samples else 0.0
        if k < pa.k_force:
            u[k] = runner.observe(y_m, pa.u_open[k])
        else:
            if k == pa.k_force:
                y_start = y_m
                runner.freeze()
            F = sc.protocol.force_N
            u[k] = runner.step(y_m, y_start + (F - y_start) * pa.shape[k], (F - y_start) * pa.shape_dot[k])
        d.ctrl[0] = u[k]
        mujoco.mj_forwardSkip(m, d, mujoco.mjtStage.mjSTAGE_VEL, 1)
        mujoco.mj_checkAcc(m, d)
        mujoco.mj_RungeKutta(m, d, 4)
        for _ in range(nsub - 1):
            mujoco.mj_step(m, d)
        mujoco.mj_forward(m, d)
    return y_true, u


@pytest.mark.parametrize("controller,estimator", [("vss-ao", "physical"), ("sta", "none"), ("vss-ao-online",
                                                                                            "physical")])
def test_compiled_loop_is_a_python_loop_of_runner_steps(controller: str, estimator: str) -> None:
    """The compiled co-simulation equals, bit for bit, the loop written in Python around Runner with MuJoCo's
    bindings: the same step, the same sensor model (noise, quantisation, delay) and the same protocol."""
    sc = Scenario(controller=controller, estimator=estimator, workpiece=Workpiece(k_w=2500.0, b_w=600.0),
                  protocol=Protocol(identification_s=0.03, force_phase_s=0.04, reference="ramp", ramp_s=0.02),
                  sensor=Sensor(noise_std_N=0.01, quantization_N=1e-3, delay_samples=2, seed=11))
    plant = MujocoPlant.from_params(sc.gripper, sc.workpiece)
    res = simulate_mujoco(scenario=sc, plant=plant)
    y_true, u = python_loop(sc, plant)
    assert res.termination == "completed"
    assert np.array_equal(res.signals["y_true_N"], y_true)
    assert np.array_equal(res.signals["u_V"], u)
    assert np.array_equal(res.signals["y_meas_N"][:2], [0.0, 0.0])  # the delay: nothing measured yet


def test_runs_are_repeatable_and_leave_the_runner_state_alone() -> None:
    """Two runs on one plant give the same bits (the plant is reset), and ``simulate_mujoco`` does not depend on
    anything left in MuJoCo's data by a previous run."""
    sc = Scenario(controller="pi", protocol=Protocol(identification_s=0.02, force_phase_s=0.05))
    plant = MujocoPlant.from_params()
    a = simulate_mujoco(scenario=sc, plant=plant)
    plant.data.qpos[:] = 1.0
    b = simulate_mujoco(scenario=sc, plant=plant)
    assert np.array_equal(a.signals["y_true_N"], b.signals["y_true_N"])
    assert np.array_equal(a.signals["u_V"], b.signals["u_V"])


def test_sensor_model_is_the_engines() -> None:
    """MuJoCo's measured force is built from its true force exactly as the engine builds its own: noise from the
    case's stream, quantisation, then delay. If the engine's sensor model changes, this fails for the engine."""
    s = Sensor(noise_std_N=0.02, quantization_N=2e-3, delay_samples=3, seed=5)
    sc = Scenario(controller="pi", sensor=s, protocol=Protocol(identification_s=0.02, force_phase_s=0.03))
    z = normal_sequence(s.seed, 0, 500)
    for res in (simulate(scenario=sc), simulate_mujoco(scenario=sc)):
        y, y_m = res.signals["y_true_N"], res.signals["y_meas_N"]
        d, q = s.delay_samples, s.quantization_N
        want = [0.0] * d + [q * math.floor((y[k] + s.noise_std_N * z[k]) / q + 0.5) for k in range(y.size - d)]
        assert np.array_equal(y_m, want)
