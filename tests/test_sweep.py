"""``gripforce sweep`` and :mod:`gripforce.sweep`: ranges, cases, seeds, chunking, resume, Dask, bad input.

Reference values and where they come from:
- spec §3: the known box k_w in [100, 1e4] N/m, b_w in [100, 1000] N*s/m; the reference gripper.
- spec §5: on the sliding surface e0 decays as exp(-c t) with c = 20 1/s, so the 2 % settling time of the VSS
  with observer is ln(50)/c = 0.1956 s and it does not overshoot.
- "equal to the serial run" checks compare bit for bit with a run of the same sweep in this process (the issue
  asks for bit-identical results across backends, chunk sizes and interruptions).
"""

from __future__ import annotations

import json
import math
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from gripforce import cli
from gripforce.errors import ConfigError, ParameterError
from gripforce.metrics import METRIC_NAMES
from gripforce.params import KNOWN_BOX, Gripper, Workpiece
from gripforce.simulate import Scenario, Sensor, simulate, simulate_batch
from gripforce.sweep import (
    UNCERTAIN_GRIPPER_FIELDS,
    Axis,
    Progress,
    SweepSpec,
    load_sweep_config,
    make_range,
    parse_range,
    sweep,
)

NOISY = Scenario(sensor=Sensor(noise_std_N=0.01))


def _run_cli(argv, capsys):
    try:
        rc = cli.main(["sweep", *argv])
    except SystemExit as exc:  # argparse's own usage errors
        rc = exc.code
    cap = capsys.readouterr()
    return rc, cap.out, cap.err


def _assert_same(a: pd.DataFrame, b: pd.DataFrame) -> None:
    pd.testing.assert_frame_equal(a.reset_index(drop=True), b.reset_index(drop=True), check_exact=True)


# ----------------------------------------------------------------------------------------------- ranges
def test_ranges_log_and_linear():
    v = parse_range("100:10000:5")
    assert v[0] == 100.0 and v[-1] == 10000.0  # endpoints exact
    np.testing.assert_allclose(v, [100, 316.227766, 1000, 3162.27766, 10000], rtol=1e-8)  # 10^(2 + k/2)
    assert parse_range("0:1000:3", log=False) == (0.0, 500.0, 1000.0)
    assert parse_range("7") == (7.0,)
    assert make_range(3, 3, 1) == (3.0,)


@pytest.mark.parametrize(("text", "log", "match"), [
    ("100:1000:0", True, "count must be >= 1"),
    ("100:1000:-3", True, "count must be >= 1"),
    ("1000:100:5", True, "below start"),
    ("100:100:5", True, "empty range"),
    ("100::5", True, "empty field"),
    ("100:1000", True, "START:STOP:COUNT"),
    ("a:1000:5", True, "not a number"),
    ("100:1000:2.5", True, "integer"),
    ("0:1000:5", True, "log spacing needs start > 0"),
])
def test_bad_ranges(text, log, match):
    with pytest.raises(ConfigError, match=match):
        parse_range(text, log=log)


@pytest.mark.parametrize("argv", [
    ["--k-w", "100:1000:0"],                # count <= 0
    ["--k-w", "1000:100:3"],                # stop below start
    ["--b-w", "300:300:4"],                 # empty range
    ["--k-w", "0:1000:3", "--linear"],      # k_w must be >= 1e-3 (params: workpiece.k_w domain [1e-3, 1e9])
    ["--b-w=-10:100:3", "--linear"],         # b_w must be >= 0
    ["--controller", "vss,nope"],
    ["--monte-carlo", "-1"],
    ["--gripper-uncertainty", "1.5"],
])
def test_bad_input_exits_2(tmp_path, capsys, argv):
    rc, _, err = _run_cli([*argv, "--out", str(tmp_path / "o"), "--quiet"], capsys)
    assert rc == 2
    assert "gripforce sweep: error:" in err and "Traceback" not in err
    assert not (tmp_path / "o" / "results.parquet").exists()


def test_physical_domain_message_names_field(tmp_path, capsys):
    rc, _, err = _run_cli(["--k-w", "0:1000:3", "--linear", "--out", str(tmp_path / "o")], capsys)
    assert rc == 2 and "workpiece.k_w" in err and "[0.001, 1e+09] N/m" in err


