"""A finished sweep as the robustness view draws it: heatmap cells or points, and the scenario of any case.

It reads only the sweep's outputs, ``results.parquet`` and ``manifest.json`` (:mod:`gripforce.sweep`): the
manifest's base scenario and sweep identity, and the row of a case (its workpiece, plant gripper, noise, sample
period, axis values, seed and case number). :meth:`SweepView.setting` rebuilds the case from them, and
:func:`reproduction` says whether a run of it gave the row's metrics bit for bit.
"""

from __future__ import annotations

import dataclasses
import json
import math
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from gripforce.app.setting import Setting
from gripforce.errors import ConfigError
from gripforce.metrics import METRIC_NAMES
from gripforce.params import Gripper, Workpiece
from gripforce.scenario import scenario_from_dict

__all__ = ["Panel", "SweepView", "reproduction"]

# the uniform gripper uncertainty perturbs these fields of the plant's gripper (gripforce.sweep)
_UNCERTAIN = ("k_s", "b_s", "m_r", "b_r", "J_m", "R_a", "k_t")
_EXTRA_METRICS = ("ident_err_pct", "k_w_err_pct", "b_w_err_pct")


@dataclass(frozen=True)
class Panel:
    """One controller's heatmap.

    A grid sweep over (k_w, b_w) gives cells: ``k`` and ``b`` the axis values, ``value`` (len(b), len(k)) the
    worst over any further axis (largest magnitude; NaN where a case stopped or has no value), ``case`` the case
    each cell opens (the stopped one, else the worst) and ``stopped`` the cells with a stopped case. Otherwise
    (Monte Carlo, or any other plan) one point per case, with ``k``, ``b``, ``value``, ``case`` and ``stopped``
    as flat arrays.
    """

    controller: str
    estimator: str
    grid: bool
    k: np.ndarray
    b: np.ndarray
    value: np.ndarray
    case: np.ndarray
    stopped: np.ndarray


def _scalar(v: Any) -> Any:
    return v.item() if isinstance(v, np.generic) else v


def _missing(v: Any) -> bool:
    return v is None or (isinstance(v, float) and math.isnan(v))


