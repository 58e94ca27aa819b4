"""``gripforce app`` in a real browser (issue #17): headless Chromium driven through Playwright.

The server runs as ``gripforce app --port 0`` (a free loopback port, printed when it listens). The test moves the
k_w slider with the mouse and waits until every time plot has painted the new data, reads the metrics table and
compares it with ``gripforce simulate --json`` for the same setting (the reference: the CLI, a separate path from
the page through argparse and the scenario flags), types a value outside k_w's domain and compares the message
with the CLI's, downloads the exported TOML and loads it back, opens a sweep's case by clicking its heatmap and
compares the shown metrics with the sweep's ``results.parquet`` row, and saves screenshots into the test's
output directory (``tmp_path``).

Chromium is Debian's ``/usr/bin/chromium`` (``.ci/run`` installs it). Without it the test is skipped, unless
``GRIPFORCE_REQUIRE_BROWSER=1`` (set by ``.ci/run``), where a missing browser fails.
"""

from __future__ import annotations

import ast
import dataclasses
import json
import math
import os
import re
import statistics
import subprocess
import sys
import threading
from pathlib import Path

import pytest

from _cli import run

REQUIRED = os.environ.get("GRIPFORCE_REQUIRE_BROWSER") == "1"
if REQUIRED:  # CI: a missing piece is a failure, not a skip
    import bokeh  # noqa: F401
    import playwright.sync_api as playwright_api
else:
    pytest.importorskip("bokeh")
    playwright_api = pytest.importorskip("playwright.sync_api")

CHROMIUM = Path(os.environ.get("GRIPFORCE_CHROMIUM", "/usr/bin/chromium"))
FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
         "--disable-component-update", "--disable-sync", "--no-first-run"]
BUDGET_MS = 100.0  # issue #17: slider release to redrawn plot
SWEEP = ["--k-w", "200:2000:3", "--b-w", "50:500:3", "--controller", "vss-ao,pi", "--noise-std", "0.01",
         "--seed", "3", "--set", "protocol.identification_s=0.2", "--set", "protocol.force_phase_s=0.2"]

if not CHROMIUM.is_file():
    if REQUIRED:
        raise RuntimeError(f"GRIPFORCE_REQUIRE_BROWSER=1 but there is no {CHROMIUM} (apt-get install chromium)")
    pytest.skip(f"no {CHROMIUM} (apt-get install chromium chromium-driver)", allow_module_level=True)


