"""Property-based fuzzing of the CLI (issue #11, "A fuzz suite"): every subcommand's flags, ``--set``, and generated
scenario and sweep TOML files.

Properties: no exception escapes ``gripforce.cli.main`` (no traceback); every usage error is exit 2 with exactly
one ``gripforce COMMAND: error:`` line that names what was wrong; where a flag's valid domain is documented, exit 0
for every value inside it and exit 2 naming the field for every value outside it (the domains are typed in here
from the documentation). Runs are kept cheap: tiny protocols (20 samples), small sweeps, only the controller and
estimator kernels the rest of the suite compiles anyway.

Budget: the ``ci`` hypothesis profile (default, tests/conftest.py) draws 150 examples per property; set
``HYPOTHESIS_PROFILE=long`` for 3,000. With ``GRIPFORCE_FUZZ_REPORT=FILE`` the per-subcommand counts of
invocations and tracebacks are written to FILE as JSON at the end of the module.
"""

from __future__ import annotations

import collections
import json
import math
import os
import re
import subprocess
import sys
import tempfile
from pathlib import Path

import pytest

from _cli import TINY, TINY_SET, Result, run

hypothesis = pytest.importorskip("hypothesis")
from hypothesis import given  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

COUNTS: collections.Counter[str] = collections.Counter()
TRACEBACKS: collections.Counter[str] = collections.Counter()
EXAMPLES: dict[str, list[str]] = collections.defaultdict(list)

# Field paths and flags an error line may name (from the scenario file schema in gripforce.scenario).
_NAMED = re.compile(r"\b(gripper|model_gripper|workpiece|protocol|sensor|simulation|controller|estimator|box|sweep|"
                    r"lambdas|TOML|argument|arguments|--[a-z][a-z0-9-]*)\b")


def fuzz_run(argv: list[str]) -> Result:
    """Run and account: every invocation is counted per subcommand, every escaped exception recorded."""
    r = run(argv)
    commands = ("plant", "simulate", "sweep", "identify", "codegen", "reproduce")
    cmd = argv[0] if argv and argv[0] in commands else "(top level)"
    COUNTS[cmd] += 1
    if r.escaped is not None or "Traceback" in r.err:
        TRACEBACKS[cmd] += 1
        if len(EXAMPLES[cmd]) < 5:
            EXAMPLES[cmd].append(f"{argv!r:.300}\n{r.escaped or r.err}")
    return r


def check(r: Result, argv: list[str], *names: str) -> None:
    """No traceback; exit 0, 1 (--strict) or 2; a usage error is one line naming the input."""
    assert r.escaped is None, r.escaped
    assert "Traceback" not in r.err
    assert r.rc in (0, 1, 2), (r.rc, r.err)
    if r.rc == 1:
        assert "--strict" in argv, r.err
    if r.rc == 2:
        lines = r.error_lines
        assert len(lines) == 1, r.err
        line = lines[0]
        assert line.startswith("gripforce") and len(line) < 1500, line
        assert all(len(q) <= 82 for q in re.findall(r"'([^']*)'", line)), line  # values cut to 80 characters
        if names:
            assert any(n in line for n in names), (names, line)
        else:
            assert _NAMED.search(line) or any(a in line for a in argv if len(a) > 3), line


@pytest.fixture(scope="module", autouse=True)
def _report():
    yield
    out = {"invocations": dict(COUNTS), "tracebacks": dict(TRACEBACKS), "examples": dict(EXAMPLES)}
    path = os.environ.get("GRIPFORCE_FUZZ_REPORT")
    if path:
        Path(path).write_text(json.dumps(out, indent=1) + "\n")


