"""One browser session of ``gripforce app``: the controls, the live view, the export and the robustness view.

Every entry is checked on the server's event loop as a scenario file's value is; a refused one shows its
message beside its control and changes nothing else (the last valid result stays). An accepted one becomes
the setting and is run on the one simulation thread: the compiled engine releases the GIL, and a session with
runs still queued keeps only its newest, so dragging never builds a backlog. The result is drawn on the event
loop in one combined document change.
"""

from __future__ import annotations

import dataclasses
import html
import logging
import threading
import time
from concurrent.futures import Future, ThreadPoolExecutor
from functools import partial
from typing import Any

from bokeh.document import Document
from bokeh.events import DocumentReady
from bokeh.layouts import column, row
from bokeh.models import Button, ColumnDataSource, Div, InlineStyleSheet, RadioButtonGroup, Select, TabPanel, Tabs

from gripforce import registry
from gripforce.app.fields import Field, Section, apply_value, current_value, sections
from gripforce.app.plots import LivePlots, truth_html
from gripforce.app.robust import RobustView
from gripforce.app.run import LiveRun, check_size, run_setting
from gripforce.app.script import download_script, page_scripts
from gripforce.app.setting import EXPORT_NAME, Setting, command_text, simulate_argv
from gripforce.app.sweepview import SweepView, reproduction
from gripforce.app.widgets import FieldControl, css_name
from gripforce.display import METRIC_UNITS
from gripforce.errors import ConfigError, ParameterError
from gripforce.scenario import Scenario

__all__ = ["AppConfig", "Session", "metrics_html"]

log = logging.getLogger("gripforce.app")

_SIM = ThreadPoolExecutor(max_workers=1, thread_name_prefix="gripforce-sim")  # one run at a time, all sessions
_ERROR = {"color": "#b00020"}
_CONTROLS_W = 400
_PLOTS_W = 720
_SIDE_W = 360
_PICK_CSS = ".bk-btn { padding: 4px 4px; font-size: 12px; }"  # seven sections in the controls' width
_SLOTS = ("status", "truth", "metrics", "origin", "command", "toml")


@dataclasses.dataclass(frozen=True)
class AppConfig:
    """What every session starts from: the setting, the ``--config`` file (absolute path) and its scenario,
    and a sweep directory to load."""

    setting: Setting
    config: str | None = None
    base: Scenario = dataclasses.field(default_factory=Scenario)
    sweep: str | None = None


def metrics_html(run: LiveRun) -> str:
    """The metrics table; each value cell carries its exact value in ``data-value`` (``repr`` of the float).

    ``overshoot_abs_pct`` (on the absolute level) follows ``overshoot_pct`` (on the step increment), as in
    ``gripforce simulate --json``; the row's tip states the convention.
    """
    res = run.result
    summary = res.summary()  # the CLI's values: a grasp's two overshoots agree, the linear protocol's differ
    rows: list[tuple[str, str, str, float | None]] = [("termination", res.termination, "", None)]
    for name, value in res.metrics.items():
        rows.append((name, f"{value:.6g}", METRIC_UNITS.get(name, ""), value))
        if name == "overshoot_pct":
            a = float(summary["overshoot_abs_pct"])
            rows.append(("overshoot_abs_pct", f"{a:.6g}", "%", a))
    units = {"k_w": "N/m", "b_w": "N·s/m", "m_w": "kg"}
    for k, v in res.identified.items():
        rows.append((f"identified {k}", "n/a" if v is None else f"{v:.6g}", units[k], v))
    cells = []
    for name, text, unit, exact in rows:
        key = name.removeprefix("identified ")
        data = f' data-metric="{html.escape(key)}"' + (f' data-value="{exact!r}"' if exact is not None else "")
        tip = f" title='{html.escape(summary['overshoot_convention'])}'" if name.startswith("overshoot") else ""
        cells.append(f"<tr{tip}><td>{html.escape(name)}</td><td class='gf-value'{data} style='text-align:right'>"
                     f"{html.escape(text)}</td><td>{html.escape(unit)}</td></tr>")
    return ("<table class='gf-metrics' style='border-collapse:collapse;font-size:13px'>"
            "<tr><th align='left'>metric</th><th align='right'>value</th><th></th></tr>" + "".join(cells) + "</table>")


