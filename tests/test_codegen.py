"""Generated C (``gripforce codegen``): clean build, equality with the Python engine, faults, CLI.

Equality is checked two ways:

* **ctypes, open replay.** The generated ``gripforce_ctrl.c`` is built as a shared library and driven with
  the simulator's own measured force samples ``y_meas_N`` (noise included), its open-loop input and its
  reference; the returned ``u[k]`` must equal ``simulate(...).signals["u_V"]`` within 1e-9 V.
* **example program, closed loop.** ``example_main.c`` closes the loop with its own baked ZOH plant and
  reproduces the simulator's noise stream (``gripforce.sim.noise``); its force and input traces must equal the
  simulator's.

Single precision is compared in closed loop (float controller, double plant in ``example_main.c``) with the
double-precision simulation: the force trace and the step metrics must agree within 1 % of the force level.
"""

from __future__ import annotations

import ctypes
import io
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from gripforce import __version__
from gripforce.codegen import CodegenError, generate, write
from gripforce.estimators import _kernel as EK
from gripforce.metrics import force_metrics
from gripforce.params import HARD, SOFT
from gripforce.simulate import Scenario, Sensor, protocol_arrays, simulate

CC = shutil.which("gcc") or "gcc"
STRICT = ["-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-O2", "-ffp-contract=off"]
CONFIGS = [("vss", None), ("vss-ao", "physical"), ("vss-ao", "rls"), ("sta", None), ("pi", None)]
FLOAT_CONFIGS = [c for c in CONFIGS if c[1] != "rls"]
U_TOL_DOUBLE = 1e-9  # [V]
FLOAT_FORCE_TOL = 0.01  # fraction of the force level (documented in docs/codegen.md)


def _scenario(controller: str, estimator: str | None, wp=SOFT, noise: float = 0.0, seed: int = 7) -> Scenario:
    return Scenario(controller=controller, estimator=estimator, workpiece=wp,
                    sensor=Sensor(noise_std_N=noise, seed=seed))


def _cc(args: list[str], cwd: Path) -> None:
    res = subprocess.run([CC, *args], cwd=cwd, capture_output=True, text=True)
    assert res.returncode == 0, f"gcc {' '.join(args)} failed:\n{res.stderr}"
    assert res.stderr == "", res.stderr


class Lib:
    """A generated controller loaded through ctypes, with its ``gf_state`` as a ctypes structure."""

    def __init__(self, d: Path, prefix: str = "gf_") -> None:
        header = (d / "gripforce_ctrl.h").read_text()
        up = prefix.upper()
        es_n = int(re.search(rf"#define {up}ES_N (\d+)", header).group(1))
        cs_n = int(re.search(rf"#define {up}CS_N (\d+)", header).group(1))
        real = ctypes.c_float if re.search(rf"#define {up}SINGLE_PRECISION 1", header) else ctypes.c_double

        class State(ctypes.Structure):
            _fields_ = [("es", real * es_n), ("cs", real * cs_n), ("frozen", ctypes.c_int),
                        ("fault", ctypes.c_int)]

        self.State = State
        self.dll = ctypes.CDLL(str(d / "libgf.so"))
        p = prefix
        self.init = getattr(self.dll, p + "init")
        self.observe = getattr(self.dll, p + "observe")
        self.observe.argtypes = [ctypes.POINTER(State), ctypes.c_double, ctypes.c_double]
        self.freeze = getattr(self.dll, p + "freeze")
        self.freeze.argtypes = [ctypes.POINTER(State), ctypes.c_int]
        self.step = getattr(self.dll, p + "step")
        self.step.argtypes = [ctypes.POINTER(State), ctypes.c_double, ctypes.c_double]
        self.step.restype = ctypes.c_double
        self.status = getattr(self.dll, p + "status")
        self.status.argtypes = [ctypes.POINTER(State)]
        self.clear = getattr(self.dll, p + "clear_faults")
        self.faults = {name: int(v) for name, v in re.findall(rf"#define {up}FAULT_(\w+) (\d+)", header)}

    def new_state(self):
        st = self.State()
        self.init(ctypes.byref(st))
        return st


def _build(sc: Scenario, d: Path, precision: str = "double", prefix: str = "gf_") -> Path:
    d.mkdir(parents=True, exist_ok=True)
    write(sc, d, prefix=prefix, precision=precision)
    _cc([*STRICT, "-fPIC", "-shared", "gripforce_ctrl.c", "-o", "libgf.so", "-lm"], d)
    _cc([*STRICT, "example_main.c", "gripforce_ctrl.c", "-o", "example_main", "-lm"], d)
    return d


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    """Build (once per module) the generated code of each configuration and precision."""
    cache: dict[tuple, Path] = {}

    def get(controller: str, estimator: str | None, precision: str = "double", wp=SOFT, noise: float = 0.0):
        key = (controller, estimator, precision, wp.k_w, noise)
        if key not in cache:
            d = tmp_path_factory.mktemp(f"cg_{controller}_{estimator}_{precision}")
            cache[key] = _build(_scenario(controller, estimator, wp, noise), d, precision)
        return cache[key]

    return get


