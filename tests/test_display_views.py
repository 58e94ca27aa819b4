"""The notebook views attached to every result class (issue #16 item 1) and the views of batches, identifications
from logs and calibrations (:mod:`gripforce.display.results`, :mod:`gripforce.display.logs`).

What is checked, and against what:
- each result's ``__repr__`` and ``_repr_html_`` are the :mod:`gripforce.display` views, and the repr is short
  (two lines; the dataclass repr it replaces printed every array, 4.5 kB for one run);
- every number in a table is the result's own number: parsed back and compared with the attribute, with the
  ``summary()`` entry, or with a statistic computed here with numpy from the raw arrays;
- the inline figure is a PNG (its signature), and without a figure there is no image.
"""

from __future__ import annotations

import re

import numpy as np
import pytest

from gripforce import display
from gripforce.calibration import calibrate, calibration_excitation
from gripforce.identify import from_log, identify
from gripforce.logs import Log
from gripforce.metrics import METRIC_NAMES
from gripforce.params import HARD, Workpiece
from gripforce.simulate import Protocol, Scenario, Sensor, SimulationConfig, simulate, simulate_batch
from gripforce.sweep import sweep
from test_display import SHORT, _image, _parse

WP = Workpiece(k_w=2345.0, b_w=432.0)


@pytest.fixture(scope="module")
def batch():
    # Two of the six stop at saturation (u_max 0.5 V for 10 ms): the statistics must leave them out.
    stop = SimulationConfig(u_max_V=0.5, saturation_limit_s=0.01)
    scs = [Scenario(protocol=SHORT, workpiece=w) for w in (HARD, WP, Workpiece(), HARD)]
    scs += [Scenario(protocol=SHORT, simulation=stop)] * 2
    return simulate_batch(scs, n_traces=1)


@pytest.fixture(scope="module")
def experiment():
    return identify(duration_s=0.5, noise_std_N=0.01, seed=2, workpiece=WP)


def _log(res, workpiece=None) -> Log:
    return Log.from_samples(u_V=res.signals["u_V"], force_N=res.signals["y_meas_N"],
                            sample_period_s=res.sample_period_s, workpiece=workpiece, gripper=res.scenario.gripper)


def _short_repr(obj, view) -> str:
    text = repr(obj)
    assert text == view(obj)
    assert len(text.split("\n")) == 2 and len(text) < 400, text
    return text


def test_every_result_class_uses_the_views(tmp_path, batch, experiment):
    run = simulate(scenario=Scenario(protocol=SHORT))
    _short_repr(run, display.simulation_repr)
    assert run._repr_html_() == display.simulation_html(run)
    _short_repr(batch, display.batch_repr)
    assert batch._repr_html_() == display.batch_html(batch)
    sw = sweep(Scenario(protocol=SHORT), controllers="vss", k_w=[500.0], b_w=[100.0], out=tmp_path / "sw")
    _short_repr(sw, display.sweep_repr)
    assert sw._repr_html_() == display.sweep_html(sw)
    _short_repr(experiment, display.identification_repr)
    assert experiment._repr_html_() == display.identification_html(experiment)
    li = from_log(_log(experiment, WP), bootstrap=0)
    _short_repr(li, display.log_identification_repr)
    assert li._repr_html_() == display.log_identification_html(li)


def test_sweep_repr_without_its_table(tmp_path):
    sw = sweep(Scenario(protocol=SHORT), controllers="vss", k_w=[500.0], b_w=[100.0], out=tmp_path / "sw")
    (tmp_path / "sw" / "results.parquet").unlink()
    from gripforce.sweep import SweepResult

    text = repr(SweepResult(sw.out_dir))  # the manifest alone: no exception from a repr
    assert text.split("\n")[1].startswith("  results table not readable")


def test_batch_views(batch):
    names = batch.termination_names()
    assert names.count("saturated") == 2  # the fixture's premise
    done = np.array([n == "completed" for n in names])
    lines = display.batch_repr(batch).split("\n")
    assert lines[0] == "BatchResult: 6 cases (completed 4, saturated 2), 1 trace kept"
    p = _parse(display.batch_html(batch))
    table = {r[0]: r[1:] for r in p.rows[1:]}
    for j, name in enumerate(METRIC_NAMES):
        v = batch.metrics[done, j]
        v = v[np.isfinite(v)]
        med, mx, unit, n = table[name]
        assert int(n) == v.size and unit == display.METRIC_UNITS[name]
        if v.size:
            assert float(med) == pytest.approx(np.median(v), rel=1e-3, abs=1e-12), name
            assert float(mx) == pytest.approx(v.max(), rel=1e-3, abs=1e-12), name
        else:
            assert med == mx == "n/a"
    os_med = float(re.search(r"overshoot ([0-9.e+-]+) /", lines[1]).group(1))
    assert os_med == pytest.approx(np.median(batch.metrics[done, METRIC_NAMES.index("overshoot_pct")]),
                                   rel=5e-3, abs=1e-12)
    assert _image(p)[:8] == b"\x89PNG\r\n\x1a\n"
    assert not _parse(display.batch_html(batch, figure=None)).imgs