def test_outside_known_box_warns_but_runs(tmp_path, capsys):
    rc, _, err = _run_cli(["--k-w", "50:100:2", "--b-w", "100:100:1", "--out", str(tmp_path / "o"), "--quiet",
                             "--no-plots"], capsys)
    assert rc == 0
    assert "outside the known box" in err
    assert len(pd.read_parquet(tmp_path / "o" / "results.parquet")) == 2


def test_unwritable_out(tmp_path, capsys):
    f = tmp_path / "file"
    f.write_text("x")
    rc, _, err = _run_cli(["--k-w", "100:1000:2", "--out", str(f / "sub"), "--quiet"], capsys)
    assert rc == 2 and "not writable" in err


def test_unreachable_scheduler_fails_fast(tmp_path, capsys):
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()  # nothing listens there now
    t0 = time.monotonic()
    rc, _, err = _run_cli(["--k-w", "100:1000:2", "--out", str(tmp_path / "o"), "--quiet",
                           "--scheduler", f"tcp://127.0.0.1:{port}", "--scheduler-timeout", "2"], capsys)
    assert rc == 2
    assert "cannot reach the Dask scheduler" in err
    assert time.monotonic() - t0 < 15
    assert not (tmp_path / "o" / "manifest.json").exists()  # nothing written before connecting


# -------------------------------------------------------------------------------------------- the cases
def test_case_enumeration_and_columns(tmp_path):
    r = sweep(controllers="vss,vss-ao", k_w="100:10000:3", b_w="100:1000:2", out=tmp_path / "o", chunk_size=4)
    df = r.to_dataframe()
    assert len(df) == 12
    assert list(df["case"]) == list(range(12))
    assert list(df["controller"]) == ["vss"] * 6 + ["vss-ao"] * 6
    assert list(df["estimator"]) == ["none"] * 6 + ["physical"] * 6  # each controller's default estimator
    # the grid in C order, b_w fastest
    np.testing.assert_allclose(df["workpiece.k_w"][:6], [100, 100, 1000, 1000, 1e4, 1e4])
    np.testing.assert_allclose(df["workpiece.b_w"][:6], [100, 1000] * 3)
    for col in (*METRIC_NAMES, "k_w_hat", "b_w_hat", "m_w_hat", "ident_err_pct", "termination", "seed",
                "case_seed", "sample", "gripper.k_s", "sensor.noise_std_N", "simulation.sample_period_s"):
        assert col in df.columns
    assert (df["termination"] == "completed").all()
    m = json.loads((tmp_path / "o" / "manifest.json").read_text())
    assert m["status"] == "complete" and m["n_cases"] == 12 and m["chunk_size"] == 4
    assert len(m["chunks"]) == 4  # 6 cases per controller in chunks of 4: 4 + 2, twice
    assert "timing" in m and "gripforce_version" in m and "[workpiece]" in m["scenario_toml"]
    assert not list((tmp_path / "o" / "parts").glob(".*"))


def test_sweep_matches_single_simulation_and_spec():
    r = sweep(controllers="vss-ao", k_w=[500.0], b_w=[100.0])
    row = r.to_dataframe().iloc[0]
    one = simulate()  # the default scenario: vss-ao, physical estimator, soft workpiece
    for k, v in one.metrics.items():
        assert row[k] == v or (math.isnan(v) and math.isnan(row[k]))
    assert row["k_w_hat"] == one.identified["k_w"]
    # spec §5: first-order decay with c = 20 1/s on the surface -> 2 % settling at ln(50)/20, no overshoot
    assert row["settling_time_s"] == pytest.approx(math.log(50) / 20, rel=0.01)
    assert row["overshoot_pct"] < 0.05


