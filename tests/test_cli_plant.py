"""``gripforce plant``, run as a subprocess: the --json contract, values, overrides and usage errors.

All invocations are launched once per module, concurrently (``results`` fixture), to keep the suite fast.
Expected values are computed independently in tests/conftest.py (``ref``) from spec §2 and §4.1.
"""

from __future__ import annotations

import json
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from importlib.metadata import version
from pathlib import Path

import numpy as np
import pytest

from gripforce.params import Gripper, Workpiece

CLI = [sys.executable, "-m", "gripforce.cli"]
SCRIPT = Path(sys.executable).parent / "gripforce"  # the console script of the active environment

JSON_KEYS = {"A", "B", "C", "num", "den", "poles", "zeros", "dc_gain", "hf_gain", "M", "B_lumped", "K_u", "canonical"}

# Scenario files written by the ``results`` fixture.
FILES = {
    # a modified gripper and a workpiece (none of them in the spec)
    "custom.toml": (
        "[gripper]\nk_s = 3.5e4\nb_s = 12.5\nm_r = 0.42\nR_a = 3.1\nB_m = 2e-6\nn = 12\n"
        "[workpiece]\nk_w = 999.0\nb_w = 250.0\nm_w = 0.5\n"
    ),
    "unknown_key.toml": "[workpiece]\nk_x = 1.0\n",
    "unknown_table.toml": "[observer]\ngamma = 1.0\n",
    "wrong_type.toml": '[workpiece]\nk_w = "abc"\n',
    "wrong_type_bool.toml": "[gripper]\nR_a = true\n",
    "bad_value.toml": "[gripper]\nb_s = 0.0\n",
    "bad_syntax.toml": "[workpiece\nk_w = 1\n",
}
CUSTOM_GRIPPER = Gripper(k_s=3.5e4, b_s=12.5, m_r=0.42, R_a=3.1, B_m=2e-6, n=12.0)

GOOD = {
    "default": ["plant", "--json"],
    "new_wp": ["plant", "--json", "--k-w", "2345", "--b-w", "432", "--m-w", "0.23"],
    "new_wp_eq": ["plant", "--json", "--k-w=2345", "--b-w=432", "--m-w=0.23"],
    "file": ["plant", "--json", "--config", "{tmp}/custom.toml"],
    "file_flags": ["plant", "--json", "--config", "{tmp}/custom.toml", "--k-w", "2345", "--m-w", "0.23"],
    "lambdas": ["plant", "--json", "--lambdas", "3,30,300"],
    "lambdas_wp": ["plant", "--json", "--k-w", "2345", "--b-w", "432", "--m-w", "0.23", "--lambdas", "3,30,300"],
    "b_w_zero": ["plant", "--json", "--b-w", "0"],
    "text": ["plant", "--k-w", "2345"],
    "version": ["--version"],
    "help": ["--help"],
    "plant_help": ["plant", "--help"],
}

# (argv, words one of which the error line must contain)
BAD: dict[str, tuple[list[str], tuple[str, ...]]] = {}
for _flag, _field in (("--k-w", "k_w"), ("--b-w", "b_w"), ("--m-w", "m_w")):
    for _label, _value in (("neg", "-5"), ("nan", "nan"), ("inf", "inf"), ("nonnum", "abc"), ("empty", ""),
                           ("neg_eq", "=-1e3")):  # fmt: skip
        _argv = ["plant", _flag + _value] if _value.startswith("=") else ["plant", _flag, _value]
        BAD[f"{_field}-{_label}"] = (_argv, (_field, _flag))
BAD["k_w-zero"] = (["plant", "--k-w", "0"], ("k_w", "--k-w"))
BAD["m_w-zero"] = (["plant", "--m-w", "0"], ("m_w", "--m-w"))
BAD["nan-with-json"] = (["plant", "--json", "--m-w", "nan"], ("m_w",))
BAD["cfg-unknown-key"] = (["plant", "--config", "{tmp}/unknown_key.toml"], ("k_x",))
BAD["cfg-unknown-table"] = (["plant", "--config", "{tmp}/unknown_table.toml"], ("observer",))
BAD["cfg-wrong-type"] = (["plant", "--config", "{tmp}/wrong_type.toml"], ("k_w",))
BAD["cfg-wrong-type-bool"] = (["plant", "--config", "{tmp}/wrong_type_bool.toml"], ("R_a",))
BAD["cfg-bad-value"] = (["plant", "--config", "{tmp}/bad_value.toml", "--k-w", "500"], ("b_s",))
BAD["cfg-bad-syntax"] = (["plant", "--config", "{tmp}/bad_syntax.toml"], ("TOML",))
BAD["cfg-missing"] = (["plant", "--config", "{tmp}/does_not_exist.toml"], ("does_not_exist.toml",))
BAD["cfg-flag-bad"] = (["plant", "--config", "{tmp}/custom.toml", "--b-w", "-1"], ("b_w",))
for _label, _value in (("two", "1,2"), ("four", "5,50,500,5000"), ("dup", "5,5,500"), ("zero", "0,50,500"),
                       ("neg", "=-5,50,500"), ("nan", "nan,50,500"), ("inf", "5,inf,500"), ("text", "a,b,c"),
                       ("empty", "")):  # fmt: skip
    _argv = ["plant", "--lambdas" + _value] if _value.startswith("=") else ["plant", "--lambdas", _value]
    BAD[f"lambdas-{_label}"] = (_argv, ("lambdas",))
