"""Results of simulations: labelled signals, metrics, and the files they are saved to."""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from gripforce.errors import ConfigError
from gripforce.scenario.toml import json_safe
from gripforce.scenario.types import Scenario
from gripforce.sim.engine import TERMINATIONS

__all__ = ["OVERSHOOT_CONVENTION", "BatchResult", "SimulationResult", "identified_workpiece"]

OVERSHOOT_CONVENTION = ("overshoot_pct: python-control step_info on the step increment, "
                        "100 (max y - r) / (r - y0) with y0 the force at the start of the force phase; "
                        "overshoot_abs_pct: on the absolute level, 100 (max y - r) / r (the spec's expected values)")
"""How the two overshoots are measured; stated in every ``--json`` output and ``metrics.json``."""
GRASP_OVERSHOOT_CONVENTION = ("grasp: overshoot_pct = overshoot_abs_pct = 100 max(0, impact_peak_N - r) / r, the "
                              "largest true force from the touch to the release over the target force r")
"""The grasp protocol's overshoot (issue #13: over the target force)."""


def _version() -> str:
    from gripforce import __version__

    return __version__


def identified_workpiece(estimate: np.ndarray) -> dict[str, float | None]:
    """``k_w`` [N/m], ``b_w`` [N·s/m] and ``m_w`` [kg] from an estimator's one-element output record
    (:data:`gripforce.estimators.base.OUTPUT`); all None when its workpiece estimate is not finite."""
    wp = estimate["workpiece"][0]
    has_wp = bool(np.all(np.isfinite(wp)))
    return {"k_w": float(wp[2]) if has_wp else None, "b_w": float(wp[1]) if has_wp else None,
            "m_w": float(wp[0]) if has_wp else None}