def test_monte_carlo_and_gripper_uncertainty():
    spec = SweepSpec(controllers=("vss-ao", "pi"), monte_carlo=200, seed=7, gripper_uncertainty=0.2)
    assert spec.n_cases == 400
    k = np.array([spec.scenario(0, j).workpiece.k_w for j in range(200)])
    b = np.array([spec.scenario(0, j).workpiece.b_w for j in range(200)])
    assert k.min() >= KNOWN_BOX.k_w_min and k.max() <= KNOWN_BOX.k_w_max
    assert b.min() >= KNOWN_BOX.b_w_min and b.max() <= KNOWN_BOX.b_w_max
    # uniform in log space: log10 k_w ~ U(2, 4) has mean 3 and sd 2/sqrt(12) = 0.577; 200 samples: 4-sigma band
    assert abs(np.log10(k).mean() - 3.0) < 4 * 0.577 / math.sqrt(200)
    nominal = Gripper()
    for j in range(50):
        sc = spec.scenario(0, j)
        assert sc.model_gripper == nominal  # the controller and estimator assume the nominal gripper
        for f in UNCERTAIN_GRIPPER_FIELDS:
            ratio = getattr(sc.gripper, f) / getattr(nominal, f)
            assert 0.8 <= ratio <= 1.2
        assert sc.gripper.k_e == nominal.k_e and sc.gripper.n == nominal.n  # not perturbed
    # common random numbers: controller 2 meets the same workpiece and gripper as controller 1
    assert spec.scenario(1, 17).workpiece == spec.scenario(0, 17).workpiece
    assert spec.scenario(1, 17).gripper == spec.scenario(0, 17).gripper
    # and a different seed gives different samples
    other = SweepSpec(monte_carlo=5, seed=8)
    assert other.scenario(0, 0).workpiece != SweepSpec(monte_carlo=5, seed=7).scenario(0, 0).workpiece


def test_determinism_across_chunk_sizes():
    kw = dict(controllers="vss,vss-ao", monte_carlo=9, seed=11, gripper_uncertainty=0.2)
    a = sweep(NOISY, chunk_size=2, **kw).to_dataframe()
    b = sweep(NOISY, chunk_size=7, **kw).to_dataframe()
    _assert_same(a, b)
    assert (a["termination"] == "completed").sum() >= 9
    c = sweep(NOISY, chunk_size=7, **{**kw, "seed": 12}).to_dataframe()
    assert not a["ripple_N"].fillna(-1.0).equals(c["ripple_N"].fillna(-1.0))  # the seed matters


def test_in_process_modes_bit_identical():
    # Fewer chunks than cores: one chunk at a time over all cores (numba's parallel loop); more: one chunk per
    # core, each on the serial kernel in its own thread. Same bits either way.
    kw = dict(controllers="vss-ao", monte_carlo=12, seed=4, gripper_uncertainty=0.1)
    one = sweep(NOISY, chunk_size=64, **kw)
    many = sweep(NOISY, chunk_size=2, **kw)
    assert one.manifest["timing"]["backend"]["mode"] == "parallel loop"
    if len(os.sched_getaffinity(0)) > 1:
        assert many.manifest["timing"]["backend"]["mode"] == "chunk per thread"
    _assert_same(one.to_dataframe(), many.to_dataframe())
    import numba

    before = numba.get_num_threads()
    numba.set_num_threads(1)  # the user's limit holds for the chunk threads too
    try:
        limited = sweep(NOISY, chunk_size=2, **kw)
    finally:
        numba.set_num_threads(before)
    assert limited.manifest["timing"]["backend"]["threads"] == 1
    _assert_same(limited.to_dataframe(), one.to_dataframe())


def test_sweep_toml(tmp_path):
    p = tmp_path / "sweep.toml"
    p.write_text('[sweep]\ncontrollers = ["vss-ao", "pi"]\nseed = 3\n[sweep.grid]\n'
                 '"workpiece.k_w" = {start = 100, stop = 1e4, count = 3, log = true}\n'
                 '"controller.vss-ao.c" = [10, 40]\n')
    kw = load_sweep_config(p)
    spec = SweepSpec(**kw)
    assert spec.block_sizes() == {"vss-ao": 6, "pi": 3}  # the gain axis applies to vss-ao only
    df = sweep(spec=spec).to_dataframe()
    ao = df[df["controller"] == "vss-ao"]
    assert list(ao["controller.vss-ao.c"]) == [10.0, 40.0] * 3
    assert df[df["controller"] == "pi"]["controller.vss-ao.c"].isna().all()
    # c sets the surface: settling ln(50)/c (spec §5)
    np.testing.assert_allclose(ao["settling_time_s"], [math.log(50) / c for c in (10, 40)] * 3, rtol=0.03)


