"""Calibrate the gripper from recorded logs: a grey-box output-error fit of the lumped parameters (issue #15).

The fitted parameters are the lumped ``M, B, K_u, k_s, b_s`` of spec §2, and ``L_a`` when the plant has
armature inductance (spec §8). Each log is simulated with the exact sampled-data model of
:mod:`gripforce.calibration.model` under its own recorded input, its initial state eliminated by linear least
squares, and ``scipy.optimize.least_squares`` minimises the output error over the log-parameters. What each
experiment can identify, and why a force log needs a known reference workpiece or an encoder log, is in
docs/calibration.md; :meth:`CalibrationProblem.invariant_directions` checks it before fitting.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from scipy.optimize import least_squares

from gripforce.calibration.problem import LUMPED, MIN_CALIBRATION_SAMPLES, CalibrationProblem
from gripforce.calibration.result import CalibrationResult
from gripforce.errors import ConfigError, ParameterError
from gripforce.logs import Log
from gripforce.safeio import oserror_text

__all__ = ["LUMPED", "MIN_CALIBRATION_SAMPLES", "CalibrationProblem", "CalibrationResult", "calibrate",
           "write_gripper_toml"]

_BOUND = math.log(1e3)  # each parameter stays within a factor 1e3 of its starting value
_STARTS = 3  # starts of the force-only fit of an unknown workpiece
_HOPS = (0.88, 1 / 0.88)  # restarts along (M, k_s, b_s), see _hop


# ---------------------------------------------------------------------------------------------- solving
@dataclass
class _Fit:
    theta: np.ndarray
    weights: np.ndarray
    status: int
    message: str
    nfev: int
    at_bound: bool = False


def _solve(prob: CalibrationProblem, max_nfev: int) -> _Fit:
    """Least squares, reweighting each log by its residual RMS until the weights settle (Gaussian ML)."""
    n_exp = len(prob.experiments)
    theta = np.zeros(len(prob.theta_names))
    weights = np.array([max(float(np.sqrt(np.mean(r * r))), 1e-300) for r, _ in prob.experiment_residuals(theta)])
    lo, hi = -_BOUND * np.ones_like(theta), _BOUND * np.ones_like(theta)
    fit = None
    for _ in range(1 if n_exp == 1 else 6):
        res = least_squares(prob.residual, theta, jac="2-point", bounds=(lo, hi), args=(weights,),
                            xtol=1e-10, max_nfev=max_nfev)
        theta = res.x
        fit = _Fit(theta, weights, res.status, res.message, res.nfev, bool(np.any(res.active_mask != 0)))
        new = np.array([max(float(np.sqrt(np.mean(r * r))), 1e-300) for r, _ in prob.experiment_residuals(theta)])
        if np.max(np.abs(new / weights - 1.0)) < 1e-3:
            break
        weights = new
    assert fit is not None
    fit.weights = weights
    return fit


def _staged_start(prob: CalibrationProblem, max_nfev: int) -> CalibrationProblem:
    """The problem again, started from sub-fits, when it fits workpieces alongside the gripper.

    The joint fit of an unknown workpiece and the gripper can fall into a wrong minimum from a start 30 %
    off. The force logs alone determine everything up to the common impedance scale (fitted with ``k_s``
    held, if nothing else pins the scale); the encoder logs alone, with that fit's ``K_u`` held, give ``M``
    and so the scale; the joint fit then starts from the rescaled result.
    """
    if not prob.nuisance:
        return prob
    extra: tuple[str, ...] = ()
    if prob.derived(free=False, wp_start=prob.wp_start).invariant_directions().shape[0] and "k_s" not in prob.hold:
        extra = ("k_s",)
    if prob.derived(free=False, extra_hold=extra, wp_start=prob.wp_start).invariant_directions().shape[0]:
        return prob  # nothing to stage: the check of the full problem has the final word
    # The force-only fit has local minima in the workpiece: start it from the best few grid points (computed
    # with the same starting gripper as here).
    best: tuple[float, dict[str, float], dict[int, tuple[float, float, float]]] = (math.inf, {}, {})
    for rank in range(_STARTS):
        trial = prob.derived(free=False, extra_hold=extra, wp_start={i: g[rank][1] for i, g in prob.grids.items()})
        theta = _solve(trial, max_nfev).theta
        r = trial.residual(theta)
        if float(r @ r) < best[0]:
            best = (float(r @ r), *trial.values(theta))
    _, vals, wps = best
    if extra and prob.experiments[-1].kind == "free":
        free = prob.derived(contact=False, extra_hold=("k_s", "b_s", "K_u"), start={"K_u": vals["K_u"]})
        if not free.invariant_directions().shape[0] and "M" not in prob.hold:
            alpha = free.values(_solve(free, max_nfev).theta)[0]["M"] / vals["M"]
            vals = {**vals, **{n: vals[n] * alpha for n in ("M", "B", "k_s", "b_s")}}
            wps = {i: (alpha * wp[0], alpha * wp[1], alpha * wp[2]) for i, wp in wps.items()}
    return prob.derived(start={n: v for n, v in vals.items() if n not in prob.hold}, wp_start=wps)


def _cost(prob: CalibrationProblem, fit: _Fit) -> float:
    r = prob.residual(fit.theta, fit.weights)
    return float(r @ r)


def _hop(prob: CalibrationProblem, fit: _Fit, max_nfev: int) -> _Fit:
    """Restart from the solution moved along ``(M, k_s, b_s)`` and keep the lowest cost.

    The output-error cost can have a second minimum with ``M``, ``k_s`` and ``b_s`` all about 13 % off and
    residuals as white as at the truth (seen on a light reference workpiece, 1 gripper in 40; see
    docs/calibration.md): a start from anywhere in the +-30 % box can fall into either.
    """
    if not {"M", "k_s", "b_s"} <= set(prob.names):
        return fit
    best, best_cost = fit, _cost(prob, fit)
    vals, wps = prob.values(fit.theta)
    for alpha in _HOPS:
        trial_prob = prob.derived(start={n: v * alpha if n in ("M", "k_s", "b_s") else v for n, v in vals.items()
                                         if n not in prob.hold}, wp_start=wps)
        trial = _solve(trial_prob, max_nfev)
        # Compared on the original problem's parameters and weights.
        moved = _Fit(prob.theta_of(*trial_prob.values(trial.theta)), best.weights, trial.status, trial.message,
                     trial.nfev, trial.at_bound)
        cost = _cost(prob, moved)
        if cost < best_cost * (1 - 1e-9):
            best, best_cost = moved, cost
    return best


def calibrate(contact_logs: Sequence[Log] = (), *, free_logs: Sequence[Log] = (), reference: Any = None,
              gripper: Any = None, hold: Sequence[str] = (), inductance_H: float | None = None, lags: int = 20,
              max_nfev: int = 200, u_max_V: float | None = None) -> CalibrationResult:
    """Fit the lumped gripper parameters to recorded logs.

    Parameters
    ----------
    contact_logs : sequence of Log
        Force logs of the finger squeezing a workpiece (the grasp kept throughout).
    free_logs : sequence of Log
        Encoder logs (``position_m``) of the finger moving in free space.
    reference : Workpiece or sequence of (Workpiece or None), optional
        The known workpiece of each contact log; default: the workpiece in each log's metadata, else
        unknown (fitted with the gripper, which then needs an encoder log or a held parameter).
    gripper : Gripper, optional
        The given gripper: the starting point, the held values and the physical fields kept when the
        result is written as a gripper (default: the first log's, else the reference gripper).
    hold : sequence of str
        Lumped parameters kept at their given values.
    inductance_H : float, optional
        The plant has armature inductance; fit ``L_a`` starting here [H] (default: the given gripper's
        ``L_a`` if it has one above 0, else no inductance).
    lags : int
        Lags of the Ljung-Box whiteness test.
    max_nfev : int
        Budget of residual evaluations per least-squares pass.
    u_max_V : float, optional
        The amplifier limit [V] for the saturation check (default: each log's, else 24 V).

    Raises
    ------
    ConfigError
        A bad log, or parameters the logs cannot identify (the message says which and what to add).
    """
    if isinstance(lags, bool) or not isinstance(lags, int) or not 1 <= lags < MIN_CALIBRATION_SAMPLES // 5:
        raise ParameterError("lags", lags, f"an integer in [1, {MIN_CALIBRATION_SAMPLES // 5 - 1}]")
    prob = CalibrationProblem(contact_logs, free_logs=free_logs, reference=reference, gripper=gripper, hold=hold,
                              inductance_H=inductance_H, u_max_V=u_max_V)
    prob = _staged_start(prob, max_nfev)
    fit = _hop(prob, _solve(prob, max_nfev), max_nfev)
    return CalibrationResult.build(prob, fit.theta, fit.weights, fit.status, fit.message, fit.nfev, fit.at_bound,
                                   lags)


def write_gripper_toml(result: CalibrationResult, path: str | Path) -> Path:
    """Write the calibrated gripper as a TOML file that every command's ``--config`` accepts."""
    p = Path(path)
    try:
        p.write_text(result.to_toml(), encoding="utf-8")
    except OSError as exc:
        raise ConfigError(f"cannot write {str(p)!r}: {oserror_text(exc)}") from None
    return p
