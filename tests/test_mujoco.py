"""MuJoCo as a second plant (issue #14), open loop: the MJCF mapping, the step response against the exact plant,
convergence as the substep shrinks, the naive mapping, the approach through a gap, and bad input.

References are independent of both gripforce's plant code and MuJoCo: the lumped values and (A, B, C) typed in
again from the spec (tests/conftest.py, ``ref``), discretised here with scipy's ``expm``; the pad model (the pad
rides on the workpiece, so its mass adds to m_w, docs/mujoco.md); scipy's ``solve_ivp`` with event location for
the free approach.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.linalg
from scipy.integrate import solve_ivp

mujoco = pytest.importorskip("mujoco")

from gripforce.cosim.mjcf import MujocoOptions, build_mjcf  # noqa: E402
from gripforce.cosim.mujoco import MujocoPlant, simulate_mujoco  # noqa: E402
from gripforce.errors import ConfigError, ParameterError  # noqa: E402
from gripforce.params import HARD, SOFT, Gripper, Workpiece  # noqa: E402
from gripforce.simulate import Protocol, Scenario, SimulationConfig, simulate  # noqa: E402

TS = 1e-4
STEP_WP = Workpiece(k_w=1234.0, b_w=345.0)
PAD = 1e-3


def exact_step(ref, wp: Workpiece, n: int, u: float = 1.0) -> np.ndarray:
    """Sampled force of spec §2's plant under a held ``u``: ZOH by the augmented-matrix exponential."""
    A, B, C = ref.matrices(Gripper(), wp)
    aug = np.zeros((5, 5))
    aug[:4, :4] = A * TS
    aug[:4, 4] = B * TS
    E = scipy.linalg.expm(aug)
    Ad, Bd = E[:4, :4], E[:4, 4]
    x = np.zeros(4)
    y = np.empty(n)
    for k in range(n):
        y[k] = C @ x
        x = Ad @ x + Bd * u
    return y


def with_pad(wp: Workpiece, pad: float = PAD) -> Workpiece:
    return Workpiece(m_w=wp.m_w + pad, k_w=wp.k_w, b_w=wp.b_w)


# ------------------------------------------------------------------------------------------------ mapping
def test_built_model_carries_the_lumped_parameters(ref) -> None:
    """The compiled model holds M, B, K_u (spec §2 formulas, conftest), k_s, b_s, the workpiece and the pad."""
    g, wp = Gripper(), HARD
    M, B, K_u = ref.lumped(g)
    p = MujocoPlant.from_params(g, wp, gap_m=3e-3, u_max_V=20.0)
    m = p.model
    jid = {n: m.joint(n).id for n in ("rack", "sensor", "workpiece")}
    assert m.body("finger").mass[0] == pytest.approx(M, rel=1e-15)
    assert m.dof_damping[m.jnt_dofadr[jid["rack"]]] == pytest.approx(B, rel=1e-15)
    assert m.actuator("motor").gear[0] == pytest.approx(K_u, rel=1e-15)
    assert list(m.actuator("motor").ctrlrange) == [-20.0, 20.0]
    assert (m.jnt_stiffness[jid["sensor"]], m.dof_damping[m.jnt_dofadr[jid["sensor"]]]) == (g.k_s, g.b_s)
    assert (m.jnt_stiffness[jid["workpiece"]], m.dof_damping[m.jnt_dofadr[jid["workpiece"]]]) == (wp.k_w, wp.b_w)
    assert m.body("workpiece").mass[0] == pytest.approx(wp.m_w, rel=1e-15)
    assert m.body("pad").mass[0] == pytest.approx(PAD, rel=1e-15)
    assert m.opt.timestep == 1e-5 and m.pair_solref[0, 0] == pytest.approx(2e-5, rel=1e-15)
    assert m.body("workpiece").pos[0] == 3e-3
    assert all(m.dof_armature == 0.0) and all(m.dof_frictionloss == 0.0) and not any(m.opt.gravity)


