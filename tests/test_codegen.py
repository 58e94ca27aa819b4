"""Generated C (``gripforce codegen``): clean build, equality with the Python engine, faults, prefixes, CLI.

The C is translated from the numba-compiled source; these tests check the result against the simulator itself:

* **replay through ctypes**: the generated library, driven with the simulator's own measured force samples,
  its open-loop input, its reference and the reference's slope, returns the simulator's commands bit for bit
  (the test bound is 1e-9 V), and ends in the Runner's state byte for byte — for every registered controller,
  with ramps and trapezoids, sensor noise, and the estimator adapting in closed loop
  (:mod:`gripforce.conformance` runs the same comparison for every registered algorithm);
* **example program**: ``example_main.c`` closes the loop with the plant, the noise stream and the multisine
  translated from the simulator's own functions; its traces equal the simulator's.

Single precision is compared in closed loop with the double-precision simulation: the force trace and the step
metrics must agree within 1 % of the force level.
"""

from __future__ import annotations

import io
import re
import subprocess
from pathlib import Path

import numpy as np
import pytest

from gripforce import __version__
from gripforce.codegen import CodegenError, generate, write
from gripforce.codegen.loader import build_controller, compile_c
from gripforce.conformance import _drive, _replay_inputs
from gripforce.controllers import names as controller_names
from gripforce.metrics import force_metrics
from gripforce.params import HARD, SOFT
from gripforce.registry import get
from gripforce.simulate import Protocol, Runner, Scenario, Sensor, simulate

STRICT = ["-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-O2", "-ffp-contract=off"]
U_TOL_DOUBLE = 1e-9  # [V]
FLOAT_FORCE_TOL = 0.01  # fraction of the force level (documented in docs/codegen.md)


def _estimators_for(controller: str) -> list[str | None]:
    return ["physical", "rls", "paper"] if get("controller", controller).uses_estimator else [None, "physical"]


CONFIGS = [(c, e) for c in controller_names() for e in _estimators_for(c)]
FLOAT_CONFIGS = [(c, e) for c, e in CONFIGS if e not in ("rls", "paper")]


def _scenario(controller: str, estimator: str | None, wp=SOFT, noise: float = 0.0, seed: int = 7, **proto) -> Scenario:
    return Scenario(controller=controller, estimator=estimator, workpiece=wp,
                    sensor=Sensor(noise_std_N=noise, seed=seed), protocol=Protocol(**proto))


def _run_example(d: Path, *args: str) -> np.ndarray:
    out = subprocess.run([str(d / "example_main"), *args], capture_output=True, text=True, check=True).stdout
    head, _, body = out.partition("\n")
    assert head == "k,t_s,y_true_N,y_meas_N,u_V,status"
    return np.loadtxt(io.StringIO(body), delimiter=",")


def _build_example(sc: Scenario, d: Path, precision: str = "double") -> Path:
    write(sc, d, precision=precision)
    compile_c(d, ["example_main.c", "gripforce_ctrl.c"], "example_main")
    return d


# ------------------------------------------------------------------------------------------------ build
@pytest.mark.parametrize(("controller", "estimator", "precision"),
                         [(*c, "double") for c in CONFIGS] + [(*c, "float") for c in FLOAT_CONFIGS])
def test_compiles_cleanly(controller, estimator, precision, tmp_path):
    d = _build_example(_scenario(controller, estimator), tmp_path, precision)  # strict flags, -Werror
    compile_c(d, ["gripforce_ctrl.c"], "libx.so", shared=True)
    if precision == "float":  # no accidental double arithmetic in the single-precision code
        compile_c(d, ["-c", "gripforce_ctrl.c"], "x.o", flags=(*STRICT, "-Wdouble-promotion"))


@pytest.mark.parametrize("precision", ["double", "float"])
def test_dependency_free(precision):
    files = generate(_scenario("vss-ao", "physical"), precision=precision)
    for name in ("gripforce_ctrl.h", "gripforce_ctrl.c"):
        includes = re.findall(r"#include\s*([<\"][^>\"]+[>\"])", files[name])
        assert set(includes) <= {"<math.h>", "<stdint.h>", "<stddef.h>", '"gripforce_ctrl.h"'}, (name, includes)
        code = re.sub(r"/\*.*?\*/", "", files[name], flags=re.S)
        assert not re.search(r"\b(malloc|calloc|realloc|free|printf)\b", code)
    assert "} gf_state;" in files["gripforce_ctrl.h"]
    assert f"typedef {precision} gf_real;" in files["gripforce_ctrl.h"]


