"""Text and HTML views of simulations, batches, sweeps and identification experiments.

Each function reads only the public attributes of its result (:class:`~gripforce.sim.results.SimulationResult`,
:class:`~gripforce.sim.results.BatchResult`, :class:`~gripforce.sweep.SweepResult`,
:class:`~gripforce.identify.IdentificationResult`), so that the result classes can use them as ``__repr__`` and
``_repr_html_``. The ``*_repr`` texts are one or two lines: what ran, how it ended, the key metrics. The ``*_html``
views add a metrics table and a small inline figure (a PNG or SVG ``data:`` URI), or a note instead of the figure
when matplotlib is not installed. Importing this module does not import matplotlib, and nothing here changes
matplotlib's backend.
"""

from __future__ import annotations

import html
import math
from collections.abc import Mapping, Sequence
from typing import Any

from gripforce.display.figures import batch_figure, ident_figure, run_figure, sweep_figure

__all__ = [
    "METRIC_UNITS",
    "batch_html",
    "batch_repr",
    "identification_html",
    "identification_repr",
    "simulation_condition",
    "simulation_html",
    "simulation_repr",
    "sweep_condition",
    "sweep_html",
    "sweep_repr",
]

METRIC_UNITS = {
    "overshoot_pct": "%",
    "rise_time_s": "s",
    "settling_time_s": "s",
    "steady_state_error_N": "N",
    "ripple_N": "N",
    "u_hf_rms_V": "V",
    "u_tv_V_per_s": "V/s",
    "u_reversals_per_s": "1/s",
    "u_max_abs_V": "V",
}
"""Unit of each metric of :data:`gripforce.metrics.METRIC_NAMES` (spec §7)."""
_SUMMARY_METRICS = ("overshoot_pct", "settling_time_s", "ripple_N", "u_hf_rms_V", "ident_err_pct")
_SUMMARY_UNITS = {**METRIC_UNITS, "ident_err_pct": "%"}


def _num(v: Any, digits: int = 4) -> str:
    """A number to ``digits`` significant digits; ``n/a`` for None, NaN or inf."""
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "n/a"
    return f"{float(v):.{digits}g}"


def _values(vals: Sequence[float], unit: str, scale: float = 1.0) -> str:
    vs = sorted({float(v) * scale for v in vals})
    text = ", ".join(f"{v:g}" for v in vs[:4]) + (", …" if len(vs) > 4 else "")
    return f"{text} {unit}" if len(vs) == 1 else f"{{{text}}} {unit}"


# ------------------------------------------------------------------------------------------- conditions
def simulation_condition(result: Any) -> str:
    """Protocol, sample period and sensor noise of a run (or identification experiment), in one line."""
    sc = result.scenario
    p = sc.protocol
    ident = f"after {p.identification_s:g} s of open-loop identification" if p.identification_s > 0 else "at t = 0"
    return (f"{p.force_N:g} N {p.reference} {ident}; Ts = {sc.sample_period_s * 1e3:g} ms; "
            f"sensor noise σ = {sc.sensor.noise_std_N:g} N")


def sweep_condition(df: Any = None, identity: Mapping[str, Any] | None = None) -> str:
    """The condition of a sweep in one line: noise, Ts, gripper, protocol, sampling plan and seed.

    ``identity`` is the manifest's ``"sweep"`` object (:meth:`gripforce.sweep.SweepSpec.identity`); without it
    only noise and Ts are given, read from the columns of the results table ``df``. An axis over noise or Ts
    shows as the set of its values.
    """
    if identity is None:
        if df is None:
            raise ValueError("sweep_condition needs the results table or the sweep identity")
        return (f"sensor noise σ = {_values(df['sensor.noise_std_N'].tolist(), 'N')}; "
                f"Ts = {_values(df['simulation.sample_period_s'].tolist(), 'ms', 1e3)}")
    sc = identity.get("scenario", {})
    axes = identity.get("axes", {})
    noise = axes.get("sensor.noise_std_N") or [sc.get("sensor", {}).get("noise_std_N", 0.0)]
    ts = axes.get("simulation.sample_period_s") or [sc.get("simulation", {}).get("sample_period_s", math.nan)]
    parts = [f"sensor noise σ = {_values(noise, 'N')}", f"Ts = {_values(ts, 'ms', 1e3)}"]
    u = float(identity.get("gripper_uncertainty") or 0.0)
    if u > 0:
        parts.append(f"plant gripper ±{u * 100:g} % (k_s, b_s, m_r, b_r, J_m, R_a, k_t), model nominal")
    elif sc.get("model_gripper"):
        parts.append("model gripper differs from the plant's")
    else:
        parts.append("nominal gripper")
    p = sc.get("protocol")
    if p:
        ident = f"after {p['identification_s']:g} s identification" if p["identification_s"] > 0 else "at t = 0"
        parts.append(f"{p['force_N']:g} N {p['reference']} {ident}")
    mc = int(identity.get("monte_carlo") or 0)
    if mc:
        box = identity.get("box") or {}
        plan = f"Monte Carlo: {mc} workpieces log-uniform"
        if box:
            plan += (f" over k_w {box['k_w_min']:g}–{box['k_w_max']:g} N/m, "
                     f"b_w {box['b_w_min']:g}–{box['b_w_max']:g} N·s/m")
        parts.append(plan)
    elif "workpiece.k_w" in axes and "workpiece.b_w" in axes:
        parts.append(f"{len(axes['workpiece.k_w'])} × {len(axes['workpiece.b_w'])} grid")
    others = [f"{k} ({len(v)} values)" for k, v in axes.items() if k not in ("workpiece.k_w", "workpiece.b_w")]
    if others:
        parts.append("heatmap cells: the worst over " + ", ".join(others))
    if mc or u > 0 or any(float(v) > 0 for v in noise):
        parts.append(f"seed {identity.get('seed', 0)}")
    return "; ".join(parts)


