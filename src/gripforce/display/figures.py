"""The small inline figures of the notebook views (4.2 in wide, drawn at 96 dpi): matplotlib is imported only
when one is drawn, and only through :class:`matplotlib.figure.Figure` (never pyplot, never the backend)."""

from __future__ import annotations

from typing import Any

__all__ = ["batch_figure", "calibration_figure", "ident_figure", "log_ident_figure", "run_figure", "sweep_figure"]


def run_figure(result: Any) -> Any:
    from gripforce.plotting._common import draw_held, new_figure, style

    t, s = result.time_s, result.signals
    with style():
        fig = new_figure((4.2, 2.8))
        ax_f, ax_u = fig.subplots(2, 1, sharex=True)
        ax_f.plot(t, s["y_true_N"], color="C0", lw=0.8, label="force")
        ax_f.plot(t, s["y_ref_N"], color="k", ls="--", lw=0.7, label="reference")
        ax_f.set_ylabel("F [N]")
        ax_f.legend(loc="lower right")
        draw_held(ax_u, t, s["u_V"], result.scenario.sample_period_s, max_bins=150)
        ax_u.set_ylabel("u [V]")
        ax_u.set_xlabel("time [s]")
    return fig


def sweep_figure(df: Any) -> Any:
    import numpy as np
    from matplotlib.colors import LogNorm

    from gripforce.plotting._common import new_figure, style
    from gripforce.plotting.sweep import colour_norm

    ctrls = list(dict.fromkeys(df["controller"]))
    with style():
        fig = new_figure((4.2, 0.8 + 0.28 * len(ctrls)))
        ax = fig.add_subplot()
        done = df["termination"] == "completed"
        norm, _ = colour_norm(df.loc[done, "overshoot_pct"].to_numpy(float))  # the heatmaps' scale
        assert norm.vmin is not None  # colour_norm sets both limits
        log = isinstance(norm, LogNorm)
        for i, c in enumerate(ctrls):
            v = df.loc[done & (df["controller"] == c), "overshoot_pct"].to_numpy(float)
            v = v[np.isfinite(v)]
            if log:
                v = np.maximum(v, norm.vmin)  # zeros at the floor, which the title names
            ax.plot(v, np.full(v.size, i), "|", ms=6, mew=0.6, color="C0")
            if v.size:
                ax.plot([np.median(v)], [i], "v", ms=4, color="k")
        ax.set_yticks(range(len(ctrls)), ctrls)
        ax.invert_yaxis()
        if log:
            ax.set_xscale("log")
            ax.set_title(f"values below {norm.vmin:.2g} % (incl. 0) drawn at {norm.vmin:.2g} %")
        ax.set_xlabel("overshoot [%] of each completed case; ▼ median")
        ax.grid(True, axis="x")
    return fig


def ident_figure(result: Any) -> Any:
    import numpy as np

    from gripforce.plotting._common import new_figure, style

    t = result.time_s
    t_pos = np.where(t > 0, t, np.nan)
    wp = result.scenario.workpiece
    tr = result.tracked_workpiece()
    with style():
        fig = new_figure((4.2, 2.6))
        ax = fig.add_subplot()
        with np.errstate(invalid="ignore", divide="ignore"):
            ax.plot(t_pos, np.abs(tr[:, 2] - wp.k_w) / wp.k_w, lw=0.8, label="k_w")
            ax.plot(t_pos, np.abs(tr[:, 1] - wp.b_w) / wp.b_w, lw=0.8, label="b_w")
        ax.axhline(0.01, color="k", ls=":", lw=0.7, label="1 %")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("time [s]")
        ax.set_ylabel("relative error [1]")
        ax.legend()
        ax.grid(True)
    return fig


def batch_figure(result: Any) -> Any:
    import numpy as np

    from gripforce.metrics import METRIC_NAMES
    from gripforce.plotting._common import new_figure, style

    done = np.array([n == "completed" for n in result.termination_names()], dtype=bool)
    v = np.asarray(result.metrics[done, METRIC_NAMES.index("overshoot_pct")], dtype=float)
    v = v[np.isfinite(v)]
    with style():
        fig = new_figure((4.2, 2.2))
        ax = fig.add_subplot()
        if v.size:
            ax.hist(v, bins=max(1, min(30, v.size)), color="C0")
        ax.set_xlabel("overshoot [%] of the step increment (completed cases)")
        ax.set_ylabel("cases")
        ax.grid(True, axis="y")
    return fig


def log_ident_figure(result: Any) -> Any:
    import numpy as np

    from gripforce.plotting._common import new_figure, style

    t = result.time_s
    t_pos = np.where(t > 0, t, np.nan)
    tr = result.tracked_workpiece()
    truth = result.workpiece_true
    # Against the truth when the log names it; otherwise against the final estimate (how far it still moved).
    ref_k, ref_b = (truth.k_w, truth.b_w) if truth is not None else (tr[-1, 2], tr[-1, 1])
    with style():
        fig = new_figure((4.2, 2.6))
        ax = fig.add_subplot()
        with np.errstate(invalid="ignore", divide="ignore"):
            ax.plot(t_pos, np.abs(tr[:, 2] - ref_k) / abs(ref_k), lw=0.8, label="k_w")
            ax.plot(t_pos, np.abs(tr[:, 1] - ref_b) / abs(ref_b), lw=0.8, label="b_w")
        ax.axhline(0.01, color="k", ls=":", lw=0.7, label="1 %")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("time in the log [s]")
        ax.set_ylabel("relative error [1]" if truth is not None else "rel. distance to final [1]")
        ax.legend()
        ax.grid(True)
    return fig


def calibration_figure(result: Any) -> Any:
    import numpy as np

    from gripforce.plotting._common import new_figure, style

    names = list(result.theta_names)
    c = np.asarray(result.correlation, dtype=float)
    side = 1.6 + 0.3 * len(names)
    with style():
        fig = new_figure((min(4.2, side + 1.0), min(4.2, side)))
        ax = fig.add_subplot()
        im = ax.imshow(c, vmin=-1.0, vmax=1.0, cmap="RdBu_r")
        ax.set_xticks(range(len(names)), names, rotation=90)
        ax.set_yticks(range(len(names)), names)
        fig.colorbar(im, ax=ax, label="correlation of the estimates [1]")
        if not np.all(np.isfinite(c)):
            ax.set_title("no correlation: the Jacobian is rank-deficient")
        else:
            ax.set_title("correlation of the fitted parameters")
    return fig
