"""Text and HTML views of results (:mod:`gripforce.display`), on real runs, sweeps and identifications.

What is checked, and against what:
- the numbers in the tables are the results' numbers: each table cell is parsed back and compared with the
  result's attribute, or with a statistic computed here from the results table with numpy;
- the units are those of spec §7 (typed in here again);
- the inline figure is a real PNG (its header) or SVG of the stated size at 96 dpi;
- text taken from the user (an output directory) is escaped;
- the reprs are one or two lines and name controller, estimator and termination.
"""

from __future__ import annotations

import base64
import html.parser
import math
import os
import re
import subprocess
import sys
from pathlib import Path
from typing import ClassVar

import numpy as np
import pytest

from gripforce import display
from gripforce.identify import identify
from gripforce.metrics import METRIC_NAMES
from gripforce.simulate import Protocol, Scenario, SimulationConfig, simulate
from gripforce.sweep import SweepResult, sweep

SHORT = Protocol(identification_s=0.1, force_phase_s=0.3)
SPEC_UNITS = {"overshoot_pct": "%", "rise_time_s": "s", "settling_time_s": "s", "steady_state_error_N": "N",
              "ripple_N": "N", "u_hf_rms_V": "V", "u_tv_V_per_s": "V/s", "u_reversals_per_s": "1/s",
              "u_max_abs_V": "V"}


class _Parsed(html.parser.HTMLParser):
    """Table rows, images and tag balance of an HTML fragment."""

    VOID: ClassVar[frozenset[str]] = frozenset({"img", "br", "hr", "meta", "input"})

    def __init__(self, text: str) -> None:
        super().__init__()
        self.rows: list[list[str]] = []
        self.imgs: list[dict[str, str]] = []
        self.stack: list[str] = []
        self._cell: list[str] | None = None
        self.feed(text)
        self.close()

    def handle_starttag(self, tag, attrs):
        if tag == "img":
            self.imgs.append(dict(attrs))
        if tag not in self.VOID:
            self.stack.append(tag)
        if tag == "tr":
            self.rows.append([])
        if tag in ("td", "th"):
            self._cell = []

    def handle_endtag(self, tag):
        assert self.stack and self.stack.pop() == tag, f"unbalanced </{tag}>"
        if tag in ("td", "th"):
            self.rows[-1].append("".join(self._cell or []))
            self._cell = None

    def handle_data(self, data):
        if self._cell is not None:
            self._cell.append(data)


def _parse(text: str) -> _Parsed:
    p = _Parsed(text)
    assert not p.stack, p.stack
    return p


def _image(p: _Parsed, mime: str = "image/png") -> bytes:
    (img,) = p.imgs
    head, data = img["src"].split(",", 1)
    assert head == f"data:{mime};base64"
    return base64.b64decode(data)


@pytest.fixture(scope="module")
def run():
    return simulate(scenario=Scenario(controller="vss-ao", protocol=SHORT))


@pytest.fixture(scope="module")
def swept(tmp_path_factory):
    out = tmp_path_factory.mktemp("sw") / "a<b>&c"
    return sweep(Scenario(protocol=SHORT), controllers="vss,vss-ao", k_w=[200.0, 2000.0], b_w=[100.0, 800.0],
                 out=out)


def test_simulation_repr(run):
    text = display.simulation_repr(run)
    lines = text.split("\n")
    assert len(lines) == 2
    assert lines[0].startswith("SimulationResult: vss-ao (estimator physical) on k_w = 500 N/m")
    assert lines[0].endswith(": completed")
    shown = float(re.search(r"overshoot ([0-9.e+-]+) %", lines[1]).group(1))
    assert shown == pytest.approx(run.metrics["overshoot_pct"], rel=1e-3)


def test_simulation_html_table_and_figure(run):
    p = _parse(display.simulation_html(run))
    table = {r[0]: r[1:] for r in p.rows[1:]}
    for name in METRIC_NAMES:
        value, unit = table[name]
        assert unit == SPEC_UNITS[name]
        assert float(value) == pytest.approx(run.metrics[name], rel=1e-5), name
    for k in ("k_w", "b_w", "m_w"):
        assert float(table[f"identified {k}"][0]) == pytest.approx(run.identified[k], rel=1e-5)
    png = _image(p)
    assert png[:8] == b"\x89PNG\r\n\x1a\n"
    w, h = int.from_bytes(png[16:20], "big"), int.from_bytes(png[20:24], "big")
    assert (w, h) == (int(4.2 * 96), int(2.8 * 96))  # the small figure, 4.2 x 2.8 in at 96 dpi


def test_no_figure_and_svg_figure(run):
    assert not _parse(display.simulation_html(run, figure=None)).imgs
    svg = _image(_parse(display.simulation_html(run, figure="svg")), "image/svg+xml")
    assert b"<svg" in svg[:1000]


