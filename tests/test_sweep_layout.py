"""The sweep package's layout (issue #12 item 9): modules by concern, none too long, no import circles, the
public names where they were, and progress through tqdm when it is there."""

from __future__ import annotations

import ast
import io
import subprocess
import sys
from pathlib import Path

import pytest

import gripforce.sweep as sw

PKG = Path(sw.__file__).parent


def _imports(path: Path) -> set[str]:
    """The gripforce.sweep modules a module imports (at any level: a function-level import counts too)."""
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("gripforce.sweep."):
            out.add(node.module.split(".")[2])
        elif isinstance(node, ast.Import):
            out |= {a.name.split(".")[2] for a in node.names if a.name.startswith("gripforce.sweep.")}
    return out


def test_no_import_circles_and_no_long_modules():
    mods = {p.stem: p for p in PKG.glob("*.py") if p.stem != "__init__"}
    graph = {m: _imports(p) for m, p in mods.items()}
    assert all(dep in mods for deps in graph.values() for dep in deps)
    # a topological order exists (Kahn's algorithm) iff the graph has no cycle
    done: list[str] = []
    while len(done) < len(graph):
        ready = [m for m in graph if m not in done and graph[m] <= set(done)]
        assert ready, f"import circle among {sorted(set(graph) - set(done))}"
        done += ready
    for m, p in mods.items():
        assert len(p.read_text().splitlines()) <= 400, m
        assert "from gripforce.sweep import" not in p.read_text(), m  # submodules never import the package


@pytest.mark.parametrize("mod", sorted(p.stem for p in PKG.glob("*.py") if p.stem != "__init__"))
def test_each_module_imports_first(mod):
    """Imported first, alone, in a fresh interpreter: a circle through the package would fail here."""
    code = f"import gripforce.sweep.{mod}, sys; assert 'matplotlib' not in sys.modules"
    subprocess.run([sys.executable, "-c", code], check=True)


def test_public_names():
    from gripforce.sweep import (  # noqa: F401 - what callers import
        DEFAULT_CHUNK_SIZE,
        KEY_METRICS,
        UNCERTAIN_GRIPPER_FIELDS,
        Axis,
        Chunk,
        Progress,
        SweepResult,
        SweepSpec,
        format_summary,
        identity_diff,
        load_sweep_config,
        make_range,
        parse_range,
        run_chunk,
        summarize,
        sweep,
    )

    assert set(sw.__all__) <= set(dir(sw))


def test_progress_through_tqdm_when_installed(monkeypatch, capsys):
    pytest.importorskip("tqdm")
    from gripforce.sweep.progress import Progress, default_enabled, progress_bar

    bar = progress_bar(10, 2, enabled=True)
    assert type(bar.bar).__module__.startswith("tqdm")
    assert bar.bar.n == 2 and bar.bar.total == 10  # the parts already on disk count as done
    bar.update(8)
    bar.close()
    assert "10/10" in capsys.readouterr().err
    monkeypatch.setitem(sys.modules, "tqdm.auto", None)  # tqdm absent: the built-in bar
    assert isinstance(progress_bar(10, 0, enabled=True), Progress)
    s = io.StringIO()
    bar = progress_bar(10, 0, enabled=True, stream=s)  # an explicit stream: the built-in bar on it
    bar.update(10)
    bar.close()
    assert "10/10 cases" in s.getvalue()
    assert isinstance(progress_bar(10, 0, enabled=False), Progress)
    assert default_enabled() is False  # pytest captures stderr: not a terminal, not a notebook