# ---------------------------------------------------------------------------------------------- text
def simulation_repr(result: Any) -> str:
    """Two lines: controller, estimator, workpiece, condition and termination; then the key metrics."""
    sc = result.scenario
    w = sc.workpiece
    m = result.metrics
    first = (f"SimulationResult: {sc.controller} (estimator {sc.estimator}) on k_w = {w.k_w:g} N/m, "
             f"b_w = {w.b_w:g} N·s/m; Ts = {sc.sample_period_s * 1e3:g} ms, noise σ = {sc.sensor.noise_std_N:g} N: "
             f"{result.termination}")
    second = (f"  overshoot {_num(m['overshoot_pct'])} % (of the step increment), "
              f"2 % settling {_num(m['settling_time_s'])} s, ripple {_num(m['ripple_N'])} N, "
              f"u RMS above 50 Hz {_num(m['u_hf_rms_V'])} V")
    return f"{first}\n{second}"


def _batch_stats(result: Any) -> tuple[dict[str, int], list[tuple[str, float, float, int]]]:
    """Termination counts, and per metric its median and maximum over the completed cases (with their count)."""
    import numpy as np

    from gripforce.metrics import METRIC_NAMES

    names = result.termination_names()
    counts = {n: names.count(n) for n in dict.fromkeys(names)}
    done = np.array([n == "completed" for n in names], dtype=bool)
    stats = []
    for j, name in enumerate(METRIC_NAMES):
        v = np.asarray(result.metrics[done, j], dtype=float)
        v = v[np.isfinite(v)]
        stats.append((name, float(np.median(v)) if v.size else math.nan, float(v.max()) if v.size else math.nan,
                      int(v.size)))
    return counts, stats


def _traces(result: Any) -> str:
    n = int(result.traces.shape[0])
    return f"{n} trace" + ("" if n == 1 else "s")


def batch_repr(result: Any) -> str:
    """Two lines: cases, terminations and traces kept; then median and worst of the key metrics."""
    counts, stats = _batch_stats(result)
    st = {name: (p50, mx) for name, p50, mx, _ in stats}
    ends = ", ".join(f"{k} {v}" for k, v in counts.items())
    first = f"BatchResult: {len(result.termination_names())} cases ({ends}), {_traces(result)} kept"

    def pair(name: str) -> str:
        return f"{_num(st[name][0], 3)} / {_num(st[name][1], 3)}"

    second = (f"  completed cases, median / max: overshoot {pair('overshoot_pct')} % (of the step increment), "
              f"2 % settling {pair('settling_time_s')} s, ripple {pair('ripple_N')} N")
    return f"{first}\n{second}"


def _completed(df: Any) -> str:
    parts = []
    for c, d in df.groupby("controller", sort=False):
        n_done = int((d["termination"] == "completed").sum())
        parts.append(f"{c} {n_done}/{len(d)}")
    return "completed: " + ", ".join(parts)