class SweepView:
    """The results of the sweep in ``directory`` (``results.parquet`` and ``manifest.json``)."""

    def __init__(self, directory: str | Path) -> None:
        import pandas as pd

        d = Path(directory).expanduser()
        for name in ("manifest.json", "results.parquet"):
            if not (d / name).is_file():
                raise ConfigError(f"{str(d)!r} holds no finished sweep: no {name} (run gripforce sweep --out DIR)")
        try:
            self.manifest = json.loads((d / "manifest.json").read_text())
            self.identity = dict(self.manifest["sweep"])
            raw = tomllib.loads(self.manifest["scenario_toml"])
        except (OSError, ValueError, KeyError, TypeError) as exc:
            raise ConfigError(f"{d / 'manifest.json'}: not a sweep manifest ({exc})") from None
        self.directory = d
        self.base = scenario_from_dict(raw, source=f"{d / 'manifest.json'} (scenario_toml)")
        self.df = pd.read_parquet(d / "results.parquet")
        self._rows = {int(c): i for i, c in enumerate(self.df["case"].to_numpy())}

    @property
    def controllers(self) -> list[str]:
        return list(dict.fromkeys(self.df["controller"]))

    def metrics(self) -> list[str]:
        """The metric columns with at least one value."""
        names = [m for m in (*METRIC_NAMES, *_EXTRA_METRICS) if m in self.df.columns]
        return [m for m in names if bool(np.isfinite(self.df[m].to_numpy(float)).any())]

    def condition(self) -> str:
        """The sweep's condition in one line (:func:`gripforce.display.sweep_condition`)."""
        from gripforce.display import sweep_condition

        return sweep_condition(self.df, self.identity)

    def panel(self, controller: str, metric: str) -> Panel:
        """The cells (or points) of ``metric`` for ``controller``."""
        if metric not in self.df.columns:
            raise ConfigError(f"unknown metric {metric!r}; valid: {', '.join(self.metrics())}")
        d = self.df[self.df["controller"] == controller]
        if d.empty:
            raise ConfigError(f"no controller {controller!r} in this sweep; valid: {', '.join(self.controllers)}")
        k = d["workpiece.k_w"].to_numpy(float)
        b = d["workpiece.b_w"].to_numpy(float)
        stopped = (d["termination"] != "completed").to_numpy()
        v = d[metric].to_numpy(float).copy()
        v[stopped] = np.nan
        case = d["case"].to_numpy(np.int64)
        est = str(d["estimator"].iloc[0])
        ku, bu = np.unique(k), np.unique(b)
        if ku.size > 1 and bu.size > 1 and len(set(zip(k.tolist(), b.tolist(), strict=True))) == ku.size * bu.size:
            Z = np.full((bu.size, ku.size), np.nan)
            C = np.full((bu.size, ku.size), -1, dtype=np.int64)
            S = np.zeros((bu.size, ku.size), dtype=bool)
            ik, ib = np.searchsorted(ku, k), np.searchsorted(bu, b)
            for j in range(v.size):
                r, c = ib[j], ik[j]
                if S[r, c]:
                    continue
                if stopped[j]:  # the cell shows the stop: it opens that case
                    S[r, c], Z[r, c], C[r, c] = True, np.nan, case[j]
                elif C[r, c] < 0 or (math.isnan(Z[r, c]) and not math.isnan(v[j])) or abs(v[j]) > abs(Z[r, c]):
                    Z[r, c], C[r, c] = v[j], case[j]
            return Panel(controller, est, True, ku, bu, Z, C, S)
        return Panel(controller, est, False, k, b, v, case, stopped)

    def row(self, case: int) -> Any:
        """The results row of case number ``case``."""
        try:
            return self.df.iloc[self._rows[int(case)]]
        except KeyError:
            raise ConfigError(f"no case {case} in this sweep ({len(self.df)} cases)") from None

    def setting(self, case: int) -> Setting:
        """The setting that reruns case ``case``: its scenario, with the sweep's seed, and its noise stream."""
        r = self.row(case)
        base = self.base
        ctrl, est = str(r["controller"]), str(r["estimator"])
        same = ctrl == base.controller
        # as gripforce.sweep gives each controller its base: its own default configuration unless it is the base's
        keep_est = est == base.estimator and (same or self.identity.get("estimator") is not None)
        sc = dataclasses.replace(base, controller=ctrl, controller_config=base.controller_config if same else None,
                                 estimator=est, estimator_config=base.estimator_config if keep_est else None)
        axes: dict[str, list[Any]] = dict(self.identity.get("axes") or {})
        grip = {f.name: self._typed(f, r[f"gripper.{f.name}"]) for f in dataclasses.fields(Gripper)}
        ch: dict[str, Any] = {
            "workpiece": Workpiece(**{f.name: float(r[f"workpiece.{f.name}"]) for f in dataclasses.fields(Workpiece)}),
            "gripper": Gripper(**grip),
            "sensor": dataclasses.replace(sc.sensor, noise_std_N=float(r["sensor.noise_std_N"]), seed=int(r["seed"])),
            "simulation": dataclasses.replace(sc.simulation, sample_period_s=float(r["simulation.sample_period_s"])),
        }
        sc = dataclasses.replace(sc, **ch)
        cfg: dict[str, dict[str, Any]] = {}
        for path in axes:
            parts = path.split(".")
            if parts[0] in ("workpiece", "gripper", "model_gripper") or path in ("sensor.noise_std_N",
                                                                                  "simulation.sample_period_s"):
                continue
            v = _scalar(r[path])
            if _missing(v):  # an axis of another controller's or estimator's block
                continue
            if parts[0] in ("controller", "estimator"):
                if parts[1] == (ctrl if parts[0] == "controller" else est):
                    cfg.setdefault(parts[0], {})[parts[2]] = v
            else:
                cfg.setdefault(parts[0], {})[parts[1]] = v
        for sec, kv in cfg.items():
            if sec in ("controller", "estimator"):
                attr = f"{sec}_config"
                sc = dataclasses.replace(sc, **{attr: dataclasses.replace(getattr(sc, attr), **kv)})
            else:
                sc = dataclasses.replace(sc, **{sec: dataclasses.replace(getattr(sc, sec), **kv)})
        sc = dataclasses.replace(sc, model_gripper=self._model_gripper(r, axes))
        origin = f"sweep {self.directory} case {int(case)} ({ctrl})"
        return Setting(sc, int(r["sample"]), origin)

    @staticmethod
    def _typed(f: dataclasses.Field, v: Any) -> Any:
        v = _scalar(v)
        return int(v) if f.metadata.get("kind") == "int" else float(v)

    def _model_gripper(self, r: Any, axes: dict[str, list[Any]]) -> Gripper | None:
        """The gripper the controller and estimator assume in case row ``r`` (None: the plant's)."""
        base = self.base
        model = base.model_gripper
        model_axes = {p.split(".", 1)[1]: _scalar(r[p]) for p in axes if p.startswith("model_gripper.")}
        if model_axes:
            model = dataclasses.replace(model or base.gripper, **model_axes)
        u = float(self.identity.get("gripper_uncertainty") or 0.0)
        if u <= 0.0 or model is not None:
            return model
        # The plant's gripper is the nominal one perturbed; the model is the nominal one, axis values included.
        nominal: dict[str, Any] = {}
        for p, values in axes.items():
            if not p.startswith("gripper."):
                continue
            name = p.split(".", 1)[1]
            got = _scalar(r[p])
            if name not in _UNCERTAIN:
                nominal[name] = got
                continue
            near = [v for v in values if v and abs(got / v - 1.0) <= u * (1.0 + 1e-12)]
            if len(near) != 1:
                raise ConfigError(f"case {int(r['case'])}: cannot tell the nominal {p} of a perturbed gripper "
                                  f"({got!r} is within ±{u:g} of {len(near)} axis values)")
            nominal[name] = near[0]
        return dataclasses.replace(base.gripper, **nominal)


def reproduction(view: SweepView, case: int, metrics: dict[str, float], termination: str) -> str | None:
    """None if a run's metrics and termination equal the sweep row's bit for bit, else what differs."""
    r = view.row(case)
    diff = []
    if str(r["termination"]) != termination:
        diff.append(f"termination {termination} (sweep: {r['termination']})")
    for m in METRIC_NAMES:
        a, b = float(metrics[m]), float(r[m])
        if not (a == b or (math.isnan(a) and math.isnan(b))):
            diff.append(f"{m} {a!r} (sweep: {b!r})")
    return "; ".join(diff) if diff else None