@pytest.fixture(scope="module")
def paths(tmp_path_factory) -> dict[str, str]:
    """Paths of every awkward kind, made once per module."""
    d = tmp_path_factory.mktemp("fuzzpaths")
    (d / "good.toml").write_text("[workpiece]\nk_w = 800.0\n")
    (d / "empty.toml").write_text("")
    (d / "adir").mkdir()
    (d / "x.png").mkdir()
    (d / "dangling").symlink_to(d / "nowhere")
    (d / "dangling.png").symlink_to(d / "nowhere.png")
    (d / "afile").write_text("x")
    fifo = d / "fifo.toml"
    os.mkfifo(fifo)
    return {
        "good": str(d / "good.toml"), "empty": str(d / "empty.toml"), "dir": str(d / "adir"),
        "png_dir": str(d / "x.png"), "dangling": str(d / "dangling"), "dangling_png": str(d / "dangling.png"),
        "file": str(d / "afile"), "under_file": str(d / "afile" / "sub"), "fifo": str(fifo), "zero": "/dev/zero",
        "null": "/dev/null", "missing": str(d / "missing.toml"), "empty_path": "",
        "not_utf8": os.fsdecode(os.fsencode(str(d)) + b"/\xff\xfe.png"), "long": str(d) + "/" + "y" * 300,
        "nul": str(d) + "/a\0b", "dash": "--", "base": str(d),
    }


# ----------------------------------------------------------------------------------------------- values
FLOAT = st.floats(allow_nan=True, allow_infinity=True)
SPECIAL = st.sampled_from(["", " ", "--", "-", "nan", "inf", "-inf", "1e", "0x10", "1,2", "1e-320", "1e308", "1e309",
                           "-0", "abc", "1_000", "１２", "9" * 400, "1" * 5000, "\x00", "𝟙"])
TEXT = st.text(max_size=30)
NUMBER_TEXT = st.one_of(FLOAT.map(repr), st.integers(-(10**30), 10**30).map(str), SPECIAL)
ANY_VALUE = st.one_of(NUMBER_TEXT, TEXT, SPECIAL)


PATH_KEYS = st.sampled_from(["good", "empty", "dir", "png_dir", "dangling", "dangling_png", "file", "under_file",
                             "fifo", "zero", "null", "missing", "empty_path", "not_utf8", "long", "nul", "dash"])
# Outputs that must be refused: for a directory (--out) and for a figure (--plot, which also refuses directories)
BAD_OUT_KEYS = st.sampled_from(["dangling", "file", "under_file", "zero", "empty_path", "not_utf8", "long", "nul",
                                "fifo"])
BAD_PLOT_KEYS = st.one_of(BAD_OUT_KEYS, st.sampled_from(["png_dir", "dangling_png", "dir"]))


def _in(v: float, lo: float, hi: float, zero: bool = False) -> bool:
    return (zero and v == 0.0) or (math.isfinite(v) and lo <= v <= hi)


# Documented domains (gripforce.params): workpiece k_w in [1e-3, 1e9] N/m, b_w 0 or [1e-12, 1e6] N*s/m,
# m_w in [1e-6, 1e3] kg; sensor noise 0 or [1e-12, 1e12] N.
WORKPIECE_ORACLE = {
    "--k-w": ("workpiece.k_w", lambda v: _in(v, 1e-3, 1e9)),
    "--b-w": ("workpiece.b_w", lambda v: _in(v, 1e-12, 1e6, zero=True)),
    "--m-w": ("workpiece.m_w", lambda v: _in(v, 1e-6, 1e3)),
}


def _as_float(text: str) -> float | None:
    try:
        return float(text)
    except ValueError:
        return None


# ----------------------------------------------------------------------------------- oracles per flag
@given(flag=st.sampled_from(sorted(WORKPIECE_ORACLE)), value=NUMBER_TEXT)
def test_plant_workpiece_flags_exit_0_inside_the_domain_2_outside(flag, value):
    argv = ["plant", "--json", f"{flag}={value}"]
    r = fuzz_run(argv)
    field, ok = WORKPIECE_ORACLE[flag]
    v = _as_float(value)
    if v is not None and ok(v):
        check(r, argv)
        assert r.rc == 0, r.err
    else:
        check(r, argv, field, flag)
        assert r.rc == 2


@given(flag=st.sampled_from(sorted(WORKPIECE_ORACLE)), value=NUMBER_TEXT)
def test_simulate_workpiece_flags(flag, value):
    argv = ["simulate", "--json", *TINY, f"{flag}={value}"]
    r = fuzz_run(argv)
    field, ok = WORKPIECE_ORACLE[flag]
    v = _as_float(value)
    if v is not None and ok(v):
        check(r, argv)
        assert r.rc == 0, r.err
        assert json.loads(r.out)["termination"] in ("completed", "diverged", "force_limit", "saturated",
                                                   "estimator_diverged")
    else:
        check(r, argv, field, flag)
        assert r.rc == 2


