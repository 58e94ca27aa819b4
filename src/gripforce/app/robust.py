"""The robustness view: a sweep's heatmaps over (k_w, b_w), one per controller, on one colour scale.

Cells of a grid sweep are drawn on log axes (each the worst over any further axis), Monte Carlo cases as points,
stopped cases crossed. Clicking a cell or point opens that case in the live view.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path

import numpy as np
from bokeh.layouts import column, row
from bokeh.models import (
    Button,
    ColorBar,
    ColumnDataSource,
    CustomJSTickFormatter,
    Div,
    FixedTicker,
    HoverTool,
    LinearColorMapper,
    LogColorMapper,
    Select,
    TapTool,
    TextInput,
)
from bokeh.palettes import RdBu11, Viridis256
from bokeh.plotting import figure

from gripforce.app.sweepview import Panel, SweepView
from gripforce.errors import ConfigError, ParameterError

__all__ = ["LOG_TICK_JS", "RobustView", "log_ticks"]

_ERROR_STYLE = {"color": "#b00020", "font-size": "12px"}
_MAX_LABELS = 6  # labels on a 340 px panel's axis that stay apart at the default 11 px font

LOG_TICK_JS = """
const a = Math.abs(tick);
for (const [u, s] of [[1e9, "G"], [1e6, "M"], [1e3, "k"]]) {
  if (a >= u) return String(Number((tick / u).toPrecision(3))) + s;
}
return String(Number(tick.toPrecision(3)));
"""
"""The log axes' tick label: 3 significant digits with an SI suffix (``500``, ``1k``, ``20k``, ``0.05``)."""


def log_ticks(lo: float, hi: float, reach: int = 2) -> tuple[list[float], list[float]]:
    """Major and minor ticks of a log axis showing ``[lo, hi]`` (positive), over ``reach`` more decades either
    side (a pan or zoom out still finds ticks).

    The major ticks are the 1-2-5 values, or, when more than :data:`_MAX_LABELS` of those fall in ``[lo, hi]``,
    the decades (every ``n``-th, ``n`` the smallest that leaves at most that many in it); the minor ticks are 1..9
    times each decade.
    """
    e0, e1 = math.floor(math.log10(lo)), math.ceil(math.log10(hi))
    exps = range(e0 - reach, e1 + reach + 1)

    def count(vs: list[float]) -> int:
        return sum(lo <= v <= hi for v in vs)

    major = [float(f"{m}e{e}") for e in exps for m in (1, 2, 5)]
    n = 1
    while count(major) > _MAX_LABELS:
        major = [float(f"1e{e}") for e in exps if e % n == 0]
        n += 1
    return major, [float(f"{m}e{e}") for e in exps for m in range(1, 10)]


def _edges(v: np.ndarray) -> np.ndarray:
    """Cell edges on a log axis: geometric midpoints, the outer cells as wide as their neighbours."""
    if v.size == 1:
        return np.array([v[0] / 1.2, v[0] * 1.2])
    lv = np.log(v)
    mid = 0.5 * (lv[1:] + lv[:-1])
    return np.exp(np.concatenate([[lv[0] - (mid[0] - lv[0])], mid, [lv[-1] + (lv[-1] - mid[-1])]]))


def _mapper(values: np.ndarray) -> LinearColorMapper | LogColorMapper:
    """One colour scale for all panels: symmetric and diverging for signed values, logarithmic for positive
    values spanning more than two decades, else linear (as the sweep's PNG heatmaps choose)."""
    v = values[np.isfinite(values)]
    grey = "#bfbfbf"
    if v.size == 0:
        return LinearColorMapper(palette=Viridis256, low=0.0, high=1.0, nan_color=grey)
    lo, hi = float(v.min()), float(v.max())
    if lo < 0.0:
        m = max(abs(lo), abs(hi))
        return LinearColorMapper(palette=tuple(reversed(RdBu11)), low=-m, high=m, nan_color=grey)
    pos = v[v > 0.0]
    if pos.size and math.log10(hi / float(pos.min())) > 2.0:
        return LogColorMapper(palette=Viridis256, low=max(float(pos.min()), 1e-6 * hi), high=hi, nan_color=grey,
                              low_color=Viridis256[0])
    if hi == lo:
        pad = abs(hi) * 0.05 or 1.0
        lo, hi = max(0.0, lo - pad), hi + pad
    return LinearColorMapper(palette=Viridis256, low=lo, high=hi, nan_color=grey)