def _short_condition(identity: Mapping[str, Any]) -> str:
    """Plan, noise, Ts and gripper uncertainty of a sweep, briefly (the repr's share of :func:`sweep_condition`)."""
    sc = identity.get("scenario", {})
    axes = identity.get("axes", {})
    mc = int(identity.get("monte_carlo") or 0)
    if mc:
        plan = f"Monte Carlo {mc}"
    elif "workpiece.k_w" in axes and "workpiece.b_w" in axes:
        plan = f"{len(axes['workpiece.k_w'])} × {len(axes['workpiece.b_w'])} grid"
    else:
        plan = "grid over " + ", ".join(axes) if axes else "one case each"
    noise = axes.get("sensor.noise_std_N") or [sc.get("sensor", {}).get("noise_std_N", 0.0)]
    ts = axes.get("simulation.sample_period_s") or [sc.get("simulation", {}).get("sample_period_s", math.nan)]
    u = float(identity.get("gripper_uncertainty") or 0.0)
    grip = f", gripper ±{u * 100:g} %" if u > 0 else ""
    return f"{plan}, noise σ = {_values(noise, 'N')}, Ts = {_values(ts, 'ms', 1e3)}{grip}"


def sweep_repr(result: Any) -> str:
    """Two lines: cases, controllers, condition, status and directory; then the completed count per controller."""
    man = result.manifest
    ident = man.get("sweep")
    n = man.get("n_cases", "?")
    ctrls = ", ".join(man.get("cases_per_controller", {}) or (ident or {}).get("controllers", []))
    cond = _short_condition(ident) if ident else ""
    where = f" in {result.out_dir}" if result.out_dir is not None else " (in memory)"
    first = f"SweepResult: {n} cases of {ctrls} ({cond}): {man.get('status', 'unknown')}{where}"
    try:
        done = _completed(result.to_dataframe())
    except OSError as exc:  # a sweep directory without its table (still running, or moved): say so, never raise
        done = f"results table not readable ({exc.strerror or exc})"
    return f"{first}\n  {done}"


def identification_repr(result: Any) -> str:
    """Two lines: estimator, excitation, condition, termination and convergence; then the estimates."""
    s = result.summary()
    t1 = s["time_to_1pct_s"]
    conv = f"within 1 % from t = {t1:g} s" if s["converged"] else "not converged"
    first = (f"IdentificationResult: estimator {s['estimator']}, {s['excitation']} for {s['duration_s']:g} s, "
             f"noise σ = {s['noise_std_N']:g} N: {s['termination']}, {conv}")
    wt = s["workpiece_true"]
    est = s if s["k_w"] is not None else s.get("recovered_from_theta") or {}
    how = "" if s["k_w"] is not None else " (recovered from θ̂)"
    second = (f"  k_w {_num(est.get('k_w'), 6)} N/m (true {wt['k_w']:g}), b_w {_num(est.get('b_w'), 6)} N·s/m "
              f"(true {wt['b_w']:g}){how}; max θ relative error {_num(s['theta_rel_error'], 3)}")
    return f"{first}\n{second}"


# ---------------------------------------------------------------------------------------------- HTML
def _table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> str:
    head = "".join(f"<th style='text-align:left;padding:1px 8px'>{html.escape(h)}</th>" for h in header)
    body = "".join("<tr>" + "".join(f"<td style='padding:1px 8px'>{html.escape(str(c))}</td>" for c in r) + "</tr>"
                   for r in rows)
    return f"<table style='border-collapse:collapse;font-size:90%'><tr>{head}</tr>{body}</table>"


def _figure_html(make: Any, figure: str | None, alt: str) -> str:
    """``<img>`` with the figure ``make()`` returns as a data URI; a note if matplotlib is missing."""
    if figure is None:
        return ""
    try:
        from gripforce.plotting._common import figure_data_uri
    except ImportError:
        return "<p style='font-size:85%'><i>(inline figure needs matplotlib)</i></p>"
    uri = figure_data_uri(make(), format=figure, dpi=96.0)
    return f"<img src='{uri}' alt='{html.escape(alt, quote=True)}' style='max-width:100%'>"


def _box(title: str, table: str, fig: str) -> str:
    return (f"<div class='gripforce-result'><p style='margin:2px 0'>{title}</p>"
            f"<div style='display:flex;flex-wrap:wrap;gap:12px;align-items:flex-start'>{table}{fig}</div></div>")


def simulation_html(result: Any, *, figure: str | None = "png") -> str:
    """HTML view of a run: a header, the metrics and the identified workpiece, and force and input over time.

    ``figure`` is ``"png"``, ``"svg"`` or None (no figure).
    """
    from gripforce.metrics import METRIC_NAMES

    sc = result.scenario
    w = sc.workpiece
    title = (f"<b>SimulationResult</b>: {html.escape(sc.controller)} (estimator {html.escape(str(sc.estimator))}) "
             f"on k_w = {w.k_w:g} N/m, b_w = {w.b_w:g} N·s/m, m_w = {w.m_w:g} kg; "
             f"{html.escape(simulation_condition(result))}: <b>{html.escape(result.termination)}</b> "
             f"after {result.steps} steps")
    rows = [(k, _num(result.metrics[k], 6), METRIC_UNITS.get(k, "")) for k in METRIC_NAMES]
    # the spec's convention beside step_info's (the relation is in SimulationResult.overshoot_abs_pct)
    rows.append(("overshoot_abs_pct (of the absolute level)", _num(result.overshoot_abs_pct, 6), "%"))
    units = {"k_w": "N/m", "b_w": "N·s/m", "m_w": "kg"}
    rows += [(f"identified {k}", _num(v, 6), units[k]) for k, v in result.identified.items() if v is not None]
    table = _table(("metric (force phase; overshoot of the step increment)", "value", "unit"), rows)
    return _box(title, table, _figure_html(lambda: run_figure(result), figure, "force and input"))