class Session:
    """The page of one browser session, built into ``doc``."""

    def __init__(self, doc: Document, cfg: AppConfig) -> None:
        self.doc = doc
        self.cfg = cfg
        self.setting = cfg.setting  # the last accepted setting (running or shown)
        self.shown: LiveRun | None = None
        self._pending: tuple[Setting, float, str | None] | None = None
        self._busy = False
        self._lock = threading.Lock()
        self._gen = 0
        self._sweep: SweepView | None = None
        self.controls: dict[str, FieldControl] = {}
        self._algo_msg: dict[str, Div] = {}
        self.plots = LivePlots(_PLOTS_W)
        self.title = Div(text="<b>gripforce app</b>", styles={"font-size": "16px"})
        # Texts that change with each result: filled in the page from `info` (see gripforce.app.script)
        self.info = ColumnDataSource(data={k: [""] for k in _SLOTS} | {"gen": [0], "toml_raw": [""]})
        mono = {"font-family": "monospace", "font-size": "12px", "overflow-wrap": "anywhere"}
        self.slots = {
            "status": Div(width=_PLOTS_W, height=40, css_classes=["gf-status"]),
            "truth": Div(width=_PLOTS_W, height=18, css_classes=["gf-truth-line"],
                         styles={"font-size": "12px", "color": "#555"}),
            "metrics": Div(width=_SIDE_W, height=300, css_classes=["gf-metrics-box"]),
            "origin": Div(width=_SIDE_W, height=36, css_classes=["gf-origin"], styles={"font-size": "12px"}),
            "command": Div(width=_SIDE_W, height=120, css_classes=["gf-command"], styles=mono),
            "toml": Div(width=_SIDE_W, height=300, css_classes=["gf-toml"],
                        styles={"overflow-y": "auto", "font-size": "11px", "border": "1px solid #ddd"}),
        }
        self.redraw = Div(width=_PLOTS_W, height=18, css_classes=["gf-redraw"], styles={"font-size": "12px"})
        on_load, on_info, on_data = page_scripts(self.info, self.slots, self.redraw, self.plots.source)
        self.info.js_on_change("data", on_info)
        self.plots.source.js_on_change("data", on_data)
        doc.js_on_event(DocumentReady, on_load)
        doc.js_on_event(DocumentReady, self.plots.fit)
        self.download = Button(label=f"Download {EXPORT_NAME}", width=_SIDE_W - 20, css_classes=["gf-download"])
        self.download.js_on_click(download_script(self.info, EXPORT_NAME))
        # The section picker and the one box that holds the picked section's controls. (A Tabs whose panel's
        # child is replaced later shows an empty panel in Bokeh 3.9; a column's children are replaced reliably.)
        self.section_pick = RadioButtonGroup(labels=[], active=0, width=_CONTROLS_W, css_classes=["gf-section-pick"],
                                             stylesheets=[InlineStyleSheet(css=_PICK_CSS)])
        self.section_box = column(children=[], width=_CONTROLS_W, css_classes=["gf-sections"])
        self._section_keys: list[tuple[str, tuple[str, ...]]] = []
        self._sections: tuple[Section, ...] = ()
        self._built: str | None = None
        self._build_sections()
        self.section_pick.on_change("active", lambda attr, old, new: self._fill(new))
        sl = self.slots
        side = column(Div(text="<b>metrics</b> (force phase)"), sl["metrics"], sl["origin"],
                      Div(text="<b>export</b>: the equivalent command line"), sl["command"], self.download,
                      sl["toml"], width=_SIDE_W)
        controls = column(self.section_pick, self.section_box, width=_CONTROLS_W)
        # the true values of the estimates, under the time plots
        live = row(controls, column(sl["status"], self.redraw, self.plots.grid, sl["truth"]), side)
        self.robust = RobustView(self.open_case, cfg.sweep)
        self.tabs = Tabs(tabs=[TabPanel(child=live, title="Live"), TabPanel(child=self.robust.layout,
                                                                            title="Robustness")])
        doc.title = "gripforce app"
        doc.add_root(column(self.title, self.tabs))
        self._request(self.setting, time.perf_counter(), None)

    # ------------------------------------------------------------------------------------------- controls
    def _build_sections(self) -> None:
        """Name one button per section (anew when the sections changed: another controller or estimator) and
        fill the box with the picked one's controls.

        Only the picked section has controls on the page. Every control is several elements of the page, and the
        browser's style and layout work grows with their number (with all sections built, each update of the page
        took several times longer).
        """
        secs = sections(self.setting.scenario)
        keys = [(s.key, tuple(f.path for f in s.fields)) for s in secs]
        if keys != self._section_keys:
            self._sections = secs
            self._section_keys = keys
            self._built = None
            labels = [s.key for s in secs]
            if list(self.section_pick.labels) != labels:
                active = min(self.section_pick.active or 0, len(secs) - 1)
                self.section_pick.update(labels=labels, active=active)
        self._fill(self.section_pick.active or 0)

    def _fill(self, index: int) -> None:
        """Put the controls of section ``index`` into the box (built anew: they show the current setting)."""
        key = self._section_keys[index][0]
        if self._built == key:
            return
        self.controls = {}
        self._algo_msg = {}
        self.section_box.children = [self._section(self._sections[index])]
        self._built = key

    def _section(self, sec: Section) -> Any:
        sc = self.setting.scenario
        items: list[Any] = [Div(text=html.escape(sec.title), width=_CONTROLS_W - 20,
                                styles={"font-size": "12px", "color": "#555"})]
        if sec.key in ("controller", "estimator"):
            names = list(registry.names(sec.key))
            pick = Select(title=sec.key, value=str(sec.algorithm), options=names, width=_CONTROLS_W - 20,
                          css_classes=[css_name(sec.key)])
            msg = Div(text="", visible=False, styles=_ERROR, width=_CONTROLS_W - 20, css_classes=["gf-message"])
            self._algo_msg[sec.key] = msg
            pick.on_change("value", partial(self._choose, sec.key))
            items += [pick, msg, Div(text=html.escape(registry.get(sec.key, str(sec.algorithm)).summary),
                                     width=_CONTROLS_W - 20, styles={"font-size": "12px"})]
        for fld in sec.fields:
            c = FieldControl(fld, current_value(sc, fld), self._entered, _CONTROLS_W)
            self.controls[fld.path] = c
            items.append(c.layout)
        return column(*items, width=_CONTROLS_W)

    def _entered(self, fld: Field, value: Any) -> None:
        """A value typed, slid, picked or ticked: check it, then run it or say why not."""
        t0 = time.perf_counter()
        ctl = self.controls.get(fld.path)
        try:
            new = self.setting.replace(apply_value(self.setting.scenario, fld.path, value))
            check_size(new)
        except (ParameterError, ConfigError) as exc:
            if ctl is not None:
                ctl.refused(str(exc))
            return
        if ctl is not None:
            ctl.accepted(current_value(new.scenario, fld))
        self._accept(new, t0, fld.path)

    def _choose(self, family: str, attr: str, old: str, name: str) -> None:
        """Another controller or estimator: its default configuration; the estimator stays where it can."""
        t0 = time.perf_counter()
        sc = self.setting.scenario
        msg = self._algo_msg[family]
        try:
            if family == "controller":
                est = sc.estimator
                if est == "none" and registry.get("controller", name).uses_estimator:
                    est = None  # the controller's default estimator
                new_sc = dataclasses.replace(sc, controller=name, controller_config=None, estimator=est,
                                             estimator_config=sc.estimator_config if est == sc.estimator else None)
            else:
                new_sc = dataclasses.replace(sc, estimator=name, estimator_config=None)
            new = self.setting.replace(new_sc)
            check_size(new)
        except (ParameterError, ConfigError) as exc:
            msg.update(text=str(exc), visible=True)
            return
        msg.update(text="", visible=False)
        self._accept(new, t0, family)

    def _accept(self, new: Setting, t0: float, source: str | None) -> None:
        old = self.setting.scenario
        self.setting = new
        self._build_sections()
        self._sync(old)
        self._request(new, t0, source)

    def _sync(self, old: Scenario) -> None:
        """Show the setting's values in the controls whose value changed (a refused entry elsewhere stays)."""
        sc = self.setting.scenario
        for c in self.controls.values():
            v = current_value(sc, c.field)
            try:
                changed = v != current_value(old, c.field)
            except AttributeError:  # a field of another controller or estimator: new controls
                changed = True
            if changed:
                c.show(v)

    def _publish(self, **texts: Any) -> None:
        """Send changed slot texts (and ``gen``) to the page in one event."""
        self.info.data = {**self.info.data, **{k: [v] for k, v in texts.items()}}

    def _export(self, st: Setting) -> dict[str, str]:
        """The export slots for setting ``st``: the command line and the scenario file."""
        text = st.toml()
        argv = simulate_argv(st.scenario, config=self.cfg.config, base=self.cfg.base)
        note = "" if st.portable else (f"<br><span style='color:#b26a00'>noise: this is the stream of sweep case "
                                       f"{st.case_index}; the file and the command run the scenario's own "
                                       f"stream</span>")
        hint = f"<br><span style='color:#555'>(with the downloaded {EXPORT_NAME})</span>" if EXPORT_NAME in argv \
            else ""
        command = (f"<code class='gf-argv' data-argv='{html.escape(repr(argv))}'>"
                   f"{html.escape(command_text(argv))}</code>{hint}{note}")
        return {"command": command, "toml": f"<pre style='margin:4px'>{html.escape(text)}</pre>", "toml_raw": text}

    # -------------------------------------------------------------------------------------------- running
    def _request(self, st: Setting, t0: float, source: str | None) -> None:
        with self._lock:
            self._pending = (st, t0, source)
            if self._busy:
                return
            self._busy = True
        self._submit()

    def _submit(self) -> None:
        with self._lock:
            item = self._pending
            self._pending = None
            if item is None:
                self._busy = False
                return
        st, t0, source = item
        self.doc.add_timeout_callback(partial(self._slow, self._gen, st), 400)
        fut = _SIM.submit(run_setting, st)
        fut.add_done_callback(lambda f: self.doc.add_next_tick_callback(partial(self._finished, f, st, t0, source)))

    def _finished(self, fut: Future, st: Setting, t0: float, source: str | None) -> None:
        try:
            self._draw(fut.result(), t0)
        except (ParameterError, ConfigError) as exc:
            self._refuse_run(source, str(exc))
        except Exception as exc:  # the server must not die on any input: say so and keep the last result
            log.exception("gripforce app: run failed")
            self._refuse_run(source, f"the run failed: {type(exc).__name__}: {exc}")
        finally:
            self._submit()

    def _slow(self, gen: int, st: Setting) -> None:
        if self._gen == gen and self._busy:
            sc = st.scenario
            self._publish(status=self._status_text(st, f"computing… (the first run of {sc.controller} with "
                                                       f"{sc.estimator} compiles its kernel: about 10 s, once)"))

    def _refuse_run(self, source: str | None, text: str) -> None:
        last = self.shown.setting if self.shown is not None else self.cfg.setting
        ctl = self.controls.get(source or "")
        if ctl is not None:
            ctl.refused(text)
        elif source in self._algo_msg:
            self._algo_msg[source].update(text=text, visible=True)
        else:
            self._publish(status=self._status_text(last, f"<span style='color:#b00020'>{html.escape(text)}</span>"))
        if self._pending is None and last != self.setting:
            old = self.setting.scenario
            self.setting = last
            self._build_sections()
            self._sync(old)

    def _status_text(self, st: Setting, extra: str = "") -> str:
        sc = st.scenario
        head = (f"<b>{html.escape(sc.controller)}</b> with estimator <b>{html.escape(str(sc.estimator))}</b>, "
                f"k_w = {sc.workpiece.k_w:g} N/m, b_w = {sc.workpiece.b_w:g} N·s/m, Ts = {sc.sample_period_s:g} s")
        return f"{head}<br>{extra}"

    def _draw(self, run: LiveRun, t0: float) -> None:
        st = run.setting
        self.shown = run
        origin = ""
        if st.origin and self._sweep is not None and st == self._sweep_setting:
            diff = reproduction(self._sweep, self._sweep_case, run.result.metrics, run.result.termination)
            origin = (f"<span class='gf-reproduced' style='color:#1b7a1b'>{html.escape(st.origin)}: "
                      "this run reproduces the sweep's metrics bit for bit</span>" if diff is None else
                      f"<span class='gf-not-reproduced' style='color:#b00020'>"
                      f"{html.escape(st.origin)}: differs from the sweep: {html.escape(diff)}</span>")
        elif st.origin:
            origin = f"from {html.escape(st.origin)}, changed"
        self._gen += 1
        # The plots leave first, in a message of their own: the texts (the export parses a command line) follow
        # on the next tick, so that their work does not delay the redraw.
        self.plots.show(run)
        n = len(run.result.time_s)
        server_ms = (time.perf_counter() - t0 - run.compute_s) * 1e3
        status = self._status_text(
            st, f"<span class='gf-compute'>engine {run.compute_s * 1e3:.1f} ms for {n} samples · "
                f"server {server_ms:.1f} ms · {self.plots.points_sent()} points sent</span>")
        self.doc.add_next_tick_callback(partial(self._texts, run, status, origin, self._gen))

    def _texts(self, run: LiveRun, status: str, origin: str, gen: int) -> None:
        """Publish the texts of the drawn run (unless a newer one was drawn meanwhile)."""
        if gen == self._gen:
            self._publish(status=status, truth=truth_html(run.estimates), metrics=metrics_html(run), origin=origin,
                          gen=gen, **self._export(run.setting))

    # ------------------------------------------------------------------------------------------ the sweep
    _sweep_setting: Setting | None = None
    _sweep_case = -1

    def open_case(self, view: SweepView, case: int) -> None:
        """Open case ``case`` of a sweep in the live view."""
        t0 = time.perf_counter()
        try:
            st = view.setting(case)
            check_size(st)
        except (ParameterError, ConfigError) as exc:
            self.robust.message.text = str(exc)
            return
        self._sweep, self._sweep_case, self._sweep_setting = view, case, st
        self.tabs.active = 0
        self._accept(st, t0, None)
