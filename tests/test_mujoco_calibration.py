"""Issue #15 on a plant gripforce did not write: calibrate, identify and control from logs recorded in MuJoCo.

References and where they come from:

- the calibrated lumped values: the closed forms of spec §2/§8 in tests/calib_reference.py (``ref.lumped``) of
  the gripper MuJoCo was built from; MuJoCo shares no model code with the fit;
- the identified workpiece: the one MuJoCo was built with;
- control: the same loop with the perturbed gripper's true model (the oracle), in MuJoCo too.

Tolerances are those of the synthetic round trips (tests/test_calibrate.py, docs/calibration.md): 1 % and
3 standard errors per lumped parameter; vss-ao-online's ripple and overshoot within 10 %. MuJoCo's model has a
1 g pad the lumped model lacks (docs/mujoco.md): the calibration whose reference mass includes the pad is held to
those tolerances; the block's mass alone is the route docs/calibration.md reports beside it.
"""

from __future__ import annotations

import numpy as np
import pytest

mujoco = pytest.importorskip("mujoco")

import calib_reference as ref  # noqa: E402
from gripforce.calibration import calibrate  # noqa: E402
from gripforce.calibration.excitation import calibration_excitation  # noqa: E402
from gripforce.cosim.batch import simulate_batch_on  # noqa: E402
from gripforce.cosim.mujoco import MujocoPlant, simulate_mujoco  # noqa: E402
from gripforce.cosim.plantspec import PlantSpec  # noqa: E402
from gripforce.identify import from_log, identify  # noqa: E402
from gripforce.logs import Log  # noqa: E402
from gripforce.metrics import METRIC_NAMES  # noqa: E402
from gripforce.params import HARD, KNOWN_BOX, Gripper, Workpiece  # noqa: E402
from gripforce.simulate import Protocol, Scenario, Sensor  # noqa: E402

pytestmark = pytest.mark.slow

TS, NOISE, PAD = 1e-4, 0.01, 1e-3
PRE = 3000  # samples held at the first level before the log: MuJoCo starts at rest at zero force
LUMPED = ("M", "B", "K_u", "k_s", "b_s")
MUJOCO = PlantSpec(kind="mujoco")
REFERENCE = Workpiece(k_w=2000.0, b_w=50.0, m_w=0.5)


def _mujoco_log(g: Gripper, w: Workpiece, u: np.ndarray, seed: int) -> Log:
    """``u`` played on MuJoCo's model of ``g`` squeezing ``w`` after PRE samples at ``u[0]``; the played part."""
    exc = np.concatenate([np.full(PRE, u[0]), u])
    sc = Scenario(gripper=g, workpiece=w, controller="sta", sensor=Sensor(noise_std_N=NOISE, seed=seed),
                  protocol=Protocol(identification_s=exc.size * TS, force_phase_s=0.0, excitation="none"))
    res = simulate_mujoco(scenario=sc, plant=MujocoPlant.from_params(g, w), excitation=exc)
    assert res.termination == "completed"
    log = res.to_log()
    return Log.from_samples(u_V=log.u_V[PRE:], force_N=log.force_N[PRE:], sample_period_s=TS)


@pytest.fixture(scope="module")
def calibrated() -> list[tuple[Gripper, object, object]]:
    """Two perturbed grippers (+-30 %), each calibrated from a 2 s MuJoCo log: (truth, pad given, block only)."""
    u, _ = calibration_excitation(TS, 2.0)
    out = []
    for i, w in enumerate((REFERENCE, HARD)):
        g = ref.perturbed(np.random.default_rng(30_000 + i))
        log = _mujoco_log(g, w, u, 100 + i)
        with_pad = Workpiece(k_w=w.k_w, b_w=w.b_w, m_w=w.m_w + PAD)
        out.append((g, calibrate([log], reference=with_pad, gripper=Gripper()),
                    calibrate([log], reference=w, gripper=Gripper())))
    return out


def test_calibration_from_mujoco_logs_within_the_synthetic_tolerances(calibrated) -> None:
    """Reference mass with the pad: every lumped parameter within 1 % and 3 standard errors of the closed forms."""
    for g, res, _ in calibrated:
        assert res.converged, res.converged_reason
        truth = ref.lumped(g)
        for n in LUMPED:
            v, s = res.values[n], res.stderr[n]
            assert abs(v / truth[n] - 1) < 0.01, (n, v, truth[n])
            assert abs(v - truth[n]) < 3 * s, (n, v, truth[n], s)


def test_calibration_without_the_pad_still_within_one_percent(calibrated) -> None:
    """The block's mass alone (a user does not know the pad): 1 g on 0.1-0.5 kg stays inside 1 %."""
    for g, _, res in calibrated:
        truth = ref.lumped(g)
        for n in LUMPED:
            assert abs(res.values[n] / truth[n] - 1) < 0.01, (n, res.values[n], truth[n])


def test_identify_a_workpiece_from_a_mujoco_log_with_the_calibrated_gripper(calibrated) -> None:
    """identify's experiment run in MuJoCo, its log through from_log with the calibrated model: the true k_w, b_w."""
    g, res, _ = calibrated[0]
    w = Workpiece(k_w=1500.0, b_w=250.0)
    sc = Scenario(gripper=g, workpiece=w, estimator="physical", sensor=Sensor(noise_std_N=NOISE, seed=300),
                  model_gripper=res.gripper)
    run = identify(sc, duration_s=1.0, plant=MUJOCO)
    log = Log.from_samples(u_V=run.signals["u_V"], force_N=run.signals["y_meas_N"], sample_period_s=TS)
    fit = from_log(log, gripper=res.gripper)
    summary = fit.summary()
    # issue #14: the identified workpiece within 0.5 % (the pad's 1 g is in m_w, which physical does not fit)
    assert abs(summary["k_w"] / w.k_w - 1) < 0.005, summary["k_w"]
    assert abs(summary["b_w"] / w.b_w - 1) < 0.005, summary["b_w"]


def test_control_in_mujoco_with_the_calibrated_model_matches_the_oracle(calibrated) -> None:
    """vss-ao-online online for 1 s on the box corners: the calibrated model's worst ripple and overshoot within
    10 % of the true model's (the criterion of #15, on worst cases), and the nominal model's not (so it can fail)."""
    g, res, _ = calibrated[0]
    base = Scenario(controller="vss-ao-online", sensor=Sensor(noise_std_N=NOISE, seed=7),
                    protocol=Protocol(identification_s=0.0, force_phase_s=1.0, adapt_during_force=True))
    corners = [Workpiece(k_w=k, b_w=b) for k in (KNOWN_BOX.k_w_min, KNOWN_BOX.k_w_max)
               for b in (KNOWN_BOX.b_w_min, KNOWN_BOX.b_w_max)]
    cols = [METRIC_NAMES.index("ripple_N"), METRIC_NAMES.index("overshoot_pct")]
    worst = {}
    for row, model in (("oracle", None), ("calibrated", res.gripper), ("fallback", Gripper())):
        scs = [base.replace(gripper=g, model_gripper=model, workpiece=w) for w in corners]
        batch = simulate_batch_on(MUJOCO, scs, case_index=np.arange(len(scs)), seed=15, threads=2)
        assert np.all(batch.termination == 0), batch.termination_names()
        worst[row] = batch.metrics[:, cols].max(axis=0)
    assert np.all(worst["calibrated"] <= 1.1 * worst["oracle"]), worst
    assert worst["fallback"][0] > 1.1 * worst["oracle"][0], worst  # an uncalibrated model is visibly worse