def _replay(lib: Lib, sc: Scenario, y: np.ndarray, y_ref: np.ndarray) -> np.ndarray:
    """Drive the C controller with given measured force samples over the reference protocol."""
    pa = protocol_arrays(sc.protocol, sc.sample_period_s)
    st = lib.new_state()
    ref = ctypes.byref(st)
    u = np.empty(pa.n)
    u_max = sc.simulation.u_max_V
    for k in range(pa.k_force):
        lib.observe(ref, y[k], pa.u_open[k])
        u[k] = min(max(pa.u_open[k], -u_max), u_max)
    lib.freeze(ref, 1)
    for k in range(pa.k_force, pa.n):
        u[k] = lib.step(ref, y[k], y_ref[k])
    assert lib.status(ref) == 0
    return u


def _run_example(d: Path, *args: str) -> np.ndarray:
    out = subprocess.run([str(d / "example_main"), *args], capture_output=True, text=True, check=True).stdout
    head, _, body = out.partition("\n")
    assert head == "k,t_s,y_true_N,y_meas_N,u_V,status"
    return np.loadtxt(io.StringIO(body), delimiter=",")


# ------------------------------------------------------------------------------------------------ build
@pytest.mark.parametrize(("controller", "estimator", "precision"),
                         [(*c, "double") for c in CONFIGS] + [(*c, "float") for c in FLOAT_CONFIGS])
def test_compiles_cleanly(built, controller, estimator, precision, tmp_path):
    d = built(controller, estimator, precision)  # strict flags, shared library and example program
    if precision == "float":  # no accidental double arithmetic in the single-precision code
        _cc([*STRICT, "-Wdouble-promotion", "-c", str(d / "gripforce_ctrl.c"), "-o", str(tmp_path / "x.o")], d)


@pytest.mark.parametrize("precision", ["double", "float"])
def test_dependency_free(precision):
    files = generate(_scenario("vss-ao", "physical"), precision=precision)
    for name in ("gripforce_ctrl.h", "gripforce_ctrl.c"):
        includes = re.findall(r"#include\s*([<\"][^>\"]+[>\"])", files[name])
        assert set(includes) <= {"<math.h>", "<stdint.h>", '"gripforce_ctrl.h"'}, (name, includes)
        code = re.sub(r"/\*.*?\*/", "", files[name], flags=re.S)
        assert not re.search(r"\b(malloc|calloc|realloc|free|printf)\b", code)
    assert "typedef struct gf_state gf_state;" in files["gripforce_ctrl.h"]
    assert f"typedef {precision} gf_real;" in files["gripforce_ctrl.h"]


def test_header_records_scenario_version_and_period():
    sc = _scenario("sta", None, HARD)
    h = generate(sc)["gripforce_ctrl.h"]
    assert f"gripforce {__version__}" in h and f'#define GF_VERSION "{__version__}"' in h
    assert "Ts = 0.0001 s" in h and "#define GF_TS 0.0001" in h
    assert "k_w = 5000.0" in h and 'name = "sta"' in h  # the scenario, as TOML
    c = generate(sc)["gripforce_ctrl.c"]
    assert "static const gf_real GF_C_K1 = 0.6;" in c  # gains baked as named constants


# --------------------------------------------------------------------------------------------- equality
@pytest.mark.parametrize("noise", [0.0, 0.01])
@pytest.mark.parametrize("wp", [SOFT, HARD], ids=["soft", "hard"])
@pytest.mark.parametrize(("controller", "estimator"), CONFIGS)
def test_u_equals_python_engine(built, controller, estimator, wp, noise):
    sc = _scenario(controller, estimator, wp, noise)
    res = simulate(scenario=sc)
    assert res.termination == "completed"
    lib = Lib(built(controller, estimator, "double", wp, noise))
    u = _replay(lib, sc, res.signals["y_meas_N"], res.signals["y_ref_N"])
    du = np.max(np.abs(u - res.signals["u_V"]))
    assert du <= U_TOL_DOUBLE, f"max |du| = {du:g} V"


