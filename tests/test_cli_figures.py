"""The CLI's figure files: ``--format`` on ``reproduce`` and ``sweep``, the suffix of ``simulate --plot``.

The overshoot printed in Fig. 3 and 4 is compared with ``metrics.csv`` written by the same command (the
metrics' own tests prove those values against python-control); the SVG keeps its text as text, so the titles
are read from the file.
"""

from __future__ import annotations

import csv
import json
import re

import pytest

from gripforce import cli

pytest.importorskip("matplotlib")


def _main(argv, capsys):
    try:
        rc = cli.main(argv)
    except SystemExit as exc:  # argparse's own usage errors
        rc = exc.code
    cap = capsys.readouterr()
    return rc, cap.out, cap.err


def _svg_text(path) -> str:
    return " ".join(re.findall(r"<text[^>]*>([^<]*)</text>", path.read_text(encoding="utf-8")))


def test_reproduce_svg(tmp_path, capsys):
    rc, out, _ = _main(["reproduce", "--out", str(tmp_path), "--format", "svg"], capsys)
    assert rc == 0
    assert f"wrote {tmp_path / 'fig3.svg'}" in out and f"wrote {tmp_path / 'fig4.svg'}" in out
    with (tmp_path / "metrics.csv").open() as fh:
        rows = {(r["controller"], r["workpiece"]): r for r in csv.DictReader(fh)}
    for fig, ctrl in (("fig3", "vss"), ("fig4", "vss-ao")):
        text = _svg_text(tmp_path / f"{fig}.svg")
        assert f"Fig. {fig[-1]}: " in text
        assert not re.search(r"no overshoot|no chattering|chatters", text)
        shown = [float(v) for v in re.findall(r"overshoot ([0-9.e+-]+) % of the", text)]
        want = [float(rows[(ctrl, piece)]["overshoot_pct"]) for piece in ("soft", "hard")]
        assert shown == [pytest.approx(w, rel=5e-3) for w in want]
    assert not list(tmp_path.glob("*.png"))


def test_reproduce_rejects_unknown_format(tmp_path, capsys):
    rc, _, err = _main(["reproduce", "--out", str(tmp_path), "--format", "gif"], capsys)
    assert rc == 2 and "invalid choice: 'gif'" in err
    assert not list(tmp_path.iterdir())


def test_sweep_pdf_heatmaps(tmp_path, capsys):
    out = tmp_path / "o"
    rc, stdout, _ = _main(["sweep", "--controller", "vss,sta", "--k-w", "100:10000:2", "--b-w", "100:1000:2",
                           "--out", str(out), "--quiet", "--json", "--format", "pdf", "--max-overshoot", "1"],
                          capsys)
    assert rc == 0
    figs = json.loads(stdout)["figures"]
    assert [f.rsplit("/", 1)[1] for f in figs] == ["heatmap_overshoot_pct.pdf", "heatmap_settling_time_s.pdf",
                                                    "heatmap_u_hf_rms_V.pdf", "heatmap_ident_err_pct.pdf"]
    for f in figs:
        with open(f, "rb") as fh:
            assert fh.read(5) == b"%PDF-"


def test_simulate_plot_format_from_suffix(tmp_path, capsys):
    p = tmp_path / "run.svg"
    rc, _, _ = _main(["simulate", "--json", "--plot", str(p), "--identification-s", "0.1", "--force-phase-s",
                      "0.2"], capsys)
    assert rc == 0 and p.read_bytes()[:5] == b"<?xml" and "<svg" in p.read_text()