def test_header_records_scenario_version_and_period():
    sc = _scenario("sta", None, HARD)
    h = generate(sc)["gripforce_ctrl.h"]
    assert f"gripforce {__version__}" in h and f'#define GF_VERSION "{__version__}"' in h
    assert "Ts = 0.0001 s" in h and "#define GF_TS 0.0001" in h
    assert "k_w = 5000.0" in h and 'name = "sta"' in h  # the scenario, as TOML
    c = generate(sc)["gripforce_ctrl.c"]
    assert ".k1 = 0.6" in c and ".k2 = 30.0" in c  # gains baked into the static const parameter record


# --------------------------------------------------------------------------------------------- equality
@pytest.mark.parametrize(("controller", "estimator"), CONFIGS)
def test_u_and_state_equal_python(controller, estimator, tmp_path):
    """Every controller with each estimator it takes, a ramp, noise, the estimator adapting in closed loop: the
    commands are the simulator's and the final state is the Runner's (the conformance checks add trapezoids)."""
    sc = _scenario(controller, estimator, HARD, 0.01, reference="ramp", adapt_during_force=True,
                   identification_s=0.5, force_phase_s=0.5, ramp_s=0.1)
    res, y, u_open, yd, yd_dot = _replay_inputs(sc)
    gen = build_controller(sc, tmp_path)
    run = Runner(sc)
    u_c = _drive(gen, sc, y, u_open, yd, yd_dot)
    u_r = _drive(run, sc, y, u_open, yd, yd_dot)
    n = res.steps
    du = np.max(np.abs(u_c[:n] - res.signals["u_V"][:n]))
    assert du <= U_TOL_DOUBLE, f"max |du| = {du:g} V"
    assert np.array_equal(u_c, u_r)  # measured: bit for bit, always
    for member, rec in (("est", run._es), ("estimate", run._eo), ("ctrl", run._cs), ("control", run._co),
                        ("board", run._bs)):
        assert gen.part(member).tobytes() == rec.tobytes(), member


@pytest.mark.parametrize(("controller", "estimator", "noise"),
                         [("vss-ao", "physical", 0.01), ("vss", None, 0.01), ("vss-ao", "rls", 0.0),
                          ("vss-ao-online", "physical", 0.01)])
def test_example_program_closed_loop_equals_python(controller, estimator, noise, tmp_path):
    sc = _scenario(controller, estimator, HARD, noise)
    a = _run_example(_build_example(sc, tmp_path))  # noise level and seed default to the scenario's
    res = simulate(scenario=sc)
    assert np.max(np.abs(a[:, 4] - res.signals["u_V"])) <= U_TOL_DOUBLE
    assert np.max(np.abs(a[:, 2] - res.signals["y_true_N"])) <= 1e-9
    assert np.max(np.abs(a[:, 3] - res.signals["y_meas_N"])) <= 1e-9
    assert np.all(a[:, 5] == 0)


@pytest.mark.parametrize("noise", [0.0, 0.01])
@pytest.mark.parametrize("wp", [SOFT, HARD], ids=["soft", "hard"])
@pytest.mark.parametrize(("controller", "estimator"), [c for c in FLOAT_CONFIGS if c[1] != "none"][:8])
def test_float_closed_loop_within_bound(controller, estimator, wp, noise, tmp_path):
    sc = _scenario(controller, estimator, wp, noise)
    a = _run_example(_build_example(sc, tmp_path, "float"))
    k0 = int(round(sc.protocol.identification_s / sc.sample_period_s))
    res = simulate(scenario=sc)
    F = sc.protocol.force_N
    assert np.all(np.isfinite(a)) and np.all(a[:, 5] == 0)
    ref = res.metrics
    # Pointwise: a switching controller's chattering phase may differ, so its ripple is allowed on top.
    assert np.max(np.abs(a[:, 2] - res.signals["y_true_N"])) <= FLOAT_FORCE_TOL * F + ref["ripple_N"]
    m = force_metrics(a[k0:, 2], a[k0:, 4], y_ref_final=F, Ts=sc.sample_period_s, y_start=a[k0, 3])
    assert abs(m["overshoot_pct"] - ref["overshoot_pct"]) / 100.0 <= FLOAT_FORCE_TOL
    assert abs(m["steady_state_error_N"] - ref["steady_state_error_N"]) <= FLOAT_FORCE_TOL * F
    assert abs(m["ripple_N"] - ref["ripple_N"]) <= FLOAT_FORCE_TOL * F


