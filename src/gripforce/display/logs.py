"""Text and HTML views of what is computed from recorded logs: identifications and gripper calibrations.

The results are :class:`~gripforce.identify.LogIdentification` (:func:`gripforce.identify.from_log`) and
:class:`~gripforce.calibration.CalibrationResult` (:func:`gripforce.calibration.calibrate`). As in
:mod:`gripforce.display.results`, each view reads only the result's public attributes and its ``summary()``.
"""

from __future__ import annotations

import html
import math
from typing import Any

from gripforce.display.figures import calibration_figure, log_ident_figure
from gripforce.display.results import _box, _figure_html, _num, _table

__all__ = ["calibration_html", "calibration_repr", "log_identification_html", "log_identification_repr"]

_WP_UNITS = (("k_w", "N/m"), ("b_w", "N·s/m"), ("m_w", "kg"))
_LUMPED_UNITS = {"M": "kg", "B": "N·s/m", "K_u": "N/V", "k_s": "N/m", "b_s": "N·s/m", "L_a": "H"}


# ------------------------------------------------------------------------------------- log identification
def _log_estimates(s: dict[str, Any]) -> tuple[dict[str, Any], str]:
    """The workpiece estimate of a log report (the estimator's own, or recovered from theta-hat) and how."""
    if s["k_w"] is not None:
        return s, "estimate"
    return s.get("recovered_from_theta") or {}, "recovered from θ̂"


def _log_convergence(s: dict[str, Any]) -> str:
    if s["converged"] is None:
        return "truth unknown"
    return f"within 1 % from t = {s['time_to_1pct_s']:g} s" if s["converged"] else "not converged"


def log_identification_repr(result: Any) -> str:
    """Two lines: estimator, log, window, noise, termination and convergence; then the estimates with their
    standard errors."""
    s = result.summary()
    w0, w1 = s["window_s"]
    noise = "n/a" if s["noise_std_N"] is None else f"{s['noise_std_N']:.3g}"
    first = (f"LogIdentification: estimator {s['estimator']} on {s['source']}, {w0:g}–{w1:g} s at "
             f"Ts = {s['sample_period_s'] * 1e3:g} ms, noise σ ≈ {noise} N (estimated): {s['termination']}, "
             f"{_log_convergence(s)}")
    est, how = _log_estimates(s)
    parts = []
    for k, unit in _WP_UNITS[:2]:
        se = s.get(f"{k}_stderr")
        parts.append(f"{k} {_num(est.get(k), 6)}" + (f" ± {_num(se, 2)}" if se is not None else "") + f" {unit}")
    second = "  " + ", ".join(parts)
    if any(s.get(f"{k}_stderr") is not None for k, _ in _WP_UNITS[:2]):
        second += " (± 1 standard error, parametric bootstrap)"
    if how != "estimate":
        second += f" ({how})"
    if s["pinned_at_box_edge"]:
        second += "; at the box edge: " + ", ".join(s["pinned_at_box_edge"])
    return f"{first}\n{second}"