BAD["no-command"] = ([], ("command", "COMMAND", "plant"))
BAD["unknown-command"] = (["fly"], ("fly",))
BAD["unknown-flag"] = (["plant", "--k_w", "5"], ("--k_w",))


def _run(argv: list[str]) -> subprocess.CompletedProcess:
    return subprocess.run(argv, capture_output=True, text=True, timeout=120, check=False)


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("cli")
    for name, text in FILES.items():
        (tmp / name).write_text(text, encoding="utf-8")
    jobs = {f"good:{k}": CLI + [a.format(tmp=tmp) for a in v] for k, v in GOOD.items()}
    jobs |= {f"bad:{k}": CLI + [a.format(tmp=tmp) for a in v[0]] for k, v in BAD.items()}
    if SCRIPT.exists():
        jobs["script:version"] = [str(SCRIPT), "--version"]
        jobs["script:new_wp"] = [str(SCRIPT), "plant", "--json", "--k-w", "2345", "--b-w", "432", "--m-w", "0.23"]
        jobs["script:bad"] = [str(SCRIPT), "plant", "--k-w", "-5"]
    with ThreadPoolExecutor(max_workers=8) as pool:
        futures = {k: pool.submit(_run, v) for k, v in jobs.items()}
        return {k: f.result() for k, f in futures.items()}


def _json(results, key):
    proc = results[key]
    assert proc.returncode == 0, proc.stderr
    assert "Traceback" not in proc.stderr
    return json.loads(proc.stdout)


def _check_summary(ref, out, g: Gripper, w: Workpiece, lam=(5.0, 50.0, 500.0)):
    """Compare a --json object with independent computations (spec §2, §4.1), 1e-9 relative."""
    assert set(out) == JSON_KEYS
    assert set(out["canonical"]) == {"lambda", "a", "b"}
    A, B, C = ref.matrices(g, w)
    np.testing.assert_allclose(out["A"], A, rtol=1e-9, atol=0)
    np.testing.assert_allclose(out["B"], B, rtol=1e-9, atol=0)
    np.testing.assert_allclose(out["C"], C, rtol=1e-9, atol=0)
    num, den = ref.tf(g, w)
    np.testing.assert_allclose(out["num"], num, rtol=1e-9, atol=0)
    np.testing.assert_allclose(out["den"], den, rtol=1e-9, atol=0)
    poles = [complex(re, im) for re, im in out["poles"]]
    ref.match_roots(poles, np.roots(den), rtol=1e-9)
    disc = complex(w.b_w**2 - 4 * w.m_w * w.k_w)
    zeros_ref = [-g.k_s / g.b_s, (-w.b_w + disc**0.5) / (2 * w.m_w), (-w.b_w - disc**0.5) / (2 * w.m_w)]
    ref.match_roots([complex(re, im) for re, im in out["zeros"]], zeros_ref, rtol=1e-9)
    M, B_l, K_u = ref.lumped(g)
    assert out["dc_gain"] == pytest.approx(K_u, rel=1e-9)  # spec §2: G(0) = K_u
    assert out["hf_gain"] == pytest.approx(K_u * g.b_s / M, rel=1e-9)  # spec §2: C_p B_p = K_u b_s / M
    assert out["M"] == pytest.approx(M, rel=1e-9)
    assert out["B_lumped"] == pytest.approx(B_l, rel=1e-9)
    assert out["K_u"] == pytest.approx(K_u, rel=1e-9)
    a, b = ref.canonical(num, den, lam)
    assert out["canonical"]["lambda"] == list(lam)
    np.testing.assert_allclose(out["canonical"]["a"], a, rtol=1e-9, atol=0)
    np.testing.assert_allclose(out["canonical"]["b"], b, rtol=1e-9, atol=0)


# ------------------------------------------------------------------------------------------ success
def test_json_default_is_reference_soft(results, ref):
    out = _json(results, "good:default")
    _check_summary(ref, out, Gripper(), Workpiece(k_w=500.0, b_w=100.0, m_w=0.1))
    # spec §4.1 table, soft row
    assert ref.spec_close(out["canonical"]["a"][1], "18280.1")
    assert ref.spec_close(out["canonical"]["b"][2], "725357")


@pytest.mark.parametrize("key", ["good:new_wp", "good:new_wp_eq"])
def test_json_new_workpiece(results, ref, key):
    _check_summary(ref, _json(results, key), Gripper(), Workpiece(k_w=2345.0, b_w=432.0, m_w=0.23))