def test_float_rls_refused():
    with pytest.raises(CodegenError, match="single precision"):
        generate(_scenario("vss-ao", "rls"), precision="float")


# ----------------------------------------------------------------------------------------------- faults
BAD = [(float("nan"), 10.0), (float("inf"), 10.0), (-float("inf"), 10.0), (1e308, 10.0), (5.0, float("nan")),
       (5.0, 1e308), (-1e306, 10.0)]


@pytest.mark.parametrize(("controller", "estimator"), [("vss-ao", "physical"), ("sta", None),
                                                       ("vss-ao-online", "physical")])
def test_runner_and_c_fault_alike(controller, estimator, tmp_path):
    """NaN, +-inf, 1e308 and a burst of 100 bad samples, then clean ones: both hold the last safe output, raise the
    input fault, recover after clearing it, and agree bit for bit throughout (issue #11)."""
    sc = _scenario(controller, estimator, noise=0.01)
    _, y, u_open, yd, _ = _replay_inputs(sc)
    gen = build_controller(sc, tmp_path)
    run = Runner(sc)
    k0 = int(round(sc.protocol.identification_s / sc.sample_period_s))
    for loop in (gen, run):
        for k in range(k0):
            loop.observe(y[k], u_open[k])
        loop.freeze(True)
    seq = [(y[k], yd[k]) for k in range(k0, k0 + 50)] + BAD + [BAD[k % len(BAD)] for k in range(100)]
    held = None
    for yk, rk in seq:
        uc, ur = gen.step(yk, rk, 0.0), run.step(yk, rk, 0.0)
        assert uc == ur and np.isfinite(uc)
        if not (np.isfinite(yk) and abs(yk) <= run.y_bound_N and np.isfinite(rk) and abs(rk) <= run.y_bound_N):
            assert uc == held  # the last safe output is held
        held = uc
        assert gen.status == run.status
    assert run.status == Runner.FAULT_INPUT
    assert gen.observe(float("nan"), 0.5) == run.observe(float("nan"), 0.5) == held
    for loop in (gen, run):
        loop.clear_faults()
        assert loop.status == 0
    # Control resumes exactly where it was: the bad samples never reached the state.
    twin = Runner(sc)
    for k in range(k0):
        twin.observe(y[k], u_open[k])
    twin.freeze(True)
    for k in range(k0, k0 + 50):
        twin.step(y[k], yd[k], 0.0)
    for k in range(k0 + 50, k0 + 500):
        uc, ur, ut = gen.step(y[k], yd[k], 0.0), run.step(y[k], yd[k], 0.0), twin.step(y[k], yd[k], 0.0)
        assert uc == ur == ut
    assert gen.status == run.status == 0


def test_estimator_divergence_is_reported_and_output_safe(tmp_path):
    """A non-finite estimate (injected into the state) latches the divergence, and the command stays 0 V in both."""
    sc = _scenario("vss-ao", "rls")
    gen = build_controller(sc, tmp_path)
    run = Runner(sc)
    gen.part("est")["vartheta"][0, 1] = np.nan  # the C state is this numpy buffer
    run._es["vartheta"][0, 1] = np.nan
    for loop in (gen, run):
        assert loop.observe(1.0, 0.5) == 0.5
        assert loop.status == Runner.FAULT_DIVERGED
        loop.freeze(True)
    for _ in range(5):
        uc, ur = gen.step(1.0, 10.0, 0.0), run.step(1.0, 10.0, 0.0)
        assert uc == ur == 0.0
    assert gen.status == run.status == Runner.FAULT_DIVERGED | Runner.FAULT_OUTPUT
    gen.clear_faults()
    assert gen.status == Runner.FAULT_DIVERGED  # a divergence stays until init