@pytest.mark.parametrize(("controller", "estimator"), [("vss-ao", "physical"), ("vss-ao", "rls"), ("pi", None)])
def test_state_equals_python_runner(built, controller, estimator):
    """The whole estimator and controller state, not only u, equals simulate.Runner's after each phase."""
    from gripforce.simulate import Runner

    sc = _scenario(controller, estimator, HARD, 0.01)
    res = simulate(scenario=sc)
    y, y_ref = res.signals["y_meas_N"], res.signals["y_ref_N"]
    pa = protocol_arrays(sc.protocol, sc.sample_period_s)
    lib = Lib(built(controller, estimator, "double", HARD, 0.01))
    st = lib.new_state()
    run = Runner(sc)

    def same() -> None:
        np.testing.assert_array_equal(np.array(st.es), run.es)  # NaN == NaN here
        np.testing.assert_array_equal(np.array(st.cs), run.cs)

    same()
    for k in range(pa.k_force):
        lib.observe(ctypes.byref(st), y[k], pa.u_open[k])
        run.observe(y[k], pa.u_open[k])
    same()
    lib.freeze(ctypes.byref(st), 1)
    run.freeze(True)
    for k in range(pa.k_force, pa.k_force + 2000):
        assert lib.step(ctypes.byref(st), y[k], y_ref[k]) == run.step(y[k], y_ref[k])
    same()


@pytest.mark.parametrize(("controller", "estimator", "noise"),
                         [("vss-ao", "physical", 0.01), ("vss", None, 0.01), ("vss-ao", "rls", 0.0)])
def test_example_program_closed_loop_equals_python(built, controller, estimator, noise):
    sc = _scenario(controller, estimator, HARD, noise)
    d = built(controller, estimator, "double", HARD, noise)
    a = _run_example(d)  # noise level and seed default to the scenario's
    k0 = int(round(sc.protocol.identification_s / sc.sample_period_s))
    # The example computes the multisine with the C library's sin(); feed the same input to the simulator.
    res = simulate(scenario=sc, excitation=a[:k0, 4])
    assert np.max(np.abs(a[:, 4] - res.signals["u_V"])) <= U_TOL_DOUBLE
    assert np.max(np.abs(a[:, 2] - res.signals["y_true_N"])) <= 1e-9
    assert np.max(np.abs(a[:, 3] - res.signals["y_meas_N"])) <= 1e-9
    assert np.all(a[:, 5] == 0)


@pytest.mark.parametrize("noise", [0.0, 0.01])
@pytest.mark.parametrize("wp", [SOFT, HARD], ids=["soft", "hard"])
@pytest.mark.parametrize(("controller", "estimator"), FLOAT_CONFIGS)
def test_float_closed_loop_within_bound(built, controller, estimator, wp, noise):
    sc = _scenario(controller, estimator, wp, noise)
    a = _run_example(built(controller, estimator, "float", wp, noise))
    k0 = int(round(sc.protocol.identification_s / sc.sample_period_s))
    res = simulate(scenario=sc, excitation=a[:k0, 4])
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
def _to_force_phase(lib: Lib, sc: Scenario, n_steps: int):
    res = simulate(scenario=sc)
    y, y_ref = res.signals["y_meas_N"], res.signals["y_ref_N"]
    pa = protocol_arrays(sc.protocol, sc.sample_period_s)
    st = lib.new_state()
    for k in range(pa.k_force):
        lib.observe(ctypes.byref(st), y[k], pa.u_open[k])
    lib.freeze(ctypes.byref(st), 1)
    u = None
    for k in range(pa.k_force, pa.k_force + n_steps):
        u = lib.step(ctypes.byref(st), y[k], y_ref[k])
    return st, u, y[pa.k_force + n_steps:], y_ref[pa.k_force + n_steps:]


@pytest.mark.parametrize(("controller", "estimator"), [("vss-ao", "physical"), ("sta", None)])
def test_non_finite_input_is_ignored(built, controller, estimator):
    sc = _scenario(controller, estimator)
    lib = Lib(built(controller, estimator))
    st, u_last, y_next, yr_next = _to_force_phase(lib, sc, 50)
    twin = lib.State.from_buffer_copy(st)
    before = bytes(st)
    for bad_y, bad_ref in ((float("nan"), 10.0), (float("inf"), 10.0), (5.0, float("nan")), (-float("inf"), 1.0)):
        u = lib.step(ctypes.byref(st), bad_y, bad_ref)
        assert u == u_last  # the held (last applied) voltage, never NaN
    lib.observe(ctypes.byref(st), float("nan"), 0.5)
    lib.observe(ctypes.byref(st), 1.0, float("nan"))
    assert lib.status(ctypes.byref(st)) == lib.faults["INPUT"]
    st.fault = 0
    assert bytes(st) == before  # estimator and controller state untouched by the bad samples
    st.fault = lib.faults["INPUT"]
    lib.clear(ctypes.byref(st))
    assert lib.status(ctypes.byref(st)) == 0
    # The loop goes on exactly as if the bad samples had never been seen.
    for k in range(200):
        assert lib.step(ctypes.byref(st), y_next[k], yr_next[k]) == lib.step(ctypes.byref(twin), y_next[k],
                                                                               yr_next[k])


