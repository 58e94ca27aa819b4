"""``--plant exact|mujoco`` on simulate, identify and sweep (issue #14 item 2), and MuJoCo sweeps on every backend.

References and where they come from:

- the co-simulation itself is checked against the exact engine and scipy in tests/test_mujoco*.py; here the
  reference for the plumbing is :func:`simulate_mujoco` called directly with the options the flags name
  (equality), plus a run with other options that must differ (the flags are not ignored);
- the physics of a MuJoCo sweep: the exact engine's sweep of the same cases on the *pad model* (m_w + 1 g,
  docs/mujoco.md), which MuJoCo reproduces to 0.1 mN per sample for continuous controllers, so a sweep that lost
  a case's workpiece, gripper or noise stream on the way to MuJoCo would miss it by far more;
- bit-identity across chunk sizes, threads, Dask and resume: the same sweep run once, uninterrupted, in-process;
- the identified workpiece: the true one (issue #14: within 0.5 %).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

mujoco = pytest.importorskip("mujoco")

from gripforce import cli  # noqa: E402
from gripforce.cosim.mjcf import MujocoOptions, build_mjcf  # noqa: E402
from gripforce.cosim.mujoco import simulate_mujoco  # noqa: E402
from gripforce.cosim.plantspec import PlantSpec  # noqa: E402
from gripforce.errors import ConfigError  # noqa: E402
from gripforce.identify import identify  # noqa: E402
from gripforce.params import Workpiece  # noqa: E402
from gripforce.scenario import json_safe  # noqa: E402
from gripforce.simulate import Protocol, Scenario, Sensor  # noqa: E402
from gripforce.sweep import SweepSpec, sweep  # noqa: E402
from gripforce.sweep.axes import Axis  # noqa: E402

SHORT = Protocol(identification_s=0.05, force_phase_s=0.1)
NOISY = Scenario(sensor=Sensor(noise_std_N=0.01, seed=3), protocol=SHORT)
MUJOCO = PlantSpec(kind="mujoco")
PAD = 1e-3
RENAMES = (("rack", "slider"), ("motor", "amp"), ("force", "load"), ("workpiece", "part"))
NAMES = "rack=slider,actuator=amp,sensor=load,workpiece=part"


def _run(argv: list[str], capsys) -> tuple[int, str, str]:
    try:
        rc = cli.main(argv)
    except SystemExit as exc:  # argparse's own usage errors
        rc = exc.code
    cap = capsys.readouterr()
    return rc, cap.out, cap.err


@pytest.fixture(scope="module")
def config(tmp_path_factory) -> Path:
    p = tmp_path_factory.mktemp("cfg") / "short.toml"
    p.write_text("[protocol]\nidentification_s = 0.05\nforce_phase_s = 0.1\n\n[sensor]\nnoise_std_N = 0.01\n"
                 "seed = 3\n", encoding="utf-8")
    return p


@pytest.fixture(scope="module")
def user_mjcf(tmp_path_factory) -> Path:
    """The built model with every element renamed: a user's file that needs --mjcf-names."""
    xml = build_mjcf()
    for old, new in RENAMES:  # the workpiece's body and geom keep their names: only its joint is an element
        if old == "workpiece":
            xml = xml.replace('<joint name="workpiece"', f'<joint name="{new}"')
        else:
            xml = xml.replace(f'name="{old}"', f'name="{new}"').replace(f'joint="{old}"', f'joint="{new}"')
    p = tmp_path_factory.mktemp("mjcf") / "gripper.xml"
    p.write_text(xml, encoding="utf-8")
    return p


def _metrics(out: str) -> dict:
    return json.loads(out)


def _as_json(metrics: dict) -> dict:
    """What --json prints for these metrics (NaN as null)."""
    return json.loads(json.dumps(json_safe(metrics)))


