"""Heatmaps of a robustness sweep over (k_w, b_w), one panel per controller (needs matplotlib).

Grid sweeps are drawn as cells on log axes, each the worst value over any further axis (a gain, a replicate);
Monte Carlo sweeps as coloured points. All panels of a figure share one colour scale and one colourbar, so the
controllers compare directly; the scale is logarithmic when the values span more than two decades. Cases that
did not complete are marked ``x``; a grey cell has no value (its meaning, per metric, is in the key). With a
threshold, a contour (grid) or red rings (Monte Carlo) show where the metric exceeds it, and each panel counts
the cases that fail it as the sweep summary does (a case with no value, or that did not complete, fails).
"""

from __future__ import annotations

import math
import textwrap
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.colors import LogNorm, Normalize, SymLogNorm
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

from gripforce.display import sweep_condition
from gripforce.plotting._common import DEFAULT_DPI, finish, new_figure, style

__all__ = ["HEATMAP_METRICS", "colour_norm", "plot_heatmap", "plot_sweep_heatmap"]

HEATMAP_METRICS = ("overshoot_pct", "settling_time_s", "u_hf_rms_V", "ident_err_pct")
_LABELS = {
    "overshoot_pct": "overshoot [%]",
    "rise_time_s": "10–90 % rise time [s]",
    "settling_time_s": "2 % settling time [s]",
    "u_hf_rms_V": "RMS of u above 50 Hz [V]",
    "u_tv_V_per_s": "total variation of u [V/s]",
    "u_reversals_per_s": "reversals of u [1/s]",
    "u_max_abs_V": "max |u| [V]",
    "ident_err_pct": "identification error [%]",
    "k_w_err_pct": "k_w identification error [%]",
    "b_w_err_pct": "b_w identification error [%]",
    "ripple_N": "steady-state ripple p-p [N]",
    "steady_state_error_N": "steady-state error [N]",
}
# What a missing value of a completed case means (the grey cells' key).
_NAN_MEANING = {
    "settling_time_s": "never within the 2 % band in the force phase",
    "rise_time_s": "never reached 90 % of the step",
    "ident_err_pct": "no workpiece estimate",
    "k_w_err_pct": "no workpiece estimate",
    "b_w_err_pct": "no workpiece estimate",
}
_IDENT = ("ident_err_pct", "k_w_err_pct", "b_w_err_pct")
LOG_DECADES = 2.0
"""A non-negative metric whose positive values span more than this many decades gets a logarithmic scale."""
LOG_FLOOR = 1e-6
"""The logarithmic scale starts at most this factor below its largest value; smaller values (and 0) take the
lowest colour, which the colourbar's end triangle marks."""


def _edges(v: np.ndarray) -> np.ndarray:
    """Cell edges on a log axis: geometric midpoints, the outer cells as wide as their neighbours."""
    if v.size == 1:
        return np.array([v[0] / 1.2, v[0] * 1.2])
    lv = np.log(v)
    mid = 0.5 * (lv[1:] + lv[:-1])
    return np.exp(np.concatenate([[lv[0] - (mid[0] - lv[0])], mid, [lv[-1] + (lv[-1] - mid[-1])]]))


def colour_norm(values: np.ndarray) -> tuple[Normalize, str]:
    """The colour scale shared by all panels, and the colourbar's ``extend`` (``"min"`` if values fall below it).

    Signed values: symmetric about 0; linear, or if their magnitudes span more than :data:`LOG_DECADES` decades
    symmetric-logarithmic (linear within ``+-max(min |v| > 0, LOG_FLOOR * max |v|)``). Non-negative values whose
    positive part spans more than :data:`LOG_DECADES` decades: logarithmic from ``max(min positive,
    LOG_FLOOR * max)`` to the max. Otherwise linear from the min to the max.
    """
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    if v.size == 0:
        return Normalize(0.0, 1.0), "neither"
    lo, hi = float(v.min()), float(v.max())
    if lo < 0.0:
        m = max(abs(lo), abs(hi))
        nz = np.abs(v[v != 0.0])
        if math.log10(m / float(nz.min())) > LOG_DECADES:
            # logarithmic in |v| on both sides, linear within +-linthresh around 0
            return SymLogNorm(max(float(nz.min()), LOG_FLOOR * m), vmin=-m, vmax=m, base=10), "neither"
        return Normalize(-m, m), "neither"
    pos = v[v > 0.0]
    if pos.size and math.log10(hi / float(pos.min())) > LOG_DECADES:
        vmin = max(float(pos.min()), LOG_FLOOR * hi)
        return LogNorm(vmin, hi), "min" if lo < vmin else "neither"
    if hi == lo:
        pad = abs(hi) * 0.05 or 1.0
        return Normalize(max(0.0, lo - pad), hi + pad), "neither"
    return Normalize(lo, hi), "neither"


