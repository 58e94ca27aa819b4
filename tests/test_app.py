"""``gripforce app`` without a browser (issue #17): the controls as data, the export, the sweep view, the CLI.

References: the scenario's dataclasses and the registry (the controls must list exactly their fields), the
CLI (`gripforce simulate --json`, ``--set`` messages) as the independent path from flags to a run, a brute-force
M4 reduction written out here, the ISO 3 R20 series against ``10^(i/20)``, and a sweep's ``results.parquet``
(what ``gripforce sweep`` computed in its own batch).
"""

from __future__ import annotations

import dataclasses
import json
import math
import socket

import numpy as np
import pytest

from _cli import assert_usage_error, run
from gripforce import registry
from gripforce.app.decimate import m4_indices, window
from gripforce.app.fields import R20, apply_value, current_value, format_value, sections, slider_scale
from gripforce.app.run import run_setting
from gripforce.app.setting import EXPORT_NAME, Setting, scenario_of_argv, simulate_argv
from gripforce.errors import ParameterError
from gripforce.params import Params, check_value, param
from gripforce.scenario import Scenario, load_scenario

SHORT = {"identification_s": 0.05, "force_phase_s": 0.05}


def _short(sc: Scenario) -> Scenario:
    return dataclasses.replace(sc, protocol=dataclasses.replace(sc.protocol, **SHORT))


def _with_meta(obj) -> list[str]:
    """The init fields of ``obj`` that carry gripforce metadata (a kind, or a float domain)."""
    return [f.name for f in dataclasses.fields(obj) if f.init and ("kind" in f.metadata or "lo" in f.metadata)]


# ------------------------------------------------------------------------------------------------- controls
@pytest.mark.parametrize("controller", registry.names("controller"))
def test_sections_are_the_scenarios_dataclasses_and_the_registrys_configs(controller):
    sc = Scenario(controller=controller)
    got = {s.key: s for s in sections(sc)}
    configs = ("controller_config", "estimator_config")  # shown as the controller and estimator sections
    params = [f.name for f in dataclasses.fields(sc) if isinstance(getattr(sc, f.name), Params)
              and f.name not in configs]
    assert set(params) <= set(got)
    for name in params:
        assert [f.name for f in got[name].fields] == _with_meta(getattr(sc, name))
    assert got["controller"].algorithm == controller
    assert [f.name for f in got["controller"].fields] == _with_meta(sc.controller_config)
    assert all(f.path == f"controller.{controller}.{f.name}" for f in got["controller"].fields)
    if sc.estimator_config is None:
        assert got["estimator"].fields == ()
    else:
        assert [f.name for f in got["estimator"].fields] == _with_meta(sc.estimator_config)


@dataclasses.dataclass(frozen=True, kw_only=True)
class _Fixture(Params):
    """A section the page has never seen (as a new scenario section would add)."""

    section = "fixture"
    clamp_width_m: float = param(0.002, "m", lo=0.0, lo_open=False, hi=0.1, doc="width of the clamping fixture")


@dataclasses.dataclass(frozen=True, kw_only=True)
class _WithFixture(Scenario):
    fixture: _Fixture = dataclasses.field(default_factory=_Fixture)


def test_a_new_section_gets_controls_and_checks_without_editing_the_page():
    sc = _WithFixture()
    (fixture,) = [s for s in sections(sc) if s.key == "fixture"]
    (width,) = fixture.fields
    assert (width.path, width.unit, width.doc) == ("fixture.clamp_width_m", "m", "width of the clamping fixture")
    assert apply_value(sc, "fixture.clamp_width_m", 0.004).fixture.clamp_width_m == 0.004
    with pytest.raises(ParameterError) as exc:
        apply_value(sc, "fixture.clamp_width_m", 0.5)
    with pytest.raises(ParameterError) as ref:  # the dataclass's own check, as a scenario file meets it
        _Fixture(clamp_width_m=0.5)
    assert str(exc.value) == str(ref.value)