# ---------------------------------------------------------------------------------------------- simulate
def test_simulate_on_mujoco_is_the_cosimulation_with_the_flags_options(config, capsys) -> None:
    argv = ["simulate", "--config", str(config), "--controller", "sta", "--json", "--plant", "mujoco"]
    rc, out, err = _run([*argv, "--pad-mass", "0.002", "--mujoco-integrator", "Euler", "--mujoco-substep", "2e-5"],
                        capsys)
    assert rc == 0, err
    got = _metrics(out)
    sc = NOISY.replace(controller="sta")
    want = simulate_mujoco(scenario=sc, options=MujocoOptions(pad_mass_kg=0.002, integrator="Euler", substep_s=2e-5))
    assert got["plant"] == "mujoco" and got["termination"] == "completed"
    assert {k: got[k] for k in want.metrics} == _as_json(want.metrics)
    rc, out, _ = _run(argv, capsys)  # the default options give other numbers: the flags were not ignored
    assert rc == 0 and _metrics(out)["ripple_N"] != got["ripple_N"]
    assert {k: _metrics(out)[k] for k in want.metrics} == _as_json(simulate_mujoco(scenario=sc).metrics)


def test_user_mjcf_with_its_names(config, user_mjcf, capsys) -> None:
    """A user's file (the built model, renamed) with --mjcf-names runs bit for bit like the built model."""
    rc, out, err = _run(["simulate", "--config", str(config), "--controller", "pi", "--json", "--plant", "mujoco",
                         "--mjcf", str(user_mjcf), "--mjcf-names", NAMES], capsys)
    assert rc == 0, err
    want = simulate_mujoco(scenario=NOISY.replace(controller="pi")).metrics
    assert {k: _metrics(out)[k] for k in want} == _as_json(want)
    plant = PlantSpec.from_file(user_mjcf, names=dict(n.split("=") for n in NAMES.split(",")), substep_s=2e-5)
    assert plant.build(NOISY).model.opt.timestep == 2e-5  # --mujoco-substep replaces the file's time step


BAD = [
    (["--plant", "mujoco", "--pad-mass", "0"], "mujoco.pad_mass_kg = 0"),
    (["--plant", "mujoco", "--pad-mass", "nan"], "mujoco.pad_mass_kg"),
    (["--plant", "mujoco", "--mujoco-substep", "3e-5"], "mujoco.substep_s = 3e-05 is invalid: valid domain is a "
                                                        "divisor of the sample period"),
    (["--plant", "mujoco", "--mujoco-substep=-1e-5"], "mujoco.substep_s = -1e-05"),
    (["--plant", "mujoco", "--mujoco-integrator", "RK45"], "mujoco.integrator = 'RK45'"),
    (["--pad-mass", "0.002"], "--pad-mass needs --plant mujoco"),
    (["--plant", "exact", "--mjcf", "x.xml"], "--mjcf needs --plant mujoco"),
    (["--plant", "mujoco", "--mjcf-names", "rack=x"], "give --mjcf FILE too"),
    (["--plant", "mujoco", "--mjcf", "{missing}"], "cannot read MJCF file"),
    (["--plant", "mujoco", "--mjcf", "{user}"], "no joint named 'rack'"),
    (["--plant", "mujoco", "--mjcf", "{user}", "--mjcf-names", "rack"], "mujoco.names: 'rack' is not ROLE=NAME"),
    (["--plant", "mujoco", "--mjcf", "{user}", "--mjcf-names", "finger=slider"], "unknown element role(s) finger"),
    (["--plant", "mujoco", "--mjcf", "{user}", "--mjcf-names", NAMES, "--pad-mass", "0.002"],
     "--pad-mass applies to the built model"),
    (["--plant", "mujoco", "--mjcf", "{user}", "--mjcf-names", NAMES, "--mujoco-substep", "3e-5"],
     "mujoco.substep_s = 3e-05"),
    (["--plant", "bullet"], "invalid choice: 'bullet'"),
]


