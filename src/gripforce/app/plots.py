"""The live plots: force against reference, the input as steps, the sliding variable, the estimates against the
truth, and the armature current when the run traces it. They share one time axis.

All drawn lines take their data from one source, so that a new result reaches the page as one message and each
plot paints once: one time column ``t`` and a column ``<key>_y`` per line, at the samples that show what each
line's pixels show of the visible window (the union of the lines' M4 samples, :func:`gripforce.app.decimate.
m4_union`). One shared time column, not one per line, makes the message fewer and smaller binary buffers; the
page receives each as its own websocket frame, and on a busy machine every frame waits its turn. Lines not
drawn (estimates the estimator has not, the current the plant has not, the measured force when it equals the
true one) read an empty source instead. A pan or zoom (Bokeh's ``RangesUpdate``) recomputes the data from the
full trace kept here.

Each plot's value axis is an explicit range that the page fits to its drawn lines over the visible time window
(:data:`FIT_JS`) when new data arrive, when the time axis moves and on a reset, before the plot paints: a
``DataRange1d`` would recompute its bounds over every renderer's data in each paint and send them back to the
server, one message per plot and update. Zooming is in time only (the value axis always fits).
"""

from __future__ import annotations

import math
from functools import partial
from typing import Any

import numpy as np
from bokeh.events import RangesUpdate, Reset
from bokeh.layouts import gridplot
from bokeh.models import ColumnDataSource, CustomJS, GlyphRenderer, Legend, Range1d, Span
from bokeh.palettes import Category10_10
from bokeh.plotting import figure

from gripforce.app.decimate import m4_union, window
from gripforce.app.run import Estimates, LiveRun

__all__ = ["CURRENT_SIGNALS", "FIT_JS", "FIT_PAD", "TIME_PLOT_TAG", "LivePlots", "truth_html"]

TIME_PLOT_TAG = "gf-time-plot"
"""Tag of every time plot (the page's script finds them by it to time their redraw)."""

CURRENT_SIGNALS = ("current_A",)
"""Trace columns taken as the armature current [A], first found wins: the hybrid plant traces ``current_A``
(:func:`gripforce.sim.batch.signal_names`), spec §2's linear plant none, and then the plot hides."""

_N_EST = 8  # at most 8 estimates: theta = (a1..a4, b1..b4)
_TOOLS = "xpan,xwheel_zoom,xbox_zoom,reset,save"
_MARGIN = 0.1  # data sent reaches this fraction of the visible span beyond either side (a short pan needs none)
_FRAME = 90  # pixels of a plot's width outside its frame (axis, toolbar)
_TOOLBAR = 30  # pixels of a vertical toolbar's width
FIT_PAD = 0.05
"""Margin of a fitted value axis beyond its lines' extent on either side, as a fraction of the extent (Bokeh's
``DataRange1d`` default, ``range_padding = 0.1`` of the extent in all)."""

FIT_JS = """
// Fit the value axis of each plot to its drawn lines over the visible time window: a sample counts when the line
// reaches the window from it (the one before the window's start, held by a step, and the one after its end
// included). Not synchronised: the server does not use the value axes.
const t = source.data.t;
const n = t == null ? 0 : t.length;
for (const [plot, lines] of fits) {
  const x0 = plot.x_range.start, x1 = plot.x_range.end;
  let lo = Infinity, hi = -Infinity;
  for (const [line, col] of lines) {
    if (line.data_source !== source) continue;  // not drawn (a line hidden by its legend counts, as in DataRange1d)
    const y = source.data[col];
    for (let i = 0; i < n; i++) {
      if (t[i] > x1 && (i === 0 || t[i - 1] > x1)) break;
      if (t[i] < x0 && i + 1 < n && t[i + 1] < x0) continue;
      const v = y[i];
      if (!Number.isFinite(v)) continue;  // NaN after a stop; +-Infinity where float32 overflowed
      if (v < lo) lo = v;
      if (v > hi) hi = v;
    }
  }
  if (!(lo <= hi)) continue;  // nothing drawn: the axis stays
  const pad = hi > lo ? pad_frac * (hi - lo) : (lo !== 0 ? pad_frac * Math.abs(lo) : 1);
  plot.y_range.setv({start: lo - pad, end: hi + pad}, {sync: false});
}
"""
"""The code of the value axes' fit; arguments ``source`` (the lines' data), ``fits`` (a list of ``[plot, [[line,
column], ...]]``) and ``pad_frac`` (:data:`FIT_PAD`)."""

_FOLLOW = """
const line = cb_obj.document.get_model_by_id(line_id);
if (line != null) line.visible = cb_obj.visible;
"""


def truth_html(est: Estimates) -> str:
    """The line under the time plots: the true value each estimate is divided by (empty without any)."""
    if not est.names:
        return ""
    vals = ", ".join(f"{n} = {v:.4g}" for n, v in zip(est.names, est.truth, strict=True))
    return f"<span class='gf-truth'>estimates divided by the true {vals}</span>"