@given(value=NUMBER_TEXT)
def test_simulate_noise_and_force(value):
    v = _as_float(value)
    for flag, field, ok in (("--noise-std", "sensor.noise_std_N", lambda x: _in(x, 1e-12, 1e12, zero=True)),
                            ("--force", "--force", lambda x: _in(x, 1e-12, 1e12))):
        argv = ["simulate", *TINY, f"{flag}={value}"]
        r = fuzz_run(argv)
        if v is not None and ok(v):
            check(r, argv)
            assert r.rc == 0, r.err
        else:
            check(r, argv, field, flag, "protocol.force_N")
            assert r.rc == 2


@given(value=NUMBER_TEXT)
def test_protocol_lengths_are_bounded(value):
    """Durations: [0, ...] s and at most 10,000,000 samples in all (gripforce.limits); long valid runs are not run
    here (only values that are refused, or tiny ones, reach the engine)."""
    v = _as_float(value)
    if v is not None and math.isfinite(v) and 0.0 <= v <= 1000.0:
        value = "0.0005"  # possibly valid: replaced by a tiny phase, a long run is not what is under test here
    for flag, field in (("--force-phase-s", "protocol.force_phase_s"),
                        ("--identification-s", "protocol.identification_s")):
        argv = ["simulate", "--identification-s", "0.001", "--force-phase-s", "0.001", f"{flag}={value}"]
        r = fuzz_run(argv)
        check(r, argv, field, flag)


# --------------------------------------------------------------------------------------------- --set
SECTIONS = {
    "gripper": ["A_m", "R_a", "k_t", "k_e", "J_m", "B_m", "n", "r", "m_r", "b_r", "k_s", "b_s"],
    "model_gripper": ["k_s", "b_s", "R_a"],
    "workpiece": ["m_w", "k_w", "b_w"],
    "protocol": ["identification_s", "force_phase_s", "force_N", "reference", "ramp_s", "hold_s", "excitation",
                 "excitation_offset_V", "excitation_amplitude_V", "prbs_bit_s", "adapt_during_force"],
    "sensor": ["noise_std_N", "quantization_N", "delay_samples", "seed"],
    "simulation": ["sample_period_s", "u_max_V", "force_limit_N", "saturation_limit_s"],
    "controller": ["c", "psi1", "psi5", "k_f", "fix_b1", "b1_floor", "name", "vss-ao.c", "pi.k_p", "sta.k1"],
    "estimator": ["lambda1", "lambda2", "p0", "forgetting", "name", "rls.p0", "paper.gamma"],
}
NAMES = st.sampled_from(["vss-ao", "pi", "physical", "none", "nope", "VSS", ""])
SET_VALUE = st.one_of(NUMBER_TEXT, st.sampled_from(["true", "false", '"ramp"', "ramp", "[1, 2]", "{a = 1}", "'x'",
                                                     '"', "[[[[[[[[[[", "1979-05-27"]), NAMES, TEXT)
SET_PATH = st.one_of(
    st.sampled_from(sorted(SECTIONS)).flatmap(lambda s: st.sampled_from(SECTIONS[s]).map(lambda f: f"{s}.{f}")),
    st.sampled_from(["foo.bar", "workpiece", "workpiece.", ".k_w", "workpiece.k_w.x", "controller.nope.c",
                     "estimator.physical.nope", "", "sweep.seed"]),
    TEXT,
)


def _set_item(path: str, value: str) -> str:
    # Selecting an algorithm other than the ones the suite compiles anyway would compile another kernel: such names
    # become "nope", which is refused before anything runs.
    if path.endswith(".name") and value not in ("vss-ao", "pi", "physical", "none"):
        value = "nope"
    return f"{path}={value}"


@given(items=st.lists(st.tuples(SET_PATH, SET_VALUE), min_size=1, max_size=4))
def test_set_on_plant(items):
    argv = ["plant", "--json"]
    for path, value in items:
        argv += ["--set", _set_item(path, value)]
    check(fuzz_run(argv), argv)


