"""The result of :func:`gripforce.calibration.calibrate`: estimates, uncertainty, diagnostics, a gripper TOML.

Writing the result as a gripper: the fit determines lumped quantities, and many physical grippers share them.
The one written keeps the given gripper's ``R_a``, ``k_t``, ``n`` and ``r`` (and every field the fit does not
touch) and scales field groups so that each lumped value comes out as fitted:

- ``m_r`` and ``J_m`` by ``M / M_given`` (their split of ``M`` is kept);
- ``b_r``, ``B_m`` and ``k_e`` by ``B / B_given`` (the back-EMF share of ``B`` is kept, as the fit assumes);
- ``A_m`` by ``K_u / K_u_given``;
- ``k_s``, ``b_s`` (and ``L_a``, when the gripper has that field) are set.

Every scaled field stays positive, so the written gripper always passes validation.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from gripforce.calibration.model import ljung_box
from gripforce.scenario import dump_toml

JSON_KEYS = {"M": "M_kg", "B": "B_N_s_per_m", "K_u": "K_u_N_per_V", "k_s": "k_s_N_per_m",
             "b_s": "b_s_N_s_per_m", "L_a": "L_a_H"}
UNITS = {"M": "kg", "B": "N*s/m", "K_u": "N/V", "k_s": "N/m", "b_s": "N*s/m", "L_a": "H"}
HELD_FIELDS = ("R_a", "k_t", "n", "r")
SCALED_FIELDS = {"M": ("m_r", "J_m"), "B": ("b_r", "B_m", "k_e"), "K_u": ("A_m",)}
WHITE_P = 0.05  # the Ljung-Box level below which the residuals are called correlated
STRONG_CORRELATION = 0.99  # |rho| above this is reported: the logs barely separate the two parameters
RANK_TOL = 1e-8  # singular values of the column-normalised Jacobian below this (relative) count as zero


def electrical_share(g: Any) -> float:
    """The back-EMF share ``(n/r)^2 k_t k_e / R_a / B`` of the lumped damping of gripper ``g``."""
    return (g.n / g.r) ** 2 * g.k_t * g.k_e / g.R_a / g.B


def express_gripper(given: Any, values: dict[str, float]) -> tuple[Any, dict[str, float]]:
    """The physical gripper written for lumped ``values``, and the factor applied to each scaled field."""
    factors = {"M": values["M"] / given.M, "B": values["B"] / given.B, "K_u": values["K_u"] / given.K_u}
    changes: dict[str, float] = {"k_s": values["k_s"], "b_s": values["b_s"]}
    scaled = {}
    for lumped, names in SCALED_FIELDS.items():
        for name in names:
            changes[name] = getattr(given, name) * factors[lumped]
            scaled[name] = factors[lumped]
    if "L_a" in given.field_names():
        changes["L_a"] = values["L_a"]
    return dataclasses.replace(given, **changes), scaled


def _f(v: float) -> float | None:
    return float(v) if math.isfinite(v) else None


@dataclass(frozen=True)
class CalibrationResult:
    """Fitted lumped parameters with standard errors, correlations, residual diagnostics and the gripper."""

    values: dict[str, float]  # every lumped parameter used (fitted and held)
    stderr: dict[str, float | None]  # None for a held parameter
    fitted: tuple[str, ...]
    held: tuple[str, ...]
    has_inductance: bool
    theta_names: tuple[str, ...]  # fitted parameters, workpieces fitted alongside included
    correlation: np.ndarray
    workpieces: list[dict[str, Any]]  # the workpieces fitted alongside (contact logs without a reference)
    logs: list[dict[str, Any]]  # per log: source, kind, samples, Ts, reference, residual RMS, whiteness
    residual_rms_N: float | None
    residual_rms_m: float | None
    converged: bool
    converged_reason: str
    jacobian_rank: int
    jacobian_condition: float
    least_squares: dict[str, Any]
    gripper_given: Any
    gripper: Any
    scaled_fields: dict[str, float]

    @classmethod
    def build(cls, prob: Any, theta: np.ndarray, weights: np.ndarray, status: int, message: str, nfev: int,
              at_bound: bool, lags: int) -> CalibrationResult:
        """Evaluate the diagnostics of ``prob`` at the solution ``theta``."""
        parts = prob.experiment_residuals(theta)
        J = prob.jacobian(theta, weights)
        r = prob.residual(theta, weights)
        n_lin = sum(rank for _, rank in parts)  # initial states fitted alongside
        p = theta.shape[0]
        dof = max(1, r.shape[0] - p - n_lin)
        s2 = float(r @ r) / dof
        norms = np.sqrt(np.sum(J * J, axis=0))
        norms[norms == 0.0] = 1.0
        _, sv, vt = np.linalg.svd(J / norms, full_matrices=False)
        rank = int(np.sum(sv > RANK_TOL * sv[0])) if sv.size else 0
        cond = float(sv[0] / sv[-1]) if sv.size and sv[-1] > 0 else math.inf
        if rank == p:
            inv = (vt.T / sv**2) @ vt  # (Jn^T Jn)^-1 of the column-normalised Jacobian
            cov = s2 * inv / np.outer(norms, norms)
        else:
            cov = np.full((p, p), math.nan)
        sd = np.sqrt(np.diag(cov))  # of log-parameters: relative standard errors
        corr = cov / np.outer(sd, sd) if rank == p else cov
        vals, wps = prob.values(theta)
        order = ("M", "B", "K_u", "k_s", "b_s", "L_a")
        used = [n for n in order if (n in prob.names or n in prob.hold) and (n != "L_a" or prob.has_inductance)]
        vals = {n: vals[n] for n in used}
        stderr: dict[str, float | None] = {n: None for n in vals}
        for j, n in enumerate(prob.names):
            stderr[n] = _f(vals[n] * sd[j])
        workpieces = []
        for m, i in enumerate(prob.nuisance):
            entry: dict[str, Any] = {"log": prob.experiments[i].log.source}
            for k, w in enumerate(("k_w", "b_w", "m_w")):
                entry[w] = wps[i][k]
                entry[f"{w}_stderr"] = _f(wps[i][k] * sd[len(prob.names) + 3 * m + k])
            workpieces.append(entry)
        logs = []
        force_sq = [float(res @ res) for (res, _), e in zip(parts, prob.experiments, strict=True)
                    if e.kind == "contact"]
        pos_sq = [float(res @ res) for (res, _), e in zip(parts, prob.experiments, strict=True) if e.kind == "free"]
        n_force = sum(e.log.n_samples for e in prob.experiments if e.kind == "contact")
        n_pos = sum(e.log.n_samples for e in prob.experiments if e.kind == "free")
        for (res, _), e in zip(parts, prob.experiments, strict=True):
            q, pval = ljung_box(res, lags)
            wp = e.workpiece
            logs.append({"log": e.log.source, "kind": e.kind, "n_samples": e.log.n_samples,
                         "sample_period_s": e.log.sample_period_s,
                         "reference_workpiece": None if wp is None else dict(zip(("k_w", "b_w", "m_w"), wp,
                                                                                 strict=True)),
                         "reference_source": e.reference_source,
                         "residual_rms": float(np.sqrt(np.mean(res * res))),
                         "residual_unit": "N" if e.kind == "contact" else "m",
                         "whiteness": {"test": "Ljung-Box", "lags": lags, "Q": q, "p_value": pval,
                                       "white": bool(pval >= WHITE_P)}})
        reasons = []
        if status <= 0:
            reasons.append(f"least_squares stopped without meeting a tolerance ({message})")
        if at_bound:
            reasons.append("a parameter reached its bound (a factor 1e3 from its start)")
        if rank < p:
            reasons.append(f"the Jacobian has rank {rank} < {p}: not identifiable at the solution")
        if rank == p and not np.all(np.isfinite(sd)):
            reasons.append("a standard error is not finite")
        gripper, scaled = express_gripper(prob.gripper_given, {**prob.start, **vals})
        return cls(values=vals, stderr=stderr, fitted=prob.names, held=prob.hold, has_inductance=prob.has_inductance,
                   theta_names=tuple(prob.theta_names), correlation=corr, workpieces=workpieces, logs=logs,
                   residual_rms_N=math.sqrt(sum(force_sq) / n_force) if n_force else None,
                   residual_rms_m=math.sqrt(sum(pos_sq) / n_pos) if n_pos else None,
                   converged=not reasons, converged_reason="; ".join(reasons) or "ok",
                   jacobian_rank=rank, jacobian_condition=cond,
                   least_squares={"status": int(status), "message": str(message), "nfev": int(nfev),
                                  "at_bound": bool(at_bound)},
                   gripper_given=prob.gripper_given, gripper=gripper, scaled_fields=scaled)

    def __repr__(self) -> str:
        from gripforce.display import calibration_repr

        return calibration_repr(self)

    def _repr_html_(self) -> str:
        from gripforce.display import calibration_html

        return calibration_html(self)

    @property
    def white(self) -> bool:
        """Every log's residuals pass the Ljung-Box test at the 5 % level."""
        return all(entry["whiteness"]["white"] for entry in self.logs)

    def strong_correlations(self, level: float = STRONG_CORRELATION) -> list[tuple[str, str, float]]:
        """Pairs of fitted parameters whose estimates correlate beyond ``level``: the logs barely separate them."""
        c = self.correlation
        names = self.theta_names
        return [(names[i], names[j], float(c[i, j])) for i in range(len(names)) for j in range(i + 1, len(names))
                if math.isfinite(c[i, j]) and abs(c[i, j]) > level]

    def summary(self) -> dict[str, Any]:
        """The ``gripforce calibrate --json`` object."""
        out: dict[str, Any] = {}
        for n, v in self.values.items():
            out[JSON_KEYS[n]] = v
            out[JSON_KEYS[n] + "_stderr"] = self.stderr[n]
        out.update(residual_rms_N=self.residual_rms_N, residual_rms_m=self.residual_rms_m, converged=self.converged,
                   converged_reason=self.converged_reason, fitted=list(self.fitted), held=list(self.held),
                   white=self.white, strong_correlations=[list(t) for t in self.strong_correlations()],
                   correlation={"names": list(self.theta_names), "matrix": self.correlation.tolist()},
                   workpieces=self.workpieces, logs=self.logs, jacobian_rank=self.jacobian_rank,
                   jacobian_condition=self.jacobian_condition, least_squares=self.least_squares,
                   gripper=self.gripper.to_dict(), gripper_held_fields=list(HELD_FIELDS),
                   gripper_scaled_fields=self.scaled_fields,
                   L_a_written=bool(self.has_inductance and "L_a" in self.gripper.field_names()))
        return out

    def to_toml(self) -> str:
        """A scenario file with the calibrated ``[gripper]`` table; the header records how it was obtained."""
        from gripforce import __version__

        lines = [f"gripforce {__version__} calibration (gripforce calibrate); converged: {self.converged}"]
        for entry in self.logs:
            ref = entry["reference_workpiece"]
            wp = "" if ref is None else (f", reference k_w = {ref['k_w']:g} N/m, b_w = {ref['b_w']:g} N*s/m, "
                                         f"m_w = {ref['m_w']:g} kg ({entry['reference_source']})")
            lines.append(f"log {entry['log']}: {entry['kind']}, {entry['n_samples']} samples{wp}")
        for n, v in self.values.items():
            s = self.stderr[n]
            lines.append(f"{n} = {v:.8g} {UNITS[n]}" + (f" +- {s:.3g} (1 stderr)" if s is not None else " (held)"))
        lines.append("lumped values expressed with R_a, k_t, n, r held at their given values; scaled: "
                     + ", ".join(f"{k} x{v:.6g}" for k, v in self.scaled_fields.items()) + "; set: k_s, b_s")
        if self.has_inductance and "L_a" not in self.gripper.field_names():
            lines.append(f"L_a = {self.values['L_a']:.6g} H is not written: this gripforce's [gripper] has no L_a")
        return dump_toml({"gripper": self.gripper}, header="\n".join(lines))