class LivePlots:
    """The time plots of the live view, ``width`` pixels wide."""

    def __init__(self, width: int = 720) -> None:
        self.width = width
        self.x_range = Range1d(0.0, 1.0)
        self._t = np.zeros(1)
        self._y: dict[str, np.ndarray | None] = {}  # the full trace of each line (None: not drawn)
        self._lines: dict[str, tuple[GlyphRenderer, Any]] = {}  # key -> (line, its legend item)
        self._plot: dict[str, Any] = {}  # key -> its figure
        self.source = ColumnDataSource(data={})
        # Lines not drawn take their (empty) columns from here: the page then skips them when new data arrive
        self._idle = ColumnDataSource(data={})
        self.force = self._figure("force [N]", 230, "gf-plot-force")
        self.input = self._figure("input u [V]", 170, "gf-plot-input")
        self.sliding = self._figure("sliding variable s [N]", 150, "gf-plot-sliding")
        self.estimates = self._figure("estimate / truth", 170, "gf-plot-estimates")
        self.current = self._figure("armature current [A]", 150, "gf-plot-current")
        self._line(self.force, "y_meas", "measured", color="#9e9e9e", alpha=0.6, width=1)
        self._line(self.force, "y_true", "force", color=Category10_10[0], width=1.6)
        self._line(self.force, "y_ref", "reference", color="black", dash="dashed", width=1.2)
        self._line(self.input, "u", "u (held)", color=Category10_10[1], width=1.2, step=True)
        self.u_limits = [Span(location=v, dimension="width", line_color="#d62728", line_dash="dotted", line_width=1)
                         for v in (24.0, -24.0)]
        for s in self.u_limits:
            self.input.add_layout(s)
        self._line(self.sliding, "s", "s", color=Category10_10[2], width=1.2)
        self.sliding.add_layout(Span(location=0.0, dimension="width", line_color="black", line_width=0.6))
        self.estimates.add_layout(Span(location=1.0, dimension="width", line_color="black", line_dash="dashed",
                                       line_width=1.2))
        for i in range(_N_EST):
            self._line(self.estimates, f"est{i}", f"est{i}", color=Category10_10[i], width=1.4)
        self._line(self.current, "i", "current", color=Category10_10[4], width=1.2)
        self.current.visible = False
        self.estimates.visible = False
        for f in self.figures:
            f.xaxis.major_label_text_font_size = "9pt"
        self.force.xaxis.visible = False  # the plots share their time axis: it is labelled below the input's
        self.force.min_border_bottom = 4
        empty = {"t": np.zeros(0, dtype=np.float32)} | {f"{k}_y": np.zeros(0, dtype=np.float32) for k in self._y}
        self._idle.data = empty
        self.source.data = dict(empty)
        for f in self.figures:
            f.on_event(RangesUpdate, self._ranges)
        # One toolbar beside the time plots that every update redraws, not one each: fewer page elements to position
        # and style on each paint (measured with four plots: their paints 2 ms shorter, docs/app.md)
        for f in self.figures:
            f.width = self.width - _TOOLBAR  # the toolbar leaves the plot: its frame keeps its width
        self.grid = gridplot([[f] for f in self.figures], merge_tools=True, toolbar_location="right")
        """The time plots under one toolbar, their frames aligned (a hidden plot takes no room)."""
        self.fit = CustomJS(args={"source": self.source, "pad_frac": FIT_PAD,
                             "fits": [[f, [[ln, f"{k}_y"] for k, (ln, _) in self._lines.items() if self._plot[k] is f]]
                                      for f in self.figures]}, code=FIT_JS)
        """The value axes' fit (:data:`FIT_JS`); the page also runs it once loaded (data that came with the page
        raise no change)."""
        self.source.js_on_change("data", self.fit)
        # A line that joins the drawn ones arrives in a message after the data (the server sends one per change):
        # the fit runs again then, or a newly shown line (noise on, another estimator) would be left out.
        for line, _ in self._lines.values():
            line.js_on_change("data_source", self.fit)
        self.x_range.js_on_change("start", self.fit)
        self.x_range.js_on_change("end", self.fit)
        for f in self.figures:
            f.js_on_event(Reset, self.fit)

    @property
    def figures(self) -> list:
        return [self.force, self.input, self.sliding, self.estimates, self.current]

    def _figure(self, label: str, height: int, name: str):
        f = figure(width=self.width, height=height, x_range=self.x_range, y_range=Range1d(0.0, 1.0), tools=_TOOLS,
                   toolbar_location="right",
                   name=name, tags=[TIME_PLOT_TAG], output_backend="canvas")
        f.yaxis.axis_label = label
        f.min_border_left = 60
        f.add_layout(Legend(location="top_left", click_policy="hide", background_fill_alpha=0.6,
                            label_text_font_size="9pt", spacing=0, padding=4), "center")
        return f

    def _line(self, fig, key: str, label: str, *, color: str, width: float, alpha: float = 1.0,
              dash: str = "solid", step: bool = False) -> None:
        """A line of ``fig`` from the columns of ``key``, and its legend entry.

        The legend entry stands for an empty copy of the line, whose visibility the line follows: a legend
        redraws itself whenever the data of a line it names change, which would be every update.
        """
        self._y[key] = None
        kw = {"line_color": color, "line_width": width, "line_alpha": alpha, "line_dash": dash}
        x, y = "t", f"{key}_y"
        draw = partial(fig.step, mode="after") if step else fig.line
        line = draw(x, y, source=self._idle, **kw)
        stand_in = draw(x=[math.nan], y=[math.nan], legend_label=label, **kw)  # one point: the legend draws its glyph
        # The line follows by its id, not through a reference: the page's legend rebuilds its elements on any change
        # of a model its items reach (callbacks' arguments included), and a reference would reach the line's data.
        stand_in.js_on_change("visible", CustomJS(args={"line_id": line.id}, code=_FOLLOW))
        # found once: Figure.legend scans the figure's renderers on every access
        item = next(it for it in fig.legend[0].items if stand_in in it.renderers)
        self._lines[key] = (line, item)
        self._plot[key] = fig

    # --------------------------------------------------------------------------------------------- updates
    def show(self, run: LiveRun) -> None:
        """Draw a run; the visible window stays unless the run's duration changed."""
        res = run.result
        sig = res.signals
        t = res.time_s
        new_span = len(t) != len(self._t) or (len(t) > 1 and t[-1] != self._t[-1])
        self._t = t
        sensor = run.setting.scenario.sensor
        exact = sensor.noise_std_N == 0.0 and sensor.quantization_N == 0.0 and sensor.delay_samples == 0
        full: dict[str, np.ndarray | None] = {"y_meas": None if exact else sig["y_meas_N"], "y_true": sig["y_true_N"],
                                              "y_ref": sig["y_ref_N"], "u": sig["u_V"], "s": sig["s_N"]}
        est = run.estimates
        for i in range(_N_EST):
            if i < len(est.names):
                full[f"est{i}"] = sig[est.signals[i]] / est.truth[i]
                # the name only: a label that changes (the true value with each k_w) rebuilds the legend's
                # elements in the page on every update; the true values are a text line (truth_html)
                item = self._lines[f"est{i}"][1]
                if getattr(item.label, "value", None) != est.names[i]:
                    item.label = {"value": est.names[i]}
            else:
                full[f"est{i}"] = None
        self.estimates.visible = bool(est.names)
        cur = next((c for c in CURRENT_SIGNALS if c in sig), None)
        full["i"] = sig[cur] if cur is not None else None
        self.current.visible = cur is not None
        u_max = run.setting.scenario.simulation.u_max_V
        self.u_limits[0].location, self.u_limits[1].location = u_max, -u_max
        end = float(t[-1]) if len(t) > 1 else 1.0
        if new_span:
            self.x_range.update(start=0.0, end=end, reset_start=0.0, reset_end=end)
        # lines that stop being drawn leave the shared source before its columns go; new ones join after
        for key, y in full.items():
            if y is None:
                self._attach(key, False)
        self._y.update(full)
        self._redraw(self.x_range.start, self.x_range.end)
        for key, y in full.items():
            if y is not None:
                self._attach(key, True)

    def _attach(self, key: str, on: bool) -> None:
        line, legend_item = self._lines[key]
        src = self.source if on else self._idle
        if line.data_source is not src:
            line.data_source = src
        if legend_item.visible != on:
            legend_item.visible = on

    def _ranges(self, event: RangesUpdate) -> None:
        if event.x0 is not None and event.x1 is not None:
            self._redraw(float(event.x0), float(event.x1))

    def _redraw(self, t0: float, t1: float) -> None:
        """Send the drawn lines' samples over the window around ``[t0, t1]``."""
        i0, i1 = window(self._t, t0, t1, _MARGIN)
        # one bucket per pixel column over the part of the window the trace covers (the margins reach beyond the
        # visible span, but not beyond the trace: the full view has one bucket per column of the frame)
        covered = float(self._t[i1 - 1] - self._t[i0]) if i1 > i0 else 0.0
        n_buckets = max(1, math.ceil((self.width - _FRAME) * covered / (t1 - t0))) if t1 > t0 else 1
        ys = {key: y for key, y in self._y.items() if y is not None}
        idx = m4_union(list(ys.values()), i0, i1, n_buckets)
        # float32 halves the message; at most 1e6 samples of 1 us, that is 0.12 sample of time resolution
        cols = {"t": self._t[idx].astype(np.float32)} | {f"{k}_y": y[idx].astype(np.float32) for k, y in ys.items()}
        self.source.data = cols

    def points_sent(self) -> int:
        """Points sent in the last update (the source's length times its lines)."""
        return len(self.source.data.get("t", ())) * (len(self.source.data) - 1)