def batch_html(result: Any, *, figure: str | None = "png") -> str:
    """HTML view of a batch: terminations, the median and maximum of every metric over the completed cases, and
    the distribution of the overshoot."""
    counts, stats = _batch_stats(result)
    ends = ", ".join(f"{html.escape(k)} {v}" for k, v in counts.items())
    title = f"<b>BatchResult</b>: {len(result.termination_names())} cases ({ends}), {_traces(result)} kept"
    rows = [(name, _num(p50, 4), _num(mx, 4), METRIC_UNITS.get(name, ""), str(n)) for name, p50, mx, n in stats]
    table = _table(("metric (completed cases; overshoot of the step increment)", "median", "max", "unit", "cases"),
                   rows)
    return _box(title, table, _figure_html(lambda: batch_figure(result), figure, "overshoot per case"))


def sweep_html(result: Any, *, figure: str | None = "png") -> str:
    """HTML view of a sweep: a header with the condition, per-controller statistics, and the overshoot of every
    case per controller."""
    man = result.manifest
    df = result.to_dataframe()
    ident = man.get("sweep")
    cond = sweep_condition(df, ident)
    where = html.escape(str(result.out_dir)) if result.out_dir is not None else "in memory"
    title = (f"<b>SweepResult</b>: {len(df)} cases; {html.escape(cond)}: <b>{html.escape(str(man.get('status')))}"
             f"</b> ({where})")
    summ = result.summary()
    rows = []
    for c, e in summ["controllers"].items():
        term = ", ".join(f"{k} {v}" for k, v in e["terminations"].items() if k != "completed")
        row = [c, f"{e['completed']}/{e['cases']}" + (f" ({term})" if term else "")]
        for name in _SUMMARY_METRICS:
            m = e["metrics"].get(name)
            row.append("n/a" if m is None else f"{_num(m['p50'], 3)} / {_num(m['max'], 3)}")
        rows.append(row)
    header = ["controller", "completed", *(f"{n} p50 / max [{_SUMMARY_UNITS[n]}]" for n in _SUMMARY_METRICS)]
    return _box(title, _table(header, rows),
                _figure_html(lambda: sweep_figure(df), figure, "overshoot per case"))


def identification_html(result: Any, *, figure: str | None = "png") -> str:
    """HTML view of an identification run: the report (estimates against the truth) and the k_w, b_w errors
    over time."""
    s = result.summary()
    t1 = s["time_to_1pct_s"]
    conv = f"within 1 % from t = {t1:g} s" if s["converged"] else "not converged"
    title = (f"<b>IdentificationResult</b>: estimator {html.escape(s['estimator'])}, "
             f"{html.escape(s['excitation'])} excitation for {s['duration_s']:g} s, "
             f"noise σ = {s['noise_std_N']:g} N, Ts = {s['sample_period_s'] * 1e3:g} ms: "
             f"<b>{html.escape(s['termination'])}</b>, {conv}")
    wt = s["workpiece_true"]
    est = s if s["k_w"] is not None else s.get("recovered_from_theta") or {}
    how = "estimate" if s["k_w"] is not None else "recovered from θ̂"
    rows = []
    for k, unit in (("k_w", "N/m"), ("b_w", "N·s/m"), ("m_w", "kg")):
        v = est.get(k)
        rel = None if v is None or not math.isfinite(v) else abs(v - wt[k]) / wt[k]
        rows.append((f"{k} [{unit}]", _num(v, 6), f"{wt[k]:g}", _num(rel, 3)))
    rows.append(("max θ_i relative error", "", "", _num(s["theta_rel_error"], 3)))
    rows.append(("e1 RMS, first / last 10 % [N]",
                 f"{_num(s['e1_rms_first_10pct_N'], 3)} / {_num(s['e1_rms_last_10pct_N'], 3)}", "", ""))
    table = _table(("quantity", how, "true", "relative error"), rows)
    return _box(title, table, _figure_html(lambda: ident_figure(result), figure, "identification errors"))