def _worst(a: float, b: float) -> float:
    """The worse of two values: the larger magnitude (NaN only if both are)."""
    if math.isnan(a):
        return b
    if math.isnan(b):
        return a
    return a if abs(a) >= abs(b) else b


def _panel_data(d: Any, metric: str) -> dict[str, Any]:
    """One controller's cases reduced for drawing: a grid of worst values, or the points."""
    k = d["workpiece.k_w"].to_numpy(float)
    b = d["workpiece.b_w"].to_numpy(float)
    done = (d["termination"] == "completed").to_numpy()
    v = d[metric].to_numpy(float).copy()
    v[~done] = np.nan
    ku, bu = np.unique(k), np.unique(b)
    n_pairs = len(set(zip(k.tolist(), b.tolist(), strict=True)))
    out: dict[str, Any] = {"k": k, "b": b, "v": v, "done": done}
    if ku.size > 1 and bu.size > 1 and n_pairs == ku.size * bu.size:
        Z = np.full((bu.size, ku.size), np.nan)
        stopped = np.zeros((bu.size, ku.size), dtype=bool)
        ik, ib = np.searchsorted(ku, k), np.searchsorted(bu, b)
        for j in range(v.size):
            if not done[j]:
                stopped[ib[j], ik[j]] = True
            else:
                Z[ib[j], ik[j]] = _worst(Z[ib[j], ik[j]], v[j])
        Z[stopped] = np.nan  # a cell with any stopped case has no value: it did not complete
        out.update(grid=True, ku=ku, bu=bu, Z=Z, stopped=stopped, per_cell=v.size // (ku.size * bu.size))
    else:
        out["grid"] = False
    return out


def _n_fail(d: Any, metric: str, threshold: float) -> int | None:
    """Cases failing ``metric <= threshold`` as the sweep summary counts them (None: nothing to check)."""
    vals = d[metric].abs() if metric == "steady_state_error_N" else d[metric]
    if metric in _IDENT and vals.isna().all():
        return None
    done = d["termination"] == "completed"
    return int((~(vals <= threshold) | ~done).sum())


def plot_heatmap(df: Any, metric: str, path: str | Path | None = None, *, title: str | None = None,
                 condition: str | None = None, threshold: float | None = None, format: str | None = None,
                 dpi: float = DEFAULT_DPI, show: bool = False) -> Figure:
    """One (k_w, b_w) panel per controller of ``metric`` (a column of the sweep's results), one colour scale.

    Parameters
    ----------
    df : pandas.DataFrame
        The sweep's results (:meth:`gripforce.sweep.SweepResult.to_dataframe`).
    metric : str
        The column to draw.
    path : path, optional
        Where to save the figure; its suffix gives the format unless ``format`` is given.
    title : str, optional
        First title line (default: the metric and its unit).
    condition : str, optional
        Second title line (default: :func:`gripforce.display.sweep_condition` of ``df`` alone: noise and Ts).
    threshold : float, optional
        Upper limit of the metric (its unit): drawn as a contour or rings, and counted per panel.
    format : {"png", "svg", "pdf"}, optional
        Output format (default: from the suffix, else PNG).
    dpi : float
        Resolution of raster output [1/in].
    show : bool
        Make the figure through pyplot and call ``pyplot.show()``.

    Returns
    -------
    matplotlib.figure.Figure
    """
    import matplotlib as mpl

    ctrls = list(dict.fromkeys(df["controller"]))
    data = {c: _panel_data(df[df["controller"] == c], metric) for c in ctrls}
    pool = np.concatenate([p["Z"].ravel() if p["grid"] else p["v"] for p in data.values()] or [np.empty(0)])
    norm, extend = colour_norm(pool)
    assert norm.vmin is not None and norm.vmax is not None  # colour_norm sets both limits
    diverging = norm.vmin < 0
    base = mpl.colormaps["RdBu_r" if diverging else "viridis"]
    cmap = base.with_extremes(bad="0.75", under=base(0.0))
    label = _LABELS.get(metric, metric)
    unit = label[label.rfind("[") + 1:-1] if label.endswith("]") else ""
    n = len(ctrls)
    ncol = min(n, 3)
    nrow = math.ceil(n / ncol)
    key: dict[str, Any] = {}
    with style():
        fig = new_figure((2.45 * ncol + 1.0, 2.1 * nrow + 1.1), show)
        axes = []
        for i, c in enumerate(ctrls):
            ax = fig.add_subplot(nrow, ncol, i + 1)
            axes.append(ax)
            d = df[df["controller"] == c]
            p = data[c]
            ax.set_xscale("log")
            ax.set_yscale("log")
            ax.set_xlabel("k_w [N/m]")
            ax.set_ylabel("b_w [N·s/m]")
            head = f"{c} (estimator {d['estimator'].iloc[0]})"
            if threshold is not None:
                nf = _n_fail(d, metric, threshold)
                n_stop = int((d["termination"] != "completed").sum())
                stop = f" ({n_stop} stopped)" if n_stop else ""
                head += ("\nthreshold n/a (no estimate)" if nf is None
                         else f"\n{nf} of {len(d)} cases fail ≤ {threshold:g} {unit}{stop}")
            ax.set_title(head)
            if np.all(np.isnan(p["v"])) and p["done"].any():
                ax.text(0.5, 0.5, f"no value\n({_NAN_MEANING.get(metric, 'undefined')})", ha="center",
                        va="center", transform=ax.transAxes)
                ax.set_xlim(p["k"].min() / 1.2, p["k"].max() * 1.2)
                ax.set_ylim(p["b"].min() / 1.2, p["b"].max() * 1.2)
                continue
            if p["grid"]:
                Z = p["Z"]
                ax.pcolormesh(_edges(p["ku"]), _edges(p["bu"]), np.ma.masked_invalid(_drawable(Z, norm)), cmap=cmap,
                              norm=norm, shading="flat")
                if np.any(np.isnan(Z) & ~p["stopped"]):
                    key["grey"] = True
                yy, xx = np.nonzero(p["stopped"])
                if yy.size:
                    ax.plot(p["ku"][xx], p["bu"][yy], "x", color="k", ms=4, mew=0.8)
                    key["x"] = True
                zc = np.abs(Z) if metric == "steady_state_error_N" else Z
                if threshold is not None and np.nanmin(zc) < threshold < np.nanmax(zc):
                    ax.contour(p["ku"], p["bu"], np.ma.masked_invalid(zc), levels=[threshold], colors="r",
                               linewidths=1.0)
                    key["contour"] = True
            else:
                done, v = p["done"], p["v"]
                has = done & np.isfinite(v)
                ax.scatter(p["k"][has], p["b"][has], c=_drawable(v[has], norm), cmap=cmap, norm=norm, s=9,
                           edgecolors="0.45", lw=0.2)  # an outline: values near a white mid-colour stay visible
                if np.any(done & ~np.isfinite(v)):
                    ax.scatter(p["k"][done & ~has], p["b"][done & ~has], color="0.75", s=9, lw=0)
                    key["grey"] = True
                if (~done).any():
                    ax.plot(p["k"][~done], p["b"][~done], "x", color="k", ms=4, mew=0.8)
                    key["x"] = True
                if threshold is not None:
                    vc = np.abs(v) if metric == "steady_state_error_N" else v
                    above = has & (vc > threshold)
                    if above.any():
                        ax.scatter(p["k"][above], p["b"][above], s=30, facecolors="none", edgecolors="r", lw=0.8)
                        key["rings"] = True
        cb = fig.colorbar(mpl.cm.ScalarMappable(norm=norm, cmap=cmap), ax=axes, label=label, extend=extend,
                          shrink=min(1.0, 0.5 + 0.25 * nrow))
        if threshold is not None and norm.vmin <= threshold <= norm.vmax:
            cb.ax.axhline(threshold, color="r", lw=1.0)
            key["bar"] = True
        handles = _key_handles(key, metric, threshold, unit, norm, extend, df)
        if handles:
            fig.legend(handles=handles, loc="outside lower center", ncol=min(len(handles), 2), frameon=False)
        first = title or f"{label} over the workpiece box"
        cond = condition if condition is not None else sweep_condition(df)
        # about 14 characters of 9 pt text per inch of figure width
        fig.suptitle(f"{first}\n" + textwrap.fill(cond, width=int(14 * fig.get_figwidth())))
    return finish(fig, path, format, dpi, show)


def _drawable(v: np.ndarray, norm: Normalize) -> np.ndarray:
    """``v`` with the values below a log scale's floor (0 included) moved just under it.

    A logarithmic norm masks values <= 0, which would then print as grey "no value" cells; moved under the
    floor they take the ``under`` colour, as the colourbar's end triangle says.
    """
    if not isinstance(norm, LogNorm):
        return v
    assert norm.vmin is not None  # colour_norm sets both limits
    with np.errstate(invalid="ignore"):
        return np.where(v < norm.vmin, 0.5 * norm.vmin, v)


def _key_handles(key: Mapping[str, bool], metric: str, threshold: float | None, unit: str,
                 norm: Normalize, extend: str, df: Any) -> list[Any]:
    """Legend entries for what the panels use: grey cells, crosses, threshold marks, the log scale's floor."""
    out: list[Any] = []
    if key.get("grey"):
        out.append(Patch(facecolor="0.75", label=f"grey: no value ({_NAN_MEANING.get(metric, 'undefined')})"))
    if key.get("x"):
        stopped = df.loc[df["termination"] != "completed", "termination"].value_counts()
        why = ", ".join(f"{k} {v}" for k, v in stopped.items())
        out.append(Line2D([], [], ls="", marker="x", color="k", label=f"x: run stopped, no value (all panels: {why})"))
    if key.get("contour") or key.get("bar"):
        where = ", ".join(w for w, k in (("on the colourbar", "bar"), ("a contour where a panel crosses it", "contour"))
                          if key.get(k))
        out.append(Line2D([], [], color="r", lw=1.0, label=f"red line: the {threshold:g} {unit} threshold ({where})"))
    if key.get("rings"):
        out.append(Line2D([], [], ls="", marker="o", mfc="none", mec="r",
                          label=f"red ring: above {threshold:g} {unit}"))
    if extend == "min":
        out.append(Patch(facecolor="none", edgecolor="none",
                         label=f"values below {norm.vmin:.2g} {unit} (incl. 0): the lowest colour"))
    if isinstance(norm, SymLogNorm):
        out.append(Patch(facecolor="none", edgecolor="none",
                         label=f"colour scale linear within ±{norm.linthresh:.2g} {unit}, logarithmic beyond"))
    return out


def plot_sweep_heatmap(result: Any, metric: str, path: str | Path | None = None, *,
                       threshold: float | None = None, **options: Any) -> Figure:
    """:func:`plot_heatmap` of a :class:`~gripforce.sweep.SweepResult`, its condition taken from the manifest."""
    df = result.to_dataframe()
    options.setdefault("condition", sweep_condition(df, result.manifest.get("sweep")))
    return plot_heatmap(df, metric, path, threshold=threshold, **options)
