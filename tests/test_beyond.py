"""vss-ao-online (issue #7): regression tests pinning the targets on soft, hard and the four box corners.

The targets are the issue's table; the cases are the paper's soft and hard workpieces and the corners of the
known box (spec §3), with seeded 0.01 N RMS sensor noise.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from gripforce import HARD, KNOWN_BOX, SOFT, Gripper
from gripforce.metrics import METRIC_NAMES
from gripforce.simulate import Protocol, Scenario, Sensor, SimulationConfig, simulate_batch

CASES = [SOFT, HARD, *KNOWN_BOX.corners()]
ONLINE = Protocol(identification_s=0.0, force_phase_s=1.0, adapt_during_force=True)
IDENT_FIRST = Protocol()
NOISE = Sensor(noise_std_N=0.01, seed=2026)
COL = {name: i for i, name in enumerate(METRIC_NAMES)}


def _run(protocol: Protocol, ts: float = 1e-4, **kw) -> np.ndarray:
    scs = [Scenario(controller="vss-ao-online", workpiece=wp, protocol=protocol, sensor=NOISE,
                    simulation=SimulationConfig(sample_period_s=ts), **kw) for wp in CASES]
    res = simulate_batch(scs)
    assert res.termination_names() == ["completed"] * len(CASES)
    return res.metrics


def test_online_from_t0_meets_first_row() -> None:
    """Issue #7 row 1: online from t = 0, 0.01 N noise, Ts = 1e-4 s."""
    m = _run(ONLINE)
    assert np.all(m[:, COL["overshoot_pct"]] <= 1.0), m[:, COL["overshoot_pct"]]
    assert np.all(m[:, COL["settling_time_s"]] <= 0.25), m[:, COL["settling_time_s"]]
    assert np.all(m[:, COL["ripple_N"]] <= 0.05), m[:, COL["ripple_N"]]
    assert np.all(m[:, COL["u_hf_rms_V"]] <= 0.2), m[:, COL["u_hf_rms_V"]]


def test_identification_first_meets_second_row() -> None:
    """Issue #7 row 2: the reference protocol (identification first), 0.01 N noise, Ts = 1e-4 s."""
    m = _run(IDENT_FIRST)
    assert np.all(m[:, COL["overshoot_pct"]] <= 0.5)
    assert np.all(m[:, COL["settling_time_s"]] <= 0.2)
    assert np.all(m[:, COL["ripple_N"]] <= 0.03)
    assert np.all(m[:, COL["u_hf_rms_V"]] <= 0.1)


def test_one_kilohertz_loop_meets_third_row() -> None:
    """Issue #7 row 3: as row 1 at Ts = 1 ms, where the paper's u_eq is unstable (spec §5)."""
    m = _run(ONLINE, ts=1e-3)
    assert np.all(m[:, COL["overshoot_pct"]] <= 2.0)
    assert np.all(m[:, COL["settling_time_s"]] <= 0.3)
    assert np.all(m[:, COL["ripple_N"]] <= 0.1)


@pytest.mark.parametrize("scale", [0.8, 1.2])
def test_gripper_model_error_does_not_break_it(scale: float) -> None:
    """Issue #7 row 4 (pinned at two extreme perturbations): plant gripper off by -20 % / +20 %."""
    nominal = Gripper()
    true = dataclasses.replace(nominal, **{f: getattr(nominal, f) * scale for f in
                                           ("k_s", "b_s", "m_r", "b_r", "J_m", "R_a", "k_t")})
    m = _run(ONLINE, gripper=true, model_gripper=nominal)
    assert np.all(m[:, COL["overshoot_pct"]] <= 2.0)


def test_paper_vss_ao_online_fails_where_the_new_design_does_not() -> None:
    """The reason for the new design: the paper's vss-ao adapting from t = 0 overshoots (spec §6: 3-65 %)."""
    scs = [Scenario(controller="vss-ao", workpiece=wp, protocol=ONLINE, sensor=NOISE) for wp in CASES]
    m = simulate_batch(scs).metrics
    assert np.nanmax(m[:, COL["overshoot_pct"]]) > 3.0
