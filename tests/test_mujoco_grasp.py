"""The grasp through MuJoCo against the hybrid plant (issue #14, "Gap and approach"): the contact time within one
sample and the impact peak within 2 %, on the soft and the hard workpiece, from gaps of 2 and 5 mm.

Both runs close the same supervisor (``gripforce.sim.supervisor``) on their own plant; L_a = 0 and no current
limit, since the MuJoCo model's motor is spec §2's lumped one. The hybrid plant's contact is massless (spec §8:
the force jumps to b_s v at the touch); MuJoCo's 1 g pad spreads that jump over sqrt(m_pad / k_s) = 0.14 ms and
rides on the workpiece in contact (docs/mujoco.md: the pad model, m_w + 1 g). So the comparison is honest in two
ways: the touch time itself (the pad reaching the surface against the sensor face reaching it, both located
inside a period) must agree within one sample; and the impact peak, the largest force from the touch to the
release, is compared to the hybrid plant with the pad's mass added to the workpiece (what MuJoCo converges to)
and to the spec's plant, both within 2 %.
"""

from __future__ import annotations

import pytest

mujoco = pytest.importorskip("mujoco")

from gripforce.cosim.mujoco import simulate_mujoco  # noqa: E402
from gripforce.params import HARD, SOFT, Gripper, Workpiece  # noqa: E402
from gripforce.simulate import Grasp, Scenario, Sensor, simulate  # noqa: E402

CASES = [(w, gap) for w in ("soft", "hard") for gap in (0.002, 0.005)]
WP = {"soft": SOFT, "hard": HARD}


@pytest.mark.parametrize(("wp", "gap"), CASES)
def test_mujoco_grasp_contact_and_impact_agree_with_hybrid(wp: str, gap: float) -> None:
    w = WP[wp]
    sc = Scenario(controller="sta", workpiece=w, gripper=Gripper(counts_per_rev=2048),
                  sensor=Sensor(noise_std_N=0.01, seed=2),
                  grasp=Grasp(gap_m=gap, approach_speed_m_per_s=0.1, hold_s=0.2, duration_s=0.6))
    mj = simulate_mujoco(scenario=sc)
    hy = simulate(scenario=sc)
    pad = simulate(scenario=sc.replace(workpiece=Workpiece(m_w=w.m_w + 1e-3, k_w=w.k_w, b_w=w.b_w)))
    Ts = sc.sample_period_s
    for r in (mj, hy, pad):
        assert r.termination == "completed"
        assert r.grasp["contact_losses"] == 0 and r.grasp["false_contacts"] == 0
    assert abs(mj.grasp["contact_time_s"] - hy.grasp["contact_time_s"]) <= Ts
    assert abs(mj.grasp["impact_peak_N"] - pad.grasp["impact_peak_N"]) <= 0.02 * pad.grasp["impact_peak_N"]
    assert abs(mj.grasp["impact_peak_N"] - hy.grasp["impact_peak_N"]) <= 0.02 * hy.grasp["impact_peak_N"]
