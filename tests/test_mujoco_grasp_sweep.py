"""Grasps on MuJoCo through the commands and the sweep (issues #13 and #14): the gap reaches the model, and a
MuJoCo sweep of grasps is the single co-simulations of its cases, bit for bit.

References: the single grasp co-simulation (``simulate_mujoco``, tested against the hybrid plant in
tests/test_mujoco_grasp.py) for each case; and the exact engine's touch time for the same case (its free-space
approach is tested against the closed form in tests/test_grasp.py), which MuJoCo's must match within one sample.
"""

from __future__ import annotations

import json

import pytest

mujoco = pytest.importorskip("mujoco")

import numpy as np  # noqa: E402

from gripforce import cli  # noqa: E402
from gripforce.cosim.mujoco import simulate_mujoco  # noqa: E402
from gripforce.cosim.plantspec import PlantSpec  # noqa: E402
from gripforce.errors import ConfigError  # noqa: E402
from gripforce.params import Gripper  # noqa: E402
from gripforce.simulate import Grasp, Scenario, Sensor  # noqa: E402
from gripforce.sweep import SweepSpec, sweep  # noqa: E402

GRASP = Grasp(gap_m=0.004, approach_speed_m_per_s=0.1, hold_s=0.1, duration_s=0.35)
BASE = Scenario(controller="sta", gripper=Gripper(counts_per_rev=2048), sensor=Sensor(noise_std_N=0.01, seed=4),
                grasp=GRASP)


def test_cli_mujoco_grasp_starts_at_the_gap(capsys) -> None:
    """``--plant mujoco --protocol grasp --gap G``: the touch comes after travelling G, as on the exact plant."""
    argv = ["simulate", "--protocol", "grasp", "--gap", "0.004", "--approach-speed", "0.1", "--json"]
    assert cli.main(argv) == 0
    exact = json.loads(capsys.readouterr().out)
    assert cli.main([*argv, "--plant", "mujoco"]) == 0
    mj = json.loads(capsys.readouterr().out)
    assert exact["contact_time_s"] > 0.03  # 4 mm at 0.1 m/s after the acceleration: about 40 ms
    assert abs(mj["contact_time_s"] - exact["contact_time_s"]) <= 1e-4  # one sample (Ts = 1e-4 s)


def test_mujoco_grasp_sweep_is_its_single_cosimulations(tmp_path) -> None:
    spec = SweepSpec(base=BASE, controllers=("sta", "vss-ao-online"), monte_carlo=3, seed=11,
                     axes=(), plant=PlantSpec(kind="mujoco"))
    res = sweep(spec=spec, out=tmp_path / "mj", progress=False, chunk_size=2)
    df = res.to_dataframe()
    assert len(df) == 6 and set(df["termination"]) == {"completed"}
    ex = sweep(spec=SweepSpec(base=BASE, controllers=("sta", "vss-ao-online"), monte_carlo=3, seed=11, axes=()),
               progress=False).to_dataframe()
    for bi in range(2):
        for sample in range(3):
            sc = spec.scenario(bi, sample)
            row = df[(df["controller"] == sc.controller) & (df["sample"] == sample)].iloc[0]
            one = simulate_mujoco(scenario=sc, case_index=sample, seed=11)
            for name, v in {**one.metrics, **one.grasp}.items():  # bit for bit (NaN where both are undefined)
                assert np.array_equal(row[name], v, equal_nan=True), (name, row[name], v)
            assert row["termination"] == one.termination
            erow = ex[(ex["controller"] == sc.controller) & (ex["sample"] == sample)].iloc[0]
            assert erow["workpiece.k_w"] == row["workpiece.k_w"]  # the same case on both plants
            assert abs(row["contact_time_s"] - erow["contact_time_s"]) <= sc.sample_period_s
            assert row["false_contacts"] == 0 and row["contact_losses"] == 0


def test_mujoco_grasp_batch_refuses_what_the_model_lacks() -> None:
    from gripforce.cosim.batch import simulate_batch_on

    with pytest.raises(ConfigError, match="inductance"):
        simulate_batch_on(PlantSpec(kind="mujoco"), [BASE.replace(gripper=Gripper(L_a=0.24e-3))])
    with pytest.raises(ConfigError, match="either grasp"):
        simulate_batch_on(PlantSpec(kind="mujoco"), [BASE, BASE.replace(grasp=None)])