@given(items=st.lists(st.tuples(SET_PATH, SET_VALUE), min_size=1, max_size=3))
def test_set_on_simulate(items):
    argv = ["simulate", "--json"]
    for path, value in items:
        if path.startswith(("controller.sta", "estimator.rls", "estimator.paper", "protocol.identification_s",
                            "protocol.force_phase_s", "simulation.sample_period_s")):
            continue  # other kernels, or long protocols: covered on plant, which validates the same scenario
        argv += ["--set", _set_item(path, value)]
    argv += TINY_SET
    check(fuzz_run(argv), argv)


# -------------------------------------------------------------------------------- generic flag fuzzing
def _flag_args(vocab: dict[str, st.SearchStrategy | None]) -> st.SearchStrategy[list[str]]:
    def one(flag: str) -> st.SearchStrategy[list[str]]:
        values = vocab[flag]
        if values is None:
            return st.just([flag])
        return values.flatmap(lambda v: st.sampled_from([[flag, v], [f"{flag}={v}"]]))
    pairs = st.lists(st.sampled_from(sorted(vocab)).flatmap(one), max_size=5)
    return pairs.map(lambda ps: [a for p in ps for a in p])


CONTROLLER = st.one_of(st.sampled_from(["vss-ao", "pi", "nope", "", "vss-ao,pi", "VSS"]), TEXT)
ESTIMATOR = st.one_of(st.sampled_from(["physical", "none", "kalman", ""]), TEXT)
SCENARIO_FLAGS: dict[str, st.SearchStrategy | None] = {
    "--k-w": NUMBER_TEXT, "--b-w": NUMBER_TEXT, "--m-w": NUMBER_TEXT, "--controller": CONTROLLER,
    "--estimator": ESTIMATOR, "--noise-std": NUMBER_TEXT, "--seed": st.one_of(st.integers(-5, 2**64).map(str),
                                                                              NUMBER_TEXT),
    "--set": st.tuples(SET_PATH, SET_VALUE).map(lambda pv: _set_item(*pv)), "--bogus": None, "-v": None, "-q": None,
    "--json": None,
}


_PATH_MARK = "\x00path:"  # a placeholder no generated text starts with: replaced by the fixture's path


def _with_paths(argv: list[str], paths: dict[str, str]) -> list[str]:
    """Replace the placeholders, also in the ``--flag=VALUE`` form."""
    out = []
    for a in argv:
        if _PATH_MARK in a:
            head, _, key = a.partition(_PATH_MARK)
            a = head + paths[key]
        out.append(a)
    return out


def _pathflag(paths_keys: st.SearchStrategy[str]) -> st.SearchStrategy[str]:
    return paths_keys.map(lambda k: _PATH_MARK + k)


def _fresh_dir(paths: dict[str, str]) -> str:
    return tempfile.mkdtemp(dir=paths["base"])


@given(extra=_flag_args({**SCENARIO_FLAGS, "--config": _pathflag(PATH_KEYS), "--lambdas": st.one_of(
    st.lists(NUMBER_TEXT, min_size=1, max_size=4).map(",".join), SPECIAL)}))
def test_plant_flags(paths, extra):
    argv = _with_paths(["plant", *[a for a in extra if a not in ("--controller", "--estimator")]], paths)
    # plant takes no --controller/--estimator: argparse refuses them, which is a case too
    check(fuzz_run(argv), argv)


@given(extra=_flag_args({**SCENARIO_FLAGS, "--config": _pathflag(PATH_KEYS), "--ts": NUMBER_TEXT,
                         "--force": NUMBER_TEXT, "--reference": st.sampled_from(["step", "ramp", "trapezoid", "sine"]),
                         "--ramp-s": NUMBER_TEXT, "--hold-s": NUMBER_TEXT, "--keep-adapting": None,
                         "--strict": None, "--plot": _pathflag(BAD_PLOT_KEYS),
                         "--out": _pathflag(BAD_OUT_KEYS)}))
def test_simulate_flags(paths, extra):
    argv = _with_paths(["simulate", *extra, *TINY], paths)  # TINY last: it wins over a config's protocol
    check(fuzz_run(argv), argv)


