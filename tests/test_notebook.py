"""The example notebook (issue #16 item 1): ``examples/quickstart.ipynb`` executes top to bottom in a real
Jupyter kernel (nbclient, ipykernel) and its figures appear.

What is checked, and against what:
- every cell runs without error (nbclient raises ``CellExecutionError`` otherwise);
- every cell tagged ``figure`` shows an image: a PNG output (a figure) or an HTML view whose inline ``<img>``
  decodes to a PNG (its 8-byte signature, PNG spec §5.2);
- the symptom of issue #16: after gripforce plotted, matplotlib's backend is still the inline one the notebook
  chose, and a plain ``pyplot`` cell still shows its figure (two cells added here, around the notebook's own);
- the files the notebook writes (the log, the generated C) are there, in the notebook's working directory.
"""

from __future__ import annotations

import base64
import os
import re
from pathlib import Path

import nbclient
import nbformat
import pytest

ROOT = Path(__file__).resolve().parents[1]
NOTEBOOK = ROOT / "examples" / "quickstart.ipynb"
PNG = b"\x89PNG\r\n\x1a\n"

pytestmark = pytest.mark.slow


def _images(cell) -> list[bytes]:
    """The PNG images a cell shows: figure outputs and the inline images of HTML outputs, decoded."""
    out = []
    for o in cell.get("outputs", []):
        data = o.get("data", {})
        if "image/png" in data:
            out.append(base64.b64decode(data["image/png"]))
        out += [base64.b64decode(m) for m in re.findall(r"src='data:image/png;base64,([^']+)'",
                                                          data.get("text/html", ""))]
    return out


def _text(cell) -> str:
    return "".join(o.get("text", "") for o in cell.get("outputs", []) if o.get("output_type") == "stream")


@pytest.fixture(scope="module")
def executed(tmp_path_factory):
    work = tmp_path_factory.mktemp("nb")
    nb = nbformat.read(NOTEBOOK, as_version=4)
    first = next(i for i, c in enumerate(nb.cells) if c.cell_type == "code")
    probe = "import matplotlib\nprint('backend', matplotlib.get_backend())"
    nb.cells.insert(first + 1, nbformat.v4.new_code_cell(probe))
    nb.cells.append(nbformat.v4.new_code_cell(probe + "\nimport matplotlib.pyplot as plt\nplt.plot([0, 1], [1, 0])\n"
                                                        "plt.show()"))
    # The kernel inherits this environment: it imports the gripforce under test, not another install.
    env = {"PYTHONPATH": os.pathsep.join([str(ROOT / "src"), os.environ.get("PYTHONPATH", "")])}
    old = {k: os.environ.get(k) for k in env}
    os.environ.update(env)
    try:
        nbclient.NotebookClient(nb, timeout=600, kernel_name="python3",
                                resources={"metadata": {"path": str(work)}}).execute()
    finally:
        for k, v in old.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v
    return nb, work, first


def test_runs_and_its_figures_appear(executed):
    nb, _, _ = executed
    tagged = [c for c in nb.cells if "figure" in c.metadata.get("tags", [])]
    assert len(tagged) >= 5  # the run, its plot, the sweep, its heatmap, the log identification
    for cell in tagged:
        images = _images(cell)
        assert images, f"no figure shown by:\n{cell.source}"
        for png in images:
            assert png[:8] == PNG and len(png) > 2000, cell.source


def test_backend_untouched_and_pyplot_still_shows(executed):
    nb, _, first = executed
    before = _text(nb.cells[first + 1]).strip()
    # what %matplotlib inline chose ("inline" or "module://matplotlib_inline.backend_inline" by matplotlib version)
    assert before.startswith("backend ") and "inline" in before, before
    last = nb.cells[-1]
    assert _text(last).strip() == before  # gripforce's plots did not switch it
    (png,) = _images(last)  # and the user's own pyplot figure still appears
    assert png[:8] == PNG


def test_written_files(executed):
    nb, work, _ = executed
    out = work / "out" / "quickstart"
    assert (out / "experiment.parquet").stat().st_size > 0
    for name in ("gripforce_ctrl.h", "gripforce_ctrl.c", "example_main.c"):
        assert (out / "c" / name).stat().st_size > 1000, name
    text = "".join(_text(c) for c in nb.cells)
    if "no C compiler found" not in text:
        assert "input and force identical to the simulator's: True" in text