def test_the_grasp_section_gets_its_controls():
    """The real [grasp] section (issue #13) appears with its gap and approach speed, checked like the TOML."""
    from gripforce.scenario import Grasp

    sc = Scenario(grasp=Grasp())
    (grasp,) = [s for s in sections(sc) if s.key == "grasp"]
    paths = {f.path for f in grasp.fields}
    assert {"grasp.gap_m", "grasp.approach_speed_m_per_s"} <= paths
    with pytest.raises(ParameterError, match=r"grasp\.gap_m"):
        apply_value(sc, "grasp.gap_m", -1.0)


@pytest.mark.parametrize(("path", "cli_path", "text"), [
    ("workpiece.k_w", "workpiece.k_w", "-5.0"),
    ("workpiece.m_w", "workpiece.m_w", "1e9"),
    ("sensor.noise_std_N", "sensor.noise_std_N", "-1.0"),
    ("simulation.sample_period_s", "simulation.sample_period_s", "0.0"),
    ("controller.vss-ao.c", "controller.c", "-1.0"),
    ("estimator.physical.lambda1", "estimator.lambda1", "0.0"),
])
def test_a_refused_value_has_the_clis_message(path, cli_path, text):
    from gripforce.app.fields import field_of, parse_text

    sc = Scenario(controller="vss-ao")
    with pytest.raises(ParameterError) as exc:
        apply_value(sc, path, parse_text(field_of(sc, path), text))
    argv = ["simulate", "--controller", "vss-ao", "--set", f"{cli_path}={text}"]
    line = assert_usage_error(run(argv), cli_path.split(".")[-1])
    assert line == f"gripforce simulate: error: {exc.value}"


def test_r20_is_the_iso3_series():
    # ISO 3 R20: 10^(i/20) rounded to three figures, with the standard's few deviations of at most 1.3 %
    for i, text in enumerate(R20):
        assert abs(float(text) / 10 ** (i / 20) - 1.0) < 0.013, text


@pytest.mark.parametrize("controller", ["vss-ao", "pi"])
def test_every_slider_position_is_a_valid_value(controller):
    sc = Scenario(controller=controller)
    checked = 0
    for sec in sections(sc):
        for fld in sec.fields:
            v = current_value(sc, fld)
            scale = slider_scale(fld, v)
            if scale is None:
                continue
            for p in range(scale.start, scale.end + 1):
                x = scale.value(p)
                # inside the field's own domain, as the dataclasses check it (a cross-field rule, such as the
                # estimator's distinct lambdas, may still refuse a combination: the page then says so)
                assert check_value(fld.path, x, fld.meta) == x
                assert scale.position(x) == p
            pos = scale.position(v)
            assert pos is not None and abs(scale.value(pos) / v - 1.0) < 0.07  # the handle sits near the value
            checked += 1
    assert checked >= 10


def test_format_value_reads_back_exactly():
    rng = np.random.default_rng(1)
    for v in [*rng.standard_normal(200) * 10.0 ** rng.integers(-12, 12, 200), 500.0, 1e-6, 0.1, 0.0]:
        assert float(format_value(float(v))) == float(v)
    assert format_value(500.0) == "500" and format_value(True) == "true"


# ---------------------------------------------------------------------------------------------------- M4
def _m4_reference(y: np.ndarray, i0: int, i1: int, n_buckets: int) -> list[int]:
    """Per pixel column: the first and last finite samples and the first minimum and maximum (Jugel et al.)."""
    n = i1 - i0
    kept: list[int] = []
    for b in range(n_buckets):
        a, e = i0 + b * n // n_buckets, i0 + (b + 1) * n // n_buckets
        if e <= a:
            continue
        idx = [i for i in range(a, e) if math.isfinite(y[i])]
        if not idx:
            kept.append(a)
            continue
        seg = [y[i] for i in idx]
        chosen = {idx[0], idx[-1], idx[seg.index(min(seg))], idx[seg.index(max(seg))]}
        kept += sorted(chosen)
    return kept


def test_m4_keeps_what_each_pixel_column_shows():
    rng = np.random.default_rng(7)
    y = np.cumsum(rng.standard_normal(5003))
    y[100:140] = np.nan
    y[2000] = np.nan
    for i0, i1, nb in ((0, 5003, 37), (17, 4990, 300), (0, 5003, 1250), (100, 141, 5)):
        got = m4_indices(y, i0, i1, nb)
        if i1 - i0 <= 4 * nb:  # few samples per column: every one is sent
            assert got.tolist() == list(range(i0, i1))
        else:
            assert got.tolist() == _m4_reference(y, i0, i1, nb)


