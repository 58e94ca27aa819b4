"""Figures: matplotlib's backend is never touched, every entry point writes PNG/SVG/PDF at the asked resolution,
the held input is drawn as zero-order-hold steps, titles report measured values, every axis has a unit, and the
heatmaps share one colour scale with a key and threshold marks.

Reference values and where they come from:
- PNG size: the PNG header (IHDR, bytes 16-24) holds width and height in pixels, which must be the figure size
  [in] times the dpi; read here with ``int.from_bytes``, not through matplotlib.
- Zero-order hold: ``u[k]`` is applied on ``[t_k, t_k + Ts)`` (spec §6, the sampled loop); the drawn polyline is
  evaluated at mid-sample times.
- Per-bin range and mean: computed here with a plain loop over the bins.
- Overshoot in the titles: python-control's ``step_info`` convention on the step increment, recomputed here from
  the trace as ``100 (max(y - y0) - (F - y0)) / (F - y0)``.
- Threshold counts: :func:`gripforce.sweep.summarize`, the sweep summary's own count (a separate code path).
"""

from __future__ import annotations

import math
import os
import re
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

matplotlib = pytest.importorskip("matplotlib")

from matplotlib.colors import LogNorm, Normalize, SymLogNorm  # noqa: E402
from matplotlib.contour import ContourSet  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from gripforce.errors import ConfigError, ParameterError  # noqa: E402
from gripforce.plotting._common import draw_held, resolve_format  # noqa: E402
from gripforce.plotting.sweep import colour_norm, plot_heatmap  # noqa: E402
from gripforce.simulate import Protocol, Scenario, simulate  # noqa: E402
from gripforce.sweep import summarize, sweep  # noqa: E402

SHORT = Protocol(identification_s=0.1, force_phase_s=0.3)
SRC = str(Path(__file__).resolve().parents[1] / "src")


@pytest.fixture(scope="module")
def runs():
    return {c: simulate(scenario=Scenario(controller=c, protocol=SHORT)) for c in ("vss", "vss-ao")}


def _png_size(data: bytes) -> tuple[int, int]:
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and data[12:16] == b"IHDR"
    return int.from_bytes(data[16:20], "big"), int.from_bytes(data[20:24], "big")


def _texts(fig: Figure) -> list[str]:
    return [t.get_text() for t in fig.findobj(matplotlib.text.Text)]


def _run(code: str, env: dict[str, str], cwd: Path) -> subprocess.CompletedProcess:
    full = {**os.environ, **env, "PYTHONPATH": os.pathsep.join([SRC, str(cwd)])}
    for k in ("DISPLAY", "WAYLAND_DISPLAY") if env.get("MPLBACKEND") == "tkagg" else ():
        full.pop(k, None)
    return subprocess.run([sys.executable, "-c", textwrap.dedent(code), str(cwd)], env=full, cwd=cwd,
                          capture_output=True, text=True, timeout=600)


# ------------------------------------------------------------------------------------------- backends
_EVERY_PLOT = """
    import sys, matplotlib
    before = matplotlib.get_backend()
    import gripforce, gripforce.plotting, gripforce.plotting.sweep, gripforce.plotting.identify
    import gripforce.display, gripforce.reproduce, gripforce.cli
    from gripforce import display
    from gripforce.identify import identify
    from gripforce.simulate import Protocol, Scenario, simulate
    from gripforce.sweep import sweep
    out = sys.argv[1]
    P = Protocol(identification_s=0.05, force_phase_s=0.1)
    res = simulate(scenario=Scenario(protocol=P))
    res.plot(out + "/r.png"); res.plot(out + "/r.svg"); res.plot(out + "/r.pdf"); res.plot()
    idr = identify(duration_s=0.1)
    idr.plot(out + "/i.png")
    sw = sweep(base=Scenario(protocol=P), controllers="vss,sta", k_w=[200.0, 2000.0], b_w=[100.0, 500.0])
    sw.heatmap("overshoot", out + "/h.png", threshold=1.0)
    from gripforce.plotting import plot_paper_figure
    plot_paper_figure([res, res], "two runs", out + "/p.png")
    display.simulation_html(res); display.sweep_html(sw); display.identification_html(idr)
    for r in (res, sw, idr):  # the notebook views, as Jupyter calls them
        repr(r); r._repr_html_()
    assert "matplotlib.pyplot" not in sys.modules, "pyplot was imported"
    assert matplotlib.get_backend() == before, (before, matplotlib.get_backend())
"""


