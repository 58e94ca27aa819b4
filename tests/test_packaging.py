"""Packaging metadata (issue #16, item 4): license, typing marker, declared dependencies against real imports.

References: PEP 639 (a ``license`` string is an SPDX expression; setuptools implements it from 77.0),
PEP 561 (``py.typed`` marks a typed package and must be installed with it), and the ``import`` statements of
``src/`` read here with :mod:`ast` (nothing is imported).
"""

from __future__ import annotations

import ast
import re
import sys
import tomllib
from importlib.metadata import version
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PYPROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text())
PROJECT = PYPROJECT["project"]
# import name -> distribution that provides it; a new third-party import must be added here and declared
DIST_OF = {"numpy": "numpy", "numba": "numba", "pandas": "pandas", "pyarrow": "pyarrow", "matplotlib": "matplotlib",
           "control": "control", "distributed": "dask", "scipy": "scipy", "mujoco": "mujoco",
           "bokeh": "bokeh", "tornado": "tornado", "tqdm": "tqdm", "argcomplete": "argcomplete"}


def _name(req: str) -> str:
    return re.match(r"[A-Za-z0-9_.-]+", req).group(0).lower()


def _imports() -> dict[str, set[str]]:
    """Third-party top-level modules imported anywhere in ``src/``, each with the files importing it."""
    out: dict[str, set[str]] = {}
    for path in (ROOT / "src").rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names = [node.module]
            else:
                continue
            for n in names:
                top = n.split(".")[0]
                if top not in sys.stdlib_module_names and top not in ("gripforce", "__future__"):
                    out.setdefault(top, set()).add(path.name)
    return out


def test_every_import_is_declared_and_scipy_is_an_extra():
    core = {_name(r) for r in PROJECT["dependencies"]}
    extras = {_name(r) for reqs in PROJECT["optional-dependencies"].values() for r in reqs}
    imports = _imports()
    # scipy: only the calibration (an extra) and the tests' references
    assert set(imports.get("scipy", set())) <= {"fit.py", "model.py"}, imports.get("scipy")
    assert "scipy" not in core
    assert "scipy" in {_name(r) for r in PROJECT["optional-dependencies"]["calibrate"]}
    assert "scipy" in {_name(r) for r in PROJECT["optional-dependencies"]["test"]}  # the tests' references
    for mod, files in imports.items():
        assert mod in DIST_OF, f"{mod} (imported in {sorted(files)}) is not a known dependency"
        assert DIST_OF[mod] in core | extras, mod
    assert core == {"numpy", "numba"}


def test_numba_bounded_to_the_tested_minor_release():
    from packaging.specifiers import SpecifierSet
    from packaging.version import Version

    (req,) = [r for r in PROJECT["dependencies"] if _name(r) == "numba"]
    spec = SpecifierSet(req[len("numba"):])
    installed = Version(version("numba"))
    assert installed in spec
    assert Version(f"{installed.major}.{installed.minor + 1}") not in spec  # the next minor is excluded


def test_license_typed_marker_and_metadata():
    assert PROJECT["license"] == "MIT" and PROJECT["license-files"] == ["LICENSE"]
    text = (ROOT / "LICENSE").read_text()
    assert text.startswith("MIT License") and "gripforce developers" in text
    floor = [r for r in PYPROJECT["build-system"]["requires"] if _name(r) == "setuptools"]
    assert floor and int(re.search(r">=\s*(\d+)", floor[0]).group(1)) >= 77  # PEP 639 license expressions
    assert (ROOT / "src" / "gripforce" / "py.typed").is_file()
    assert "py.typed" in PYPROJECT["tool"]["setuptools"]["package-data"]["gripforce"]
    assert PROJECT["authors"] and PROJECT["keywords"] and "Typing :: Typed" in PROJECT["classifiers"]
    # PEP 639: a license expression excludes License :: classifiers
    assert not [c for c in PROJECT["classifiers"] if c.startswith("License ::")]


@pytest.mark.parametrize("extra", ["control", "io", "plot", "dask"])
def test_optional_parts_have_extras(extra):
    assert extra in PROJECT["optional-dependencies"]["all"][0]