def test_lines_sharing_one_time_column_show_their_own_m4_picture():
    """The union of several traces' M4 samples: in every pixel column each trace, drawn through them, still enters
    at its first sample, leaves at its last and spans exactly its own minimum to maximum (brute force here)."""
    from gripforce.app.decimate import m4_union

    rng = np.random.default_rng(11)
    n = 6007
    # a random walk, a switching input, a step reference
    ys = [np.cumsum(rng.standard_normal(n)), np.sign(np.sin(np.arange(n) / 37.0)),
          np.repeat([4.0, 10.0], [2000, n - 2000])]
    for i0, i1, nb in ((0, n, 630), (120, 5000, 201)):
        got = m4_union(ys, i0, i1, nb)
        assert got.tolist() == sorted(set().union(*(_m4_reference(y, i0, i1, nb) for y in ys)))
        for y in ys:
            for b in range(nb):
                a, e = i0 + b * (i1 - i0) // nb, i0 + (b + 1) * (i1 - i0) // nb
                inside = got[(got >= a) & (got < e)]
                assert inside[0] == a and inside[-1] == e - 1
                assert y[inside].min() == y[a:e].min() and y[inside].max() == y[a:e].max()


def test_window_reaches_one_sample_beyond_the_margin():
    t = np.arange(1001) * 1e-3
    i0, i1 = window(t, 0.2, 0.4, margin=0.1)
    assert t[i0] < 0.2 - 0.02 <= t[i0 + 1] and t[i1 - 1] > 0.4 + 0.02 >= t[i1 - 2]


# ------------------------------------------------------------------------------------------------ export
def _cli_json(argv: list[str]) -> dict:
    r = run([*argv[1:], "--json"])
    assert r.rc == 0, r.err
    return json.loads(r.out)


def _same(a: float, b: float | None) -> bool:
    return (b is None and math.isnan(a)) or a == b


def _assert_same_run(page_run, cli: dict) -> None:
    assert page_run.result.termination == cli["termination"]
    for k, v in page_run.result.metrics.items():
        assert _same(v, cli[k]), (k, v, cli[k])


def test_flags_reproduce_the_setting():
    sc = _short(Scenario())
    sc = apply_value(sc, "workpiece.k_w", 2500.0)
    sc = apply_value(sc, "sensor.noise_std_N", 0.02)
    sc = apply_value(sc, "workpiece.b_w", 63.0)
    argv = simulate_argv(sc)
    assert argv[:2] == ["gripforce", "simulate"] and "--config" not in argv
    assert {"--k-w", "--b-w", "--noise-std", "--identification-s"} <= set(argv)
    _assert_same_run(run_setting(Setting(sc)), _cli_json(argv))


def test_a_gain_is_exported_through_the_scenario_file(tmp_path, monkeypatch):
    sc = apply_value(_short(Scenario(controller="vss-ao")), "controller.vss-ao.c", 31.5)
    st = Setting(sc)
    argv = simulate_argv(sc)
    assert argv == ["gripforce", "simulate", "--config", EXPORT_NAME]
    (tmp_path / EXPORT_NAME).write_text(st.toml())
    assert load_scenario(str(tmp_path / EXPORT_NAME)) == sc
    monkeypatch.chdir(tmp_path)
    assert scenario_of_argv(argv) == sc
    _assert_same_run(run_setting(st), _cli_json(argv))


# ------------------------------------------------------------------------------------------------- sweep
@pytest.fixture(scope="module")
def sweep_dir(tmp_path_factory):
    d = tmp_path_factory.mktemp("app-sweep") / "out"
    r = run(["sweep", "--k-w", "300:3000:2", "--b-w", "50:400:2", "--controller", "vss-ao,pi", "--noise-std",
             "0.01", "--seed", "5", "--set", "protocol.identification_s=0.05", "--set",
             "protocol.force_phase_s=0.05", "--no-plots", "-q", "--out", str(d)])
    assert r.rc == 0, r.err
    return d