def test_sweep_toml_integer_field(tmp_path):
    """An integer field (the sensor delay, in samples) is swept with integers; each case equals a single run."""
    p = tmp_path / "sweep.toml"
    p.write_text('[sweep]\ncontrollers = ["sta"]\nseed = 2\n[sweep.grid]\n'
                 '"sensor.delay_samples" = [0, 3]\n"sensor.noise_std_N" = [0, 0.01]\n')
    spec = SweepSpec(**load_sweep_config(p))
    df = sweep(spec=spec).to_dataframe()
    assert str(df["sensor.delay_samples"].dtype) == "int64"
    assert list(df["sensor.delay_samples"]) == [0, 0, 3, 3]
    for _, row in df.iterrows():
        sc = spec.scenario(0, int(row["sample"]))
        assert sc.sensor.delay_samples == row["sensor.delay_samples"]
        # reference: the same case simulated alone, with the case's noise stream (sweep seed, sample)
        alone = simulate_batch([sc], case_index=np.array([row["sample"]]), seed=2)
        np.testing.assert_array_equal(row[list(METRIC_NAMES)].to_numpy(dtype=float), alone.metrics[0])
    # 0.3 ms of delay costs the super-twisting loop overshoot, with or without noise
    assert (df[df["sensor.delay_samples"] == 3]["overshoot_pct"].to_numpy()
            > df[df["sensor.delay_samples"] == 0]["overshoot_pct"].to_numpy()).all()
    bad = tmp_path / "bad.toml"
    for vals in ("[0, 1.5]", "[nan]", "[inf]", '["two"]', "[true]"):
        bad.write_text(f'[sweep.grid]\n"sensor.delay_samples" = {vals}\n')
        with pytest.raises(ConfigError, match="not an integer"):
            SweepSpec(**load_sweep_config(bad))
    assert SweepSpec(axes=(Axis("sensor.delay_samples", (2.0, np.int64(1))),)).axes[0].values == (2, 1)


@pytest.mark.parametrize(("text", "match"), [
    ('[sweep]\nfoo = 1\n', "unknown key"),
    ('[sweep.grid]\n"workpiece.nope" = [1, 2]\n', "unknown field"),
    ('[sweep.grid]\n"plant.k_w" = [1, 2]\n', "unknown section"),
    ('[sweep.grid]\n"workpiece.k_w" = []\n', "empty list"),
    ('[sweep.grid]\n"workpiece.k_w" = {start = 1e4, stop = 100, count = 3}\n', "below start"),
    ('[sweep.grid]\n"workpiece.k_w" = {start = 100, stop = 1e3}\n', "missing count"),
    ('[sweep.grid]\n"controller.nope.c" = [1]\n', "unknown controller"),
    ('[other]\nx = 1\n', "one \\[sweep\\] table"),
])
def test_sweep_toml_errors(tmp_path, text, match):
    p = tmp_path / "s.toml"
    p.write_text(text)
    with pytest.raises(ConfigError, match=match):
        SweepSpec(**load_sweep_config(p))


def test_axis_values_validated_up_front():
    with pytest.raises(ParameterError, match=r"workpiece\.b_w"):
        SweepSpec(axes=(Axis("workpiece.b_w", (100.0, -1.0)),))
    with pytest.raises(ConfigError, match="conflicts with Monte Carlo"):
        SweepSpec(axes=(Axis("workpiece.k_w", (100.0,)),), monte_carlo=3)


# ------------------------------------------------------------------------------------------ resume, kill
def test_resume_refuses_a_different_sweep(tmp_path, capsys):
    out = str(tmp_path / "o")
    base = ["--k-w", "100:1000:2", "--b-w", "100:100:1", "--out", out, "--quiet", "--no-plots"]
    assert _run_cli(base, capsys)[0] == 0
    rc, _, err = _run_cli([*base, "--noise-std", "0.01", "--resume"], capsys)
    assert rc == 2
    assert "different sweep" in err and "sensor.noise_std_N: on disk 0.0, now 0.01" in err
    rc, _, err = _run_cli(base, capsys)  # no --resume on an existing sweep: refused, not overwritten
    assert rc == 2 and "--resume" in err
    rc, _, err = _run_cli([*base, "--resume"], capsys)  # the same sweep resumes (nothing left to run)
    assert rc == 0


