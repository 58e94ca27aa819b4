"""One algorithm, one file: the registry, dispatch by type, conformance of every algorithm, and a plug-in.

The conformance checks (gripforce.conformance, in the manner of Gymnasium's check_env) run on every registered
controller and estimator: validated configuration, no allocation in the compiled step, determinism, reset, the
real-time runner equal to the simulator and the generated C equal to both, on ramp and trapezoid references with
noise and closed-loop adaptation. A P controller written in one file inside the tests (tests/plugins) then goes
through simulate, a sweep, the CLI, the runner and codegen with no edit anywhere else.
"""

from __future__ import annotations

import importlib

import numpy as np
import pytest

from gripforce import controllers, estimators, registry
from gripforce.conformance import ConformanceError, check_controller, check_estimator
from gripforce.errors import ConfigError

BUILTIN_CONTROLLERS = ("vss", "vss-ao", "vss-bl", "sta", "pi", "admittance", "vss-ao-online")
BUILTIN_ESTIMATORS = ("none", "paper", "rls", "physical")


def test_the_registry_is_the_one_list(capsys):
    """CLI choices and help, __all__ and the names come from the registry (no hand-kept list to drift)."""
    from gripforce.cli import main

    assert controllers.names()[:7] == BUILTIN_CONTROLLERS
    assert estimators.names()[:4] == BUILTIN_ESTIMATORS
    for name in controllers.names():
        assert registry.get("controller", name).config.__name__ in controllers.__all__
    assert main(["simulate", "--help"]) == 0  # help is a success, returned like every other exit status
    text = " ".join(capsys.readouterr().out.split())
    for name in (*controllers.names(), *estimators.names()):
        assert f"{name}:" in text, name
    assert "recommended when the workpiece is unknown: vss-ao-online" in text


def test_unknown_names_are_clear_errors():
    with pytest.raises(ConfigError, match="valid controllers: vss, vss-ao"):
        registry.get("controller", "lqr")
    with pytest.raises(ConfigError, match="valid estimators: none, paper, rls, physical"):
        registry.get("estimator", "kalman")


def test_dispatch_is_by_the_type_of_the_parameters():
    """Each algorithm's parameter record is its own numba type; only the algorithms used are compiled in."""
    types = {numba_type(registry.get(f, n).params) for f in registry.FAMILIES for n in registry.names(f)}
    assert len(types) == len(controllers.names()) + len(estimators.names())


def numba_type(dtype):
    import numba

    return numba.from_dtype(dtype)


@pytest.mark.parametrize("name", BUILTIN_CONTROLLERS)
def test_controller_conforms(name, tmp_path):
    report = check_controller(name, workdir=tmp_path)
    assert "no allocation" in report and "C = simulator (ramp)" in report and "C = simulator (trapezoid)" in report


@pytest.mark.parametrize("name", BUILTIN_ESTIMATORS)
def test_estimator_conforms(name, tmp_path):
    report = check_estimator(name, workdir=tmp_path)
    assert "reset" in report and "C = simulator (ramp)" in report


@pytest.fixture
def bad_controllers():
    mod = importlib.import_module("plugins.bad_controllers")
    importlib.reload(mod)
    yield mod
    for name in ("bad-alloc", "bad-reset"):
        registry.unregister("controller", name)


def test_conformance_catches_allocation(bad_controllers):
    with pytest.raises(ConformanceError, match="allocates memory"):
        check_controller("bad-alloc", c=False)


def test_conformance_catches_a_step_that_writes_its_parameters(bad_controllers):
    with pytest.raises(ConformanceError, match="reset"):
        check_controller("bad-reset", c=False)


@pytest.fixture
def p_controller():
    mod = importlib.import_module("plugins.p_controller")
    importlib.reload(mod)
    yield mod
    registry.unregister("controller", "p")


def test_a_plug_in_controller_runs_everywhere(p_controller, tmp_path, capsys):
    """One new file plus its register() call: simulate, sweep, CLI, runner and codegen all take it."""
    from gripforce.cli import main
    from gripforce.simulate import Protocol, Runner, Scenario, simulate
    from gripforce.sweep import sweep

    assert "p" in controllers.names()
    short = Protocol(identification_s=0.1, force_phase_s=0.4)
    # The closed loop is linear, so its force trace has an independent reference: scipy's ZOH discretisation of
    # the spec's plant (conftest.Ref, typed in from spec §2) closed in plain numpy with u = F/K_u + k_p (F - y).
    from scipy.signal import cont2discrete

    from conftest import Ref
    from gripforce.params import HARD, Gripper

    g = Gripper()
    A, B, C = Ref.matrices(g, HARD)
    Ad, Bd, *_ = cont2discrete((A, B.reshape(4, 1), C.reshape(1, 4), 0.0), 1e-4, method="zoh")
    _, _, K_u = Ref.lumped(g)
    x = np.zeros(4)
    y_ref = np.empty(4000)
    for k in range(4000):
        y_ref[k] = C @ x
        u = min(max(10.0 / K_u + 0.3 * (10.0 - y_ref[k]), -24.0), 24.0)
        x = Ad @ x + Bd[:, 0] * u
    res = simulate(controller="p", estimator="none", workpiece=HARD,
                   protocol=Protocol(identification_s=0.0, force_phase_s=0.4, excitation="none"))
    assert res.termination == "completed"
    np.testing.assert_allclose(res.signals["y_true_N"], y_ref, rtol=0, atol=1e-9)
    sw = sweep(Scenario(protocol=short), controllers="p,sta", monte_carlo=4, seed=1)
    df = sw.to_dataframe()
    assert sorted(set(df["controller"])) == ["p", "sta"] and (df["termination"] == "completed").all()
    assert main(["simulate", "--controller", "p", "--identification-s", "0.1", "--force-phase-s", "0.4",
                 "--json"]) == 0
    assert '"controller": "p"' in capsys.readouterr().out
    sc = Scenario(controller="p", protocol=short)
    run = Runner(sc)
    assert np.isfinite(run.step(1.0, 10.0))
    report = check_controller("p", workdir=tmp_path)  # runner = simulator = generated C
    assert "C = simulator (trapezoid)" in report
    assert main(["codegen", "--controller", "p", "--out", str(tmp_path / "c")]) == 0


def test_an_installed_plug_in_registers_through_its_entry_point(tmp_path):
    """A distribution declaring ``[gripforce.algorithms]`` is found by name, without an import by the user.

    A fresh interpreter sees a fake installed distribution (a ``.dist-info`` with ``entry_points.txt``) whose entry
    point is the P controller of tests/plugins; built-in names resolve without scanning the distributions.
    """
    import os
    import subprocess
    import sys
    from pathlib import Path

    dist = tmp_path / "gripforce_p-1.0.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: gripforce-p\nVersion: 1.0\n")
    (dist / "entry_points.txt").write_text("[gripforce.algorithms]\np = p_controller\n")
    plugins = Path(__file__).parent / "plugins"
    code = (
        "import sys\n"
        "from gripforce import registry\n"
        "registry.get('controller', 'vss')\n"
        "assert 'p_controller' not in sys.modules, 'a built-in name scanned the plug-ins'\n"
        "spec = registry.get('controller', 'p')\n"
        "assert spec.module == 'p_controller', spec.module\n"
        "assert 'p' in registry.names('controller')\n"
        "print('ok')\n"
    )
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(tmp_path), str(plugins), os.environ.get("PYTHONPATH", "")])}
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "ok"
