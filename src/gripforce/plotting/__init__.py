"""Figures (requires matplotlib). The core library never imports this package."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

if TYPE_CHECKING:
    from gripforce.simulate import SimulationResult

__all__ = ["plot_paper_figure", "plot_result"]


def plot_result(result: SimulationResult, path: str | Path | None = None) -> Any:
    """Force against reference (top) and control input (bottom) over the whole protocol."""
    t = result.time_s
    s = result.signals
    fig, (ax_f, ax_u) = plt.subplots(2, 1, sharex=True, figsize=(8, 5.5), constrained_layout=True)
    ax_f.plot(t, s["y_meas_N"], color="0.7", lw=0.6, label="measured force")
    ax_f.plot(t, s["y_true_N"], color="C0", lw=1.2, label="true force")
    ax_f.plot(t, s["y_ref_N"], color="k", ls="--", lw=1.0, label="reference")
    ax_f.set_ylabel("force F [N]")
    ax_f.legend(loc="lower right", fontsize=8)
    ax_f.grid(alpha=0.3)
    ax_u.plot(t, s["u_V"], color="C3", lw=0.6)
    ax_u.set_ylabel("input u [V]")
    ax_u.set_xlabel("time [s]")
    ax_u.grid(alpha=0.3)
    sc = result.scenario
    fig.suptitle(f"{sc.controller} ({sc.estimator}), k_w = {sc.workpiece.k_w:g} N/m, b_w = {sc.workpiece.b_w:g} N·s/m"
                 f" — {result.termination}", fontsize=10)
    if path is not None:
        fig.savefig(path, dpi=130)
        plt.close(fig)
    return fig


def plot_paper_figure(results: Sequence[SimulationResult], title: str, path: str | Path,
                      zoom_s: float = 0.005) -> None:
    """The paper's Fig. 3/4 layout: one column per workpiece, force (with reference) over input.

    The force panels show the force phase; an inset row zooms on the input's last ``zoom_s`` seconds, where
    chattering shows.
    """
    n = len(results)
    fig, axes = plt.subplots(3, n, figsize=(5.2 * n, 7.5), constrained_layout=True, squeeze=False)
    for j, r in enumerate(results):
        k0 = r.k_force
        t = r.time_s[k0:] - r.time_s[k0]
        s = {k: v[k0:] for k, v in r.signals.items()}
        ax = axes[0, j]
        ax.plot(t, s["y_true_N"], color="C0", lw=1.2, label="force")
        ax.plot(t, s["y_ref_N"], color="k", ls="--", lw=1.0, label="reference")
        ax.set_title(f"k_w = {r.scenario.workpiece.k_w:g} N/m, b_w = {r.scenario.workpiece.b_w:g} N·s/m\n"
                     f"overshoot {r.metrics['overshoot_pct']:.3g} %, ripple {r.metrics['ripple_N'] * 1e3:.3g} mN",
                     fontsize=9)
        ax.set_ylabel("force [N]")
        ax.grid(alpha=0.3)
        ax.legend(loc="lower right", fontsize=8)
        ax = axes[1, j]
        ax.plot(t, s["u_V"], color="C3", lw=0.5)
        ax.set_ylabel("input u [V]")
        ax.grid(alpha=0.3)
        ax = axes[2, j]
        sel = t >= t[-1] - zoom_s
        ax.plot(t[sel], s["u_V"][sel], color="C3", lw=0.6)
        ax.set_ylabel(f"u, last {zoom_s * 1e3:g} ms [V]")
        ax.set_xlabel("time since the force step [s]")
        ax.set_title(f"u RMS above 50 Hz: {r.metrics['u_hf_rms_V']:.3g} V", fontsize=9)
        ax.grid(alpha=0.3)
    fig.suptitle(title, fontsize=11)
    fig.savefig(path, dpi=130)
    plt.close(fig)
