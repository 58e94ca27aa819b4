"""The calibration problem: logs, their models, residuals, Jacobian and identifiability (see calibrate.py)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from gripforce.calibration.model import contact_model, free_model, projected_residual, responses
from gripforce.calibration.result import electrical_share
from gripforce.errors import ConfigError, ParameterError
from gripforce.logs import SATURATION_SAMPLES, Log, check_saturation

LUMPED = ("M", "B", "K_u", "k_s", "b_s", "L_a")
"""The lumped parameters, in this order everywhere (``L_a`` only with armature inductance)."""
MIN_CALIBRATION_SAMPLES = 500
"""A calibration log needs at least this many samples."""
_WP = ("k_w", "b_w", "m_w")
_FREE_INVOLVES = ("M", "B", "K_u", "L_a")  # a free-space log does not load the sensor


def _lumped_of(g: Any) -> dict[str, float]:
    return {"M": g.M, "B": g.B, "K_u": g.K_u, "k_s": g.k_s, "b_s": g.b_s, "L_a": float(getattr(g, "L_a", 0.0))}


@dataclass(frozen=True)
class _Experiment:
    kind: str  # "contact" (output force_N) or "free" (output position_m)
    log: Log
    workpiece: tuple[float, float, float] | None  # (k_w, b_w, m_w); None: fitted with the gripper
    reference_source: str

    @property
    def y(self) -> np.ndarray:
        return self.log.force_N if self.kind == "contact" else self.log.position_m  # type: ignore[return-value]


def _check_contact(log: Log) -> None:
    """A contact log must keep the grasp: no stretch with force_N <= 0 (pre-contact or released)."""
    low = np.concatenate([[False], log.force_N <= 0.0, [False]]).astype(np.int8)
    d = np.diff(low)
    for s, e in zip(np.flatnonzero(d == 1), np.flatnonzero(d == -1), strict=True):
        if e - s >= SATURATION_SAMPLES:
            raise ConfigError(f"{log.source}: row {s}, column force_N: force <= 0 N for {e - s} samples: the finger "
                              "is not in contact there and the in-contact model does not apply; trim the log to "
                              "the grasp")


def _check_log(log: Log, kind: str, u_max_V: float | None) -> None:
    if not isinstance(log, Log):
        raise ConfigError(f"calibrate takes gripforce.logs.Log objects, got {type(log).__name__}")
    if log.n_samples < MIN_CALIBRATION_SAMPLES:
        raise ConfigError(f"{log.source}: row {log.n_samples}, column time_s: {log.n_samples} samples; calibration "
                          f"needs at least {MIN_CALIBRATION_SAMPLES}")
    check_saturation(log, u_max_V=u_max_V)
    if kind == "contact":
        _check_contact(log)
    elif log.position_m is None:
        raise ConfigError(f"{log.source}: header: column position_m is missing: a free-space log is an encoder log")


class CalibrationProblem:
    """The output-error least-squares problem of a set of logs; :func:`calibrate` builds and solves it.

    The unknowns ``theta`` are natural logarithms of the fitted parameters relative to their starting
    values: the fitted lumped parameters (``names``), then ``k_w, b_w, m_w`` of each contact log without a
    reference workpiece. The arguments are those of :func:`calibrate`, and: ``check=False`` skips the
    identifiability check (to study a deficient problem); ``start`` (lumped values, held ones included) and
    ``wp_start`` (per contact-log index) move the point ``theta = 0`` away from the given gripper.
    """

    def __init__(self, contact_logs: Sequence[Log] = (), *, free_logs: Sequence[Log] = (),
                 reference: Any = None, gripper: Any = None, hold: Sequence[str] = (),
                 inductance_H: float | None = None, check: bool = True, start: dict[str, float] | None = None,
                 wp_start: dict[int, tuple[float, float, float]] | None = None, u_max_V: float | None = None
                 ) -> None:
        from gripforce.params import Gripper, Workpiece

        contact_logs, free_logs = list(contact_logs), list(free_logs)
        if not contact_logs and not free_logs:
            raise ConfigError("calibration needs at least one log")
        for log in contact_logs:
            _check_log(log, "contact", u_max_V)
        for log in free_logs:
            _check_log(log, "free", u_max_V)
        refs = list(reference) if isinstance(reference, (list, tuple)) else [reference] * len(contact_logs)
        if len(refs) != len(contact_logs):
            raise ConfigError(f"{len(refs)} reference workpieces for {len(contact_logs)} contact logs")
        exps = []
        for log, ref in zip(contact_logs, refs, strict=True):
            if ref is not None and not isinstance(ref, Workpiece):
                raise ConfigError(f"a reference workpiece must be a Workpiece, got {type(ref).__name__}")
            wp, src = (ref, "given") if ref is not None else (log.workpiece, "log metadata")
            exps.append(_Experiment("contact", log, None if wp is None else (wp.k_w, wp.b_w, wp.m_w),
                                    src if wp is not None else "unknown: fitted"))
        exps += [_Experiment("free", log, None, "none needed") for log in free_logs]
        self.experiments: tuple[_Experiment, ...] = tuple(exps)
        g0 = gripper if gripper is not None else next(
            (log.gripper for log in (*contact_logs, *free_logs) if log.gripper is not None), None)
        self.gripper_given = g0 if g0 is not None else Gripper()
        if not isinstance(self.gripper_given, Gripper):
            raise ConfigError(f"gripper must be a Gripper, got {type(self.gripper_given).__name__}")
        given_start = start
        start = _lumped_of(self.gripper_given)
        if inductance_H is not None:
            if isinstance(inductance_H, bool) or not isinstance(inductance_H, (int, float)) \
                    or not (math.isfinite(inductance_H) and inductance_H > 0):
                raise ParameterError("inductance_H", inductance_H, "(0, inf) H")
            start["L_a"] = float(inductance_H)
        self.has_inductance = start["L_a"] > 0.0
        hold = (hold,) if isinstance(hold, str) else tuple(hold)
        bad = sorted(set(hold) - set(LUMPED))
        if bad:
            raise ConfigError(f"cannot hold {', '.join(bad)}: the lumped parameters are {', '.join(LUMPED)}")
        if "L_a" in hold and not self.has_inductance:
            raise ConfigError("cannot hold L_a: the plant has no armature inductance (give inductance_H)")
        self.hold = tuple(n for n in LUMPED if n in hold)
        involved = {n for e in exps for n in (_FREE_INVOLVES if e.kind == "free" else LUMPED)}
        self.names = tuple(n for n in LUMPED if n not in self.hold and (n != "L_a" or self.has_inductance))
        unused = [n for n in self.names if n not in involved]
        start.update({k: float(v) for k, v in (given_start or {}).items()})  # a staged start (_staged_start)
        self.start = start
        self.phi = electrical_share(self.gripper_given)
        self.R_a = self.gripper_given.R_a
        self.nuisance = [i for i, e in enumerate(exps) if e.kind == "contact" and e.workpiece is None]
        self.theta_names = list(self.names) + [f"{w}[{exps[i].log.source}]" for i in self.nuisance for w in _WP]
        if check:  # before the grid search below: refuse early
            if unused:
                raise ConfigError(f"no log depends on {', '.join(unused)}: a free-space log does not load the "
                                  f"sensor; add a contact log or hold them (hold={tuple(unused)!r})")
            dirs = self.invariant_directions()
            if dirs.shape[0]:
                raise ConfigError(_not_identifiable_message(self.theta_names, dirs[0]))
        self.grids = {i: self.workpiece_grid(i) for i in self.nuisance if i not in (wp_start or {})}
        self.wp_start = {i: (wp_start or {}).get(i) or self.grids[i][0][1] for i in self.nuisance}
        self.args: dict[str, Any] = {"contact_logs": contact_logs, "free_logs": free_logs,
                     "gripper": self.gripper_given, "u_max_V": u_max_V,
                     "hold": self.hold, "inductance_H": start["L_a"] if self.has_inductance else None,
                     "reference": [None if e.workpiece is None else Workpiece(k_w=e.workpiece[0], b_w=e.workpiece[1],
                                                                              m_w=e.workpiece[2])
                                   for e in exps if e.kind == "contact"]}

    def derived(self, *, contact: bool = True, free: bool = True, extra_hold: Sequence[str] = (),
                start: dict[str, float] | None = None,
                wp_start: dict[int, tuple[float, float, float]] | None = None) -> CalibrationProblem:
        """The same settings with the contact or free logs left out, more parameters held or another start.

        Not checked for identifiability (the fit stages use it on purpose on partial problems).
        """
        a = self.args
        return CalibrationProblem(a["contact_logs"] if contact else (), free_logs=a["free_logs"] if free else (),
                                  reference=a["reference"] if contact else None, gripper=a["gripper"],
                                  hold=(*a["hold"], *extra_hold), inductance_H=a["inductance_H"], check=False,
                                  start=start, wp_start=wp_start, u_max_V=a["u_max_V"])

    # ----------------------------------------------------------------------------------- parameters
    def values(self, theta: np.ndarray) -> tuple[dict[str, float], dict[int, tuple[float, float, float]]]:
        """Lumped values (fitted and held) and the fitted workpieces, at ``theta``."""
        th = np.asarray(theta, dtype=float)
        vals = dict(self.start)
        for j, n in enumerate(self.names):
            vals[n] = self.start[n] * math.exp(th[j])
        wps = {}
        for m, i in enumerate(self.nuisance):
            t = th[len(self.names) + 3 * m: len(self.names) + 3 * m + 3]
            s = self.wp_start[i]
            wps[i] = (s[0] * math.exp(t[0]), s[1] * math.exp(t[1]), s[2] * math.exp(t[2]))
        return vals, wps

    def theta_of(self, values: dict[str, float], workpieces: dict[int, tuple[float, float, float]] | None = None
                 ) -> np.ndarray:
        """The ``theta`` of given lumped values (and fitted-workpiece values), e.g. the truth in a test."""
        th = [math.log(values[n] / self.start[n]) for n in self.names]
        for i in self.nuisance:
            wp = (workpieces or {})[i]
            th += [math.log(wp[k] / self.wp_start[i][k]) for k in range(3)]
        return np.array(th)

    # ------------------------------------------------------------------------------------ residuals
    def _model(self, e: _Experiment, vals: dict[str, float], wp: tuple[float, float, float] | None
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        tau = vals["L_a"] / self.R_a if self.has_inductance else 0.0
        if e.kind == "free":
            return free_model(vals["M"], vals["B"], vals["K_u"], tau, self.phi)
        k_w, b_w, m_w = wp if wp is not None else e.workpiece  # type: ignore[misc]
        return contact_model(vals["M"], vals["B"], vals["K_u"], vals["k_s"], vals["b_s"], k_w, b_w, m_w, tau,
                             self.phi)

    def experiment_residuals(self, theta: np.ndarray) -> list[tuple[np.ndarray, int]]:
        """Per log: ``(y - y_model, the rank of its fitted initial state)``, unweighted."""
        vals, wps = self.values(theta)
        out = []
        for i, e in enumerate(self.experiments):
            A, B, C = self._model(e, vals, wps.get(i))
            Ts = e.log.sample_period_s
            assert Ts is not None  # a Log sets it on construction
            out.append(projected_residual(responses(A, B, C, e.log.u_V, Ts), e.y))
        return out

    def residual(self, theta: np.ndarray, weights: np.ndarray | None = None) -> np.ndarray:
        """All logs' residuals, each divided by its weight (its noise level), stacked."""
        w = np.ones(len(self.experiments)) if weights is None else weights
        try:
            parts = self.experiment_residuals(theta)
        except ValueError:  # a trial point so far off that the matrix exponential overflows
            return np.full(sum(e.log.n_samples for e in self.experiments), 1e6)
        return np.concatenate([r / wj for (r, _), wj in zip(parts, w, strict=True)])

    def jacobian(self, theta: np.ndarray, weights: np.ndarray | None = None, step: float = 1e-5) -> np.ndarray:
        """Central-difference Jacobian of :meth:`residual` with respect to ``theta``."""
        th = np.asarray(theta, dtype=float)
        cols = []
        for j in range(th.shape[0]):
            d = np.zeros_like(th)
            d[j] = step
            cols.append((self.residual(th + d, weights) - self.residual(th - d, weights)) / (2 * step))
        return np.column_stack(cols)

    def workpiece_grid(self, i: int) -> list[tuple[float, tuple[float, float, float]]]:
        """``(cost, (k_w, b_w, m_w))`` over a coarse grid of the known box, best first: where fits can start."""
        e = self.experiments[i]
        out = []
        for k_w in np.geomspace(100.0, 1e4, 5):
            for b_w in (100.0, 300.0, 1000.0):
                for m_w in (0.05, 0.3):
                    wp = (float(k_w), b_w, m_w)
                    A, B, C = self._model(e, self.start, wp)
                    Ts = e.log.sample_period_s
                    assert Ts is not None  # a Log sets it on construction
                    r, _ = projected_residual(responses(A, B, C, e.log.u_V, Ts), e.y)
                    out.append((float(r @ r), wp))
        return sorted(out)

    # ------------------------------------------------------------------------------ identifiability
    def invariant_directions(self) -> np.ndarray:
        """Directions in ``theta`` along which no log's output changes, for any input (rows, unit norm).

        Each experiment's output is unchanged by scaling all the impedances it involves by one factor
        (contact, unknown workpiece: M, B, k_s, b_s and that workpiece; free space: M, B, K_u), and by any
        parameter it does not involve; a contact log with a known workpiece has no such direction. The
        directions that leave every log unchanged are the intersection of these subspaces.
        """
        p = len(self.theta_names)
        n_g = len(self.names)
        stack = []
        for i, e in enumerate(self.experiments):
            own = set()
            if i in self.nuisance:
                m = self.nuisance.index(i)
                own = {n_g + 3 * m + k for k in range(3)}
            involved = [n in (_FREE_INVOLVES if e.kind == "free" else LUMPED) for n in self.names] + [
                j in own for j in range(n_g, p)]
            cols = [np.eye(p)[j] for j in range(p) if not involved[j]]  # parameters this log does not see
            group = ("M", "B", "K_u") if e.kind == "free" else ("M", "B", "k_s", "b_s") if own else ()
            if group and not set(group) & set(self.hold):  # holding one member of the group pins the scale
                scale = np.zeros(p)
                scale[:n_g] = [n in group for n in self.names]
                scale[sorted(own)] = 1.0
                cols.append(scale)
            q = np.linalg.qr(np.column_stack(cols))[0] if cols else np.zeros((p, 0))
            stack.append(np.eye(p) - q @ q.T)  # projects onto what this log does see
        return _null_rows(np.vstack(stack), p)


def _null_rows(mat: np.ndarray, p: int) -> np.ndarray:
    _, s, vt = np.linalg.svd(mat)
    rank = int(np.sum(s > 1e-9))
    return vt[rank:p]


def _not_identifiable_message(names: Sequence[str], d: np.ndarray) -> str:
    parts = [n for n, c in zip(names, d, strict=True) if abs(c) > 1e-6]
    text = ", ".join(parts)
    if len(parts) == 1:
        return f"{text} is not identifiable from these logs"
    if "K_u" in parts:
        why = ("an encoder log sees motion, not force, so it gives only K_u/M and B/M. Add a force log on a known "
               "workpiece, or hold one of them at its given value")
    else:
        why = ("force alone scales with the gripper as a whole. Give the reference workpiece, add a free-space "
               "encoder log, or hold one of them at its given value")
    return f"not identifiable: scaling {text} together leaves every log unchanged: {why}"