@pytest.mark.parametrize("command", ["simulate", "identify", "sweep"])
@pytest.mark.parametrize("flags,message", BAD)
def test_bad_plant_flags_exit_2_naming_the_field(command, flags, message, user_mjcf, tmp_path, capsys) -> None:
    flags = [f.format(missing=tmp_path / "missing.xml", user=user_mjcf) for f in flags]
    extra = ["--out", str(tmp_path / "o"), "--quiet", "--no-plots"] if command == "sweep" else []
    rc, _, err = _run([command, *flags, *extra], capsys)
    assert rc == 2 and message in err.strip().splitlines()[-1], err  # one line (argparse adds its usage above)
    assert "Traceback" not in err
    assert not (tmp_path / "o" / "manifest.json").exists()  # refused before anything ran


def test_identify_log_takes_no_plant(tmp_path, capsys) -> None:
    rc, _, err = _run(["identify", "--log", str(tmp_path / "x.csv"), "--plant", "mujoco"], capsys)
    assert rc == 2 and "no plant is simulated" in err


# ---------------------------------------------------------------------------------------------- identify
def test_identify_runs_the_experiment_in_mujoco(capsys) -> None:
    """identify --plant mujoco identifies k_w and b_w within 0.5 % (issue #14); noise-free, its m_w is the mass
    MuJoCo moves, m_w + m_pad, which the exact plant would not give; the CLI equals identify(plant=...)."""
    wp = Workpiece(k_w=1234.0, b_w=345.0)
    rc, out, err = _run(["identify", "--plant", "mujoco", "--k-w", "1234", "--b-w", "345", "--json"], capsys)
    assert rc == 0, err
    s = json.loads(out)
    assert s["plant"] == "mujoco"
    assert s["k_w"] == pytest.approx(wp.k_w, rel=5e-3) and s["b_w"] == pytest.approx(wp.b_w, rel=5e-3)
    assert s["m_w"] == pytest.approx(wp.m_w + PAD, rel=0.02) and abs(s["m_w"] - wp.m_w) > 2e-4
    res = identify(Scenario(workpiece=wp, estimator="physical"), plant=MUJOCO)
    assert s["k_w"] == res.summary()["k_w"] and s["b_w"] == res.summary()["b_w"]


# ------------------------------------------------------------------------------------------------- sweep
KW = dict(controllers="sta,pi", monte_carlo=4, seed=9, gripper_uncertainty=0.1)


@pytest.fixture(scope="module")
def mujoco_sweep() -> pd.DataFrame:
    return sweep(NOISY, chunk_size=3, plant=MUJOCO, **KW).to_dataframe()


def _same(a: pd.DataFrame, b: pd.DataFrame) -> None:
    pd.testing.assert_frame_equal(a.reset_index(drop=True), b.reset_index(drop=True), check_exact=True)


def test_mujoco_sweep_is_the_pad_model_of_the_exact_sweep(mujoco_sweep) -> None:
    """Each MuJoCo case meets its own Monte Carlo workpiece, perturbed gripper and noise stream: its metrics
    agree with the exact engine's sweep of the same cases on the pad model to the co-simulation's accuracy."""
    ex = sweep(NOISY.replace(workpiece=Workpiece(m_w=0.1 + PAD)), chunk_size=256, **KW).to_dataframe()
    mj = mujoco_sweep
    assert list(mj["case_seed"]) == list(ex["case_seed"]) and (mj["termination"] == "completed").all()
    for col in ("workpiece.k_w", "workpiece.b_w", "gripper.k_s", "gripper.R_a"):
        assert np.array_equal(mj[col], ex[col])
    assert np.max(np.abs(mj["ripple_N"] - ex["ripple_N"])) < 2e-4
    assert np.max(np.abs(mj["steady_state_error_N"] - ex["steady_state_error_N"])) < 1e-4
    assert np.max(np.abs(mj["overshoot_pct"] - ex["overshoot_pct"])) < 2e-3
    assert np.ptp(mj["ripple_N"]) > 1e-2  # the cases differ by far more than the tolerance