# 3000 cases, 600 chunks: a few seconds even with the compiled kernel, so a signal lands mid-run.
_KILL_ARGV = ["--k-w", "100:10000:100", "--b-w", "100:1000:30", "--noise-std", "0.01", "--seed", "5",
              "--chunk-size", "5", "--quiet", "--no-plots"]


def _start_and_signal(out, sig):
    proc = subprocess.Popen([sys.executable, "-m", "gripforce.cli", "sweep", *_KILL_ARGV, "--out", str(out)],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    parts = out / "parts"
    t0 = time.monotonic()
    try:
        while time.monotonic() - t0 < 300:  # generous: a cold numba cache compiles first
            if parts.is_dir() and len(list(parts.glob("part-*.parquet"))) >= 5:
                break
            if proc.poll() is not None:
                break
            time.sleep(0.005)
        os.kill(proc.pid, sig)
    finally:
        proc.wait(timeout=120)
    return proc


def _resume_and_compare(out, n_before, capsys):
    import pyarrow.parquet as pq

    rc, _, err = _run_cli([*_KILL_ARGV, "--out", str(out), "--resume"], capsys)
    assert rc == 0, err
    m = json.loads((out / "manifest.json").read_text())
    assert m["timing"]["chunks_resumed"] >= n_before
    leftovers = [p.name for p in out.rglob("*") if ".tmp" in p.name]
    assert leftovers == []  # no partial part file
    assert all(pq.read_metadata(p).num_rows == 5 for p in (out / "parts").glob("part-*.parquet"))
    got = pd.read_parquet(out / "results.parquet")
    want = sweep(NOISY, controllers="vss-ao", k_w="100:10000:100", b_w="100:1000:30", seed=5,
                 chunk_size=256).to_dataframe()
    _assert_same(got, want)


def test_kill_and_resume(tmp_path, capsys):
    out = tmp_path / "o"
    proc = _start_and_signal(out, signal.SIGKILL)
    assert proc.returncode == -signal.SIGKILL, proc.stderr.read().decode()  # killed mid-run, not finished
    assert not (out / "results.parquet").exists()
    parts = out / "parts"
    n_before = len(list(parts.glob("part-*.parquet")))
    assert 5 <= n_before < 600
    import pyarrow.parquet as pq

    # every visible part is complete even right after the kill (temporaries have hidden names)
    assert all(pq.read_metadata(p).num_rows == 5 for p in parts.glob("part-*.parquet"))
    _resume_and_compare(out, n_before, capsys)


def test_interrupt_keeps_finished_chunks(tmp_path, capsys):
    """Ctrl-C: exit 130 with a message, no traceback; every chunk finished (or running) is on disk."""
    out = tmp_path / "o"
    proc = _start_and_signal(out, signal.SIGINT)
    err = proc.stderr.read().decode()
    assert proc.returncode == 130, err
    assert "interrupted" in err and "Traceback" not in err
    assert not (out / "results.parquet").exists()
    assert json.loads((out / "manifest.json").read_text())["status"] == "running"
    n_before = len(list((out / "parts").glob("part-*.parquet")))
    assert 5 <= n_before < 600
    _resume_and_compare(out, n_before, capsys)


# ------------------------------------------------------------------------------------------------- Dask
def test_real_dask_localcluster_bit_identical():
    distributed = pytest.importorskip("distributed")
    kw = dict(controllers="vss,vss-ao", k_w="100:10000:4", b_w="100:1000:3", seed=2, gripper_uncertainty=0.2)
    serial = sweep(NOISY, chunk_size=5, **kw).to_dataframe()
    cluster = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                                       dashboard_address=None, silence_logs=40)
    try:
        with distributed.Client(cluster) as client:
            assert len(client.scheduler_info()["workers"]) == 2
            r = sweep(NOISY, chunk_size=3, client=client, **kw)
            assert r.manifest["timing"]["backend"]["backend"] == "dask"
            _assert_same(r.to_dataframe(), serial)
    finally:
        cluster.close()