def test_every_sweep_case_reruns_bit_for_bit(sweep_dir):
    from gripforce.app.sweepview import SweepView, reproduction

    view = SweepView(sweep_dir)
    assert view.controllers == ["vss-ao", "pi"]
    for case in view.df["case"]:
        st = view.setting(int(case))
        live = run_setting(st)
        assert reproduction(view, int(case), live.result.metrics, live.result.termination) is None, case


def test_heatmap_cells_are_the_results_rows(sweep_dir):
    import pandas as pd

    from gripforce.app.sweepview import SweepView

    view = SweepView(sweep_dir)
    df = pd.read_parquet(sweep_dir / "results.parquet")
    for ctrl in ("vss-ao", "pi"):
        p = view.panel(ctrl, "ripple_N")
        assert p.grid and p.value.shape == (2, 2)
        d = df[df["controller"] == ctrl]
        for i, b in enumerate(p.b):
            for j, k in enumerate(p.k):
                (row,) = d[(d["workpiece.k_w"] == k) & (d["workpiece.b_w"] == b)].itertuples()
                assert p.case[i, j] == row.case
                want = row.ripple_N if row.termination == "completed" else math.nan
                assert _same(p.value[i, j], want) or (math.isnan(want) and math.isnan(p.value[i, j]))


@pytest.mark.parametrize(("lo", "hi", "shown"), [
    (29.0, 866.0, [50, 100, 200, 500]),  # under two decades: 1-2-5
    (155.0, 5160.0, [200, 500, 1000, 2000, 5000]),
    (200.0, 2000.0, [200, 500, 1000, 2000]),  # the ends themselves are ticks
    (3.0, 2e4, [10, 100, 1000, 10000]),  # 1-2-5 would be 11 labels: decades
    (0.5, 2e6, [1, 100, 10000, 1000000]),  # seven decades: every second one
])
def test_heatmap_log_ticks_are_1_2_5_or_decades(lo, hi, shown):
    from gripforce.app.robust import log_ticks

    major, minor = log_ticks(lo, hi)
    assert [v for v in major if lo <= v <= hi] == shown
    assert min(major) < lo and max(major) > hi  # ticks beyond the data, for a pan or zoom out
    e = math.floor(math.log10(lo))
    want = [m * 10.0 ** e for m in range(1, 11)]
    assert [v for v in minor if want[0] * 0.999 <= v <= want[-1] * 1.001] == pytest.approx(want, rel=1e-12)


# --------------------------------------------------------------------------------------------------- CLI
def test_app_usage_errors_are_one_line(tmp_path):
    assert_usage_error(run(["app", "--port", "70000"]), "--port", "port")
    assert_usage_error(run(["app", "--port", "x"]), "--port", "port")
    assert_usage_error(run(["app", "--config", str(tmp_path / "missing.toml")]), "missing.toml")
    assert_usage_error(run(["app", "--sweep", str(tmp_path)]), "results.parquet", "manifest.json")


def test_a_port_in_use_is_a_usage_error():
    pytest.importorskip("bokeh")
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        port = s.getsockname()[1]
        line = assert_usage_error(run(["app", "--port", str(port)]), "--port")
    assert f"127.0.0.1:{port}" in line


@pytest.mark.parametrize("plant,shown", [("hybrid", True), ("linear", False)])
def test_the_current_is_drawn_when_the_plant_has_one(plant, shown):
    """The hybrid plant (the default) traces the armature current, algebraic with L_a = 0 (its values are checked
    against the closed form in test_hybrid_closed); the linear plant of spec §2 has none, and its plot hides."""
    from gripforce.app.plots import LivePlots
    from gripforce.app.run import run_setting
    from gripforce.app.setting import Setting
    from gripforce.simulate import Protocol, Scenario, SimulationConfig

    sc = Scenario(simulation=SimulationConfig(plant=plant), protocol=Protocol(identification_s=0.05,
                                                                              force_phase_s=0.05))
    run = run_setting(Setting(sc))
    assert ("current_A" in run.result.signals) is shown
    plots = LivePlots(800)
    plots.show(run)
    assert plots.current.visible is shown