def test_force_sensor_reads_the_sensor_spring_damper() -> None:
    """The ``force`` sensor equals k_s q + b_s dq/dt from the sensor joint's own state, with q the compression."""
    g = Gripper()
    p = MujocoPlant.from_params(g, SOFT)
    m, d = p.model, p.data
    adr, dof = m.jnt_qposadr[m.joint("sensor").id], m.jnt_dofadr[m.joint("sensor").id]
    d.ctrl[0] = 2.0
    got, want = [], []
    for _ in range(300):
        mujoco.mj_step(m, d)
        mujoco.mj_forward(m, d)
        got.append(d.sensordata[2])
        want.append(-(g.k_s * d.qpos[adr] + g.b_s * d.qvel[dof]))  # the pad moves back (-x) under compression
    assert max(want) > 1.0
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-7)


# ----------------------------------------------------------------------------------- open loop vs exact
def test_one_volt_step_agrees_with_exact_plant(ref) -> None:
    """Issue #14: a 1 V step on (k_w, b_w) = (1234, 345) agrees with the exact plant within 5 mN over 1 s."""
    n = int(1.0 / TS)
    y = MujocoPlant.from_params(workpiece=STEP_WP).run_open_loop(np.ones(n), TS)["y_N"]
    y_ex = exact_step(ref, STEP_WP, n)
    assert np.max(np.abs(y - y_ex)) < 5e-3
    assert y[-1] == pytest.approx(y_ex[-1], abs=1e-4)  # both near K_u = 10.086 N at 1 V (spec §2: G(0) = K_u)


@pytest.mark.slow
def test_converges_to_the_pad_model_as_the_substep_shrinks(ref) -> None:
    """Against the pad model the error falls at least 3x per halving of the substep (RK4 with a contact whose
    time constant is two substeps); what remains against the spec's plant is the pad's mass (0.87 mN here)."""
    n = int(0.5 / TS)
    y_pad = exact_step(ref, with_pad(STEP_WP), n)
    y_spec = exact_step(ref, STEP_WP, n)
    errs = []
    for h in (2e-5, 1e-5, 5e-6):
        y = MujocoPlant.from_params(workpiece=STEP_WP, options=MujocoOptions(substep_s=h)).run_open_loop(
            np.ones(n), TS)["y_N"]
        errs.append(np.max(np.abs(y - y_pad)))
    assert errs[0] / errs[1] > 3.0 and errs[1] / errs[2] > 3.0, errs
    assert errs[1] < 2e-5
    pad_effect = np.max(np.abs(y_pad - y_spec))
    assert 5e-4 < pad_effect < 1.2e-3  # the pad model is what MuJoCo converges to, not the spec's plant


def test_euler_is_first_order_and_within_the_target(ref) -> None:
    """MuJoCo's default integrator meets the 5 mN target too, but converges only at first order."""
    n = int(0.3 / TS)
    y_pad = exact_step(ref, with_pad(STEP_WP), n)
    errs = []
    for h in (1e-5, 5e-6):
        opts = MujocoOptions(substep_s=h, integrator="Euler", contact_impedance=0.9)
        y = MujocoPlant.from_params(workpiece=STEP_WP, options=opts).run_open_loop(np.ones(n), TS)["y_N"]
        errs.append(np.max(np.abs(y - y_pad)))
    assert errs[0] < 5e-3
    assert 1.2 < errs[0] / errs[1] < 2.5, errs


# ------------------------------------------------------------------------------------------ naive mapping
def test_naive_contact_mapping_is_measurably_wrong(ref) -> None:
    """The sensor as MuJoCo's contact with solref = "-k_s -b_s" is not the spring-damper it suggests: the 1 V step
    is off by about 2.2 N (docs/mujoco.md), and sta overshoots by 2.4 % with 0.32 N of ripple, against
    0.001 % and 0.15 mN for the exact engine and the faithful model."""
    n = int(1.0 / TS)
    y_ex = exact_step(ref, STEP_WP, n)
    naive = MujocoOptions(mapping="naive")
    y = MujocoPlant.from_params(workpiece=STEP_WP, options=naive).run_open_loop(np.ones(n), TS)["y_N"]
    assert np.max(np.abs(y - y_ex)) > 1.5
    assert y[-1] == pytest.approx(y_ex[-1], abs=0.02)  # the DC gain survives: the error is in the dynamics
    sc = Scenario(controller="sta", workpiece=SOFT)
    ex = simulate(scenario=sc)
    nv = simulate_mujoco(scenario=sc, options=naive)
    assert nv.termination == "completed"
    assert nv.metrics["overshoot_pct"] > 1.5 and ex.metrics["overshoot_pct"] < 0.01
    assert nv.metrics["ripple_N"] > 0.2 and ex.metrics["ripple_N"] < 1e-3
    assert np.max(np.abs(nv.signals["y_true_N"] - ex.signals["y_true_N"])) > 0.3