def log_identification_html(result: Any, *, figure: str | None = "png") -> str:
    """HTML view of an identification from a log: the estimates with standard errors (and errors against the
    truth when the log names it), the flags, and the estimates' convergence over time."""
    s = result.summary()
    w0, w1 = s["window_s"]
    noise = "n/a" if s["noise_std_N"] is None else f"{s['noise_std_N']:.3g}"
    title = (f"<b>LogIdentification</b>: estimator {html.escape(s['estimator'])} on {html.escape(str(s['source']))}"
             f", window {w0:g}–{w1:g} s, Ts = {s['sample_period_s'] * 1e3:g} ms, sensor noise σ ≈ {noise} N "
             f"(estimated from the log): <b>{html.escape(s['termination'])}</b>, {_log_convergence(s)}")
    est, how = _log_estimates(s)
    truth = s["workpiece_true"] or {}
    rows = []
    for k, unit in _WP_UNITS:
        v, t = est.get(k), truth.get(k)
        rel = None if v is None or t is None or not math.isfinite(v) else abs(v - t) / t
        rows.append((f"{k} [{unit}]", _num(v, 6), _num(s.get(f"{k}_stderr"), 3),
                     "unknown" if t is None else f"{t:g}", _num(rel, 3)))
    rows.append(("at the box edge", ", ".join(s["pinned_at_box_edge"]) or "none", "", "", ""))
    rows.append(("pre-contact samples in the window", str(s["pre_contact_samples"]), "", "", ""))
    rows.append(("e1 RMS, first / last 10 % [N]",
                 f"{_num(s['e1_rms_first_10pct_N'], 3)} / {_num(s['e1_rms_last_10pct_N'], 3)}", "", "", ""))
    table = _table(("quantity", how, "std. error (bootstrap)", "true", "relative error"), rows)
    return _box(title, table, _figure_html(lambda: log_ident_figure(result), figure, "convergence of k_w, b_w"))


# -------------------------------------------------------------------------------------------- calibration
def _calibration_state(result: Any) -> str:
    return "converged" if result.converged else f"not converged ({result.converged_reason})"


def _logs_line(result: Any) -> str:
    kinds = [entry["kind"] for entry in result.logs]
    return ", ".join(f"{kinds.count(k)} {k}" for k in dict.fromkeys(kinds))


def calibration_repr(result: Any) -> str:
    """Two lines: logs, fitted and held parameters, convergence; then the values with standard errors and the
    residuals."""
    held = f"; held {', '.join(result.held)}" if result.held else ""
    first = (f"CalibrationResult: {len(result.logs)} logs ({_logs_line(result)}), fitted {', '.join(result.fitted)}"
             f"{held}: {_calibration_state(result)}")
    parts = []
    for n, v in result.values.items():
        se = result.stderr[n]
        parts.append(f"{n} = {v:.5g}" + (f" ± {se:.2g}" if se is not None else " (held)") + f" {_LUMPED_UNITS[n]}")
    res = [f"{_num(r, 3)} {u}" for r, u in ((result.residual_rms_N, "N"), (result.residual_rms_m, "m"))
           if r is not None]
    white = "white" if result.white else "correlated (Ljung–Box p < 0.05)"
    second = "  " + ", ".join(parts) + f"; residual RMS {', '.join(res)}, residuals {white}"
    return f"{first}\n{second}"


def calibration_html(result: Any, *, figure: str | None = "png") -> str:
    """HTML view of a calibration: the lumped parameters with standard errors, each log's residuals and
    whiteness test, and the correlation matrix of the fitted parameters."""
    title = (f"<b>CalibrationResult</b>: {len(result.logs)} logs ({html.escape(_logs_line(result))}), Jacobian rank "
             f"{result.jacobian_rank}, condition {_num(result.jacobian_condition, 3)}: "
             f"<b>{html.escape(_calibration_state(result))}</b>")
    rows = []
    for n, v in result.values.items():
        se = result.stderr[n]
        rel = None if se is None or v == 0 else se / abs(v)
        rows.append((n, _num(v, 6), _num(se, 3) if se is not None else "held", _num(rel, 3), _LUMPED_UNITS[n]))
    params = _table(("lumped parameter", "value", "std. error", "relative", "unit"), rows)
    log_rows = [(str(e["log"]), e["kind"], str(e["n_samples"]), f"{_num(e['residual_rms'], 3)} {e['residual_unit']}",
                 _num(e["whiteness"]["p_value"], 3)) for e in result.logs]
    logs = _table(("log", "kind", "samples", "residual RMS", "Ljung–Box p (white if ≥ 0.05)"), log_rows)
    tables = f"<div>{params}<br>{logs}</div>"
    return _box(title, tables, _figure_html(lambda: calibration_figure(result), figure, "correlation matrix"))
