"""Heatmaps of a robustness sweep over (k_w, b_w), one panel per controller (needs matplotlib).

Grid sweeps are drawn as cells on log axes (the worst value over any further axis, e.g. a gain or a Monte Carlo
replicate); Monte Carlo sweeps as coloured points. Cases that did not complete are grey cells marked ``x``.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure

__all__ = ["HEATMAP_METRICS", "plot_heatmap"]

HEATMAP_METRICS = ("overshoot_pct", "settling_time_s", "u_hf_rms_V", "ident_err_pct")
_LABELS = {
    "overshoot_pct": "overshoot [%]",
    "settling_time_s": "2 % settling time [s]",
    "u_hf_rms_V": "RMS of u above 50 Hz [V]",
    "ident_err_pct": "identification error [%]",
    "ripple_N": "ripple p-p [N]",
    "steady_state_error_N": "steady-state error [N]",
}


def _edges(v: np.ndarray) -> np.ndarray:
    """Cell edges on a log axis: geometric midpoints, the outer cells as wide as their neighbours."""
    if v.size == 1:
        return np.array([v[0] / 1.2, v[0] * 1.2])
    lv = np.log(v)
    mid = 0.5 * (lv[1:] + lv[:-1])
    return np.exp(np.concatenate([[lv[0] - (mid[0] - lv[0])], mid, [lv[-1] + (lv[-1] - mid[-1])]]))


def plot_heatmap(df: Any, metric: str, path: str | Path | None = None, *, title: str | None = None) -> Figure:
    """One (k_w, b_w) panel per controller of ``metric`` (a column of the sweep's results)."""
    import matplotlib as mpl

    ctrls = list(dict.fromkeys(df["controller"]))
    n = len(ctrls)
    ncol = min(n, 3)
    nrow = math.ceil(n / ncol)
    fig = Figure(figsize=(4.6 * ncol, 3.6 * nrow), layout="constrained")
    cmap = mpl.colormaps["viridis"].with_extremes(bad="0.75")
    label = _LABELS.get(metric, metric)
    for i, c in enumerate(ctrls):
        ax = fig.add_subplot(nrow, ncol, i + 1)
        d = df[df["controller"] == c]
        k = d["workpiece.k_w"].to_numpy(float)
        b = d["workpiece.b_w"].to_numpy(float)
        done = (d["termination"] == "completed").to_numpy()
        v = d[metric].to_numpy(float).copy()
        v[~done] = np.nan
        ku, bu = np.unique(k), np.unique(b)
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_title(f"{c} ({d['estimator'].iloc[0]})", fontsize=10)
        ax.set_xlabel("k_w [N/m]")
        ax.set_ylabel("b_w [N·s/m]")
        if np.all(np.isnan(v)) and done.any():
            ax.text(0.5, 0.5, "not identified\n(no workpiece estimate)", ha="center", va="center",
                    transform=ax.transAxes)
            ax.set_xlim(k.min() / 1.2, k.max() * 1.2)
            ax.set_ylim(b.min() / 1.2, b.max() * 1.2)
            continue
        n_pairs = len(set(zip(k.tolist(), b.tolist(), strict=True)))
        if ku.size > 1 and bu.size > 1 and n_pairs == ku.size * bu.size:
            Z = np.full((bu.size, ku.size), np.nan)
            bad = np.zeros((bu.size, ku.size), dtype=bool)
            ik = np.searchsorted(ku, k)
            ib = np.searchsorted(bu, b)
            for j in range(len(v)):
                if not done[j]:
                    bad[ib[j], ik[j]] = True
                elif not np.isnan(v[j]):
                    Z[ib[j], ik[j]] = v[j] if np.isnan(Z[ib[j], ik[j]]) else max(Z[ib[j], ik[j]], v[j])
            Z[bad] = np.nan
            m = ax.pcolormesh(_edges(ku), _edges(bu), np.ma.masked_invalid(Z), cmap=cmap, shading="flat")
            yy, xx = np.nonzero(bad)
            if yy.size:
                ax.plot(ku[xx], bu[yy], "x", color="k", ms=5, label="did not complete")
                ax.legend(loc="upper right", fontsize=7)
        else:
            m = ax.scatter(k[done], b[done], c=v[done], cmap=cmap, s=12)
            if (~done).any():
                ax.plot(k[~done], b[~done], "x", color="k", ms=5, label="did not complete")
                ax.legend(loc="upper right", fontsize=7)
        fig.colorbar(m, ax=ax, label=label)
    fig.suptitle(title or f"{label} over the workpiece box", fontsize=11)
    if path is not None:
        fig.savefig(path, dpi=110)
    return fig