class RobustView:
    """Load a sweep directory, choose a metric, click a case; ``on_case(view, case)`` opens it."""

    def __init__(self, on_case: Callable[[SweepView, int], None], directory: str | None = None) -> None:
        self._on_case = on_case
        self.view: SweepView | None = None
        self.path = TextInput(title="sweep directory (gripforce sweep --out DIR)", value=directory or "", width=520,
                              css_classes=["gf-sweep-dir"])
        self.load = Button(label="Load", width=80, css_classes=["gf-sweep-load"], margin=(23, 5, 5, 5))
        self.metric = Select(title="metric", options=[], width=220, css_classes=["gf-sweep-metric"])
        self.message = Div(text="", styles=_ERROR_STYLE, css_classes=["gf-sweep-message"])
        self.caption = Div(text="", width=1100, css_classes=["gf-sweep-caption"])
        self.panels = row(children=[], css_classes=["gf-heatmaps"])
        self.load.on_click(self._load)
        self.path.on_change("value", lambda a, o, n: self._load())
        self.metric.on_change("value", lambda a, o, n: self._draw())
        self.layout = column(row(self.path, self.load, self.metric), self.message, self.caption, self.panels)
        if directory:
            self._load()

    def _load(self) -> None:
        path = self.path.value.strip()
        if not path:
            return
        try:
            view = SweepView(Path(path))
        except (ConfigError, ParameterError, OSError, ValueError) as exc:
            self.message.text = str(exc)
            return
        self.view = view
        self.message.text = ""
        metrics = view.metrics()
        self.metric.options = metrics
        if self.metric.value not in metrics:
            self.metric.value = "overshoot_pct" if "overshoot_pct" in metrics else metrics[0]  # draws
        else:
            self._draw()

    def _draw(self) -> None:
        view = self.view
        if view is None or not self.metric.value:
            return
        metric = self.metric.value
        panels = [view.panel(c, metric) for c in view.controllers]
        mapper = _mapper(np.concatenate([p.value.ravel() for p in panels]))
        n = len(view.df)
        self.caption.text = (f"<b>{metric}</b> over the workpiece box, {n} cases: {view.condition()}. "
                             "Grey: no value; ×: the run stopped. Click a cell or point to open its case.")
        figs = [self._panel(p, metric, mapper) for p in panels]
        figs[-1].add_layout(ColorBar(color_mapper=mapper, title=metric, width=12), "right")
        self.panels.children = figs

    def _panel(self, p: Panel, metric: str, mapper):
        f = figure(width=340, height=300, x_axis_type="log", y_axis_type="log", tools="pan,wheel_zoom,reset",
                   title=f"{p.controller} (estimator {p.estimator})", name=f"gf-heat-{p.controller}",
                   x_axis_label="k_w [N/m]", y_axis_label="b_w [N·s/m]")
        ke, be = (_edges(p.k), _edges(p.b)) if p.grid else (p.k, p.b)
        for axis, v in ((f.xaxis[0], ke), (f.yaxis[0], be)):
            fin = v[np.isfinite(v) & (v > 0.0)]
            if fin.size:
                major, minor = log_ticks(float(fin.min()), float(fin.max()))
                axis.ticker = FixedTicker(ticks=major, minor_ticks=minor)
            axis.formatter = CustomJSTickFormatter(code=LOG_TICK_JS)
        if p.grid:
            jj, ii = (a.ravel() for a in np.meshgrid(np.arange(p.k.size), np.arange(p.b.size)))
            src = ColumnDataSource(data={"left": ke[jj], "right": ke[jj + 1], "bottom": be[ii], "top": be[ii + 1],
                                         "k": p.k[jj], "b": p.b[ii], "v": p.value.ravel(),
                                         "case": p.case.ravel()})
            r = f.quad(left="left", right="right", bottom="bottom", top="top", source=src,
                       fill_color={"field": "v", "transform": mapper}, line_color="white", line_width=0.5,
                       selection_fill_alpha=1.0, nonselection_fill_alpha=1.0, selection_line_color="black",
                       selection_line_width=2)
            sk, sb = p.k[jj][p.stopped.ravel()], p.b[ii][p.stopped.ravel()]
        else:
            src = ColumnDataSource(data={"k": p.k, "b": p.b, "v": p.value, "case": p.case})
            r = f.scatter("k", "b", source=src, size=8, fill_color={"field": "v", "transform": mapper},
                          line_color="#737373", line_width=0.3, nonselection_fill_alpha=1.0)
            sk, sb = p.k[p.stopped], p.b[p.stopped]
        if len(sk):
            f.scatter(sk, sb, marker="x", size=9, line_color="black", line_width=1.2)
        f.add_tools(HoverTool(renderers=[r], tooltips=[("k_w", "@k{0.[000]}"), ("b_w", "@b{0.[000]}"),
                                                       (metric, "@v{0.[0000]}"), ("case", "@case")]),
                    TapTool(renderers=[r]))
        src.selected.on_change("indices", lambda a, o, new, src=src: self._tapped(src, new))
        return f

    def _tapped(self, src: ColumnDataSource, indices: list[int]) -> None:
        if not indices or self.view is None:
            return
        case = int(src.data["case"][indices[0]])
        src.selected.indices = []  # so that clicking the same cell again opens it again
        if case >= 0:
            self._on_case(self.view, case)