# ------------------------------------------------------------------------------------------------- gap
def free_touch_time(g: Gripper, u: float, gap: float) -> float:
    """Finger (M, B, K_u u) and pad (m_pad on k_s, b_s) in free space until the pad reaches ``gap``: solve_ivp
    with event location, Radau at rtol 1e-12."""
    F = g.K_u * u

    def rhs(t: float, x: np.ndarray) -> list[float]:
        _, s, vr, vs = x  # finger position, pad relative to finger (sensor joint), their velocities
        f_s = -g.k_s * s - g.b_s * vs
        ar = (F - g.B * vr - f_s) / g.M
        return [vr, vs, ar, f_s / PAD - ar]

    def touch(t: float, x: np.ndarray) -> float:
        return x[0] + x[1] - gap

    touch.terminal = True  # type: ignore[attr-defined]
    sol = solve_ivp(rhs, (0.0, 5.0), [0.0] * 4, method="Radau", rtol=1e-12, atol=1e-15, events=touch)
    return float(sol.t_events[0][0])


@pytest.mark.parametrize("wp", [SOFT, HARD], ids=["soft", "hard"])
@pytest.mark.parametrize("gap,u", [(2e-3, 1.0), (2e-3, 2.4), (5e-3, 1.0), (5e-3, 2.4)])
def test_gap_contact_time(wp: Workpiece, gap: float, u: float) -> None:
    """Open loop at a constant voltage: MuJoCo's touch instant agrees with solve_ivp's event within 1e-8 s; no
    force before it but the pad's inertia (m_pad a, a at most K_u u / M, with a 20 % margin for the transient of
    the pad on its spring-damper); the force is never negative (one-sided contact)."""
    tr = MujocoPlant.from_params(workpiece=wp, gap_m=gap).run_open_loop(np.full(int(0.3 / TS), u), TS)
    tc = tr.contact_time_s
    assert abs(tc - free_touch_time(Gripper(), u, gap)) < 1e-8
    y = tr["y_N"]
    kc = math.ceil(tc / TS)
    assert np.all(tr["pad_gap_m"][:kc] > 0) and tr["pad_gap_m"][kc] <= 0
    g = Gripper()
    assert np.max(np.abs(y[:kc])) < 1.2 * PAD * g.K_u * u / g.M
    assert np.min(y) > -1e-6
    assert y[-1] > 0.5 * g.K_u * u * (0.3 if wp is SOFT else 0.9)  # pressing, towards K_u u


# ------------------------------------------------------------------------------------------- bad input
def _renamed(xml: str, old: str, new: str) -> str:
    """The built MJCF with one element renamed (the workpiece's body and geom keep their names)."""
    if old == "workpiece":
        return xml.replace('<joint name="workpiece"', f'<joint name="{new}"')
    return xml.replace(f'name="{old}"', f'name="{new}"').replace(f'joint="{old}"', f'joint="{new}"')


@pytest.mark.parametrize("old,kind", [("rack", "joint"), ("motor", "actuator"), ("force", "sensor"),
                                      ("workpiece", "joint")])
def test_user_mjcf_without_a_named_element(old: str, kind: str) -> None:
    xml = _renamed(build_mjcf(), old, "other")
    with pytest.raises(ConfigError, match=rf"no {kind} named '{old}'.*present: .*'other'"):
        MujocoPlant.from_xml(xml)


def test_user_mjcf_with_renamed_elements_is_the_same_plant() -> None:
    """A user's file whose elements have other names, mapped with ``names=``, runs exactly like the built one."""
    xml = build_mjcf(workpiece=HARD)
    for old, new in (("rack", "slider"), ("motor", "drive"), ("force", "ft"), ("workpiece", "part")):
        xml = _renamed(xml, old, new)
    user = MujocoPlant.from_xml(xml, names={"rack": "slider", "actuator": "drive", "sensor": "ft",
                                            "workpiece": "part"})
    built = MujocoPlant.from_params(workpiece=HARD)
    u = 0.5 + 0.3 * np.sin(np.arange(2000) * 0.01)
    a, b = user.run_open_loop(u, TS), built.run_open_loop(u, TS)
    assert np.array_equal(a["y_N"], b["y_N"]) and np.array_equal(a["x_w_m"], b["x_w_m"])
    assert np.isnan(a.contact_time_s)  # a user's model has no known pad geometry