class Server:
    """``gripforce app`` in a subprocess; ``url`` once it listens."""

    def __init__(self, *args: str) -> None:
        self.proc = subprocess.Popen([sys.executable, "-m", "gripforce.cli", "app", "--port", "0", *args],
                                     stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        self.lines: list[str] = []
        self.url = ""
        found = threading.Event()

        def read() -> None:
            assert self.proc.stdout is not None
            for line in self.proc.stdout:
                self.lines.append(line)
                m = re.search(r"serving (http://127\.0\.0\.1:\d+/)", line)
                if m:
                    self.url = m.group(1)
                    found.set()
            found.set()

        threading.Thread(target=read, daemon=True).start()
        found.wait(300)  # a first use compiles the kernel
        assert self.url, "".join(self.lines)

    def stop(self) -> None:
        self.proc.terminate()
        self.proc.wait(30)
        assert "Traceback" not in "".join(self.lines), "".join(self.lines)


@pytest.fixture(scope="module")
def browser(tmp_path_factory):
    profile = tmp_path_factory.mktemp("chromium-profile")  # a fresh --user-data-dir
    with playwright_api.sync_playwright() as pw:
        ctx = pw.chromium.launch_persistent_context(str(profile), executable_path=str(CHROMIUM), headless=True,
                                                    args=FLAGS, viewport={"width": 1500, "height": 1150},
                                                    accept_downloads=True)
        yield ctx
        ctx.close()


def _metrics(page) -> dict[str, float | str]:
    """The metrics table: exact values from the cells' ``data-value`` (termination as text)."""
    out: dict[str, float | str] = {}
    cells = page.locator(".gf-metrics-box td.gf-value[data-metric]")
    for i in range(cells.count()):
        c = cells.nth(i)
        key = c.get_attribute("data-metric")
        v = c.get_attribute("data-value")
        out[key] = c.inner_text() if v is None else float(v)
    return out


def _release(page, css: str, dx: float) -> float | None:
    """Drag the slider handle of ``css`` by ``dx`` pixels, release, wait for the redraw; its time [ms]."""
    n = page.evaluate("window.gf.history.length")
    box = page.locator(f"{css} .noUi-handle").bounding_box()
    x, y = box["x"] + box["width"] / 2, box["y"] + box["height"] / 2
    page.mouse.move(x, y)
    page.mouse.down()
    page.mouse.move(x + dx, y, steps=4)
    page.mouse.up()
    page.wait_for_function(f"window.gf.history.length > {n}", timeout=20000)
    return page.evaluate("window.gf.last.release_to_paint_ms")


def _wait_argv(page, flag: str, value: str) -> list[str]:
    """Wait until the exported command line holds ``flag value``; return it."""
    raw = ""
    for _ in range(200):
        raw = page.locator(".gf-command code.gf-argv").get_attribute("data-argv") or "[]"
        argv = ast.literal_eval(raw)
        if flag in argv and argv[argv.index(flag) + 1] == value:
            return argv
        page.wait_for_timeout(50)
    raise AssertionError(f"the command line never showed {flag} {value}: {raw}")


def _wait_argv_without(page, flag: str) -> list[str]:
    """Wait until the exported command line no longer holds ``flag``; return it."""
    raw = ""
    for _ in range(200):
        raw = page.locator(".gf-command code.gf-argv").get_attribute("data-argv") or "[]"
        argv = ast.literal_eval(raw)
        if flag not in argv:
            return argv
        page.wait_for_timeout(50)
    raise AssertionError(f"the command line kept {flag}: {raw}")


_RANGES_JS = """(names) => names.map((n) => {
  const r = Bokeh.documents[0].get_model_by_name(n).y_range;
  return [r.start, r.end];
})"""


def _fitted(*traces) -> tuple[float, float]:
    """The value axis fitted to the whole ``traces`` as the page sends them (float32; NaN is not drawn), 5 % beyond
    on either side."""
    import numpy as np

    lo = min(float(np.nanmin(np.asarray(y, dtype=np.float32))) for y in traces)
    hi = max(float(np.nanmax(np.asarray(y, dtype=np.float32))) for y in traces)
    pad = 0.05 * (hi - lo)
    return lo - pad, hi + pad


def _check_axes(page, scenario) -> None:
    """Each value axis fits its lines over the whole run (the visible window): checked against the traces of
    ``scenario`` simulated here, not against the page's own data. The measured force is drawn when noise makes it
    differ from the true one; the current on the hybrid plant."""
    from gripforce.simulate import simulate

    sig = simulate(scenario=scenario).signals
    force = [sig["y_true_N"], sig["y_ref_N"]] + ([sig["y_meas_N"]] if scenario.sensor.noise_std_N > 0.0 else [])
    names = ["gf-plot-force", "gf-plot-input", "gf-plot-sliding", "gf-plot-current"]
    ranges = page.evaluate(_RANGES_JS, names)
    expected = [_fitted(*force), _fitted(sig["u_V"]), _fitted(sig["s_N"]), _fitted(sig["current_A"])]
    for got, want in zip(ranges, expected, strict=True):
        assert got == pytest.approx(want, rel=1e-9, abs=1e-15), (ranges, expected)


def _same(a: float, b: float | None) -> bool:
    return (b is None and math.isnan(a)) or a == b


def test_live_view_in_chromium(browser, tmp_path):
    from gripforce.scenario import load_scenario

    server = Server()
    try:
        page = browser.new_page()
        errors: list[str] = []
        page.on("pageerror", lambda e: errors.append(str(e)))
        page.goto(server.url)
        page.locator(".gf-metrics-box td.gf-value[data-metric]").first.wait_for(timeout=60000)
        from gripforce.scenario import Scenario

        sc = Scenario()
        _check_axes(page, sc)  # the data that came with the page are fitted too, before any change
        # every section's controls come up when picked (the controller's gains, generated from its config)
        gains = [f.name for f in dataclasses.fields(sc.controller_config) if "lo" in f.metadata]
        page.locator(".gf-section-pick button", has_text="controller").click()
        for name in gains:
            page.locator(f".gf-field-controller-{sc.controller}-{name} input").wait_for(timeout=20000)
        page.locator(".gf-section-pick button", has_text="workpiece").click()
        k_css = ".gf-field-workpiece-k_w"
        page.locator(f"{k_css} .noUi-handle").wait_for()

        # slider: five releases, each timed from the pointer's release to the last time plot's paint
        times = [_release(page, k_css, dx) for dx in (40, -25, 30, -60, 20)]
        assert all(t is not None for t in times), times
        k_text = page.locator(f"{k_css} input").input_value()
        argv = _wait_argv(page, "--k-w", k_text)
        assert argv[:2] == ["gripforce", "simulate"]
        shown = _metrics(page)

        # the reference: the CLI with the same settings (the flags the page exports)
        r = run([*argv[1:], "--json"])
        assert r.rc == 0, r.err
        ref = json.loads(r.out)
        from gripforce.metrics import METRIC_NAMES

        assert set(METRIC_NAMES) | {"termination", "overshoot_abs_pct", "k_w", "b_w", "m_w"} == set(shown)
        # both overshoot rows state the CLI's convention in their tip
        tips = page.locator(".gf-metrics-box tr[title]")
        assert [tips.nth(i).get_attribute("title") for i in range(tips.count())] == [ref["overshoot_convention"]] * 2
        for key, v in shown.items():
            if v == "n/a":  # an estimate the run has not
                assert ref[key] is None, (key, ref[key])
            elif isinstance(v, str):
                assert v == ref[key], (key, v, ref[key])
            else:  # the JSON holds NaN as null
                assert _same(v, ref[key]), (key, v, ref[key])
        assert shown["termination"] == "completed"

        from gripforce.app.setting import scenario_of_argv

        _check_axes(page, scenario_of_argv(argv))

        # a value outside the domain: the CLI's message beside the field, the last result stays
        bad = run(["simulate", "--k-w", "-5", "--json"])
        assert bad.rc == 2
        message = bad.err.strip().split(": error: ", 1)[1]
        box = page.locator(f"{k_css} input")
        box.fill("-5")
        box.press("Enter")
        msg = page.locator(f"{k_css} .gf-message")
        playwright_api.expect(msg).to_have_text(message, timeout=10000)
        page.wait_for_timeout(300)
        assert _metrics(page) == shown
        page.screenshot(path=str(tmp_path / "app-bad-value.png"), full_page=True)
        box.fill(k_text)  # back to the last valid value
        box.press("Enter")

        # noise on: the measured force joins the force plot after the data (a message of its own), and the force
        # axis is fitted to it too
        page.locator(".gf-section-pick button", has_text="sensor").click()
        noise = page.locator(".gf-field-sensor-noise_std_N input")
        noise.fill("0.05")
        noise.press("Enter")
        noisy = _wait_argv(page, "--noise-std", "0.05")
        page.wait_for_timeout(500)
        _check_axes(page, scenario_of_argv(noisy))
        noise.fill("0")
        noise.press("Enter")
        argv = _wait_argv_without(page, "--noise-std")

        # export: the downloaded TOML loads back to the setting the command line describes
        with page.expect_download() as dl:
            page.locator(".gf-download button").click()
        path = tmp_path / dl.value.suggested_filename
        dl.value.save_as(path)
        assert load_scenario(str(path)) == scenario_of_argv(argv)
        page.screenshot(path=str(tmp_path / "app.png"), full_page=True)
        assert not errors, errors
    finally:
        server.stop()

    record = {"release_to_paint_ms": times, "median_ms": statistics.median(times), "best_ms": min(times),
              "load_average_1min": os.getloadavg()[0], "cpus": os.cpu_count()}
    (tmp_path / "redraw.json").write_text(json.dumps(record, indent=1) + "\n")
    print(f"\nslider release to redrawn plots: {record} (screenshots in {tmp_path})")
    assert max(times) < 2000.0, record  # a redraw that takes seconds is broken whatever the load
    # The 100 ms budget holds on an otherwise idle machine; a machine busier than its cores (other jobs running)
    # measures them, not the page: the times are then recorded (redraw.json) and not judged.
    # Since the second rework (no Nagle on the websocket, value axes fitted in the page, the first result replayed,
    # one toolbar) the medians were 70-89 ms from an idle start (load 0.8-1.6), against 103-134 ms before, run
    # alternately (docs/app.md).
    if os.getloadavg()[0] <= (os.cpu_count() or 1):
        assert statistics.median(times) <= BUDGET_MS, f"issue #17's {BUDGET_MS:g} ms budget: {record}"


def test_sweep_cell_opens_its_case(browser, tmp_path):
    import pandas as pd

    sweep_dir = tmp_path / "sweep"
    r = run(["sweep", *SWEEP, "--no-plots", "-q", "--out", str(sweep_dir)])
    assert r.rc == 0, r.err
    server = Server("--sweep", str(sweep_dir))
    try:
        page = browser.new_page()
        page.goto(server.url)
        page.locator(".gf-metrics-box td.gf-value[data-metric]").first.wait_for(timeout=60000)
        page.get_by_text("Robustness", exact=True).click()
        heat = page.locator(".gf-heatmaps canvas").first
        heat.wait_for(timeout=20000)
        page.screenshot(path=str(tmp_path / "app-robustness.png"), full_page=True)
        # the log axes' label formatter, run by the browser's JavaScript on known ticks
        from gripforce.app.robust import LOG_TICK_JS

        ticks = [0.05, 1.0, 20.0, 500.0, 1000.0, 2000.0, 50000.0, 1e6, 2e9]
        labels = page.evaluate("([code, ticks]) => ticks.map((t) => new Function('tick', code)(t))",
                               [LOG_TICK_JS, ticks])
        assert labels == ["0.05", "1", "20", "500", "1k", "2k", "50k", "1M", "2G"]
        box = heat.bounding_box()
        # the middle of the first panel's frame: the middle cell of the 3 x 3 grid
        page.mouse.click(box["x"] + box["width"] * 0.45, box["y"] + box["height"] * 0.5)
        origin = page.locator(".gf-origin span")
        origin.wait_for(timeout=20000)
        text = origin.inner_text()
        m = re.search(r"case (\d+) \(", text)
        assert m, text
        assert "reproduces the sweep's metrics bit for bit" in text, text
        page.wait_for_timeout(300)
        shown = _metrics(page)
        row = pd.read_parquet(sweep_dir / "results.parquet").set_index("case").loc[int(m.group(1))]
        assert shown["termination"] == row["termination"]
        assert shown["overshoot_pct"] == row["overshoot_pct"]
        assert shown["steady_state_error_N"] == row["steady_state_error_N"]
        page.screenshot(path=str(tmp_path / "app-case.png"), full_page=True)
    finally:
        server.stop()
