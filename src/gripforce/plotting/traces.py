"""Time-domain figures of simulated runs: one run over its whole protocol, and the paper's Fig. 3/4 layout.

Titles report what was measured (the spec §7 metrics with their windows), never a verdict. The input is a
zero-order-held voltage and is drawn as steps; over long spans, where steps would print as a solid band, as
its range and mean per time bin (see :func:`gripforce.plotting._common.draw_held`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from matplotlib.figure import Figure

from gripforce.display import simulation_condition
from gripforce.plotting._common import DEFAULT_DPI, draw_held, finish, new_figure, style

if TYPE_CHECKING:
    from gripforce.sim.results import SimulationResult

__all__ = ["plot_paper_figure", "plot_result"]


def _g(v: float, unit: str = "", digits: int = 3) -> str:
    """``v`` to ``digits`` significant digits with its unit, or ``n/a`` if it is not finite."""
    if v is None or not math.isfinite(v):
        return "n/a"
    return f"{v:.{digits}g}{' ' + unit if unit else ''}"


def _workpiece_text(result: SimulationResult) -> str:
    w = result.scenario.workpiece
    return f"k_w = {w.k_w:g} N/m, b_w = {w.b_w:g} N·s/m, m_w = {w.m_w:g} kg"


def _steady_s(result: SimulationResult) -> float:
    """Duration of the steady window the ripple and chattering metrics are measured on [s]."""
    from gripforce.metrics import steady_window_start
    from gripforce.sim.engine import METRIC_OPTIONS

    n = result.time_s.shape[0] - result.k_force
    return (n - steady_window_start(n, METRIC_OPTIONS[0])) * result.scenario.sample_period_s


def _step_text(result: SimulationResult, sep: str = ", ") -> str:
    """Overshoot (of the step increment, the convention of :func:`gripforce.metrics.force_metrics`), settling."""
    m = result.metrics
    if result.termination != "completed":
        return f"run stopped ({result.termination}) at t = {result.steps * result.scenario.sample_period_s:.4g} s"
    y0 = float(result.signals["y_true_N"][result.k_force])
    ref = result.signals["y_ref_N"]
    y1 = float(ref[np.isfinite(ref)][-1])
    return (f"overshoot {_g(m['overshoot_pct'], '%')} of the {y0:.3g} → {y1:.3g} N step{sep}"
            f"2 % settling time {_g(m['settling_time_s'], 's')}")


def _chatter_text(result: SimulationResult) -> str:
    m = result.metrics
    return (f"u RMS above 50 Hz {_g(m['u_hf_rms_V'], 'V')}, "
            f"{_g(m['u_reversals_per_s'], '', 4)} reversals/s")


def plot_result(result: SimulationResult, path: str | Path | None = None, *, zoom_s: float = 0.005,
                format: str | None = None, dpi: float = DEFAULT_DPI, show: bool = False) -> Figure:
    """Force and input of one run over its whole protocol, and both over the last ``zoom_s`` seconds.

    Parameters
    ----------
    result : SimulationResult
        The run (``gripforce.simulate.simulate``).
    path : path, optional
        Where to save the figure; its suffix gives the format unless ``format`` is given.
    zoom_s : float
        Length of the zoomed window at the end of the run [s].
    format : {"png", "svg", "pdf"}, optional
        Output format (default: from the suffix, else PNG).
    dpi : float
        Resolution of raster output [1/in].
    show : bool
        Make the figure through pyplot and call ``pyplot.show()`` (for scripts; in a notebook the returned
        figure displays itself).

    Returns
    -------
    matplotlib.figure.Figure
    """
    t = result.time_s
    s = result.signals
    Ts = result.scenario.sample_period_s
    t_step = result.k_force * Ts
    with style():
        fig = new_figure((7.0, 6.4), show)
        gs = fig.add_gridspec(3, 2, height_ratios=(1.2, 1.0, 1.0))
        ax_f = fig.add_subplot(gs[0, :])
        ax_u = fig.add_subplot(gs[1, :], sharex=ax_f)
        ax_fz = fig.add_subplot(gs[2, 0])
        ax_uz = fig.add_subplot(gs[2, 1], sharex=ax_fz)
        ax_f.plot(t, s["y_meas_N"], color="0.65", lw=0.4, label="measured force")
        ax_f.plot(t, s["y_true_N"], color="C0", lw=0.9, label="true force")
        ax_f.plot(t, s["y_ref_N"], color="k", ls="--", lw=0.8, label="reference")
        ax_f.set_ylabel("force F [N]")
        ax_f.set_xlabel("time [s]")
        ax_f.set_title(_step_text(result), loc="left")
        how = draw_held(ax_u, t, s["u_V"], Ts, label="u")
        ax_u.set_ylabel("input u [V]")
        ax_u.set_xlabel("time [s]")
        ax_f.legend(loc="lower right")
        for ax in (ax_f, ax_u):
            if result.k_force > 0:
                ax.axvline(t_step, color="0.4", lw=0.6, ls=":")
            ax.grid(True)
        step_note = f"; dotted: force step at t = {t_step:g} s" if result.k_force > 0 else ""
        ax_u.set_title(how + step_note, loc="left")
        ok = np.isfinite(s["u_V"])
        t_end = t[ok][-1] if ok.any() else t[-1]
        sel = (t > t_end - zoom_s) & ok
        ax_fz.plot(t[sel], (s["y_true_N"][sel] - s["y_ref_N"][sel]) * 1e3, color="C0", lw=0.9, marker=".", ms=2)
        ax_fz.set_ylabel("force error F − F_ref [mN]")
        ax_fz.set_title(f"last {zoom_s * 1e3:g} ms; ripple p-p (last {_steady_s(result):g} s) "
                        f"{_g(result.metrics['ripple_N'] * 1e3, 'mN')}", loc="left")
        draw_held(ax_uz, t[sel], s["u_V"][sel], Ts, label="u")
        ax_uz.set_ylabel("input u [V], held")
        ax_uz.set_title(f"on the last {_steady_s(result):g} s: {_chatter_text(result)}", loc="left")
        for ax in (ax_fz, ax_uz):
            ax.set_xlabel("time [s]")
            ax.grid(True)
        sc = result.scenario
        fig.suptitle(f"{sc.controller} (estimator {sc.estimator}) on {_workpiece_text(result)}: "
                     f"{result.termination}\n{simulation_condition(result)}")
    return finish(fig, path, format, dpi, show)


def plot_paper_figure(results: Sequence[SimulationResult], title: str, path: str | Path | None = None, *,
                      zoom_s: float = 0.005, format: str | None = None, dpi: float = DEFAULT_DPI,
                      show: bool = False) -> Figure:
    """The paper's Fig. 3/4 layout: one column per run (workpiece), four rows over the force phase.

    Rows: force with reference; the held input (range and mean per bin); the force and the held input over the
    last ``zoom_s`` seconds, where the steady ripple and the chattering show. Each row shares its y axis across
    columns, so the runs compare at a glance. The panel titles give the measured overshoot, settling time, ripple,
    RMS of u above 50 Hz and input reversals, with the windows they are measured on.

    Parameters
    ----------
    results : sequence of SimulationResult
        One run per column.
    title : str
        What the figure shows (the condition shared by all runs is added below it).
    path, format, dpi, show
        As in :func:`plot_result`.

    Returns
    -------
    matplotlib.figure.Figure
    """
    n = len(results)
    conds = [simulation_condition(r) for r in results]
    shared = len(set(conds)) == 1
    with style():
        fig = new_figure((3.6 * n, 8.0), show)
        axes = fig.subplots(4, n, squeeze=False, sharey="row")
        for j, r in enumerate(results):
            k0 = r.k_force
            Ts = r.scenario.sample_period_s
            t = r.time_s[k0:] - r.time_s[k0]
            s = {k: v[k0:] for k, v in r.signals.items()}
            ok = np.isfinite(s["u_V"])
            t_end = t[ok][-1] if ok.any() else t[-1]
            sel = (t > t_end - zoom_s) & ok
            ax = axes[0, j]
            ax.plot(t, s["y_true_N"], color="C0", lw=0.9, label="force")
            ax.plot(t, s["y_ref_N"], color="k", ls="--", lw=0.8, label="reference")
            head = _workpiece_text(r) if shared else f"{_workpiece_text(r)}\n{conds[j]}"
            step = _step_text(r, sep="\n")
            ax.set_title(f"{head}\n{step}")
            ax.set_ylabel("force F [N]")
            ax.legend(loc="lower right")
            ax = axes[1, j]
            ax.set_title(draw_held(ax, t, s["u_V"], Ts, label="u"))
            ax.set_ylabel("input u [V]")
            for ax in axes[:2, j]:
                ax.set_xlabel("time since the force step [s]")
            ax = axes[2, j]
            ref = s["y_ref_N"][sel]
            ax.plot(t[sel], (s["y_true_N"][sel] - ref) * 1e3, color="C0", lw=0.9, marker=".", ms=2)
            ax.set_ylabel("force error F − F_ref [mN]")
            ax.set_title(f"last {zoom_s * 1e3:g} ms; ripple p-p (last {_steady_s(r):g} s) "
                         f"{_g(r.metrics['ripple_N'] * 1e3, 'mN')}")
            ax = axes[3, j]
            draw_held(ax, t[sel], s["u_V"][sel], Ts, label="u")
            ax.set_ylabel("input u [V], held")
            ax.set_title(f"last {zoom_s * 1e3:g} ms; on the last {_steady_s(r):g} s:\n{_chatter_text(r)}")
            for ax in axes[2:, j]:
                ax.set_xlabel("time since the force step [s]")
            for ax in axes[:, j]:
                ax.grid(True)
                ax.yaxis.set_tick_params(labelleft=True)
        fig.suptitle(title if not shared else f"{title}\n{conds[0]}")
    return finish(fig, path, format, dpi, show)

