"""The identification experiment (issue #3): open-loop excitation, one estimator adapting, a report.

The plant is simulated exactly under zero-order hold (the compiled simulator of :mod:`gripforce.simulate`);
the estimator sees only the sampled, optionally noisy force and the held input, as on hardware.

>>> from gripforce.identify import identify
>>> res = identify(estimator="physical", duration_s=1.0)          # doctest: +SKIP
>>> res.summary()["k_w"]                                           # doctest: +SKIP
500.0000...

Definitions used in the report (:meth:`IdentificationResult.summary`)
--------------------------------------------------------------------
``theta_rel_error``
    ``max_i |thetahat_i - theta_i| / |theta_i|`` over the 8 canonical parameters ``(a_1..4, b_1..4)`` at the
    end of the run; ``theta`` is the true canonical parameter vector of the plant for the estimator's
    ``lambda_2..4`` (spec §4.1). ``None`` if the estimate is not finite.
``time_to_1pct_s``
    The first time ``t_k = k Ts`` after which the relative errors of ``k_w`` and ``b_w`` both stay below 1 %
    until the end of the run (0 if they never exceed it; ``None`` if they exceed it at the last sample or the
    estimator diverged). For ``physical``, ``k_w`` and ``b_w`` are the estimator's own (box-projected)
    estimates. For the canonical-only estimators (``paper``, ``rls``) they are recovered from ``thetahat`` at
    every trace sample, as :func:`gripforce.canonical.tf_from_canonical` followed by
    :func:`gripforce.canonical.workpiece_from_tf` would (a vectorised evaluation of the same formulas).
``converged``
    ``True`` iff the estimator did not diverge and ``time_to_1pct_s`` is not ``None``, i.e. ``k_w`` and
    ``b_w`` (estimated, or recovered from ``thetahat``) are within 1 % of the truth at the end of the run
    and have stayed so since ``time_to_1pct_s``.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from gripforce.canonical import canonical_from_workpiece, tf_from_canonical
from gripforce.errors import ConfigError, ParameterError
from gripforce.params import Gripper
from gripforce.sim import engine

__all__ = ["CONVERGED_CRITERION", "EXCITATIONS", "IdentificationResult", "identify", "workpieces_from_thetas"]

EXCITATIONS = ("multisine", "prbs")
"""Named excitations (spec §6 multisine, and a PRBS); a user-given signal is an array instead."""

CONVERGED_CRITERION = ("not diverged, and k_w and b_w (estimated, or recovered from theta-hat for the canonical-only "
                       "estimators) within 1 % of the truth from time_to_1pct_s to the end of the run")
TOLERANCE = 0.01  # the 1 % of time_to_1pct_s and converged

# Trace columns kept in the identification result (the closed-loop ones are meaningless in open loop).
_KEPT = ("y_true_N", "y_meas_N", "u_V", "e1_N", "m_w_hat_kg", "b_w_hat_N_s_per_m", "k_w_hat_N_per_m",
         "a1_hat", "a2_hat", "a3_hat", "a4_hat", "b1_hat", "b2_hat", "b3_hat", "b4_hat")
_THETA_COLS = _KEPT[7:]

# Shortcut keyword arguments of :func:`identify` and the scenario field each one sets.
_SHORTCUTS = {"k_w": ("workpiece", "k_w"), "b_w": ("workpiece", "b_w"), "m_w": ("workpiece", "m_w"),
              "noise_std_N": ("sensor", "noise_std_N"), "seed": ("sensor", "seed"),
              "sample_period_s": ("simulation", "sample_period_s")}


def _rel(est: np.ndarray, true: float) -> np.ndarray:
    # A true value of 0 (b_w = 0 is valid) gives inf/nan: reported as such, without a warning on stderr.
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.abs(np.asarray(est, dtype=float) - true) / abs(true)


def _time_to_tol(err: np.ndarray, Ts: float, tol: float = TOLERANCE) -> float | None:
    """First ``t_k`` after which ``err`` stays below ``tol`` to the end (NaN counts as above)."""
    bad = ~(err < tol)
    if bad.size == 0 or bad[-1]:
        return None
    idx = np.flatnonzero(bad)
    return 0.0 if idx.size == 0 else float((idx[-1] + 1) * Ts)


def workpieces_from_thetas(theta: np.ndarray, gripper: Gripper, lambdas: tuple[float, float, float]) -> np.ndarray:
    """``(m_w, b_w, k_w)`` recovered from canonical estimates ``theta`` (shape ``(n, 8)``), one row each.

    The same computation as :func:`gripforce.canonical.tf_from_canonical` then
    :func:`gripforce.canonical.workpiece_from_tf` (weighted linear least squares on the 9 coefficients of the
    monic ``(N, D)``), vectorised over rows and without the workpiece validation, so that a nonsensical
    estimate gives nonsensical (even negative) numbers instead of an exception. Non-finite rows give NaN.
    """
    th = np.atleast_2d(np.asarray(theta, dtype=float))
    n = th.shape[0]
    # tf_from_canonical is affine in theta: evaluate it on the basis vectors.
    z = np.zeros(4)
    num0, den0 = tf_from_canonical(z, z, lambdas)
    base = np.concatenate([num0, den0])
    lin = np.empty((9, 8))
    for i in range(8):
        e = np.zeros(8)
        e[i] = 1.0
        nu, de = tf_from_canonical(e[:4], e[4:], lambdas)
        lin[:, i] = np.concatenate([nu, de]) - base
    target = base[None, :] + th @ lin.T  # (n, 9): monic (N, D), den[0] = 1

    g = gripper

    def raw(mw: float, bw: float, kw: float) -> np.ndarray:
        zwzs = np.polymul([mw, bw, kw], [g.b_s, g.k_s])
        den_raw = np.polyadd(np.polymul([g.M, g.B, 0.0], np.polyadd([mw, bw, kw], [g.b_s, g.k_s])), zwzs)
        zwzs = np.concatenate([np.zeros(4 - zwzs.size), zwzs])
        den_raw = np.concatenate([np.zeros(5 - den_raw.size), den_raw])
        return np.concatenate([g.K_u * zwzs, den_raw])

    p0 = raw(0.0, 0.0, 0.0)
    cols = [raw(1.0, 0.0, 0.0) - p0, raw(0.0, 1.0, 0.0) - p0, raw(0.0, 0.0, 1.0) - p0]
    out = np.full((n, 3), np.nan)
    ok = np.all(np.isfinite(target), axis=1)
    if not np.any(ok):
        return out
    tg = target[ok]
    mat = np.empty((tg.shape[0], 9, 3))
    mat[:, :, 0] = cols[0][None, :] - g.M * tg
    mat[:, :, 1] = cols[1][None, :]
    mat[:, :, 2] = cols[2][None, :]
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        w = 1.0 / np.maximum(np.abs(tg) * g.M, np.abs(p0)[None, :] + 1e-300)
        w = np.where(np.isfinite(w), w, 1.0)
        sol = np.einsum("nij,nj->ni", np.linalg.pinv(mat * w[:, :, None]), -p0[None, :] * w)
    out[ok] = sol  # columns (m_w, b_w, k_w)
    return out


@dataclass
class IdentificationResult:
    """One identification run: the trace, the final estimates and the truth."""

    scenario: Any  # gripforce.simulate.Scenario
    excitation: str
    time_s: np.ndarray
    signals: dict[str, np.ndarray]
    termination: str
    theta_hat: np.ndarray
    theta_true: np.ndarray
    workpiece_hat: np.ndarray | None  # (m_w, b_w, k_w), physical only
    _tracked: np.ndarray | None = dataclasses.field(default=None, repr=False)

    @property
    def estimator(self) -> str:
        return str(self.scenario.estimator)

    @property
    def sample_period_s(self) -> float:
        return float(self.scenario.sample_period_s)

    @property
    def duration_s(self) -> float:
        return float(self.time_s.shape[0] * self.sample_period_s)

    @property
    def diverged(self) -> bool:
        """The estimate became NaN or inf (the run stopped there)."""
        return self.termination == "estimator_diverged" or not bool(np.all(np.isfinite(self.theta_hat)))

    @property
    def theta_rel_error(self) -> float:
        """``max_i |thetahat_i - theta_i| / |theta_i|`` at the end (NaN if diverged)."""
        if self.diverged:
            return math.nan
        return float(np.max(np.abs(self.theta_hat - self.theta_true) / np.abs(self.theta_true)))

    def tracked_workpiece(self) -> np.ndarray:
        """``(m_w, b_w, k_w)`` per trace sample: the estimates, or recovered from ``thetahat`` (see module doc)."""
        if self._tracked is None:
            if self.estimator == "physical":
                s = self.signals
                self._tracked = np.column_stack([s["m_w_hat_kg"], s["b_w_hat_N_s_per_m"], s["k_w_hat_N_per_m"]])
            else:
                th = np.column_stack([self.signals[c] for c in _THETA_COLS])
                self._tracked = workpieces_from_thetas(th, self.scenario.model_gripper or self.scenario.gripper,
                                                       self.scenario.estimator_config.lambdas)
        return self._tracked

    @property
    def time_to_1pct_s(self) -> float | None:
        if self.diverged:
            return None
        wp = self.scenario.workpiece
        tr = self.tracked_workpiece()
        err = np.maximum(_rel(tr[:, 2], wp.k_w), _rel(tr[:, 1], wp.b_w))
        return _time_to_tol(err, self.sample_period_s)

    @property
    def converged(self) -> bool:
        return (not self.diverged) and self.time_to_1pct_s is not None

    def summary(self) -> dict[str, Any]:
        """The ``gripforce identify --json`` object (non-finite numbers are for the printer to null)."""
        sc = self.scenario
        wp = sc.workpiece
        div = self.diverged
        out: dict[str, Any] = {"estimator": self.estimator}
        if self.workpiece_hat is not None and not div:
            m, b, k = (float(v) for v in self.workpiece_hat)
            out.update(k_w=k, b_w=b, m_w=m)
        else:
            out.update(k_w=None, b_w=None, m_w=None)
        nan8 = [None] * 4
        out["a"] = nan8 if div else [float(v) for v in self.theta_hat[:4]]
        out["b"] = nan8 if div else [float(v) for v in self.theta_hat[4:]]
        out["a_true"] = [float(v) for v in self.theta_true[:4]]
        out["b_true"] = [float(v) for v in self.theta_true[4:]]
        out["theta_rel_error"] = None if div else self.theta_rel_error
        out["converged"] = self.converged
        out["converged_criterion"] = CONVERGED_CRITERION
        out["time_to_1pct_s"] = self.time_to_1pct_s
        out["diverged"] = div
        out["termination"] = self.termination
        if out["k_w"] is not None:
            out["k_w_rel_error"] = float(_rel(out["k_w"], wp.k_w))
            out["b_w_rel_error"] = float(_rel(out["b_w"], wp.b_w))
        else:
            out["k_w_rel_error"] = out["b_w_rel_error"] = None
        if self.estimator != "physical":
            rec = self.tracked_workpiece()[-1] if not div else np.full(3, np.nan)
            out["recovered_from_theta"] = {"k_w": float(rec[2]), "b_w": float(rec[1]), "m_w": float(rec[0])}
        e1 = self.signals["e1_N"]
        n10 = max(1, e1.shape[0] // 10)
        with np.errstate(over="ignore", invalid="ignore"):
            out["e1_rms_first_10pct_N"] = float(np.sqrt(np.mean(e1[:n10] ** 2)))
            out["e1_rms_last_10pct_N"] = float(np.sqrt(np.mean(e1[-n10:] ** 2)))
        out["workpiece_true"] = {"k_w": wp.k_w, "b_w": wp.b_w, "m_w": wp.m_w}
        out.update(excitation=self.excitation, duration_s=self.duration_s, sample_period_s=self.sample_period_s,
                   noise_std_N=sc.sensor.noise_std_N, seed=sc.sensor.seed)
        return out

    def to_dataframe(self) -> Any:
        """The trace as a ``pandas.DataFrame`` indexed by time [s], with the tracked ``k_w``, ``b_w`` errors."""
        import pandas as pd

        df = pd.DataFrame({"t_s": self.time_s, **self.signals})
        tr = self.tracked_workpiece()
        wp = self.scenario.workpiece
        df["k_w_tracked_N_per_m"] = tr[:, 2]
        df["b_w_tracked_N_s_per_m"] = tr[:, 1]
        df["k_w_rel_error"] = _rel(tr[:, 2], wp.k_w)
        df["b_w_rel_error"] = _rel(tr[:, 1], wp.b_w)
        th = np.column_stack([self.signals[c] for c in _THETA_COLS])
        with np.errstate(invalid="ignore"):
            df["theta_rel_error"] = np.max(np.abs(th - self.theta_true) / np.abs(self.theta_true), axis=1)
        return df.set_index("t_s")

    def plot(self, path: str | Path | None = None, **options: Any) -> Any:
        """Estimates against the truth over time, log axes; saved to ``path`` if given (requires matplotlib).

        ``options`` (``format``, ``dpi``, ``show``) are those of
        :func:`gripforce.plotting.identify.plot_identification`.
        """
        from gripforce.plotting.identify import plot_identification

        return plot_identification(self, path, **options)


def _samples(duration_s: float, Ts: float) -> int:
    """Number of samples of an experiment of ``duration_s`` at period ``Ts`` (validated)."""
    if isinstance(duration_s, bool) or not isinstance(duration_s, (int, float)) or not math.isfinite(duration_s) \
            or duration_s <= 0:
        raise ParameterError("duration_s", duration_s, "(0, inf) s")
    if Ts > duration_s * (1 + 1e-9):
        raise ParameterError("sample_period_s", Ts, f"(0, duration = {duration_s:g}] s",
                             "the sample period must not exceed the duration")
    return max(1, int(round(duration_s / Ts)))


def identification_protocol(protocol: Any, n: int, Ts: float, excitation: str) -> Any:
    """The open-loop protocol of an identification run of ``n`` samples: no force phase (see :func:`identify`)."""
    return dataclasses.replace(protocol, identification_s=n * Ts, force_phase_s=0.0, excitation=excitation,
                               adapt_during_force=False)


def _run_scenario(sc: Any, changes: Mapping[str, Any], duration_s: float, excitation: str) -> tuple[Any, int]:
    """Apply ``changes`` and the identification protocol to ``sc`` in one validated step."""
    direct = {k: v for k, v in changes.items() if k not in _SHORTCUTS and k not in ("controller", "controller_config")}
    grouped: dict[str, dict[str, Any]] = {}
    for key, value in changes.items():
        if key in _SHORTCUTS:
            table, fname = _SHORTCUTS[key]
            grouped.setdefault(table, {})[fname] = value
    tables = {}
    for table in ("workpiece", "sensor", "simulation", "protocol"):
        obj = direct.pop(table, getattr(sc, table))
        if table in grouped:
            obj = dataclasses.replace(obj, **grouped[table])
        tables[table] = obj
    Ts = tables["simulation"].sample_period_s
    n = _samples(duration_s, Ts)
    # Open loop throughout, with a controller that needs no estimator (it never acts on the experiment).
    tables["protocol"] = identification_protocol(tables["protocol"], n, Ts, excitation)
    return sc.replace(controller="vss", **tables, **direct), n


def identify(scenario: Any = None, *, duration_s: float = 1.0, excitation: str | np.ndarray = "multisine",
             **changes: Any) -> IdentificationResult:
    """Run an open-loop identification experiment and return its trace and report.

    Parameters
    ----------
    scenario : gripforce.simulate.Scenario, optional
        Gripper, workpiece, estimator (and its configuration), sensor and sample period. The controller and
        the force phase are ignored: the run is open loop, the estimator adapts throughout.
    duration_s : float
        Length of the experiment [s], rounded to a whole number of sample periods; it must be positive and
        at least one sample period.
    excitation : {"multisine", "prbs"} or array
        The spec §6 multisine (default), the PRBS of :func:`gripforce.simulate.prbs`, or a user-given input
        [V], one value per sample. Offset, amplitude and PRBS bit length come from ``scenario.protocol``
        (defaults 0.5 V, 0.12 V, 2 ms).
    **changes
        Scenario fields (``workpiece=``, ``estimator=``, ``estimator_config=``, ``sensor=``, ...) or the
        shortcuts ``k_w``, ``b_w``, ``m_w``, ``noise_std_N``, ``seed``, ``sample_period_s``.
    """
    from gripforce.simulate import Scenario, simulate_batch

    sc0 = scenario if scenario is not None else Scenario()
    ex_name = excitation if isinstance(excitation, str) else "user"
    if ex_name != "user" and ex_name not in EXCITATIONS:
        raise ConfigError(f"unknown excitation {excitation!r}; valid: {', '.join(EXCITATIONS)} or an array")
    run, n = _run_scenario(sc0, changes, duration_s, ex_name if ex_name != "user" else "none")
    if run.estimator in (None, "none"):
        raise ConfigError("identification needs an estimator: paper, rls or physical")
    Ts = run.sample_period_s
    user_u: np.ndarray | None = None
    if ex_name == "user":
        user_u = np.asarray(excitation, dtype=float).reshape(-1)
        if user_u.shape != (n,) or not np.all(np.isfinite(user_u)):
            raise ParameterError("excitation", f"{user_u.size} samples",
                                 f"{n} finite samples [V] (duration {duration_s:g} s at Ts = {Ts:g} s)")
    batch = simulate_batch([run], n_traces=1, excitation=user_u)
    tr = batch.traces[0, :n]
    signals = {name: tr[:, j].copy() for j, name in enumerate(engine.TRACE_SIGNALS) if name in _KEPT}
    term = engine.TERMINATIONS[int(batch.termination[0])]
    e = np.concatenate([batch.estimates["workpiece"][0], batch.estimates["theta"][0]])
    theta_hat = e[3:].copy()
    if term == "estimator_diverged" or not np.all(np.isfinite(theta_hat)):
        theta_hat = np.full(8, np.nan)
        term = "estimator_diverged"
    a_t, b_t = canonical_from_workpiece(run.gripper, run.workpiece, run.estimator_config.lambdas)
    wp_hat = e[:3].copy() if run.estimator == "physical" else None
    return IdentificationResult(scenario=run, excitation=ex_name, time_s=np.arange(n) * Ts, signals=signals,
                                termination=term, theta_hat=theta_hat, theta_true=np.concatenate([a_t, b_t]),
                                workpiece_hat=wp_hat)

