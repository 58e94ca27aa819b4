"""Identification from a recorded log (issue #15): the estimators run on the recorded samples, as on hardware.

The estimator takes each logged force sample and the command logged with it (applied from that sample until the
next), through the same compiled step as the simulator: on the samples of a simulated experiment it gives the
simulator's estimate bit for bit. The report has the keys of :meth:`IdentificationResult.summary`, the ``*_true``
and error keys null when the log does not name the workpiece, plus the standard errors of the workpiece estimate,
the estimates pinned at the box's edges, and the pre-contact samples in the window (they carry no information
on the workpiece: the force is 0).

Standard errors. The least-squares covariance of the regression is not used: its residuals are the sensor noise
through the 5th-order regression filter, strongly correlated, and its standard errors came out 10 to 30 times too
small (measured over 20 noise seeds). They are instead a parametric bootstrap: the identified plant is driven with
the logged input, sensor noise of the level estimated from the log (:func:`noise_level`) is added with
``bootstrap`` independent seeds, the same estimator is run on each replicate, and the spread of the replicates'
estimates is reported. The logged input is taken as given: in closed loop, where it depended on the noise, this
is an approximation.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numba
import numpy as np

from gripforce import registry
from gripforce.canonical import canonical_from_workpiece
from gripforce.errors import ConfigError, ParameterError
from gripforce.estimators import build_estimator
from gripforce.identify.experiment import CONVERGED_CRITERION, _rel, _time_to_tol, workpieces_from_thetas
from gripforce.params import Gripper, Workpiece

__all__ = ["BOOTSTRAP", "CONTACT_THRESHOLD_N", "LogIdentification", "from_log", "noise_level"]

CONTACT_THRESHOLD_N = 0.1
"""A sample whose |force| is below this is taken as before contact (the default of ``contact_threshold_N``)."""

BOOTSTRAP = 20
"""Replicates of the parametric bootstrap behind the standard errors."""

_EDGE_RTOL = 1e-9  # an estimate this close to a bound of its box is "pinned"
_WP_NAMES = ("m_w", "b_w", "k_w")


@numba.njit(cache=True)
def _run(ep, es, eo, y, u, trace) -> int:
    """The estimator over the samples, adapting; ``trace`` gets (e1, workpiece (3), theta (8)) per sample."""
    p, s, out = ep[0], es[0], eo[0]
    n = y.shape[0]
    for k in range(n):
        registry.estimator_update(p, s, out, y[k], True)
        registry.estimator_input(p, s, out, u[k])
        trace[k, 0] = out.e1
        for j in range(3):
            trace[k, 1 + j] = out.workpiece[j]
        for j in range(8):
            trace[k, 4 + j] = out.theta[j]
        if out.status != 0.0:
            return k + 1
    return n


@dataclass
class LogIdentification:
    """The estimate from one log, with its trace and the flags of :func:`from_log`."""

    source: str
    estimator: str
    config: Any
    gripper: Gripper
    workpiece_true: Workpiece | None
    sample_period_s: float
    window: tuple[int, int]  # [first, last + 1) sample of the log used
    time_s: np.ndarray
    e1_N: np.ndarray
    workpiece_trace: np.ndarray  # (n, 3): m_w, b_w, k_w per sample
    theta_trace: np.ndarray  # (n, 8)
    termination: str
    estimate: np.ndarray  # the estimator's output record at the end
    pre_contact_samples: int
    pinned_at_box_edge: list[str] = field(default_factory=list)
    workpiece_stderr: np.ndarray = field(default_factory=lambda: np.full(3, np.nan))  # m_w, b_w, k_w
    noise_std_N: float = math.nan  # the sensor noise estimated from the observer error

    @property
    def diverged(self) -> bool:
        return self.termination == "estimator_diverged"

    @property
    def theta_hat(self) -> np.ndarray:
        return self.estimate["theta"][0].copy()

    def _tracked(self) -> np.ndarray:
        if np.all(np.isfinite(self.workpiece_trace[-1])):
            return self.workpiece_trace
        lam = self.config.lambdas
        return workpieces_from_thetas(self.theta_trace, self.gripper, lam)

    def summary(self) -> dict[str, Any]:
        """The ``gripforce identify --log ... --json`` object (non-finite numbers are for the printer to null)."""
        out: dict[str, Any] = {"estimator": self.estimator}
        wp = self.estimate["workpiece"][0]
        std = self.workpiece_stderr
        has_wp = bool(np.all(np.isfinite(wp))) and not self.diverged
        out.update(k_w=float(wp[2]) if has_wp else None, b_w=float(wp[1]) if has_wp else None,
                   m_w=float(wp[0]) if has_wp else None)
        th = self.theta_hat
        ok = not self.diverged and bool(np.all(np.isfinite(th)))
        out["a"] = [float(v) for v in th[:4]] if ok else [None] * 4
        out["b"] = [float(v) for v in th[4:]] if ok else [None] * 4
        true = self.workpiece_true
        if true is not None:
            a_t, b_t = canonical_from_workpiece(self.gripper, true, self.config.lambdas)
            th_t = np.concatenate([a_t, b_t])
            out["a_true"], out["b_true"] = [float(v) for v in a_t], [float(v) for v in b_t]
            out["theta_rel_error"] = float(np.max(np.abs(th - th_t) / np.abs(th_t))) if ok else None
            tr = self._tracked()
            err = np.maximum(_rel(tr[:, 2], true.k_w), _rel(tr[:, 1], true.b_w))
            t1 = None if not ok else _time_to_tol(err, self.sample_period_s)
            out["converged"] = ok and t1 is not None
            out["time_to_1pct_s"] = t1
            est = tr[-1]
            out["k_w_rel_error"] = float(_rel(est[2], true.k_w)) if ok else None
            out["b_w_rel_error"] = float(_rel(est[1], true.b_w)) if ok else None
            out["workpiece_true"] = {"k_w": true.k_w, "b_w": true.b_w, "m_w": true.m_w}
        else:
            out.update(a_true=None, b_true=None, theta_rel_error=None, converged=None, time_to_1pct_s=None,
                       k_w_rel_error=None, b_w_rel_error=None, workpiece_true=None)
        out["converged_criterion"] = CONVERGED_CRITERION + " (null: the log does not name the workpiece)"
        out["diverged"] = self.diverged
        out["termination"] = self.termination
        if not np.all(np.isfinite(wp)):
            rec = self._tracked()[-1] if ok else np.full(3, np.nan)
            out["recovered_from_theta"] = {"k_w": float(rec[2]), "b_w": float(rec[1]), "m_w": float(rec[0])}
        n10 = max(1, self.e1_N.shape[0] // 10)
        with np.errstate(over="ignore", invalid="ignore"):
            out["e1_rms_first_10pct_N"] = float(np.sqrt(np.mean(self.e1_N[:n10] ** 2)))
            out["e1_rms_last_10pct_N"] = float(np.sqrt(np.mean(self.e1_N[-n10:] ** 2)))
        k0, k1 = self.window
        out.update(excitation="log", duration_s=(k1 - k0) * self.sample_period_s,
                   sample_period_s=self.sample_period_s, seed=None,
                   noise_std_N=self.noise_std_N if math.isfinite(self.noise_std_N) else None)
        for i, name in enumerate(_WP_NAMES):
            out[f"{name}_stderr"] = float(std[i]) if math.isfinite(std[i]) else None
        out["pinned_at_box_edge"] = list(self.pinned_at_box_edge)
        out["pre_contact_samples"] = self.pre_contact_samples
        out["window_s"] = [k0 * self.sample_period_s, k1 * self.sample_period_s]
        out["source"] = self.source
        return out

    def to_dataframe(self) -> Any:
        """The estimate's trace as a ``pandas.DataFrame`` indexed by time [s]."""
        import pandas as pd

        cols = {"e1_N": self.e1_N, "m_w_hat_kg": self.workpiece_trace[:, 0],
                "b_w_hat_N_s_per_m": self.workpiece_trace[:, 1], "k_w_hat_N_per_m": self.workpiece_trace[:, 2]}
        cols.update({f"theta{i + 1}_hat": self.theta_trace[:, i] for i in range(8)})
        return pd.DataFrame({"t_s": self.time_s, **cols}).set_index("t_s")