def test_log_identification_views_with_the_truth(experiment):
    li = from_log(_log(experiment, WP), bootstrap=5)
    s = li.summary()
    lines = display.log_identification_repr(li).split("\n")
    assert lines[0].startswith("LogIdentification: estimator physical on ")
    assert lines[0].endswith(f": completed, within 1 % from t = {s['time_to_1pct_s']:g} s")
    k, se = (float(x) for x in re.search(r"k_w ([0-9.e+-]+) ± ([0-9.e+-]+) N/m", lines[1]).groups())
    assert k == pytest.approx(s["k_w"], rel=1e-5) and se == pytest.approx(s["k_w_stderr"], rel=0.05)
    p = _parse(display.log_identification_html(li))
    assert p.rows[0][1] == "estimate"
    table = {r[0]: r[1:] for r in p.rows[1:]}
    for name, unit in (("k_w", "N/m"), ("b_w", "N·s/m"), ("m_w", "kg")):
        value, stderr, true, rel = table[f"{name} [{unit}]"]
        assert float(value) == pytest.approx(s[name], rel=1e-5)
        assert float(stderr) == pytest.approx(s[f"{name}_stderr"], rel=5e-3)
        assert float(true) == getattr(WP, name)
        assert float(rel) == pytest.approx(abs(s[name] - getattr(WP, name)) / getattr(WP, name), rel=5e-3,
                                           abs=1e-12)
    assert table["pre-contact samples in the window"][0] == str(s["pre_contact_samples"])
    assert _image(p)[:4] == b"\x89PNG"


def test_log_identification_views_without_the_truth(experiment):
    # rls: canonical only, so the workpiece is recovered from theta-hat; the log names no workpiece
    li = from_log(_log(experiment), estimator="rls", bootstrap=0)
    s = li.summary()
    assert s["workpiece_true"] is None and s["k_w"] is None  # the premise
    lines = display.log_identification_repr(li).split("\n")
    assert lines[0].endswith(": completed, truth unknown")
    assert "±" not in lines[1] and lines[1].endswith("(recovered from θ̂)")  # no bootstrap, no standard error
    p = _parse(display.log_identification_html(li))
    assert p.rows[0][1] == "recovered from θ̂"
    value, stderr, true, rel = {r[0]: r[1:] for r in p.rows[1:]}["k_w [N/m]"]
    assert float(value) == pytest.approx(s["recovered_from_theta"]["k_w"], rel=1e-5)
    assert (stderr, true, rel) == ("n/a", "unknown", "n/a")


@pytest.fixture(scope="module")
def calibration():
    ts, duration = 1e-4, 1.0
    u = calibration_excitation(ts, duration)[0]
    sc = Scenario(workpiece=HARD, controller="vss", estimator="none",
                  protocol=Protocol(identification_s=duration, force_phase_s=0.0),
                  sensor=Sensor(noise_std_N=0.01, seed=3))
    tr = simulate_batch([sc], n_traces=1, excitation=u).traces[0]
    return calibrate([Log.from_samples(u_V=tr[:, 2], force_N=tr[:, 1], sample_period_s=ts, workpiece=HARD)])


def test_calibration_views(calibration):
    c = calibration
    assert c.converged  # the premise of the first line
    text = _short_repr(c, display.calibration_repr)
    first, second = text.split("\n")
    assert first == "CalibrationResult: 1 logs (1 contact), fitted M, B, K_u, k_s, b_s: converged"
    m, se = (float(x) for x in re.search(r"M = ([0-9.e+-]+) ± ([0-9.e+-]+) kg", second).groups())
    assert m == pytest.approx(c.values["M"], rel=1e-4) and se == pytest.approx(c.stderr["M"], rel=0.05)
    p = _parse(c._repr_html_())
    params = {r[0]: r[1:] for r in p.rows if r[0] in c.values}
    assert set(params) == set(c.values)
    for name, (value, stderr, rel, _unit) in params.items():
        assert float(value) == pytest.approx(c.values[name], rel=1e-5)
        assert float(stderr) == pytest.approx(c.stderr[name], rel=5e-3)
        assert float(rel) == pytest.approx(c.stderr[name] / c.values[name], rel=5e-3)
    (log_row,) = [r for r in p.rows if r[1] == "contact"]
    assert float(log_row[3].split(" ")[0]) == pytest.approx(c.logs[0]["residual_rms"], rel=5e-3)
    assert float(log_row[4]) == pytest.approx(c.logs[0]["whiteness"]["p_value"], rel=5e-3, abs=1e-12)
    assert _image(p)[:4] == b"\x89PNG"


@pytest.mark.parametrize("controller", ["pi", "vss"])
def test_simulation_view_shows_both_overshoots(controller):
    run = simulate(scenario=Scenario(protocol=SHORT, controller=controller))  # both overshoot (5 % and 0.3 %)
    table = {r[0]: r[1:] for r in _parse(display.simulation_html(run)).rows[1:]}
    # Reference: the spec's absolute-level overshoot from the raw trace, 100 max(0, max y - r) / r over the force
    # phase (y the true force, r the reference where the run ends).
    y = run.signals["y_true_N"][run.k_force:run.steps]
    r = float(run.signals["y_ref_N"][run.steps - 1])
    want = max(0.0, 100.0 * (float(np.max(y)) - r) / r)
    value, unit = table["overshoot_abs_pct (of the absolute level)"]
    assert unit == "%" and float(value) == pytest.approx(want, rel=1e-5, abs=1e-9)
    assert float(table["overshoot_pct"][0]) == pytest.approx(run.metrics["overshoot_pct"], rel=1e-5)