@pytest.mark.parametrize("chunk_size", [1, 8])
def test_mujoco_sweep_bit_identical_across_chunks_and_threads(mujoco_sweep, chunk_size) -> None:
    """Chunks of 1 run one per thread; a chunk of 8 runs alone, its cases over the threads."""
    _same(sweep(NOISY, chunk_size=chunk_size, plant=MUJOCO, **KW).to_dataframe(), mujoco_sweep)


@pytest.mark.slow
def test_mujoco_sweep_on_dask_bit_identical(mujoco_sweep) -> None:
    distributed = pytest.importorskip("distributed")
    cluster = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                                       dashboard_address=None, silence_logs=40)
    try:
        with distributed.Client(cluster) as client:
            r = sweep(NOISY, chunk_size=2, client=client, plant=MUJOCO, **KW)
            assert r.manifest["timing"]["backend"]["backend"] == "dask"
            _same(r.to_dataframe(), mujoco_sweep)
    finally:
        cluster.close()


def test_mujoco_sweep_resume_verifies_parts_and_the_plant_is_its_identity(config, tmp_path, capsys) -> None:
    argv = ["sweep", "--config", str(config), "--controller", "sta", "--monte-carlo", "6", "--seed", "9",
            "--chunk-size", "2", "--quiet", "--no-plots", "--plant", "mujoco", "--pad-mass", "0.002"]
    ref_out, out = tmp_path / "ref", tmp_path / "o"
    assert _run([*argv, "--out", str(ref_out)], capsys)[0] == 0
    assert _run([*argv, "--out", str(out)], capsys)[0] == 0
    m = json.loads((out / "manifest.json").read_text())
    plant = m["sweep"]["plant"]
    assert plant["kind"] == "mujoco" and plant["options"]["pad_mass_kg"] == 0.002
    assert plant["mujoco_version"] == mujoco.__version__
    parts = sorted((out / "parts").glob("part-*.parquet"))
    parts[0].unlink()
    data = bytearray(parts[1].read_bytes())
    data[len(data) // 2] ^= 0xFF
    parts[1].write_bytes(bytes(data))
    (out / "results.parquet").unlink()
    rc, _, err = _run([*argv, "--out", str(out), "--resume"], capsys)
    assert rc == 0, err
    m = json.loads((out / "manifest.json").read_text())
    assert m["timing"]["chunks_run"] == 2 and m["timing"]["chunks_resumed"] == 1
    _same(pd.read_parquet(out / "results.parquet"), pd.read_parquet(ref_out / "results.parquet"))
    rc, _, err = _run([*argv[:-1], "0.003", "--out", str(out), "--resume"], capsys)  # another pad: another sweep
    assert rc == 2 and "plant.options.pad_mass_kg: on disk 0.002, now 0.003" in err
    rc, _, err = _run([*argv[:-4], "--out", str(out), "--resume"], capsys)  # the exact plant: another sweep
    assert rc == 2 and "plant.kind: on disk 'mujoco', now 'exact'" in err


def test_a_user_mjcf_is_a_fixed_plant(user_mjcf) -> None:
    """A sweep cannot vary what a user's file fixes; without axes it is one case per controller."""
    plant = PlantSpec.from_file(user_mjcf, names=dict(n.split("=") for n in NAMES.split(",")))
    for kw in ({"axes": (Axis("workpiece.k_w", (100.0, 1000.0)),)}, {"monte_carlo": 3},
               {"gripper_uncertainty": 0.1}, {"axes": (Axis("gripper.k_s", (4e4, 5e4)),)}):
        with pytest.raises(ConfigError, match="fixed plant"):
            SweepSpec(base=NOISY, plant=plant, **kw)
    spec = SweepSpec(base=NOISY, plant=plant, controllers=("sta", "pi"),
                     axes=(Axis("model_gripper.k_s", (4e4, 5e4)),))
    assert spec.n_cases == 4
    assert spec.identity()["plant"]["mjcf_sha256"] == PlantSpec.from_file(user_mjcf).identity()["mjcf_sha256"]