def _window(n: int, Ts: float, start_s: float | None, stop_s: float | None) -> tuple[int, int]:
    def index(value: float | None, name: str, default: int) -> int:
        if value is None:
            return default
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value < 0:
            raise ParameterError(name, value, f"[0, {n * Ts:g}] s")
        return min(n, int(round(value / Ts)))

    k0 = index(start_s, "start_s", 0)
    k1 = index(stop_s, "stop_s", n)
    if k1 - k0 < 2:
        raise ParameterError("stop_s", stop_s, f"a window of at least 2 samples after start_s = {k0 * Ts:g} s")
    return k0, k1


def _pinned(config: Any, wp: np.ndarray) -> list[str]:
    names = []
    for i, name in enumerate(_WP_NAMES):
        lo, hi = getattr(config, f"{name}_min", None), getattr(config, f"{name}_max", None)
        if lo is None or not math.isfinite(wp[i]):
            continue
        for bound in (lo, hi):
            if abs(wp[i] - bound) <= _EDGE_RTOL * max(abs(bound), 1e-300):
                names.append(name)
    return names


def from_log(source: Any, *, estimator: str = "physical", gripper: Gripper | None = None, config: Any = None,
             start_s: float | None = None, stop_s: float | None = None,
             contact_threshold_N: float = CONTACT_THRESHOLD_N, bootstrap: int = BOOTSTRAP) -> LogIdentification:
    """Run an estimator on a recorded log (docs/logs.md) and report its estimate.

    Parameters
    ----------
    source : path, pandas.DataFrame or gripforce.logs.Log
        The log (CSV with its sidecar, or Parquet).
    estimator : str
        A registered estimator (not ``none``).
    gripper : Gripper, optional
        The gripper model; default: the log's, else the reference gripper.
    config : optional
        The estimator's configuration (default: its defaults).
    start_s, stop_s : float, optional
        The window [s] from the log's first sample; the estimator starts fresh at ``start_s``.
    contact_threshold_N : float
        Samples of the window before the force first exceeds this are counted as pre-contact (and flagged).
    bootstrap : int
        Replicates of the parametric bootstrap of the standard errors (0: none).
    """
    from gripforce.logs import Log, read_log

    log = source if isinstance(source, Log) else read_log(source)
    name = str(Path(source)) if isinstance(source, (str, Path)) else getattr(log, "source", "log")
    if estimator == "none":
        raise ConfigError("identification needs an estimator: " + ", ".join(
            n for n in registry.names("estimator") if n != "none"))
    if isinstance(bootstrap, bool) or not isinstance(bootstrap, int) or bootstrap < 0:
        raise ParameterError("bootstrap", bootstrap, "an integer >= 0")
    if isinstance(contact_threshold_N, bool) or not isinstance(contact_threshold_N, (int, float)) or not (
            math.isfinite(contact_threshold_N) and contact_threshold_N >= 0):
        raise ParameterError("contact_threshold_N", contact_threshold_N, "[0, inf) N")
    g = gripper if gripper is not None else (log.gripper or Gripper())
    Ts = float(log.sample_period_s)  # type: ignore[arg-type]
    built = build_estimator(estimator, gripper=g, sample_period_s=Ts, config=config)
    k0, k1 = _window(log.n_samples, Ts, start_s, stop_s)
    y = np.ascontiguousarray(log.force_N[k0:k1], dtype=float)
    u = np.ascontiguousarray(log.u_V[k0:k1], dtype=float)
    es, eo = built.state0.copy(), built.output0.copy()
    trace = np.full((k1 - k0, 12), np.nan)
    done = _run(built.params, es, eo, y, u, trace)
    above = np.flatnonzero(np.abs(y) > contact_threshold_N)
    pre = int(above[0]) if above.size else int(y.shape[0])
    term = "estimator_diverged" if eo["status"][0] != 0.0 else "completed"
    res = LogIdentification(source=name, estimator=estimator, config=built.config, gripper=g,
                            workpiece_true=log.workpiece, sample_period_s=Ts, window=(k0, k1),
                            time_s=(k0 + np.arange(k1 - k0)) * Ts, e1_N=trace[:, 0], workpiece_trace=trace[:, 1:4],
                            theta_trace=trace[:, 4:], termination=term, estimate=eo, pre_contact_samples=pre)
    if done == k1 - k0 and term == "completed":
        res.pinned_at_box_edge = _pinned(built.config, eo["workpiece"][0])
        res.noise_std_N = noise_level(y)
        res.workpiece_stderr = _bootstrap(res, u, bootstrap)
    return res