@given(extra=_flag_args({**{k: v for k, v in SCENARIO_FLAGS.items() if k != "--controller"},
                         "--config": _pathflag(PATH_KEYS), "--ts": NUMBER_TEXT,
                         "--excitation": st.sampled_from(["multisine", "prbs", "chirp"]),
                         "--excitation-file": _pathflag(PATH_KEYS),
                         "--plot": _pathflag(BAD_PLOT_KEYS)}),
       duration=st.one_of(st.just("0.001"), NUMBER_TEXT))
def test_identify_flags(paths, extra, duration):
    v = _as_float(duration)
    if v is not None and math.isfinite(v) and 0.01 < v <= 1e6:
        duration = "0.002"  # keep valid runs tiny; refused values are what is under test
    argv = _with_paths(["identify", *extra, "--duration", duration], paths)
    check(fuzz_run(argv), argv)


RANGE = st.one_of(
    st.tuples(st.sampled_from(["100", "1e-3", "0", "-1", "nan", "1e9", "1e10", "abc", ""]),
              st.sampled_from(["200", "1000", "1e9", "inf", "100", "x"]),
              st.one_of(st.integers(-2, 3).map(str), st.sampled_from(["1e20", "nan", "inf", "2.5", "1e6", ""])))
    .map(":".join),
    st.sampled_from(["100:200", "500", "100:200:3:4", ":", "::"]), TEXT)
SWEEP_FLAGS: dict[str, st.SearchStrategy | None] = {
    "--k-w": RANGE, "--b-w": RANGE, "--m-w": NUMBER_TEXT, "--linear": None,
    "--monte-carlo": st.one_of(st.integers(-2, 3).map(str), st.sampled_from(["1000000000", "2.5", "nan"])),
    "--seed": st.one_of(st.integers(-3, 2**64).map(str), SPECIAL),
    "--gripper-uncertainty": st.one_of(st.sampled_from(["0", "0.1", "0.99", "1", "-0.1", "nan"]), NUMBER_TEXT),
    "--controller": st.sampled_from(["vss-ao", "vss-ao,vss-ao", "nope", "", ","]),
    "--estimator": st.sampled_from(["physical", "none", "kalman", ""]),
    "--ts": st.sampled_from(["1e-4", "5e-5", "3e-4", "0", "nan", "1e-9"]), "--noise-std": NUMBER_TEXT,
    "--set": st.tuples(st.sampled_from(["workpiece.m_w", "sensor.noise_std_N", "controller.c", "sensor.delay_samples",
                                        "foo.bar", "simulation.u_max_V"]), NUMBER_TEXT).map(lambda pv: "=".join(pv)),
    "--resume": None, "--chunk-size": st.one_of(st.integers(-2, 10**6).map(str), SPECIAL),
    "--workers": st.sampled_from(["0", "-1", "100000", "x", "2.5"]),
    "--scheduler": st.sampled_from(["tcp://127.0.0.1", ":abc", "tcp://:1", "http://x:1", "tcp://h:0", "",
                                    "tcp://h:99999", "inproc://x"]),
    "--scheduler-timeout": NUMBER_TEXT,
    "--save-traces": st.one_of(st.integers(-2, 3).map(str), st.sampled_from(["1000000", "x"])),
    "--max-overshoot": NUMBER_TEXT, "--max-sse": NUMBER_TEXT, "--strict": None, "--json": None,
    "--config": _pathflag(PATH_KEYS), "--sweep-config": _pathflag(PATH_KEYS), "--bogus": None,
}


@given(extra=_flag_args(SWEEP_FLAGS), out=st.one_of(st.just("fresh"), BAD_OUT_KEYS))
def test_sweep_flags(paths, extra, out):
    out_dir = _fresh_dir(paths) if out == "fresh" else paths[out]
    argv = _with_paths(["sweep", *extra, *TINY_SET, "--out", out_dir, "-q", "--no-plots"], paths)
    if "--workers" in argv or any(a.startswith("--workers=") for a in argv):
        argv = [a for a in argv if not a.startswith("--scheduler")]
    check(fuzz_run(argv), argv)


@given(extra=_flag_args({"--json": None, "-v": None, "-q": None, "--bogus": None}), out=BAD_OUT_KEYS)
def test_reproduce_flags(paths, extra, out):
    argv = ["reproduce", *extra, "--out", paths[out]]  # only outputs that are refused: a valid one runs everything
    r = fuzz_run(argv)
    check(r, argv)
    assert r.rc == 2