# --------------------------------------------------------------------------------------- output, API
def test_cli_summary_thresholds_and_exit_status(tmp_path, capsys):
    argv = ["--controller", "vss,vss-ao", "--k-w", "100:10000:2", "--b-w", "100:1000:2", "--quiet", "--no-plots",
            "--max-overshoot", "1", "--max-settling", "0.5"]
    rc, out, _ = _run_cli([*argv, "--out", str(tmp_path / "a")], capsys)
    # vss without observer overshoots > 1 % on the softest corner (measured, see docs/robustness.md)
    assert rc == 0  # documented: a failed threshold prints FAIL but exits 0
    assert "FAIL overshoot_pct <= 1" in out and "overall: FAIL" in out
    assert "PASS overshoot_pct <= 1" in out  # vss-ao passes
    assert "p95" in out and "case" in out
    rc, out, _ = _run_cli([*argv, "--out", str(tmp_path / "b"), "--strict"], capsys)
    assert rc == 1
    rc, out, _ = _run_cli([*argv, "--out", str(tmp_path / "c"), "--json"], capsys)
    obj = json.loads(out)
    assert obj["pass"] is False and obj["controllers"]["vss-ao"]["completed"] == 4


def test_progress_bar():
    import io

    s = io.StringIO()
    p = Progress(100, enabled=True, stream=s)
    time.sleep(0.01)
    p.update(50)
    p.update(50)
    p.close()
    text = s.getvalue()
    assert "100/100 cases" in text and "cases/s" in text and "ETA" in text


def test_no_progress_when_stderr_not_a_tty(tmp_path, capsys):
    rc, _, err = _run_cli(["--k-w", "100:1000:2", "--b-w", "100:100:1", "--out", str(tmp_path / "o"),
                           "--no-plots"], capsys)
    assert rc == 0 and "\r" not in err


def test_worst_and_traces(tmp_path):
    r = sweep(controllers="vss,pi", k_w="100:10000:3", b_w="100:1000:2", out=tmp_path / "o", save_traces=2)
    df = r.to_dataframe()
    w = r.worst("overshoot")
    assert list(w["controller"]) == ["vss", "pi"]
    for _, row in w.iterrows():
        assert row["overshoot_pct"] == df[df["controller"] == row["controller"]]["overshoot_pct"].max()
    traces = sorted(p.name for p in (tmp_path / "o" / "traces").glob("*.parquet"))
    assert traces == ["trace-0000000.parquet", "trace-0000001.parquet", "trace-0000006.parquet",
                      "trace-0000007.parquet"]  # the first 2 cases of each controller
    tr = pd.read_parquet(tmp_path / "o" / "traces" / "trace-0000006.parquet")
    one = simulate(scenario=Scenario(controller="pi", workpiece=Workpiece(k_w=100.0, b_w=100.0)))
    np.testing.assert_array_equal(tr["y_true_N"].to_numpy(), one.signals["y_true_N"])


def test_heatmap_png(tmp_path):
    pytest.importorskip("matplotlib")
    r = sweep(controllers="vss-ao,sta", k_w="100:10000:3", b_w="100:1000:2", out=tmp_path / "o")
    for metric in ("overshoot", "ident_err_pct"):
        p = tmp_path / f"{metric}.png"
        fig = r.heatmap(metric, p)
        assert p.stat().st_size > 1000 and p.read_bytes()[:4] == b"\x89PNG"
        assert len([a for a in fig.axes if a.get_xscale() == "log"]) == 2  # one log-axis panel per controller


def test_core_does_not_import_matplotlib():
    code = ("import sys, gripforce.sweep, gripforce.cli.sweep, gripforce.cli; gripforce.cli.build_parser(); "
            "assert 'matplotlib' not in sys.modules, 'matplotlib imported'")
    subprocess.run([sys.executable, "-c", code], check=True)


def test_out_dir_layout(tmp_path):
    r = sweep(k_w="100:1000:2", b_w="100:100:1", out=tmp_path / "o")
    names = sorted(p.name for p in (tmp_path / "o").iterdir())
    assert names == ["manifest.json", "parts", "results.parquet", "sweep.lock"]  # the lock file stays (lock.py)
    assert Path(r.out_dir) == tmp_path / "o"


def test_help(capsys):
    assert cli.main(["sweep", "--help"]) == 0  # main returns the status, also for --help
    out = capsys.readouterr().out
    assert "--max-overshoot" in out and "--strict" in out and "exit status 1" in out