def test_backend_unchanged_by_import_plot_and_html(tmp_path):
    # A stand-in for Jupyter's inline backend (a module:// backend that records what pyplot shows).
    (tmp_path / "fake_inline.py").write_text(textwrap.dedent("""
        from matplotlib.backend_bases import FigureManagerBase
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        SHOWN = []
        class FigureCanvas(FigureCanvasAgg):
            manager_class = FigureManagerBase
        FigureManager = FigureManagerBase
        def show(*args, **kwargs):
            import matplotlib.pyplot as plt
            SHOWN.extend(plt.get_fignums())
    """))
    code = _EVERY_PLOT + """
    import fake_inline
    fig = res.plot(show=True)  # show=True goes through pyplot, on the configured backend
    assert matplotlib.get_backend() == before and fake_inline.SHOWN, fake_inline.SHOWN
    print("backend", before)
    """
    p = _run(code, {"MPLBACKEND": "module://fake_inline"}, tmp_path)
    assert p.returncode == 0, p.stderr[-3000:]
    assert p.stdout.strip() == "backend module://fake_inline"
    for name in ("r.png", "r.svg", "r.pdf", "i.png", "h.png", "p.png"):
        assert (tmp_path / name).stat().st_size > 10_000, name


def test_files_written_headless_without_switching_backend(tmp_path):
    # TkAgg cannot start without a display: if anything resolved or switched the backend, this run would fail
    # or fall back to Agg; it must write every file with the backend setting left as it was.
    p = _run(_EVERY_PLOT + "\n    print(matplotlib.get_backend())\n", {"MPLBACKEND": "tkagg"}, tmp_path)
    assert p.returncode == 0, p.stderr[-3000:]
    assert p.stdout.strip().lower() == "tkagg"
    assert (tmp_path / "r.pdf").read_bytes()[:5] == b"%PDF-"
    assert b"<svg" in (tmp_path / "r.svg").read_bytes()[:2000]
    _png_size((tmp_path / "h.png").read_bytes())


def test_core_and_display_do_not_import_matplotlib():
    code = ("import sys, gripforce.display, gripforce.simulate, gripforce.identify, gripforce.reproduce; "
            "assert 'matplotlib' not in sys.modules, 'matplotlib imported'")
    subprocess.run([sys.executable, "-c", code], check=True, env={**os.environ, "PYTHONPATH": SRC})


# -------------------------------------------------------------------------------------- formats, dpi
@pytest.mark.parametrize("dpi", [300, 50])  # whole pixels at both sizes (7 x 6.4 in)
def test_png_resolution(runs, tmp_path, dpi):
    p = tmp_path / "r.png"
    fig = runs["vss"].plot(p) if dpi == 300 else runs["vss"].plot(p, dpi=dpi)  # 300 is the default
    w_in, h_in = fig.get_size_inches()
    assert _png_size(p.read_bytes()) == (round(w_in * dpi), round(h_in * dpi))


def test_formats_and_reproducible_vector_output(runs, tmp_path):
    r = runs["vss-ao"]
    for fmt, magic in (("png", b"\x89PNG"), ("svg", b"<?xml"), ("pdf", b"%PDF-")):
        a, b = tmp_path / f"a.{fmt}", tmp_path / f"b_no_suffix_{fmt}"
        r.plot(a)
        r.plot(b, format=fmt)
        assert a.read_bytes()[:len(magic)] == magic and b.read_bytes()[:len(magic)] == magic
        if fmt != "png":  # no timestamp: the same figure gives the same bytes
            assert a.read_bytes() == b.read_bytes(), fmt
    assert "<text" in (tmp_path / "a.svg").read_text()  # text stays text in SVG