@dataclass
class SimulationResult:
    """One simulated case: labelled signals, metrics, termination and identified workpiece."""

    scenario: Scenario
    time_s: np.ndarray
    signals: dict[str, np.ndarray]
    metrics: dict[str, float]
    termination: str
    steps: int
    identified: dict[str, float | None]
    theta_hat: np.ndarray
    k_force: int  # first sample of the force phase (grasp: the hand-over to force control)
    grasp: dict[str, float] | None = None  # the grasp metrics (gripforce.sim.grasp_engine.GRASP_METRICS)

    def __repr__(self) -> str:
        from gripforce.display import simulation_repr

        return simulation_repr(self)

    def _repr_html_(self) -> str:
        from gripforce.display import simulation_html

        return simulation_html(self)

    def to_dataframe(self) -> Any:
        """The trace as a ``pandas.DataFrame`` indexed by time [s] (requires pandas)."""
        import pandas as pd

        df = pd.DataFrame({"t_s": self.time_s, **self.signals})
        return df.set_index("t_s")

    @property
    def overshoot_abs_pct(self) -> float:
        """Overshoot on the absolute level [%]: ``100 max(0, max y - r) / r`` over the force phase, with ``y`` the
        true force and ``r`` the reference where it ends; NaN if the run did not complete.

        ``metrics["overshoot_pct"]`` is step_info's, on the increment from the force ``y0`` at the start of the
        force phase: the two relate as ``overshoot_abs_pct = overshoot_pct (r - y0) / r``. The spec's expected
        values (e.g. 0.4 % for the switching VSS after the 4 N preload) are on the absolute level.
        """
        if self.termination != "completed":
            return float("nan")
        y = self.signals["y_true_N"][self.k_force:self.steps]
        r = float(self.signals["y_ref_N"][self.steps - 1])
        if y.size == 0 or not np.isfinite(r) or r == 0.0:
            return float("nan")
        return max(0.0, 100.0 * (float(np.max(y)) - r) / abs(r))

    def summary(self) -> dict[str, Any]:
        """The ``gripforce simulate --json`` object: names, termination, metrics, both overshoots and their
        convention, identified workpiece."""
        out: dict[str, Any] = {"controller": self.scenario.controller, "estimator": self.scenario.estimator,
                               "termination": self.termination}
        out.update(self.metrics)
        if self.grasp is not None:
            # A grasp's overshoot is over the target force from the touch on (the impact included): both agree.
            out.update(self.grasp)
            out["overshoot_abs_pct"] = self.metrics["overshoot_pct"]
            out["overshoot_convention"] = GRASP_OVERSHOOT_CONVENTION
        else:
            out["overshoot_abs_pct"] = self.overshoot_abs_pct
            out["overshoot_convention"] = OVERSHOOT_CONVENTION
        out.update(self.identified)
        return out

    def plot(self, path: str | Path | None = None, **options: Any) -> Any:
        """Force against reference and the held input; saved to ``path`` if given (requires matplotlib).

        ``options`` (``format``, ``dpi``, ``zoom_s``, ``show``) are those of :func:`gripforce.plotting.plot_result`.
        """
        from gripforce.plotting import plot_result

        return plot_result(self, path, **options)

    def to_log(self, note: str = "") -> Any:
        """The run as a recorded log (:class:`gripforce.logs.Log`, docs/logs.md): the measured force, the command
        applied, and the finger position where the plant gives it; the gripper and workpiece in the metadata."""
        from gripforce.logs import Log

        n = self.steps
        extra: dict[str, Any] = {}
        if "x_r_m" in self.signals:
            extra["position_m"] = self.signals["x_r_m"][:n]
        sc = self.scenario
        return Log.from_samples(u_V=self.signals["u_V"][:n], force_N=self.signals["y_meas_N"][:n],
                                sample_period_s=sc.sample_period_s, gripper=sc.gripper, workpiece=sc.workpiece,
                                u_max_V=sc.simulation.u_max_V, note=note or f"gripforce simulate: {sc.controller} "
                                f"with estimator {sc.estimator}", **extra)

    def save(self, out_dir: str | Path, formats: Sequence[str] = ("csv", "parquet", "log")) -> list[Path]:
        """Write the trace (CSV and/or Parquet), the log (``log.parquet``, docs/logs.md), ``metrics.json`` and
        ``scenario.toml`` into ``out_dir``.

        ``trace.csv`` is plain CSV that ``pandas.read_csv`` reads as is: a header row ``t_s`` followed by the
        signals of :data:`gripforce.sim.engine.TRACE_SIGNALS`, one row per sample. The gripforce version is in
        ``metrics.json`` and ``scenario.toml``. Each file is written to a temporary name and renamed, so a full
        disk leaves no truncated file.
        """
        try:
            return self._save(Path(out_dir), formats)
        except OSError as exc:
            from gripforce.safeio import oserror_text

            raise ConfigError(f"cannot write results into {str(out_dir)!r}: {oserror_text(exc)} "
                              f"({exc.filename})") from None

    def _save(self, out_dir: Path, formats: Sequence[str]) -> list[Path]:
        from gripforce.safeio import atomic_path

        d = out_dir
        d.mkdir(parents=True, exist_ok=True)
        written = []
        df = self.to_dataframe()
        meta = {"gripforce_version": _version(), "scenario": self.scenario.to_dict()}
        if "csv" in formats:
            p = d / "trace.csv"
            with atomic_path(p, "trace.csv") as tmp:
                df.to_csv(tmp)
            written.append(p)
        if "parquet" in formats:
            import pyarrow as pa
            import pyarrow.parquet as pq

            table = pa.Table.from_pandas(df)
            table = table.replace_schema_metadata({**(table.schema.metadata or {}),
                                                   b"gripforce": json.dumps(meta).encode()})
            p = d / "trace.parquet"
            with atomic_path(p, "trace.parquet") as tmp:
                pq.write_table(table, tmp)
            written.append(p)
        if "log" in formats:
            written += self.to_log().write(d / "log.parquet")
        p = d / "metrics.json"
        with atomic_path(p, "metrics.json") as tmp:
            tmp.write_text(json.dumps({**json_safe(self.summary()), **meta}, indent=2, allow_nan=False) + "\n")
        written.append(p)
        p = d / "scenario.toml"
        with atomic_path(p, "scenario.toml") as tmp:
            tmp.write_text(self.scenario.to_toml(header=f"gripforce {_version()} scenario"))
        written.append(p)
        return written


@dataclass
class BatchResult:
    """Metrics of many cases (no traces unless asked for), with each case's final estimate."""

    metrics: np.ndarray  # (nc, N_METRICS), columns METRIC_NAMES
    termination: np.ndarray  # (nc,) int8 index into TERMINATIONS
    steps: np.ndarray
    estimates: np.ndarray  # (nc,) estimator output records at the end (gripforce.estimators.base.OUTPUT)
    traces: np.ndarray  # (n_trace, N, N_SIG)
    grasp: np.ndarray | None = None  # (nc, N_GRASP) grasp metrics (gripforce.sim.grasp_engine.GRASP_METRICS)
    phases: np.ndarray | None = None  # (nc,) the supervisors' final states (grasp only)

    def __repr__(self) -> str:
        from gripforce.display import batch_repr

        return batch_repr(self)

    def _repr_html_(self) -> str:
        from gripforce.display import batch_html

        return batch_html(self)

    def termination_names(self) -> list[str]:
        return [TERMINATIONS[int(t)] for t in self.termination]