@given(extra=_flag_args({**SCENARIO_FLAGS, "--config": _pathflag(PATH_KEYS), "--float": None,
                         "--prefix": st.one_of(st.sampled_from(["gf_", "my_", "1x", "", "a b", "--"]), TEXT)}),
       out=st.one_of(st.just("fresh"), BAD_OUT_KEYS))
def test_codegen_flags(paths, extra, out):
    # Last: the C generator is being rewritten; an import failure must still be a one-line exit 2.
    out_dir = _fresh_dir(paths) if out == "fresh" else paths[out]
    argv = _with_paths(["codegen", *extra, "--out", out_dir], paths)
    check(fuzz_run(argv), argv)


@given(argv=st.lists(st.one_of(st.sampled_from(["plant", "simulate", "sweep", "identify", "codegen", "reproduce",
                                                "--version", "--help", "-h", "--", "-", "grasp"]), TEXT), max_size=3))
def test_top_level_words(argv):
    if argv and argv[0] in ("simulate", "sweep", "identify", "codegen", "reproduce"):
        argv = [argv[0], "--bogus-to-stop-a-run", *argv[1:]]
    r = fuzz_run(argv)
    check(r, argv)


# ----------------------------------------------------------------------------------- scenario TOML files
def _toml_value(v: object, depth: int = 0) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return "nan" if math.isnan(v) else ("inf" if v == math.inf else "-inf" if v == -math.inf else repr(v))
    if isinstance(v, int):
        return str(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x, depth + 1) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{json.dumps(k)} = {_toml_value(x, depth + 1)}" for k, x in v.items()) + "}"
    raise TypeError(type(v))


LEAF = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.integers(-(10**400), 10**400), st.booleans(),
                 st.text(max_size=10), st.sampled_from(["vss-ao", "pi", "physical", "none", "step", "ramp", "prbs"]))
TOML_VALUE = st.recursive(LEAF, lambda inner: st.one_of(st.lists(inner, max_size=3),
                                                        st.dictionaries(st.text(max_size=5), inner, max_size=3)),
                          max_leaves=6)
TABLE_NAMES = st.one_of(st.sampled_from([*SECTIONS, 'controller."vss-ao"', 'controller."pi"', 'estimator."physical"',
                                         'controller."nope"', "observer", "sweep"]), st.text(min_size=1, max_size=8))


def _key(section: str) -> st.SearchStrategy[str]:
    base = section.split(".")[0]
    return st.one_of(st.sampled_from([*SECTIONS.get(base, ["x"]), "name", "bogus"]), st.text(min_size=1, max_size=6))


SCENARIO_DOC = st.dictionaries(TABLE_NAMES.filter(lambda t: t != ""), st.just(None), max_size=4).flatmap(
    lambda tables: st.fixed_dictionaries({t: st.dictionaries(_key(t), TOML_VALUE, max_size=4) for t in tables}))


def _dump_doc(doc: dict[str, dict[str, object]]) -> str:
    lines = []
    for table, body in doc.items():
        name = table if re.fullmatch(r'[A-Za-z0-9_-]+(\.("[^"]*"|[A-Za-z0-9_-]+))*', table) else json.dumps(table)
        lines.append(f"[{name}]")
        lines += [f"{json.dumps(k)} = {_toml_value(v)}" for k, v in body.items()]
    return "\n".join(lines) + "\n"


@given(doc=SCENARIO_DOC, deep=st.integers(0, 3))
def test_generated_scenario_files(paths, doc, deep):
    text = _dump_doc(doc)
    if deep == 3:  # now and then an array nested far beyond any parser's recursion limit
        text += "[workpiece]\nk_w = " + "[" * 5000 + "]" * 5000 + "\n" if "workpiece" not in doc else ""
    f = Path(_fresh_dir(paths)) / "scenario.toml"
    f.write_text(text, encoding="utf-8", errors="surrogatepass")
    argv = ["plant", "--json", "--config", str(f)]
    check(fuzz_run(argv), argv)


@given(wp=st.fixed_dictionaries({
    "k_w": st.floats(1e-3, 1e9), "b_w": st.one_of(st.just(0.0), st.floats(1e-12, 1e6)), "m_w": st.floats(1e-6, 1e3)}),
    k_s=st.floats(1e-12, 1e9))