def test_format_errors(runs, tmp_path):
    with pytest.raises(ConfigError, match=r"suffix \.png but the format is 'svg'"):
        runs["vss"].plot(tmp_path / "x.png", format="svg")
    with pytest.raises(ConfigError, match=r"not supported; valid: png, svg, pdf"):
        runs["vss"].plot(tmp_path / "x", format="gif")
    with pytest.raises(ConfigError, match=r"unknown image format \.txt"):
        runs["vss"].plot(tmp_path / "x.txt")
    with pytest.raises(ParameterError, match="dpi"):
        runs["vss"].plot(tmp_path / "x.png", dpi=0)
    assert resolve_format(None, None) == "png" and resolve_format("f.PDF", None) == "pdf"
    assert not list(tmp_path.iterdir())


# ------------------------------------------------------------------------------------------ held input
def test_held_input_drawn_as_steps():
    Ts = 1e-3
    t = np.arange(7) * Ts
    u = np.array([0.0, 2.0, -1.0, -1.0, 3.0, 0.5, 1.5])
    ax = Figure().add_subplot()
    assert "held" in draw_held(ax, t, u, Ts)
    (line,) = ax.get_lines()
    assert line.get_drawstyle() == "steps-post"
    # Evaluate the drawn staircase (matplotlib's steps-post vertices) in the middle of each hold interval.
    xs, ys = matplotlib.cbook.pts_to_poststep(*line.get_data())
    for k in range(u.size):
        tau = t[k] + 0.5 * Ts
        seg = np.flatnonzero((xs[:-1] <= tau) & (tau < xs[1:]))
        assert seg.size == 1 and ys[seg[0]] == u[k]
    assert xs[-1] == pytest.approx(t[-1] + Ts)  # the last value is held for a full period too


def test_long_input_range_and_mean_per_bin():
    Ts = 1e-4
    rng = np.random.default_rng(5)
    u = rng.choice([-2.5, 2.5], size=2003)
    u[-3:] = np.nan  # a run stopped: the tail is not drawn
    t = np.arange(u.size) * Ts
    ax = Figure().add_subplot()
    how = draw_held(ax, t, u, Ts, max_bins=100)
    m = math.ceil(2000 / 100)
    assert how == f"shaded: range of u in each {m * Ts * 1e3:.3g} ms; line: its mean"
    (patch,) = ax.patches
    hi, edges, lo = patch.get_data()
    (mean_line,) = ax.get_lines()
    for i, s in enumerate(range(0, 2000, m)):
        seg = u[s:min(s + m, 2000)]
        assert (lo[i], hi[i]) == (min(seg), max(seg))
        assert mean_line.get_ydata()[i] == pytest.approx(sum(seg) / len(seg), abs=1e-12)
        assert edges[i] == pytest.approx(s * Ts)
    assert edges[-1] == pytest.approx(2000 * Ts)


# ----------------------------------------------------------------------------------- titles and labels
def _all_axes_have_units(fig: Figure) -> None:
    for ax in fig.axes:
        for lab in (ax.get_xlabel(), ax.get_ylabel()):
            if ax.get_label() == "<colorbar>" and not lab:
                continue  # a colourbar labels one side only
            assert re.search(r"\[[^\]]+\]", lab), (ax.get_title(), lab)


def test_paper_figure_titles_report_measurements(runs):
    from gripforce.plotting import plot_paper_figure

    rs = [runs["vss"], runs["vss-ao"]]
    fig = plot_paper_figure(rs, "two controllers")
    text = "\n".join(_texts(fig))
    assert not re.search(r"no overshoot|no chattering|chatters", text)
    assert "Ts = 0.1 ms" in text and "sensor noise σ = 0 N" in text
    shown = [float(v) for v in re.findall(r"overshoot ([0-9.e+-]+) % of the", text)]
    for r, v in zip(rs, shown, strict=True):
        y = r.signals["y_true_N"][r.k_force:]
        y0 = y[0]
        os_pct = max(0.0, 100 * (np.max(y - y0) - (10.0 - y0)) / (10.0 - y0))
        assert v == pytest.approx(os_pct, rel=5e-3, abs=1e-12)
    rev = [float(v) for v in re.findall(r"([0-9.e+]+) reversals/s", text)]
    assert rev == [pytest.approx(r.metrics["u_reversals_per_s"], rel=1e-3) for r in rs]
    _all_axes_have_units(fig)
    # the input rows use the zero-order-hold drawing: a range band over the phase, steps when zoomed
    assert all(ln.get_drawstyle() == "steps-post" for ln in fig.axes[3 * 2 + 0].get_lines())