def test_json_config_file_modified_gripper(results, ref):
    _check_summary(ref, _json(results, "good:file"), CUSTOM_GRIPPER, Workpiece(k_w=999.0, b_w=250.0, m_w=0.5))


def test_flags_override_file(results, ref):
    # k_w and m_w from the flags, b_w and the gripper from the file
    out = _json(results, "good:file_flags")
    _check_summary(ref, out, CUSTOM_GRIPPER, Workpiece(k_w=2345.0, b_w=250.0, m_w=0.23))


def test_lambdas_change_canonical_part(results, ref):
    out = _json(results, "good:lambdas")
    default = _json(results, "good:default")
    _check_summary(ref, out, Gripper(), Workpiece(), lam=(3.0, 30.0, 300.0))
    assert out["canonical"]["lambda"] == [3.0, 30.0, 300.0]
    assert out["canonical"]["a"][1:] != default["canonical"]["a"][1:]
    assert out["canonical"]["b"][1:] != default["canonical"]["b"][1:]
    # the model part does not depend on the lambdas
    for k in JSON_KEYS - {"canonical"}:
        assert out[k] == default[k]
    _check_summary(ref, _json(results, "good:lambdas_wp"), Gripper(), Workpiece(k_w=2345.0, b_w=432.0, m_w=0.23),
                   lam=(3.0, 30.0, 300.0))  # fmt: skip


def test_b_w_zero_is_accepted(results, ref):
    # spec §3 domain of b_w includes 0 (N*s/m)
    _check_summary(ref, _json(results, "good:b_w_zero"), Gripper(), Workpiece(b_w=0.0))


def test_json_is_strict_and_single_line(results):
    proc = results["good:new_wp"]
    assert proc.stdout.count("\n") == 1
    json.loads(proc.stdout, parse_constant=lambda c: pytest.fail(f"non-standard JSON constant {c}"))
    assert proc.stderr == ""


def test_text_output(results):
    proc = results["good:text"]
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr == ""
    assert "k_w = 2345" in proc.stdout
    for word in ("poles", "zeros", "DC gain", "canonical"):
        assert word in proc.stdout


def test_version(results):
    proc = results["good:version"]
    assert proc.returncode == 0
    assert proc.stdout.strip() == f"gripforce {version('gripforce')}"


def test_help_lists_plant(results):
    proc = results["good:help"]
    assert proc.returncode == 0
    assert "plant" in proc.stdout
    proc = results["good:plant_help"]
    assert proc.returncode == 0
    for flag in ("--k-w", "--b-w", "--m-w", "--config", "--lambdas", "--json"):
        assert flag in proc.stdout


@pytest.mark.skipif(not SCRIPT.exists(), reason="console script not installed")
def test_console_script(results, ref):
    proc = results["script:version"]
    assert proc.returncode == 0
    assert proc.stdout.strip() == f"gripforce {version('gripforce')}"
    _check_summary(ref, _json(results, "script:new_wp"), Gripper(), Workpiece(k_w=2345.0, b_w=432.0, m_w=0.23))
    bad = results["script:bad"]
    assert bad.returncode == 2
    assert "Traceback" not in bad.stderr
    assert "k_w" in bad.stderr


# ------------------------------------------------------------------------------------------- errors
@pytest.mark.parametrize("key", list(BAD))
def test_usage_error(results, key):
    proc = results[f"bad:{key}"]
    names = BAD[key][1]
    assert proc.returncode == 2, (proc.returncode, proc.stdout, proc.stderr)
    assert "Traceback" not in proc.stderr
    assert proc.stdout == ""
    lines = [line for line in proc.stderr.splitlines() if line.strip()]
    assert lines, "no message on stderr"
    error_lines = [line for line in lines if "error:" in line]
    # one error line, last; anything before it is argparse's usage synopsis
    assert len(error_lines) == 1, proc.stderr
    assert lines[-1] == error_lines[0], proc.stderr
    for line in lines[:-1]:
        assert line.startswith(("usage:", " ")), proc.stderr
    assert any(n in error_lines[0] for n in names), (names, error_lines[0])


def test_parameter_errors_are_one_line_with_domain(results):
    # Domain errors come from ParameterError: exactly one line naming field, value and domain.
    proc = results["bad:k_w-neg"]
    assert proc.stderr.count("\n") == 1
    line = proc.stderr.strip()
    assert "workpiece.k_w" in line
    assert "-5" in line
    assert "[0.001, 1e+09] N/m" in line  # the workpiece's physical stiffness range
    proc = results["bad:m_w-nan"]
    assert "workpiece.m_w" in proc.stderr and "nan" in proc.stderr


def test_bad_cases_cover_all_workpiece_fields():
    for field in ("k_w", "b_w", "m_w"):
        for label in ("neg", "nan", "inf", "nonnum"):
            assert f"{field}-{label}" in BAD