def noise_level(y: np.ndarray) -> float:
    """The sensor noise [N] of a sampled force: a robust (median absolute deviation) estimate from its second
    differences, which white noise of RMS sigma gives variance 6 sigma^2 while the sampled plant's own curvature
    contributes little at the control rate (the force is smooth between samples, spec §2)."""
    d2 = np.diff(y, 2)
    if d2.size < 8:
        return math.nan
    mad = float(np.median(np.abs(d2 - np.median(d2))))
    return 1.4826 * mad / math.sqrt(6.0)


def _bootstrap(res: LogIdentification, u: np.ndarray, replicates: int) -> np.ndarray:
    """Standard errors of (m_w, b_w, k_w): the spread of the estimator over replicates of the identified plant."""
    from gripforce.scenario import Protocol, Scenario, Sensor, SimulationConfig
    from gripforce.sim.batch import simulate_batch

    if replicates < 2:
        return np.full(3, np.nan)
    est = res._tracked()[-1]
    if not np.all(np.isfinite(est)) or not np.all(est > 0):
        return np.full(3, np.nan)
    wp = Workpiece(m_w=float(est[0]), b_w=float(est[1]), k_w=float(est[2]))
    n = u.shape[0]
    Ts = res.sample_period_s
    sc = Scenario(gripper=res.gripper, workpiece=wp, controller="sta", estimator=res.estimator,
                  estimator_config=res.config, sensor=Sensor(noise_std_N=res.noise_std_N),
                  simulation=SimulationConfig(sample_period_s=Ts),
                  protocol=Protocol(identification_s=n * Ts, force_phase_s=0.0, excitation="none"))
    batch = simulate_batch([sc] * replicates, excitation=u, seed=0)
    ok = batch.termination == 0
    if ok.sum() < 2:
        return np.full(3, np.nan)
    reps = batch.estimates["workpiece"][ok] if np.all(np.isfinite(res.estimate["workpiece"][0])) else \
        workpieces_from_thetas(batch.estimates["theta"][ok], res.gripper, res.config.lambdas)
    return np.std(reps, axis=0, ddof=1)
