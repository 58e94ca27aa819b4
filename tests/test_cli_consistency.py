"""Issue #16 item 3: one CLI — --json and --version everywhere, --set, --strict, a plain trace.csv, shell
completion, and logging instead of printing."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
import tomllib

import numpy as np
import pandas as pd
import pytest

from _cli import TINY, TINY_SET, assert_usage_error, run

CLI = [sys.executable, "-m", "gripforce.cli"]

# The columns of trace.csv as documented in `gripforce simulate --help` and SimulationResult.save: the time, then
# true and measured force, input, reference, sliding variable, equivalent control, observer error, the identified
# workpiece and the eight canonical parameters (typed in from the documentation, not read from the code).
TRACE_COLUMNS = ["t_s", "y_true_N", "y_meas_N", "u_V", "y_ref_N", "s_N", "u_eq_V", "e1_N", "m_w_hat_kg",
                 "b_w_hat_N_s_per_m", "k_w_hat_N_per_m", "a1_hat", "a2_hat", "a3_hat", "a4_hat", "b1_hat", "b2_hat",
                 "b3_hat", "b4_hat", "current_A"]  # docs/cli.md: the paper's 18 signals, then the hybrid current


def _json(r) -> dict:
    assert r.escaped is None, r.escaped
    assert r.rc == 0, r.err
    lines = r.out.strip().splitlines()
    assert len(lines) == 1, r.out  # one JSON object, one line
    return json.loads(lines[0])


# ------------------------------------------------------------------------------------------------ --json
def test_json_on_plant_simulate_identify():
    assert {"poles", "canonical"} <= set(_json(run(["plant", "--json"])))
    assert _json(run(["simulate", "--json", *TINY]))["termination"] == "completed"
    assert "theta_rel_error" in _json(run(["identify", "--json", "--duration", "0.001"]))


def test_json_on_sweep(tmp_path):
    obj = _json(run(["sweep", "--json", "--k-w", "100:200:2", "--b-w", "100", *TINY_SET, "--out", str(tmp_path),
                     "-q", "--no-plots"]))
    assert obj["n_cases"] == 2 and obj["out"] == str(tmp_path)


def test_json_on_reproduce(tmp_path, monkeypatch):
    import gripforce.reproduce as rep
    from gripforce.simulate import Protocol, Scenario, simulate

    tiny = Protocol(identification_s=0.001, force_phase_s=0.001)
    monkeypatch.setattr(rep, "run_all", lambda: {(c, k): simulate(scenario=Scenario(controller=c, workpiece=w,
                                                                                      protocol=tiny))
                                                 for c in ("vss", "vss-ao") for k, w in rep.WORKPIECES.items()})
    obj = _json(run(["reproduce", "--json", "--out", str(tmp_path)]))
    names = sorted(os.path.basename(f) for f in obj["files"])
    assert names == ["fig3.png", "fig4.png", "metrics.csv"]
    assert all(os.path.getsize(f) > 0 for f in obj["files"])
    assert {(row["controller"], row["workpiece"]) for row in obj["results"]} == {
        ("vss", "soft"), ("vss", "hard"), ("vss-ao", "soft"), ("vss-ao", "hard")}
    assert not [p for p in os.listdir(tmp_path) if p.startswith(".")]  # the temporary directory is gone


def test_json_on_codegen(tmp_path):
    obj = _json(run(["codegen", "--json", "--out", str(tmp_path)]))
    assert {os.path.basename(f) for f in obj["files"]} >= {"gripforce_ctrl.h", "gripforce_ctrl.c"}


def test_version():
    from importlib.metadata import version

    r = run(["--version"])
    assert r.rc == 0 and r.out.strip() == f"gripforce {version('gripforce')}"


# ------------------------------------------------------------------------------------------------- --set
def test_set_equals_the_same_keys_in_a_file(tmp_path):
    cfg = tmp_path / "s.toml"
    cfg.write_text(textwrap.dedent("""\
        [controller."vss-ao-online"]
        c = 25
        [sensor]
        noise_std_N = 0.01
        [protocol]
        identification_s = 0.001
        force_phase_s = 0.001
    """))
    a = _json(run(["simulate", "--json", "--config", str(cfg)]))
    out = tmp_path / "o"
    b = _json(run(["simulate", "--json", *TINY_SET, "--set", "controller.c=25", "--set", "sensor.noise_std_N=0.01",
                   "--out", str(out)]))
    assert a == b
    saved = tomllib.loads((out / "scenario.toml").read_text())
    assert saved["controller"]["vss-ao-online"]["c"] == 25.0 and saved["sensor"]["noise_std_N"] == 0.01


def test_set_grasp_fields_equal_a_grasp_table(tmp_path):
    """``--set grasp.FIELD=...`` is the ``[grasp]`` table of a file: it selects the grasp protocol (issue #13)."""
    cfg = tmp_path / "g.toml"
    cfg.write_text(textwrap.dedent("""\
        [grasp]
        gap_m = 0.003
        duration_s = 0.3
    """))
    a = _json(run(["simulate", "--json", "--config", str(cfg)]))
    b = _json(run(["simulate", "--json", "--set", "grasp.gap_m=0.003", "--set", "grasp.duration_s=0.3"]))
    assert a == b and a["contact_time_s"] > 0.0  # a 3 mm approach before the touch
    assert_usage_error(run(["simulate", "--set", "grasp.gap_m=-1"]), "grasp.gap_m")
    assert_usage_error(run(["simulate", "--set", "grasp.nope=1"]), "'nope'")


def test_set_named_controller_estimator_and_choice(tmp_path):
    out = tmp_path / "o"
    r = run(["simulate", *TINY_SET, "--set", "controller.vss-ao.psi1=0.003", "--set", "estimator.p0=100",
             "--set", "protocol.reference=ramp", "--set", "sensor.seed=7", "--out", str(out)])
    assert r.rc == 0, r.err
    saved = tomllib.loads((out / "scenario.toml").read_text())
    assert saved["controller"]["vss-ao"]["psi1"] == 0.003
    assert saved["estimator"]["name"] == "physical" and saved["estimator"]["physical"]["p0"] == 100.0
    assert saved["protocol"]["reference"] == "ramp" and saved["sensor"]["seed"] == 7


def test_set_overrides_flags_and_config(tmp_path):
    out = tmp_path / "o"
    assert run(["simulate", *TINY, "--k-w", "900", "--set", "workpiece.k_w=1234", "--out", str(out)]).rc == 0
    assert tomllib.loads((out / "scenario.toml").read_text())["workpiece"]["k_w"] == 1234.0


@pytest.mark.parametrize("item,names", [
    ("foo.bar=1", ("'foo'",)),
    ("workpiece.kw=1", ("'kw'", "k_w")),
    ("workpiece=1", ("workpiece",)),
    ("workpiece.k_w.x=1", ("k_w.x",)),
    ("controller.zz=1", ("'zz'",)),
    ("controller.nope.c=1", ("controller",)),
    ("controller.name=nope", ("nope",)),
    ("estimator.name=kalman", ("kalman",)),
    ("workpiece.k_w", ("PATH=VALUE",)),
    ("=3", ("PATH=VALUE",)),
    ("workpiece.k_w=", ("not a TOML value",)),
    ("workpiece.k_w=[1", ("not a TOML value",)),
    ("workpiece.k_w=abc", ("workpiece.k_w",)),
    ("workpiece.k_w=-5", ("workpiece.k_w",)),
    ("workpiece.k_w=nan", ("workpiece.k_w",)),
    ("workpiece.k_w=true", ("workpiece.k_w",)),
    ("controller.c=0", ("controller.vss-ao-online.c",)),  # the default controller's section
    ("sensor.seed=1.5", ("sensor.seed",)),
    ("sensor.delay_samples=-1", ("sensor.delay_samples",)),
    ("protocol.reference=sine", ("protocol.reference",)),
    ("protocol.force_phase_s=0.00015", ("protocol.force_phase_s",)),
    ("simulation.sample_period_s=0", ("simulation.sample_period_s",)),
])
def test_set_rejections_name_the_field(item, names):
    for command in (["plant"], ["simulate", *TINY]):
        assert_usage_error(run([*command, "--set", item]), *names)


def test_set_rejected_on_sweep_and_identify(tmp_path):
    assert_usage_error(run(["sweep", "--set", "workpiece.k_w=-1", "--out", str(tmp_path)]), "workpiece.k_w")
    assert_usage_error(run(["identify", "--set", "estimator.p0=-1"]), "estimator.physical.p0")


# ---------------------------------------------------------------------------------------------- --strict
@pytest.mark.parametrize("settings,termination", [
    # 0.1 V can hold at most K_u * 0.1 V = 1.01 N (spec §3: K_u = A_m n k_t / (r R_a) = 10.09 N/V): saturated
    (["--set", "simulation.u_max_V=0.1"], "saturated"),
    # a 10 N step with a 5 N force limit ends at the limit
    (["--set", "simulation.force_limit_N=5"], "force_limit"),
])
def test_strict_exits_1_when_the_run_did_not_complete(settings, termination):
    # PI (no estimator): its integrator holds the input at the limit while the force is short of the reference
    argv = ["simulate", "--json", "--controller", "pi", "--identification-s", "0", "--force-phase-s", "0.5", *settings]
    plain = run(argv)
    assert plain.rc == 0 and json.loads(plain.out)["termination"] == termination
    strict = run([*argv, "--strict"])
    assert strict.escaped is None and strict.rc == 1
    assert json.loads(strict.out)["termination"] == termination
    assert termination in strict.err and "--strict" in strict.err


def test_strict_exits_0_for_a_completed_run():
    r = run(["simulate", "--json", "--strict", *TINY])
    assert r.rc == 0 and json.loads(r.out)["termination"] == "completed"


# --------------------------------------------------------------------------------------------- trace.csv
def test_trace_csv_reads_with_plain_read_csv(tmp_path):
    r = run(["simulate", *TINY, "--out", str(tmp_path)])
    assert r.rc == 0, r.err
    df = pd.read_csv(tmp_path / "trace.csv")
    assert list(df.columns) == TRACE_COLUMNS
    # TINY is 0.001 s + 0.001 s at the default Ts = 1e-4 s: 20 samples at t = k Ts
    assert len(df) == 20
    assert df["t_s"].tolist() == pytest.approx([k * 1e-4 for k in range(20)], abs=1e-15)
    from gripforce.simulate import Protocol, Scenario, simulate

    res = simulate(scenario=Scenario(protocol=Protocol(identification_s=0.001, force_phase_s=0.001)))
    for name in TRACE_COLUMNS[1:]:  # CSV round trip: every double written in full precision
        np.testing.assert_array_equal(df[name].to_numpy(), res.signals[name])
    meta = json.loads((tmp_path / "metrics.json").read_text())
    assert meta["gripforce_version"]  # the version lives here (and in scenario.toml), not in the CSV
    assert (tmp_path / "scenario.toml").read_text().startswith("# gripforce ")


# ------------------------------------------------------------------------------------------- completion
def test_shell_completion_through_argcomplete(tmp_path):
    pytest.importorskip("argcomplete")
    out = tmp_path / "completions"
    line = "gripforce sim"
    env = {**os.environ, "_ARGCOMPLETE": "1", "COMP_LINE": line, "COMP_POINT": str(len(line)),
           "_ARGCOMPLETE_STDOUT_FILENAME": str(out), "_ARGCOMPLETE_IFS": "\n"}
    done = subprocess.run(CLI, env=env, capture_output=True, timeout=600)
    assert done.returncode == 0, done.stderr
    assert out.read_text().split() == ["simulate"]
    line = "gripforce simulate --stri"
    env.update(COMP_LINE=line, COMP_POINT=str(len(line)))
    assert subprocess.run(CLI, env=env, capture_output=True, timeout=600).returncode == 0
    assert out.read_text().split() == ["--strict"]


def test_marker_for_global_completion():
    import gripforce.cli

    with open(gripforce.cli.__file__, encoding="utf-8") as fh:
        assert "PYTHON_ARGCOMPLETE_OK" in fh.read(1024)


# ---------------------------------------------------------------------------------------------- logging
def test_library_logs_instead_of_printing():
    code = ("import logging, sys\n"
            "from gripforce import _cache\n"
            "_cache.compiling_notice('test-key-never-compiled', 'a test kernel')\n"
            "logging.basicConfig(level=logging.INFO, stream=sys.stdout, format='%(name)s %(levelname)s %(message)s')\n"
            "_cache.compiling_notice('another-key-never-compiled', 'another kernel')\n")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    assert done.stderr == ""  # without logging configured, an INFO notice is not printed
    assert done.stdout.strip() == ("gripforce INFO compiling another kernel (first use after an install or an edit; "
                                   "about 10 s, cached afterwards)")


def test_cli_maps_verbosity_to_the_logger(tmp_path):
    # 50 N/m lies outside the known box [100, 1e4] N/m: a warning; the case count is an INFO notice
    argv = ["sweep", "--k-w", "50:100:2", "--b-w", "100", *TINY_SET, "--no-plots"]
    r = run([*argv, "--out", str(tmp_path / "a")])
    assert r.rc == 0 and "warning: 1 value(s)" in r.err and "2 cases" in r.err
    r = run([*argv, "--out", str(tmp_path / "b"), "-q"])
    assert r.rc == 0 and "warning: 1 value(s)" in r.err and "2 cases" not in r.err
    r = run([*argv, "--out", str(tmp_path / "c"), "-qq"])
    assert r.rc == 0 and r.err == ""
    import logging

    r = run(["plant", "-v"])
    assert r.rc == 0 and logging.getLogger("gripforce").level == logging.DEBUG


def test_errors_are_one_line_without_usage_block():
    r = run(["simulate", "--k-w", "abc"])
    line = assert_usage_error(r, "--k-w")
    assert r.err.strip() == line and "usage:" not in r.err
    assert line.startswith("gripforce simulate: error:")