def test_estimator_divergence_is_reported_and_output_safe(built):
    lib = Lib(built("vss-ao", "physical"))
    st = lib.new_state()
    for k in range(20):
        lib.observe(ctypes.byref(st), 1e300 * (-1.0) ** k, 0.5)
    status = lib.status(ctypes.byref(st))
    assert status & lib.faults["DIVERGED"]
    assert st.es[EK.S_STATUS] == 1.0
    lib.freeze(ctypes.byref(st), 1)
    for _ in range(5):
        u = lib.step(ctypes.byref(st), 1.0, 10.0)
        assert np.isfinite(u) and abs(u) <= 24.0


# ------------------------------------------------------------------------------------------ prefix/link
def test_two_prefixes_link_into_one_program(tmp_path):
    write(_scenario("vss", None), tmp_path / "a", prefix="left_")
    write(_scenario("vss-ao", "physical"), tmp_path / "b", prefix="right_", precision="float")
    (tmp_path / "main.c").write_text(
        '#include <stdio.h>\n#include "a/gripforce_ctrl.h"\n#include "b/gripforce_ctrl.h"\n'
        "int main(void) {\n    left_state l; right_state r; double ul, ur;\n"
        "    left_init(&l); right_init(&r);\n"
        "    left_observe(&l, 0.0, 0.5); right_observe(&r, 0.0, 0.5); right_freeze(&r, 1);\n"
        "    ul = left_step(&l, 1.0, 10.0); ur = right_step(&r, 1.0, 10.0);\n"
        "    ul = left_step(&l, 1.0, 10.0); ur = right_step(&r, 1.0, 10.0); /* s > 0 from the 2nd step */\n"
        '    printf("%d %d %d\\n", left_status(&l), right_status(&r), ul > 0.0 && ur > 0.0);\n'
        "    return LEFT_FAULT_INPUT == RIGHT_FAULT_INPUT ? 0 : 1;\n}\n")
    for sub in ("a", "b"):
        _cc([*STRICT, "-c", f"{sub}/gripforce_ctrl.c", "-o", f"{sub}.o"], tmp_path)
        syms = subprocess.run(["nm", "-g", "--defined-only", f"{sub}.o"], cwd=tmp_path, capture_output=True,
                              text=True, check=True).stdout.split()
        names = syms[2::3]
        assert names and all(n.startswith("left_" if sub == "a" else "right_") for n in names), names
    _cc([*STRICT, "main.c", "a.o", "b.o", "-o", "both", "-lm"], tmp_path)
    out = subprocess.run([str(tmp_path / "both")], capture_output=True, text=True, check=True).stdout
    assert out.split() == ["0", "0", "1"]


@pytest.mark.parametrize("prefix", ["", "1x", "a-b", "gf "])
def test_bad_prefix(prefix):
    with pytest.raises(CodegenError, match="prefix"):
        generate(prefix=prefix)


def test_layout_change_is_detected(monkeypatch):
    monkeypatch.setattr(EK, "S_E1", EK.S_E1 + 1)
    with pytest.raises(CodegenError, match="out of date"):
        generate(_scenario("vss-ao", "physical"))


# ------------------------------------------------------------------------------------------------- CLI
def test_cli_writes_files(tmp_path, capsys):
    from gripforce.cli import main

    out = tmp_path / "gen"
    rc = main(["codegen", "--controller", "pi", "--k-w", "2000", "--ts", "1e-4", "--out", str(out), "--float",
               "--prefix", "pi_"])
    assert rc == 0
    assert sorted(p.name for p in out.iterdir()) == ["example_main.c", "gripforce_ctrl.c", "gripforce_ctrl.h"]
    h = (out / "gripforce_ctrl.h").read_text()
    assert "k_w = 2000.0" in h and "precision float" in h and "pi_step(" in h
    _cc([*STRICT, "example_main.c", "gripforce_ctrl.c", "-o", "ex", "-lm"], out)
    assert "wrote" in capsys.readouterr().out


@pytest.mark.parametrize("argv", [
    ["--controller", "vss-bl"],
    ["--controller", "admittance"],
    ["--controller", "nope"],
    ["--controller", "vss-ao", "--estimator", "paper"],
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