def test_result_and_identification_axes_have_units(runs):
    from gripforce.identify import identify

    _all_axes_have_units(runs["vss-ao"].plot())
    fig = identify(duration_s=0.2).plot()
    _all_axes_have_units(fig)
    assert len(fig.axes) == 4


# ------------------------------------------------------------------------------------------- heatmaps
def _frame(metric: str, values: dict[str, list[float]], term: dict[str, list[str]] | None = None,
           k=(100.0, 1000.0, 10000.0), b=(100.0, 1000.0)) -> pd.DataFrame:
    """A results table of a 3 x 2 grid per controller (b_w fastest), as a sweep writes it."""
    rows = []
    for c, vals in values.items():
        kk, bb = np.meshgrid(k, b, indexing="ij")
        for j, (kw, bw) in enumerate(zip(kk.ravel(), bb.ravel(), strict=True)):
            rows.append({"controller": c, "estimator": "none", "workpiece.k_w": kw, "workpiece.b_w": bw,
                         "termination": (term or {}).get(c, ["completed"] * 6)[j], metric: vals[j],
                         "sensor.noise_std_N": 0.0, "simulation.sample_period_s": 1e-4})
    df = pd.DataFrame(rows).assign(case=lambda d: np.arange(len(d)))
    for name in ("overshoot_pct", "settling_time_s", "ripple_N", "u_hf_rms_V", "ident_err_pct",
                 "steady_state_error_N"):
        if name not in df:
            df[name] = math.nan  # the summary's other columns
    return df


def test_heatmap_one_shared_scale_and_colourbar():
    df = _frame("overshoot_pct", {"a": [0.0, 0.001, 0.01, 0.1, 1.0, 10.0], "b": [0.5, 0.6, 0.7, 0.8, 0.9, 2.0]})
    fig = plot_heatmap(df, "overshoot_pct")
    meshes = [m for ax in fig.axes for m in ax.collections if m.get_array() is not None]
    assert len(meshes) == 3  # two panels and the colourbar
    assert len({(type(m.norm), m.norm.vmin, m.norm.vmax) for m in meshes}) == 1
    assert sum(ax.get_label() == "<colorbar>" for ax in fig.axes) == 1
    norm = meshes[0].norm
    assert isinstance(norm, LogNorm) and (norm.vmin, norm.vmax) == (0.001, 10.0)  # four decades: log
    # the 0 cell takes the lowest colour (it is not grey), and the key says so
    z = meshes[0].get_array()
    assert not np.ma.is_masked(z) and z.min() < 0.001
    assert any("below 0.001 % (incl. 0): the lowest colour" in s for s in _texts(fig))


def test_colour_norm_rules():
    n, e = colour_norm(np.array([0.19, 0.2, 0.7, np.nan]))
    assert type(n) is Normalize and (n.vmin, n.vmax, e) == (0.19, 0.7, "neither")
    n, e = colour_norm(np.array([0.0, 1e-3, 10.0]))
    assert isinstance(n, LogNorm) and (n.vmin, n.vmax, e) == (1e-3, 10.0, "min")
    n, e = colour_norm(np.array([1e-12, 1.0, 100.0]))  # the floor: at most 6 decades below the max
    assert isinstance(n, LogNorm) and n.vmin == pytest.approx(1e-4) and e == "min"
    n, _ = colour_norm(np.array([-1.0, 2.0]))
    assert type(n) is Normalize and (n.vmin, n.vmax) == (-2.0, 2.0)
    n, _ = colour_norm(np.array([-100.0, 1e-3, 5.0]))
    assert isinstance(n, SymLogNorm) and (n.vmin, n.vmax, n.linthresh) == (-100.0, 100.0, 1e-3)