# ------------------------------------------------------------------------------------------ prefix/link
def test_two_prefixes_link_into_one_program(tmp_path):
    write(_scenario("vss", None), tmp_path / "a", prefix="left_")
    write(_scenario("vss-ao", "physical"), tmp_path / "b", prefix="right_", precision="float")
    (tmp_path / "main.c").write_text(
        '#include <stdio.h>\n#include "a/gripforce_ctrl.h"\n#include "b/gripforce_ctrl.h"\n'
        "int main(void) {\n    left_state l; right_state r; double ul, ur;\n"
        "    left_init(&l); right_init(&r);\n"
        "    left_observe(&l, 0.0, 0.5); right_observe(&r, 0.0, 0.5); right_freeze(&r, 1);\n"
        "    ul = left_step(&l, 1.0, 10.0, 0.0); ur = right_step(&r, 1.0, 10.0, 0.0);\n"
        "    ul = left_step(&l, 1.0, 10.0, 0.0); ur = right_step(&r, 1.0, 10.0, 0.0); /* s > 0 from the 2nd */\n"
        '    printf("%d %d %d\\n", left_status(&l), right_status(&r), ul > 0.0 && ur > 0.0);\n'
        "    return LEFT_FAULT_INPUT == RIGHT_FAULT_INPUT ? 0 : 1;\n}\n")
    for sub in ("a", "b"):
        compile_c(tmp_path, ["-c", f"{sub}/gripforce_ctrl.c"], f"{sub}.o")
        syms = subprocess.run(["nm", "-g", "--defined-only", f"{sub}.o"], cwd=tmp_path, capture_output=True,
                              text=True, check=True).stdout.split()
        names = syms[2::3]
        assert names and all(n.startswith("left_" if sub == "a" else "right_") for n in names), names
    compile_c(tmp_path, ["main.c", "a.o", "b.o"], "both")
    out = subprocess.run([str(tmp_path / "both")], capture_output=True, text=True, check=True).stdout
    assert out.split() == ["0", "0", "1"]


@pytest.mark.parametrize("prefix", ["", "1x", "a-b", "gf "])
def test_bad_prefix(prefix):
    with pytest.raises(CodegenError, match="prefix"):
        generate(prefix=prefix)


# ------------------------------------------------------------------------------------------------- CLI
def test_every_simulate_controller_generates(tmp_path, capsys):
    """``gripforce codegen --controller NAME`` works for every name ``gripforce simulate --help`` offers."""
    from gripforce.cli import main

    assert main(["simulate", "--help"]) == 0  # help is a success, returned like every other exit status
    help_text = " ".join(capsys.readouterr().out.split())
    offered = [n for n in controller_names() if f"{n}:" in help_text]
    assert offered == list(controller_names())
    for name in offered:
        out = tmp_path / name
        assert main(["codegen", "--controller", name, "--out", str(out)]) == 0
        compile_c(out, ["example_main.c", "gripforce_ctrl.c"], "ex")


def test_cli_writes_files(tmp_path, capsys):
    from gripforce.cli import main

    out = tmp_path / "gen"
    rc = main(["codegen", "--controller", "pi", "--k-w", "2000", "--ts", "1e-4", "--out", str(out), "--float",
               "--prefix", "pi_"])
    assert rc == 0
    assert sorted(p.name for p in out.iterdir()) == ["example_main.c", "gripforce_ctrl.c", "gripforce_ctrl.h"]
    h = (out / "gripforce_ctrl.h").read_text()
    assert "k_w = 2000.0" in h and "precision float" in h and "pi_step(" in h
    compile_c(out, ["example_main.c", "gripforce_ctrl.c"], "ex")
    assert "wrote" in capsys.readouterr().out


@pytest.mark.parametrize("argv", [
    ["--controller", "nope"],
    ["--controller", "vss-ao", "--estimator", "none"],
    ["--controller", "vss-ao", "--estimator", "nope"],
    ["--controller", "vss-ao", "--estimator", "rls", "--float"],
    ["--controller", "vss", "--prefix", "9"],
])
def test_cli_bad_input_exit_2(argv, tmp_path, capsys):
    from gripforce.cli import main

    assert main(["codegen", *argv, "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "gripforce codegen: error:" in err and "Traceback" not in err
    assert not (tmp_path / "o" / "gripforce_ctrl.c").exists()


def test_cli_unwritable_out_exit_2(tmp_path, capsys):
    from gripforce.cli import main

    blocker = tmp_path / "file"
    blocker.write_text("x")
    assert main(["codegen", "--controller", "vss", "--out", str(blocker / "sub")]) == 2
    assert "is not writable" in capsys.readouterr().err