def test_valid_scenario_files_are_accepted(paths, wp, k_s):
    """Inside the documented domains every scenario file is accepted (exit 0)."""
    f = Path(_fresh_dir(paths)) / "ok.toml"
    f.write_text(_dump_doc({"workpiece": wp, "gripper": {"k_s": k_s}}))
    argv = ["plant", "--json", "--config", str(f)]
    r = fuzz_run(argv)
    check(r, argv)
    assert r.rc == 0, r.err


# -------------------------------------------------------------------------------------- sweep TOML files
AXIS_PATHS = st.one_of(st.sampled_from(["workpiece.k_w", "workpiece.b_w", "workpiece.m_w", "sensor.noise_std_N",
                                        "sensor.delay_samples", "controller.vss-ao.c", "sensor.seed", "gripper.k_s",
                                        "controller.pi.k_p", "nope.x", "workpiece"]), st.text(max_size=8))
AXIS_SPEC = st.one_of(
    st.lists(st.one_of(st.floats(allow_nan=True), st.integers(-3, 10**30), st.booleans(), st.text(max_size=4)),
             max_size=3),
    st.fixed_dictionaries({"start": st.one_of(st.floats(allow_nan=True), st.integers(-5, 10**20)),
                           "stop": st.one_of(st.floats(allow_nan=True), st.integers(-5, 10**20)),
                           "count": st.one_of(st.integers(-1, 3), st.sampled_from([10**20, 10**400, 2**63])),
                           }, optional={"log": st.one_of(st.booleans(), st.integers(0, 1))}),
    TOML_VALUE)
SWEEP_DOC = st.fixed_dictionaries({}, optional={
    "controllers": st.one_of(st.sampled_from([["vss-ao"], ["vss-ao", "vss-ao"], ["nope"], [], "vss-ao"]), TOML_VALUE),
    "estimator": st.one_of(st.sampled_from(["physical", "kalman"]), TOML_VALUE),
    "monte_carlo": st.one_of(st.integers(-1, 3), st.sampled_from([10**9, 10**400, 2.5])),
    "seed": st.one_of(st.integers(-1, 2**64), st.floats()),
    "gripper_uncertainty": st.one_of(st.floats(-0.5, 1.5), TOML_VALUE),
    "box": st.one_of(st.fixed_dictionaries({}, optional={"k_w": st.lists(st.floats(allow_nan=True), max_size=3),
                                                        "b_w": st.lists(st.floats(allow_nan=True), max_size=3)}),
                     TOML_VALUE),
    "bogus": TOML_VALUE,
})


@given(sw=SWEEP_DOC, grid=st.dictionaries(AXIS_PATHS, AXIS_SPEC, max_size=3))
def test_generated_sweep_files(paths, sw, grid):
    body = [f"{json.dumps(k)} = {_toml_value(v)}" for k, v in sw.items()]
    text = "[sweep]\n" + "\n".join(body) + "\n"
    if grid:
        text += "[sweep.grid]\n" + "\n".join(f"{json.dumps(k)} = {_toml_value(v)}" for k, v in grid.items()) + "\n"
    d = Path(_fresh_dir(paths))
    f = d / "sweep.toml"
    f.write_text(text, encoding="utf-8", errors="surrogatepass")
    argv = ["sweep", "--sweep-config", str(f), *TINY_SET, "--out", str(d / "out"), "-q", "--no-plots"]
    check(fuzz_run(argv), argv)


# ---------------------------------------------------------------------------------------- subprocesses
@pytest.mark.parametrize("argv", [
    ["plant", "--k-w", "1e-320"], ["simulate", "--config", "/dev/zero"], ["sweep", "--out", "", "--k-w", "1:2:nan"],
    ["identify", "--duration", "1e308"], ["plant", "--set", "workpiece.k_w=" + "9" * 400],
])
def test_console_script_has_no_traceback(argv):
    """A few runs through a real interpreter: the same one-line errors as in-process."""
    done = subprocess.run([sys.executable, "-m", "gripforce.cli", *argv], capture_output=True, text=True, timeout=600)
    assert done.returncode == 2 and "Traceback" not in done.stderr
    assert len(done.stderr.strip().splitlines()) == 1 and ": error: " in done.stderr
