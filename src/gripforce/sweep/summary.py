"""What a sweep found: metric names and aliases, threshold checks, worst cases and the printed summary."""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

from gripforce.errors import ConfigError
from gripforce.metrics import METRIC_NAMES

__all__ = ["ALIASES", "KEY_METRICS", "format_summary", "metric_name", "summarize", "worst_cases"]

#: The metrics the summary and the heatmaps show, with their short aliases.
KEY_METRICS = {
    "overshoot": "overshoot_pct",
    "settling": "settling_time_s",
    "ripple": "ripple_N",
    "u_hf": "u_hf_rms_V",
    "ident": "ident_err_pct",
}
ALIASES = {**KEY_METRICS, "sse": "steady_state_error_N", "rise": "rise_time_s", "tv": "u_tv_V_per_s",
           "reversals": "u_reversals_per_s", "u_max": "u_max_abs_V"}
_IDENT = ("k_w_err_pct", "b_w_err_pct", "ident_err_pct")


def metric_name(metric: str) -> str:
    """The column of a metric given by name or alias (:class:`ConfigError` if unknown)."""
    name = ALIASES.get(metric, metric)
    if name not in (*METRIC_NAMES, *_IDENT):
        raise ConfigError(f"unknown metric {metric!r}; valid: {', '.join((*METRIC_NAMES, 'ident_err_pct'))} "
                          f"or {', '.join(ALIASES)}")
    return name


def worst_cases(df: Any, metric: str, n: int = 1) -> Any:
    """The ``n`` worst cases of each controller for ``metric`` (largest |value|; a case that did not complete,
    hence has no metric, is worse than any that did)."""
    name = metric_name(metric)
    key = df[name].abs().fillna(math.inf).where(df["termination"] == "completed", math.inf)
    if name in _IDENT:
        key = df[name].abs()  # NaN: this estimator identifies nothing
    d = df.assign(_key=key).dropna(subset=["_key"])
    return (d.sort_values(["_key", "case"], ascending=[False, True], kind="stable").groupby(
        "controller", sort=False).head(n).drop(columns="_key").reset_index(drop=True))


def summarize(df: Any, thresholds: Mapping[str, float]) -> dict[str, Any]:
    """Per controller: completed count, percentiles and worst case of the key metrics, and threshold checks."""
    thr = {metric_name(k): float(v) for k, v in thresholds.items()}
    out: dict[str, Any] = {"controllers": {}, "pass": True}
    for c, d in df.groupby("controller", sort=False):
        done = d["termination"] == "completed"
        entry: dict[str, Any] = {"cases": len(d), "completed": int(done.sum()),
                                 "terminations": {str(k): int(v) for k, v in d["termination"].value_counts().items()},
                                 "metrics": {}, "checks": []}
        for name in dict.fromkeys((*KEY_METRICS.values(), "steady_state_error_N", *thr)):
            v = d.loc[done, name].abs() if name == "steady_state_error_N" else d.loc[done, name]
            v = v.dropna()
            if v.empty:
                entry["metrics"][name] = None
                continue
            iw = v.idxmax()
            entry["metrics"][name] = {
                "p50": float(v.quantile(0.5)), "p95": float(v.quantile(0.95)), "max": float(v.max()),
                "worst": {"case": int(d.at[iw, "case"]), "k_w": float(d.at[iw, "workpiece.k_w"]),
                          "b_w": float(d.at[iw, "workpiece.b_w"])},
            }
        for name, limit in thr.items():
            vals = d[name].abs() if name == "steady_state_error_N" else d[name]
            is_ident = name in ("k_w_err_pct", "b_w_err_pct", "ident_err_pct")
            if is_ident and vals.isna().all():
                entry["checks"].append({"metric": name, "limit": limit, "status": "n/a", "failed": 0})
                continue
            bad = ~(vals <= limit) | ~done
            n_bad = int(bad.sum())
            entry["checks"].append({"metric": name, "limit": limit, "status": "FAIL" if n_bad else "PASS",
                                    "failed": n_bad, "max": float(vals[done].max()) if done.any() else None})
            if n_bad:
                out["pass"] = False
        out["controllers"][str(c)] = entry
    return out


def format_summary(s: Mapping[str, Any]) -> str:
    """The printed summary of :func:`summarize`."""
    lines = []
    for c, e in s["controllers"].items():
        term = ", ".join(f"{k} {v}" for k, v in e["terminations"].items())
        lines.append(f"{c}: {e['cases']} cases ({term})")
        for name, m in e["metrics"].items():
            if m is None:
                lines.append(f"  {name:22s} n/a")
                continue
            w = m["worst"]
            lines.append(f"  {name:22s} p50 {m['p50']:<10.4g} p95 {m['p95']:<10.4g} max {m['max']:<10.4g}"
                         f" (case {w['case']}: k_w = {w['k_w']:.4g}, b_w = {w['b_w']:.4g})")
        for ch in e["checks"]:
            if ch["status"] == "n/a":
                lines.append(f"  {ch['status']:4s} {ch['metric']} <= {ch['limit']:g}: not identified by this estimator")
            else:
                mx = "n/a" if ch["max"] is None else f"{ch['max']:.4g}"
                lines.append(f"  {ch['status']:4s} {ch['metric']} <= {ch['limit']:g}: {ch['failed']} of {e['cases']} "
                             f"cases fail (max {mx}; a case that did not complete fails)")
    if any(e["checks"] for e in s["controllers"].values()):
        lines.append("overall: " + ("PASS" if s["pass"] else "FAIL"))
    return "\n".join(lines)
