"""The page's own browser code: text that changes without re-laying out the page, the redraw timer, the download.

Bokeh lays out the whole page again whenever a ``Div`` changes (about 30 to 200 ms with this page's hundreds of
controls), so the texts that change with every result travel in one non-visual data source (``info``) and are
written into fixed-size ``Div`` s here; the ``Div`` model keeps the text, silently, for any later
render of it.

The timer starts when new plot data arrive (one message: all lines share one source). It notes the time, then
waits until every visible time plot has painted: the redraw time runs from the last release of a
slider handle (``pointerup`` after a ``pointerdown`` on a noUiSlider) to that paint. The result is kept in
``window.gf.last`` (and ``window.gf.history``) and shown on the page. Texts that arrive while plots are still to
paint are written in the frame after them, so that the plots' frame does not lay out the texts as well.

Once the first result is drawn, the page sets the plots' data again, unchanged and not sent, three times in idle
moments (``gf.warm``), so that the browser has compiled the code that applies and paints new data before the
first slider release.
"""

from __future__ import annotations

from collections.abc import Mapping

from bokeh.models import ColumnDataSource, CustomJS, Div

from gripforce.app.plots import TIME_PLOT_TAG

__all__ = ["download_script", "page_scripts"]

_WARM = 3  # replays of the first result (see gf.warm)

_SET = """
function gf_set(box, html) {
  if (box.text === html) return;
  box.setv({text: html}, {silent: true});  // no change event: no re-layout, no echo to the server
  const view = Bokeh.index.find_one(box);
  if (view != null && view.markup_el != null) view.markup_el.innerHTML = html;
}
"""

_INIT = _SET + """
const gf = window.gf || (window.gf = {release: null, dragging: false, pending: null, last: null, history: []});
if (!gf.listening) {
  gf.listening = true;
  // capture phase: the handle lives in a widget's shadow DOM, the composed path still names it
  document.addEventListener("pointerdown", (ev) => {
    gf.dragging = ev.composedPath().some((el) => el.classList != null && el.classList.contains("noUi-target"));
  }, true);
  document.addEventListener("pointerup", () => {
    if (gf.dragging) {
      gf.release = performance.now();
      gf.dragging = false;
    }
  }, true);
  gf.painted = (view) => {
    const p = gf.pending;
    if (p == null) return;
    p.left.delete(view.model.id);
    if (p.left.size > 0) return;
    const t = performance.now();
    const rec = {n: gf.history.length + 1, data_to_paint_ms: t - p.t_data,
                 release_to_paint_ms: p.t_release == null ? null : t - p.t_release};
    gf.last = rec;
    gf.history.push(rec);
    gf.pending = null;
    gf.start_warm();
    if (gf.texts) {  // texts that came with the data: in the next frame, so that the plots' frame has not their layout
      gf.texts = false;
      requestAnimationFrame(gf.apply);
    }
    gf_set(out, rec.release_to_paint_ms == null
      ? `<span class="gf-redraw-ms">redraw ${rec.data_to_paint_ms.toFixed(0)} ms after the data arrived</span>`
      : `<span class="gf-redraw-ms">slider release to redrawn plots: ${rec.release_to_paint_ms.toFixed(0)} ms</span>`);
  };
  gf.apply = () => {
    for (const [name, box] of Object.entries(slots)) gf_set(box, info.data[name][0]);
  };
  // Once the page has drawn its first result, the plots' data are set again, unchanged and not sent to the
  // server, a few times in idle moments: the browser then has compiled the code that applies and paints new
  // data before the first slider release (which took 20-40 ms longer than the later ones). A drag or an
  // update on its way stops it.
  gf.warm = (left) => {
    if (left <= 0 || gf.pending != null || gf.dragging) return;
    gf.replay = {...data.data};  // the data callbacks run later (Bokeh runs CustomJS asynchronously): known by identity
    data.setv({data: gf.replay}, {check_eq: false, sync: false});
    setTimeout(() => requestAnimationFrame(() => gf.warm(left - 1)), 30);
  };
  gf.start_warm = () => {
    if (gf.warmed || data.data.t == null || data.data.t.length === 0) return;
    gf.warmed = true;
    setTimeout(() => gf.warm(WARM), 100);
  };
}
"""

_ON_LOAD = _INIT + "gf.apply();\ngf.start_warm();\n"

_ON_INFO = _INIT + """
if (gf.pending != null) gf.texts = true;  // the plots of the same result are still to paint: after them
else gf.apply();
"""

_ON_DATA = _INIT + """
if (cb_obj.data === gf.replay) return;  // the page's own replay, not a result
const views = [...Bokeh.index.query((v) => v.model.tags != null && v.model.tags.includes(tag) && v.model.visible)];
for (const v of views) {
  if (v.__gf_timed) continue;
  v.__gf_timed = true;
  // wrap the paint of the plot's canvas: the moment its new data is drawn
  const name = typeof v._actual_paint === "function" ? "_actual_paint" : "paint";
  const paint = v[name].bind(v);
  v[name] = function () { paint(); gf.painted(v); };
}
gf.pending = views.length === 0 ? null
  : {t_data: performance.now(), t_release: gf.release, left: new Set(views.map((v) => v.model.id))};
gf.release = null;
"""

_DOWNLOAD = """
const blob = new Blob([info.data.toml_raw[0]], {type: "application/toml"});
const a = document.createElement("a");
a.href = URL.createObjectURL(blob);
a.download = name;
document.body.appendChild(a);
a.click();
a.remove();
setTimeout(() => URL.revokeObjectURL(a.href), 10000);
"""


def page_scripts(info: ColumnDataSource, slots: Mapping[str, Div], out: Div, data: ColumnDataSource
                 ) -> tuple[CustomJS, CustomJS, CustomJS]:
    """The callbacks for the document's load, for changes of ``info`` (they fill the ``slots``, each from the
    column of its name) and for changes of the plots' ``data`` (it times the redraw into ``out``)."""
    args = {"info": info, "slots": dict(slots), "out": out, "data": data, "WARM": _WARM}
    return (CustomJS(args=args, code=_ON_LOAD), CustomJS(args=args, code=_ON_INFO),
            CustomJS(args={**args, "tag": TIME_PLOT_TAG}, code=_ON_DATA))


def download_script(info: ColumnDataSource, name: str) -> CustomJS:
    """A click callback that saves ``info.data["toml_raw"][0]`` as the file ``name``."""
    return CustomJS(args={"info": info, "name": name}, code=_DOWNLOAD)