def test_sweep_html_statistics_and_escaping(swept):
    text = display.sweep_html(swept)
    assert "a&lt;b&gt;&amp;c" in text and "a<b>&c" not in text  # the user's path is escaped
    p = _parse(text)
    df = swept.to_dataframe()
    header, *rows = p.rows
    i_os = header.index("overshoot_pct p50 / max [%]")
    assert [r[0] for r in rows] == ["vss", "vss-ao"]
    for r in rows:
        d = df[df["controller"] == r[0]]
        done = d["termination"] == "completed"
        assert r[1].split(" ")[0] == f"{int(done.sum())}/{len(d)}"
        v = d.loc[done, "overshoot_pct"].to_numpy()
        p50, mx = (float(x) for x in r[i_os].split(" / "))
        assert p50 == pytest.approx(np.median(v), rel=2e-3) and mx == pytest.approx(v.max(), rel=2e-3)
    assert _image(p)[:4] == b"\x89PNG"
    assert "sensor noise σ = 0 N; Ts = 0.1 ms; nominal gripper" in text and "2 × 2 grid" in text  # manifest


def test_sweep_repr(swept):
    lines = display.sweep_repr(swept).split("\n")
    assert len(lines) == 2
    assert lines[0].startswith("SweepResult: 8 cases of vss, vss-ao (2 × 2 grid, noise σ = 0 N, Ts = 0.1 ms)")
    assert lines[0].endswith(f": complete in {swept.out_dir}")
    df = swept.to_dataframe()
    n = {c: int((d["termination"] == "completed").sum()) for c, d in df.groupby("controller")}
    assert lines[1] == f"  completed: vss {n['vss']}/4, vss-ao {n['vss-ao']}/4"
    again = SweepResult(swept.out_dir)  # from disk: the manifest alone gives the same first line
    assert display.sweep_repr(again).split("\n")[0] == lines[0]


@pytest.mark.parametrize("estimator", ["physical", "rls"])
def test_identification_views(estimator):
    r = identify(estimator=estimator, duration_s=0.5)
    s = r.summary()
    lines = display.identification_repr(r).split("\n")
    assert len(lines) == 2 and lines[0].startswith(f"IdentificationResult: estimator {estimator}, multisine")
    p = _parse(display.identification_html(r))
    table = {row[0]: row[1:] for row in p.rows[1:]}
    wp = r.scenario.workpiece
    est = s if estimator == "physical" else s["recovered_from_theta"]
    assert p.rows[0][1] == ("estimate" if estimator == "physical" else "recovered from θ̂")
    for k, unit in (("k_w", "N/m"), ("b_w", "N·s/m"), ("m_w", "kg")):
        value, true, rel = table[f"{k} [{unit}]"]
        assert float(value) == pytest.approx(est[k], rel=1e-5)
        assert float(true) == getattr(wp, k)
        assert float(rel) == pytest.approx(abs(est[k] - getattr(wp, k)) / getattr(wp, k), rel=2e-3, abs=1e-12)
    if estimator == "physical":  # the estimator's own estimate is what workpiece_hat holds (m_w, b_w, k_w)
        assert float(table["k_w [N/m]"][0]) == pytest.approx(float(r.workpiece_hat[2]), rel=1e-5)
    assert _image(p)[:4] == b"\x89PNG"


def test_views_of_a_run_that_stopped():
    # 0.01 s at saturation stops the run: no metric but u_max (NaN elsewhere), shown as n/a
    sc = Scenario(controller="vss-ao", protocol=SHORT,
                  simulation=SimulationConfig(u_max_V=0.5, saturation_limit_s=0.01))
    r = simulate(scenario=sc)
    assert r.termination == "saturated"
    p = _parse(display.simulation_html(r))
    table = {row[0]: row[1] for row in p.rows[1:]}
    assert table["overshoot_pct"] == "n/a" and math.isfinite(float(table["u_max_abs_V"]))
    assert display.simulation_repr(r).split("\n")[0].endswith(": saturated")


def test_html_without_matplotlib(tmp_path):
    code = ("import sys; sys.modules['matplotlib'] = None\n"  # as if it were not installed
            "from gripforce import display\n"
            "from gripforce.simulate import Protocol, Scenario, simulate\n"
            "r = simulate(scenario=Scenario(protocol=Protocol(identification_s=0.05, force_phase_s=0.1)))\n"
            "h = display.simulation_html(r)\n"
            "assert '(inline figure needs matplotlib)' in h and '<img' not in h, h[-300:]\n"
            "assert 'overshoot_pct' in h\n")
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[1] / "src")}
    subprocess.run([sys.executable, "-c", code], check=True, env=env)