def test_heatmap_key_for_grey_and_stopped_cells():
    nan = math.nan
    df = _frame("settling_time_s", {"a": [0.2, nan, 0.3, 0.4, 0.25, 0.5]},
                {"a": ["completed"] * 5 + ["saturated"]})
    fig = plot_heatmap(df, "settling_time_s")
    texts = _texts(fig)
    assert "grey: no value (never within the 2 % band in the force phase)" in texts
    assert "x: run stopped, no value (all panels: saturated 1)" in texts
    (ax,) = [a for a in fig.axes if a.get_xscale() == "log"]
    (cross,) = [ln for ln in ax.get_lines() if ln.get_marker() == "x"]
    assert list(zip(*cross.get_data(), strict=True)) == [(10000.0, 1000.0)]
    z = ax.collections[0].get_array()
    assert int(np.ma.count_masked(z)) == 2  # the never-settled cell and the stopped one


def test_heatmap_threshold_contour_and_counts_match_the_summary():
    vals = {"a": [0.1, 0.2, 0.5, 2.0, 3.0, 4.0], "b": [0.1, 0.1, 0.1, 0.1, 0.1, 0.2]}
    df = _frame("overshoot_pct", vals, {"a": ["completed"] * 6, "b": ["completed"] * 5 + ["diverged"]})
    fig = plot_heatmap(df, "overshoot_pct", threshold=1.0)
    summ = summarize(df, {"overshoot_pct": 1.0})["controllers"]
    panels = [a for a in fig.axes if a.get_xscale() == "log"]
    for ax, c in zip(panels, ("a", "b"), strict=True):
        n_fail = summ[c]["checks"][0]["failed"]
        assert re.search(rf"\n{n_fail} of 6 cases fail ≤ 1 %", ax.get_title()), ax.get_title()
    assert [summ[c]["checks"][0]["failed"] for c in "ab"] == [3, 1]  # by hand: 2, 3, 4 > 1; one stopped
    contours = [c for c in panels[0].collections if isinstance(c, ContourSet)]
    assert len(contours) == 1 and list(contours[0].levels) == [1.0]
    assert not [c for c in panels[1].collections if isinstance(c, ContourSet)]  # all below: nothing to draw
    assert "red line: the 1 % threshold (on the colourbar, a contour where a panel crosses it)" in _texts(fig)


def test_heatmap_cell_is_worst_over_further_axes():
    df = _frame("overshoot_pct", {"a": [1.0, 2.0, 3.0, 4.0, 5.0, 6.0]})
    df2 = df.assign(**{"overshoot_pct": df["overshoot_pct"] * [0.5, 3.0, 1.0, 0.1, 2.0, 1.0]})
    both = pd.concat([df, df2], ignore_index=True)
    fig = plot_heatmap(both, "overshoot_pct")
    z = fig.axes[0].collections[0].get_array().reshape(2, 3)  # rows b_w, columns k_w
    want = both.groupby(["workpiece.b_w", "workpiece.k_w"])["overshoot_pct"].max().to_numpy().reshape(2, 3)
    np.testing.assert_array_equal(z, want)


def test_sweep_heatmap_states_the_condition(tmp_path):
    base = Scenario(protocol=SHORT)
    r = sweep(base, controllers="sta,vss-ao", monte_carlo=4, gripper_uncertainty=0.2, seed=3,
              out=tmp_path / "o")
    fig = r.heatmap("overshoot", tmp_path / "h.svg", threshold=1.0)
    sup = fig.get_suptitle().replace("\n", " ")
    for part in ("sensor noise σ = 0 N", "Ts = 0.1 ms", "plant gripper ±20 %", "Monte Carlo: 4 workpieces",
                 "seed 3", "after 0.1 s identification"):
        assert part in sup, (part, sup)
    assert (tmp_path / "h.svg").read_bytes()[:5] == b"<?xml"
    _all_axes_have_units(fig)
