"""The identification figure: estimates against the truth over time, on log-log axes (needs matplotlib)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from gripforce.plotting._common import DEFAULT_DPI, finish, new_figure, style

__all__ = ["plot_identification"]


def _rel(est: np.ndarray, true: float) -> np.ndarray:
    return np.abs(np.asarray(est, dtype=float) - true) / abs(true)


def _log_time_axes(ax: Any, title: str, ylabel: str, legend: bool = False, ncol: int = 1) -> None:
    """Log-log axes against time, titled and labelled, with an optional legend."""
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("time [s]")
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.grid(True, which="major")
    if legend:
        ax.legend(ncol=ncol)


def plot_identification(result: Any, path: str | Path | None = None, *, format: str | None = None,
                        dpi: float = DEFAULT_DPI, show: bool = False) -> Figure:
    """Four panels of an identification run: k_w and b_w estimates, their relative errors, the canonical
    parameters' relative errors and the observer error ``|e1|``, against time on log axes.

    Parameters
    ----------
    result : gripforce.identify.IdentificationResult
        The run.
    path : path, optional
        Where to save the figure; its suffix gives the format unless ``format`` is given.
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
    from gripforce.identify.experiment import _THETA_COLS, TOLERANCE

    t = result.time_s
    t_pos = np.where(t > 0, t, np.nan)  # t = 0 has no place on a log axis
    wp = result.scenario.workpiece
    tr = result.tracked_workpiece()
    th = np.column_stack([result.signals[c] for c in _THETA_COLS])
    label = "estimate" if result.estimator == "physical" else "recovered from θ̂"
    with style():
        fig = new_figure((7.0, 5.6), show)
        axes = fig.subplots(2, 2)
        ax = axes[0, 0]
        for j, (name, true, col) in enumerate((("k_w [N/m]", wp.k_w, 2), ("b_w [N·s/m]", wp.b_w, 1))):
            v = np.where(tr[:, col] > 0, tr[:, col], np.nan)
            ax.plot(t_pos, v, color=f"C{j}", lw=0.9, label=f"{name}, {label}")
            ax.axhline(true, color=f"C{j}", ls="--", lw=0.8, label=f"{name}, true")
        _log_time_axes(ax, "workpiece estimates (non-positive values not shown)",
                       "k_w [N/m], b_w [N·s/m]", legend=True)
        ax = axes[0, 1]
        with np.errstate(invalid="ignore", divide="ignore"):
            ax.plot(t_pos, _rel(tr[:, 2], wp.k_w), lw=0.9, label="k_w")
            ax.plot(t_pos, _rel(tr[:, 1], wp.b_w), lw=0.9, label="b_w")
        ax.axhline(TOLERANCE, color="k", ls=":", lw=0.8, label=f"{TOLERANCE:.0%}")
        _log_time_axes(ax, "relative error of k_w, b_w", "|estimate − true| / true [1]", legend=True)
        ax = axes[1, 0]
        with np.errstate(invalid="ignore", divide="ignore"):
            for i, c in enumerate(_THETA_COLS):
                ax.plot(t_pos, np.abs(th[:, i] - result.theta_true[i]) / abs(result.theta_true[i]), lw=0.7,
                        label=c.replace("_hat", ""))
        _log_time_axes(ax, "canonical parameters θ = (a_1..4, b_1..4)", "|θ̂_i − θ_i| / |θ_i| [1]", legend=True,
                       ncol=2)
        ax = axes[1, 1]
        ax.plot(t_pos, np.abs(result.signals["e1_N"]), lw=0.5, color="C3")
        _log_time_axes(ax, "observer output error e1 = x̂1 − y", "|e1| [N]")
        sc = result.scenario
        fig.suptitle(f"identify: estimator {result.estimator}, {result.excitation} excitation for "
                     f"{result.duration_s:g} s: {result.termination}\n"
                     f"k_w = {wp.k_w:g} N/m, b_w = {wp.b_w:g} N·s/m, m_w = {wp.m_w:g} kg; "
                     f"sensor noise σ = {sc.sensor.noise_std_N:g} N, Ts = {sc.sample_period_s * 1e3:g} ms")
    return finish(fig, path, format, dpi, show)