def test_bad_models_and_options_are_clear_errors(tmp_path) -> None:
    with pytest.raises(ConfigError, match="MuJoCo cannot load it"):
        MujocoPlant.from_xml("<mujoco><worldbody><body></mujoco>")
    with pytest.raises(ConfigError, match="cannot read MJCF file"):
        MujocoPlant.from_file(tmp_path / "missing.xml")
    hinge = build_mjcf().replace('name="rack" type="slide"', 'name="rack" type="hinge"')
    with pytest.raises(ConfigError, match=r"'rack'.*must be a slide joint"):
        MujocoPlant.from_xml(hinge)
    noisy = build_mjcf().replace('<force name="force" site="sensor"/>', '<force name="force" site="sensor" '
                                                                        'noise="0.01"/>')
    with pytest.raises(ConfigError, match=r"MuJoCo noise.*\[sensor\]"):
        MujocoPlant.from_xml(noisy)
    with pytest.raises(ConfigError, match="unknown element role"):
        MujocoPlant.from_xml(build_mjcf(), names={"finger": "rack"})
    with pytest.raises(ParameterError, match=r"mujoco\.contact_timeconst_substeps"):
        MujocoOptions(contact_timeconst_substeps=1.0)
    with pytest.raises(ParameterError, match=r"mujoco\.integrator"):
        MujocoOptions(integrator="midpoint")
    with pytest.raises(ParameterError, match=r"mujoco\.pad_mass_kg"):
        MujocoOptions(pad_mass_kg=0.0)
    with pytest.raises(ParameterError, match="gap_m"):
        MujocoPlant.from_params(gap_m=-1e-3)
    with pytest.raises(ConfigError, match="either a plant or gap_m"):
        simulate_mujoco(plant=MujocoPlant.from_params(), gap_m=1e-3)


@pytest.mark.parametrize("h", [3e-5, 2e-4, 1.5e-5])
def test_substep_that_does_not_divide_ts(h: float) -> None:
    """A substep that does not divide Ts (or exceeds it) is refused, naming the field, the value and Ts."""
    plant = MujocoPlant.from_params(options=MujocoOptions(substep_s=h))
    with pytest.raises(ParameterError, match=r"mujoco.substep_s = .* divisor of the sample period Ts = 0.0001 s"):
        plant.run_open_loop(np.ones(10), TS)
    with pytest.raises(ParameterError, match=r"mujoco\.substep_s"):
        simulate_mujoco(scenario=Scenario(controller="sta"), plant=plant)
    with pytest.raises(ParameterError, match=r"mujoco\.substep_s"):
        MujocoPlant.from_xml(build_mjcf(), substep_s=-1.0)


def test_a_state_mujoco_resets_is_reported_as_diverged(tmp_path, monkeypatch) -> None:
    """MuJoCo silently resets a non-finite or huge state (with a warning): the run ends as diverged instead."""
    monkeypatch.chdir(tmp_path)  # MuJoCo appends its warning to MUJOCO_LOG.TXT in the working directory
    huge = build_mjcf().replace(f'gear="{Gripper().K_u!r}"', 'gear="1e12"')
    plant = MujocoPlant.from_xml(huge)
    assert plant.model.actuator("motor").gear[0] == 1e12
    res = simulate_mujoco(scenario=Scenario(controller="sta"), plant=plant)
    assert res.termination == "diverged" and res.steps == 1
    assert np.isnan(res.metrics["overshoot_pct"])


def test_unstable_loop_ends_like_the_engine() -> None:
    """vss-ao at Ts = 1 ms is unstable (spec §5): MuJoCo's run ends for the same reason as the exact engine's."""
    sc = Scenario(controller="vss-ao", simulation=SimulationConfig(sample_period_s=1e-3),
                  protocol=Protocol(identification_s=1.0, force_phase_s=1.0))
    ex = simulate(scenario=sc)
    mj = simulate_mujoco(scenario=sc, options=MujocoOptions(substep_s=1e-5))
    assert ex.termination != "completed"
    assert mj.termination == ex.termination
