"""Robustness sweeps: many scenarios, chunked, resumable, in-process or on Dask.

A sweep is a :class:`SweepSpec`: a base :class:`~gripforce.simulate.Scenario`, one or more controllers, grid
axes over any scenario field (``"workpiece.k_w"``, ``"gripper.k_s"``, ``"controller.vss-ao.c"`` …), optional
Monte Carlo sampling of the workpiece over the known box, and an optional uniform gripper uncertainty.

Case numbering and seeds
    The cases of controller ``c`` are numbered ``sample = 0 .. n_c - 1`` (the grid in C order, the last axis
    fastest; with ``monte_carlo = N`` each grid point holds ``N`` consecutive samples). Everything random about a
    case, the Monte Carlo workpiece, the perturbed gripper and the sensor-noise stream, derives from
    ``(seed, sample)`` only. Two controllers therefore meet the same workpieces, grippers and noise (common random
    numbers), and results are bit-identical whatever the chunk size, the backend or the number of workers.

Execution
    Cases run in chunks; a chunk is one :func:`~gripforce.simulate.simulate_batch` call (one compiled kernel call)
    and is written as its own Parquet part
    ``parts/part-NNNNNN.parquet`` through a temporary file and an atomic rename. ``resume=True`` keeps the parts
    already on disk, so a sweep killed at any moment (even by SIGKILL) and resumed ends with the same results as
    an uninterrupted one. ``results.parquet`` is streamed from the parts at the end, so memory stays bounded by one
    chunk whatever the number of cases.

Backends
    ``in-process`` (the default, and the fastest on one machine: one chunk per core at a time, each in a thread
    running the serial kernel without the GIL; numba's parallel loop over one chunk when there are fewer chunks
    than cores),
    ``workers=N`` (a Dask ``LocalCluster`` of ``N`` processes on 127.0.0.1, dashboard off) or
    ``scheduler="tcp://HOST:PORT"`` (an existing Dask cluster). Chunks are computed on the workers and written by
    the client, so workers need no shared file system.

Nothing here imports matplotlib; :meth:`SweepResult.heatmap` imports :mod:`gripforce.plotting.sweep` on use.
"""

from __future__ import annotations

import dataclasses
import itertools
import json
import math
import os
import sys
import tempfile
import threading
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from gripforce import registry
from gripforce.errors import ConfigError, ParameterError
from gripforce.metrics import METRIC_NAMES
from gripforce.params import KNOWN_BOX, Box, Gripper, Workpiece
from gripforce.scenario import check_writable_dir, read_toml

__all__ = [
    "DEFAULT_CHUNK_SIZE",
    "KEY_METRICS",
    "UNCERTAIN_GRIPPER_FIELDS",
    "Axis",
    "Chunk",
    "SweepResult",
    "SweepSpec",
    "load_sweep_config",
    "make_range",
    "parse_range",
    "sweep",
]

DEFAULT_CHUNK_SIZE = 256
UNCERTAIN_GRIPPER_FIELDS = ("k_s", "b_s", "m_r", "b_r", "J_m", "R_a", "k_t")
_SECTIONS = ("gripper", "model_gripper", "workpiece", "sensor", "simulation", "protocol", "grasp")
_GROUP_SECTIONS = ("protocol", "simulation")  # a batch shares these: their axes split chunks
#: The metrics the summary and the heatmaps show, with their short aliases.
KEY_METRICS = {
    "overshoot": "overshoot_pct",
    "settling": "settling_time_s",
    "ripple": "ripple_N",
    "u_hf": "u_hf_rms_V",
    "ident": "ident_err_pct",
}
GRASP_SUMMARY = ("impact_peak_N", "grasp_time_s", "contact_losses", "false_contacts", "peak_current_A")
"""The grasp metrics a grasp sweep's summary shows too (worst = largest)."""
_ALIASES = {**KEY_METRICS, "sse": "steady_state_error_N", "rise": "rise_time_s", "tv": "u_tv_V_per_s",
            "reversals": "u_reversals_per_s", "u_max": "u_max_abs_V"}
_EST_COLUMNS = ("m_w_hat", "b_w_hat", "k_w_hat", *(f"theta_hat_{i}" for i in range(8)))
_GRIPPER_FIELDS = tuple(f.name for f in dataclasses.fields(Gripper))
_WP_FIELDS = tuple(f.name for f in dataclasses.fields(Workpiece))


# ----------------------------------------------------------------------------------------------- ranges
def make_range(start: Any, stop: Any, count: Any, log: bool = True, name: str = "range") -> tuple[float, ...]:
    """``count`` values from ``start`` to ``stop`` inclusive, log-spaced (default) or linear.

    Raises :class:`ConfigError` for a non-numeric bound, ``count < 1``, a stop below the start, an empty range
    (``start == stop`` with ``count > 1``) or log spacing with ``start <= 0``.
    """
    for what, v in (("start", start), ("stop", stop)):
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise ConfigError(f"{name}: {what} must be a finite number, got {v!r}")
    if isinstance(count, bool) or not isinstance(count, (int, np.integer)) or isinstance(count, float):
        raise ConfigError(f"{name}: count must be an integer, got {count!r}")
    start, stop, count = float(start), float(stop), int(count)
    if count < 1:
        raise ConfigError(f"{name}: count must be >= 1, got {count}")
    if stop < start:
        raise ConfigError(f"{name}: stop {stop:g} is below start {start:g}")
    if count == 1:
        if stop != start:
            raise ConfigError(f"{name}: count 1 needs start == stop (got {start:g}:{stop:g}); give a count >= 2")
        return (start,)
    if stop == start:
        raise ConfigError(f"{name}: empty range {start:g}:{stop:g} with count {count}; stop must exceed start")
    if log:
        if start <= 0:
            raise ConfigError(f"{name}: log spacing needs start > 0, got {start:g} (use linear spacing)")
        vals = np.geomspace(start, stop, count)
    else:
        vals = np.linspace(start, stop, count)
    vals[0], vals[-1] = start, stop
    return tuple(float(v) for v in vals)


def parse_range(text: str, *, log: bool = True, name: str = "range", need_count: bool = True) -> tuple[float, ...]:
    """Parse ``START:STOP:COUNT`` (or a single value ``V``; or ``START:STOP`` if ``need_count`` is false)."""
    parts = [p.strip() for p in str(text).split(":")]
    if any(p == "" for p in parts):
        raise ConfigError(f"{name}: empty field in range {text!r}; expected START:STOP:COUNT")
    try:
        if len(parts) == 1:
            v = float(parts[0])
            return make_range(v, v, 1, log=log, name=name)
        if len(parts) == 2 and not need_count:
            a, b = float(parts[0]), float(parts[1])
            make_range(a, b, 2, log=log, name=name)  # validate the bounds
            return (a, b)
        if len(parts) != 3:
            raise ConfigError(f"{name}: expected START:STOP:COUNT, got {text!r}")
        a, b = float(parts[0]), float(parts[1])
        c_f = float(parts[2])
    except ValueError:
        raise ConfigError(f"{name}: not a number in range {text!r}; expected START:STOP:COUNT") from None
    if c_f != int(c_f):
        raise ConfigError(f"{name}: count must be an integer, got {parts[2]!r}")
    return make_range(a, b, int(c_f), log=log, name=name)


# ------------------------------------------------------------------------------------------------ axes
@dataclass(frozen=True)
class Axis:
    """One swept scenario field: a dotted path and its values.

    Paths: ``gripper.F``, ``model_gripper.F``, ``workpiece.F``, ``sensor.F``, ``simulation.F``, ``protocol.F``,
    ``controller.NAME.F`` (applies to controller NAME only) and ``estimator.NAME.F`` (to estimator NAME only).
    """

    path: str
    values: tuple[Any, ...]

    @property
    def section(self) -> str:
        return self.path.split(".", 1)[0]

    @property
    def is_group(self) -> bool:
        return self.section in _GROUP_SECTIONS or self.path == "grasp.duration_s"  # a grasp batch shares its length

    def applies_to(self, controller: str, estimator: str) -> bool:
        parts = self.path.split(".")
        if parts[0] == "controller":
            return parts[1] == controller
        if parts[0] == "estimator":
            return parts[1] == estimator
        return True

    @property
    def is_text(self) -> bool:
        return any(isinstance(v, str) for v in self.values)

    @property
    def is_int(self) -> bool:
        return all(isinstance(v, int) and not isinstance(v, bool) for v in self.values)


def _check_axis_path(path: str) -> dataclasses.Field:
    """The dataclass field an axis path names (ConfigError if none)."""
    parts = path.split(".")
    sec = parts[0]
    if sec in _SECTIONS:
        if len(parts) != 2:
            raise ConfigError(f"sweep axis {path!r}: expected {sec}.FIELD")
        from gripforce import simulate as sim

        cls = {"gripper": Gripper, "model_gripper": Gripper, "workpiece": Workpiece, "sensor": sim.Sensor,
               "simulation": sim.SimulationConfig, "protocol": sim.Protocol, "grasp": sim.Grasp}[sec]
        fields = {f.name: f for f in dataclasses.fields(cls)}
        if parts[1] not in fields:
            raise ConfigError(f"sweep axis {path!r}: unknown field {parts[1]!r}; valid: {', '.join(fields)}")
        if path == "sensor.seed":
            raise ConfigError("sweep axis 'sensor.seed': the noise seed derives from the sweep seed and the case; "
                              "use --seed / [sweep] seed")
        return fields[parts[1]]
    elif sec in ("controller", "estimator"):
        if len(parts) != 3:
            raise ConfigError(f"sweep axis {path!r}: expected {sec}.NAME.FIELD")
        if sec == "controller":
            cls = registry.get("controller", parts[1]).config
        else:
            valid = [n for n in registry.names("estimator") if n != "none"]
            if parts[1] not in valid:
                raise ConfigError(f"sweep axis {path!r}: unknown estimator {parts[1]!r}; valid: {', '.join(valid)}")
            cls = registry.get("estimator", parts[1]).config
        fields = {f.name: f for f in dataclasses.fields(cls)}
        if parts[2] not in fields:
            raise ConfigError(f"sweep axis {path!r}: unknown field {parts[2]!r}; valid: {', '.join(fields)}")
        return fields[parts[2]]
    raise ConfigError(f"sweep axis {path!r}: unknown section {sec!r}; valid: "
                      f"{', '.join((*_SECTIONS, 'controller', 'estimator'))}")


def _typed_values(a: Axis, f: dataclasses.Field) -> Axis:
    """The axis with its values in the field's type: integers for integer fields, floats for real ones."""
    kind = f.metadata.get("kind")
    if kind == "int":
        vals = []
        for v in a.values:
            whole = isinstance(v, (int, np.integer)) or (isinstance(v, (float, np.floating)) and math.isfinite(v)
                                                         and v == int(v))
            if isinstance(v, bool) or not whole:
                raise ConfigError(f"sweep axis {a.path!r}: {v!r} is not an integer ({a.path} is an integer field)")
            vals.append(int(v))
        return Axis(a.path, tuple(vals))
    if kind is None and "lo" in f.metadata:
        return Axis(a.path, tuple(float(v) if isinstance(v, (int, np.integer)) and not isinstance(v, bool) else v
                                  for v in a.values))
    return a


def _apply(sc: Any, values: Mapping[str, Any]) -> Any:
    """``sc`` with the dotted-path values applied (validated by the dataclasses)."""
    by_sec: dict[str, dict[str, Any]] = {}
    cfg: dict[str, Any] = {}
    ecfg: dict[str, Any] = {}
    for path, v in values.items():
        parts = path.split(".")
        if parts[0] == "controller":
            if parts[1] == sc.controller:
                cfg[parts[2]] = v
        elif parts[0] == "estimator":
            if parts[1] == sc.estimator:
                ecfg[parts[2]] = v
        else:
            by_sec.setdefault(parts[0], {})[parts[1]] = v
    ch: dict[str, Any] = {}
    for sec, kv in by_sec.items():
        obj = getattr(sc, sec)
        if sec == "model_gripper" and obj is None:
            obj = sc.gripper
        if sec == "grasp" and obj is None:
            raise ConfigError(f"sweep axis grasp.{next(iter(kv))}: the base scenario has no [grasp] section "
                              "(use --protocol grasp or a scenario file with [grasp])")
        ch[sec] = dataclasses.replace(obj, **kv)
    if cfg:
        ch["controller_config"] = dataclasses.replace(sc.controller_config, **cfg)
    if ecfg:
        ch["estimator_config"] = dataclasses.replace(sc.estimator_config, **ecfg)
    return dataclasses.replace(sc, **ch) if ch else sc


# ------------------------------------------------------------------------------------------------ spec
@dataclass(frozen=True)
class Chunk:
    """One batch call: cases ``start .. stop-1`` of controller number ``block``."""

    id: int
    block: int
    controller: str
    start: int
    stop: int
    case0: int  # global case number of ``start``

    @property
    def n(self) -> int:
        return self.stop - self.start

    @property
    def file(self) -> str:
        return f"part-{self.id:06d}.parquet"


@dataclass(frozen=True)
class _Block:
    controller: str
    estimator: str
    axes: tuple[Axis, ...]
    shape: tuple[int, ...]
    n_mc: int
    case0: int

    @property
    def n(self) -> int:
        return int(math.prod(self.shape)) * self.n_mc

    @property
    def group_size(self) -> int:
        """Consecutive cases that share every batch-shared (protocol, simulation) value."""
        inner = [len(a.values) for a in self.axes if not a.is_group]
        return int(math.prod(inner)) * self.n_mc


@dataclass(frozen=True)
class SweepSpec:
    """What a sweep computes (everything that determines its results).

    Parameters
    ----------
    base : Scenario
        The scenario every case starts from.
    controllers : sequence of str
        Controllers compared side by side (default: the base scenario's).
    estimator : str, optional
        Estimator for every controller; default each controller's own default (``physical`` for the ones that
        use an estimator, ``none`` for the others), or the base scenario's for the base controller.
    axes : sequence of Axis
        Grid axes; the cases are their Cartesian product (per controller; ``controller.NAME.*`` axes only apply
        to controller NAME).
    monte_carlo : int
        If > 0, each grid point holds this many samples whose ``(k_w, b_w)`` are uniform in log space over
        ``box``.
    seed : int
        The sweep seed.
    gripper_uncertainty : float
        If > 0, the plant's gripper has k_s, b_s, m_r, b_r, J_m, R_a and k_t scaled by independent uniform factors
        in ``[1 - u, 1 + u]``; the controller and the estimator keep the nominal gripper.
    """

    base: Any = None
    controllers: tuple[str, ...] = ()
    estimator: str | None = None
    axes: tuple[Axis, ...] = ()
    monte_carlo: int = 0
    box: Box = KNOWN_BOX
    seed: int = 0
    gripper_uncertainty: float = 0.0
    _blocks: tuple[_Block, ...] = field(default=(), init=False, repr=False, compare=False)
    _bases: tuple[Any, ...] = field(default=(), init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        from gripforce.simulate import Scenario

        base = self.base if self.base is not None else Scenario()
        object.__setattr__(self, "base", base)
        ctrls = tuple(self.controllers) or (base.controller,)
        for c in ctrls:
            registry.get("controller", c)
        if len(set(ctrls)) != len(ctrls):
            raise ConfigError(f"controller listed twice in {', '.join(ctrls)}")
        object.__setattr__(self, "controllers", ctrls)
        if isinstance(self.seed, bool) or not isinstance(self.seed, (int, np.integer)) or not 0 <= self.seed < 2**63:
            raise ParameterError("sweep.seed", self.seed, "an integer in [0, 2^63)")
        mc = self.monte_carlo
        if isinstance(mc, bool) or not isinstance(mc, (int, np.integer)) or mc < 0:
            raise ParameterError("sweep.monte_carlo", mc, "an integer >= 0 (0: no Monte Carlo)")
        u = self.gripper_uncertainty
        if isinstance(u, bool) or not isinstance(u, (int, float)) or not (0.0 <= u < 1.0):
            raise ParameterError("sweep.gripper_uncertainty", u, "[0, 1) (a relative half-width, 0.2 = +-20 %)")
        object.__setattr__(self, "gripper_uncertainty", float(u))
        axes = tuple(_typed_values(a, _check_axis_path(a.path)) for a in self.axes)
        seen = set()
        for a in axes:
            if a.path in seen:
                raise ConfigError(f"sweep axis {a.path!r} given twice")
            seen.add(a.path)
            if len(a.values) == 0:
                raise ConfigError(f"sweep axis {a.path!r} has no values")
            if mc and a.path in ("workpiece.k_w", "workpiece.b_w"):
                raise ConfigError(f"sweep axis {a.path!r} conflicts with Monte Carlo, which samples k_w and b_w "
                                  f"over the box; give the box bounds instead")
        if mc:
            for name in ("k_w_min", "b_w_min"):
                if getattr(self.box, name) <= 0:
                    raise ParameterError(f"box.{name}", getattr(self.box, name),
                                         "(0, inf): Monte Carlo samples uniformly in log space")
        # group axes (batch-shared) first, so that a chunk never straddles two of their values
        axes = tuple(a for a in axes if a.is_group) + tuple(a for a in axes if not a.is_group)
        object.__setattr__(self, "axes", axes)
        blocks = []
        bases = []
        case0 = 0
        for c in ctrls:
            sc = self._controller_base(base, c)
            ax = tuple(a for a in axes if a.applies_to(c, sc.estimator))
            b = _Block(controller=c, estimator=sc.estimator, axes=ax, shape=tuple(len(a.values) for a in ax),
                       n_mc=max(1, mc), case0=case0)
            # validate every value of every axis on this controller's base scenario (clear errors up front)
            for a in ax:
                for v in a.values:
                    _apply(sc, {a.path: v})
            blocks.append(b)
            bases.append(sc)
            case0 += b.n
        object.__setattr__(self, "_blocks", tuple(blocks))
        object.__setattr__(self, "_bases", tuple(bases))

    def _controller_base(self, base: Any, c: str) -> Any:
        same = c == base.controller
        e = self.estimator
        if e is None:
            e = base.estimator if same else None
        keep_ecfg = e == base.estimator and (same or self.estimator is not None)
        try:
            return dataclasses.replace(base, controller=c, controller_config=base.controller_config if same else None,
                                       estimator=e, estimator_config=base.estimator_config if keep_ecfg else None)
        except ConfigError as exc:
            raise ConfigError(f"controller {c!r}: {exc}") from None

    # ---------------------------------------------------------------------------------------- cases
    @property
    def n_cases(self) -> int:
        return sum(b.n for b in self._blocks)

    def block_sizes(self) -> dict[str, int]:
        return {b.controller: b.n for b in self._blocks}

    def extra_columns(self) -> tuple[Axis, ...]:
        """Axes whose values are not already a fixed column of the results."""
        fixed = {f"workpiece.{f}" for f in _WP_FIELDS} | {f"gripper.{f}" for f in _GRIPPER_FIELDS} | {
            "sensor.noise_std_N", "simulation.sample_period_s"}
        return tuple(a for a in self.axes if a.path not in fixed)

    def case_values(self, block: int, sample: int) -> tuple[dict[str, Any], np.ndarray]:
        """The axis values of a case and its 9 uniform draws ``(k_w, b_w, 7 gripper factors)`` in [0, 1)."""
        b = self._blocks[block]
        gi, _ = divmod(sample, b.n_mc)
        idx = np.unravel_index(gi, b.shape) if b.shape else ()
        vals = {a.path: a.values[int(i)] for a, i in zip(b.axes, idx, strict=True)}
        need_rng = self.monte_carlo > 0 or self.gripper_uncertainty > 0
        draws = np.random.default_rng([int(self.seed), int(sample)]).random(9) if need_rng else np.zeros(9)
        return vals, draws

    def scenario(self, block: int, sample: int) -> Any:
        """The scenario of case ``sample`` of controller number ``block``."""
        vals, u = self.case_values(block, sample)
        sc = _apply(self._bases[block], vals)
        if self.monte_carlo > 0:
            bx = self.box
            k = math.exp(math.log(bx.k_w_min) + u[0] * (math.log(bx.k_w_max) - math.log(bx.k_w_min)))
            bw = math.exp(math.log(bx.b_w_min) + u[1] * (math.log(bx.b_w_max) - math.log(bx.b_w_min)))
            sc = dataclasses.replace(sc, workpiece=dataclasses.replace(sc.workpiece, k_w=k, b_w=bw))
        if self.gripper_uncertainty > 0:
            g = sc.gripper
            d = self.gripper_uncertainty
            pert = {f: getattr(g, f) * (1.0 + d * (2.0 * u[2 + i] - 1.0))
                    for i, f in enumerate(UNCERTAIN_GRIPPER_FIELDS)}
            sc = dataclasses.replace(sc, model_gripper=sc.model_gripper or g, gripper=dataclasses.replace(g, **pert))
        return sc

    def chunk_plan(self, chunk_size: int) -> list[Chunk]:
        """Chunks of at most ``chunk_size`` cases, never mixing controllers or batch-shared values."""
        if isinstance(chunk_size, bool) or not isinstance(chunk_size, (int, np.integer)) or chunk_size < 1:
            raise ParameterError("sweep.chunk_size", chunk_size, "an integer >= 1")
        out: list[Chunk] = []
        for bi, b in enumerate(self._blocks):
            g = b.group_size
            for gs in range(0, b.n, g):
                for s in range(gs, gs + g, chunk_size):
                    e = min(s + chunk_size, gs + g)
                    out.append(Chunk(id=len(out), block=bi, controller=b.controller, start=s, stop=e,
                                     case0=b.case0 + s))
        return out

    def identity(self) -> dict[str, Any]:
        """A JSON object that is equal for two specs if and only if they compute the same results."""
        d = {
            "scenario": self.base.to_dict(),
            "controllers": list(self.controllers),
            "estimator": self.estimator,
            "axes": {a.path: list(a.values) for a in self.axes},
            "monte_carlo": int(self.monte_carlo),
            "box": dataclasses.asdict(self.box) if self.monte_carlo else None,
            "seed": int(self.seed),
            "gripper_uncertainty": self.gripper_uncertainty,
        }
        return json.loads(json.dumps(d, default=_json_default))


def _json_default(o: Any) -> Any:
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, tuple):
        return list(o)
    raise TypeError(f"cannot serialise {type(o).__name__}")


# ---------------------------------------------------------------------------------------- sweep TOML
def load_sweep_config(path: str | Path) -> dict[str, Any]:
    """Read a sweep TOML file (``[sweep]`` and ``[sweep.grid]``); returns keyword arguments of :class:`SweepSpec`.

    ::

        [sweep]
        controllers = ["vss", "vss-ao"]     # optional
        estimator = "physical"              # optional
        monte_carlo = 0                     # optional: samples per grid point, (k_w, b_w) log-uniform on the box
        seed = 0                            # optional
        gripper_uncertainty = 0.2           # optional: +-20 %
        box = {k_w = [100, 1e4], b_w = [100, 1000]}   # optional: the Monte Carlo box

        [sweep.grid]
        "workpiece.k_w" = {start = 100, stop = 1e4, count = 5, log = true}   # log defaults to true
        "controller.vss-ao.c" = [10, 20, 40]                                 # or an explicit list
    """
    p = Path(path)
    raw = read_toml(p, "sweep file")
    extra = sorted(set(raw) - {"sweep"})
    if extra or "sweep" not in raw or not isinstance(raw["sweep"], Mapping):
        raise ConfigError(f"{p}: a sweep file holds one [sweep] table (and [sweep.grid]); "
                          f"got {', '.join(extra) or 'no [sweep] table'}")
    sw = dict(raw["sweep"])
    allowed = {"controllers", "estimator", "monte_carlo", "seed", "gripper_uncertainty", "box", "grid"}
    bad = sorted(set(sw) - allowed)
    if bad:
        raise ConfigError(f"{p}: unknown key(s) in [sweep]: {', '.join(bad)}; valid: {', '.join(sorted(allowed))}")
    out: dict[str, Any] = {}
    if "controllers" in sw:
        c = sw["controllers"]
        if isinstance(c, str):
            c = [c]
        if not isinstance(c, list) or not c or not all(isinstance(x, str) for x in c):
            raise ConfigError(f"{p}: [sweep] controllers must be a non-empty list of names")
        out["controllers"] = tuple(c)
    if "estimator" in sw:
        if not isinstance(sw["estimator"], str):
            raise ConfigError(f"{p}: [sweep] estimator must be a name")
        out["estimator"] = sw["estimator"]
    for key in ("monte_carlo", "seed"):
        if key in sw:
            if isinstance(sw[key], bool) or not isinstance(sw[key], int):
                raise ConfigError(f"{p}: [sweep] {key} must be an integer, got {sw[key]!r}")
            out[key] = sw[key]
    if "gripper_uncertainty" in sw:
        out["gripper_uncertainty"] = sw["gripper_uncertainty"]
    if "box" in sw:
        bx = sw["box"]
        if not isinstance(bx, Mapping) or set(bx) - {"k_w", "b_w"}:
            raise ConfigError(f"{p}: [sweep] box must be {{k_w = [lo, hi], b_w = [lo, hi]}}")
        kw: dict[str, Any] = {}
        for name in ("k_w", "b_w"):
            if name in bx:
                v = bx[name]
                if not isinstance(v, list) or len(v) != 2:
                    raise ConfigError(f"{p}: [sweep] box.{name} must be [lo, hi]")
                kw[f"{name}_min"], kw[f"{name}_max"] = v
        out["box"] = Box(**{**dataclasses.asdict(KNOWN_BOX), **kw})
    axes = []
    grid = sw.get("grid", {})
    if not isinstance(grid, Mapping):
        raise ConfigError(f"{p}: [sweep.grid] must be a table")
    for path, spec in grid.items():
        name = f"{p}: [sweep.grid] {path!r}"
        if isinstance(spec, list):
            if not spec:
                raise ConfigError(f"{name}: empty list of values")
            if not all(isinstance(v, (int, float, str, bool)) for v in spec):
                raise ConfigError(f"{name}: values must be numbers, strings or booleans")
            vals = tuple(spec)  # typed by the field in SweepSpec
        elif isinstance(spec, Mapping):
            bad = sorted(set(spec) - {"start", "stop", "count", "log"})
            missing = sorted({"start", "stop", "count"} - set(spec))
            if bad or missing:
                raise ConfigError(f"{name}: a range is {{start, stop, count, log}}; "
                                  + (f"unknown {', '.join(bad)}" if bad else f"missing {', '.join(missing)}"))
            log = spec.get("log", True)
            if not isinstance(log, bool):
                raise ConfigError(f"{name}: log must be true or false")
            vals = make_range(spec["start"], spec["stop"], spec["count"], log=log, name=name)
        else:
            raise ConfigError(f"{name}: expected a list of values or {{start, stop, count, log}}")
        axes.append(Axis(path, vals))
    out["axes"] = tuple(axes)
    return out


# ------------------------------------------------------------------------------------------- the kernel
_KERNEL_LOCK = threading.Lock()  # numba's workqueue layer forbids concurrent parallel calls in one process


def _schema(spec: SweepSpec) -> Any:
    import pyarrow as pa

    cols = [("case", pa.int64()), ("controller", pa.string()), ("estimator", pa.string()), ("sample", pa.int64()),
            ("seed", pa.int64()), ("case_seed", pa.uint64())]
    cols += [(f"workpiece.{f}", pa.float64()) for f in _WP_FIELDS]
    cols += [(f"gripper.{f}", pa.float64()) for f in _GRIPPER_FIELDS]
    cols += [("sensor.noise_std_N", pa.float64()), ("simulation.sample_period_s", pa.float64())]
    cols += [(a.path, pa.string() if a.is_text else pa.int64() if a.is_int else pa.float64())
             for a in spec.extra_columns()]
    cols += [(m, pa.float64()) for m in METRIC_NAMES]
    if spec.base.grasp is not None:
        from gripforce.sim.grasp_engine import GRASP_METRICS

        cols += [(m, pa.float64()) for m in GRASP_METRICS]
    cols += [(c, pa.float64()) for c in _EST_COLUMNS]
    cols += [("k_w_err_pct", pa.float64()), ("b_w_err_pct", pa.float64()), ("ident_err_pct", pa.float64()),
             ("termination", pa.string()), ("steps", pa.int64())]
    return pa.schema(cols)


def run_chunk(spec: SweepSpec, chunk: Chunk, n_traces: int = 0, n_threads: int | None = None
              ) -> tuple[Any, np.ndarray | None]:
    """Simulate one chunk; returns ``(pyarrow.Table, traces or None)``. Runs on a Dask worker too."""
    import pyarrow as pa

    from gripforce.canonical import canonical_from_tf
    from gripforce.plant import Plant
    from gripforce.sim.engine import TERMINATIONS
    from gripforce.sim.noise import case_seed
    from gripforce.simulate import simulate_batch

    samples = np.arange(chunk.start, chunk.stop, dtype=np.int64)
    scs = [spec.scenario(chunk.block, int(j)) for j in samples]
    if n_threads == 1:  # the serial kernel releases the GIL and may run in several threads at once
        res = simulate_batch(scs, case_index=samples, seed=int(spec.seed), n_traces=int(n_traces), parallel=False)
    else:
        with _KERNEL_LOCK:
            if n_threads is not None:
                import numba

                numba.set_num_threads(max(1, min(int(n_threads), numba.config.NUMBA_NUM_THREADS)))
            res = simulate_batch(scs, case_index=samples, seed=int(spec.seed), n_traces=int(n_traces))
    n = len(scs)
    ename = scs[0].estimator
    k_true = np.array([s.workpiece.k_w for s in scs])
    b_true = np.array([s.workpiece.b_w for s in scs])
    e = np.concatenate([res.estimates["workpiece"], res.estimates["theta"]], axis=1)
    if ename == "physical":
        k_err = 100.0 * np.abs(e[:, 2] - k_true) / k_true
        b_err = 100.0 * np.abs(e[:, 1] - b_true) / np.where(b_true > 0, b_true, np.nan)
        ident = np.fmax(k_err, b_err)
    else:
        k_err = np.full(n, np.nan)
        b_err = np.full(n, np.nan)
        ident = np.full(n, np.nan)
        if ename in ("paper", "rls"):
            lam = scs[0].estimator_config.lambdas
            for i, s in enumerate(scs):
                a, b = canonical_from_tf(*Plant(gripper=s.gripper, workpiece=s.workpiece).tf, lam)
                th = np.concatenate([a, b])
                ident[i] = 100.0 * float(np.max(np.abs(e[i, 3:] - th) / np.abs(th)))
    cols: dict[str, Any] = {
        "case": samples + (chunk.case0 - chunk.start),
        "controller": [chunk.controller] * n,
        "estimator": [ename] * n,
        "sample": samples,
        "seed": np.full(n, int(spec.seed), dtype=np.int64),
        "case_seed": np.array([case_seed(int(spec.seed), int(j)) for j in samples], dtype=np.uint64),
    }
    for f in _WP_FIELDS:
        cols[f"workpiece.{f}"] = np.array([getattr(s.workpiece, f) for s in scs], dtype=float)
    for f in _GRIPPER_FIELDS:
        cols[f"gripper.{f}"] = np.array([getattr(s.gripper, f) for s in scs], dtype=float)
    cols["sensor.noise_std_N"] = np.array([s.sensor.noise_std_N for s in scs])
    cols["simulation.sample_period_s"] = np.array([s.sample_period_s for s in scs])
    for a in spec.extra_columns():
        blk_axes = {x.path for x in spec._blocks[chunk.block].axes}
        if a.path in blk_axes:
            vals = [spec.case_values(chunk.block, int(j))[0][a.path] for j in samples]
            cols[a.path] = ([str(v) for v in vals] if a.is_text else np.array(vals, dtype=np.int64) if a.is_int
                            else np.array(vals, dtype=float))
        else:  # an axis of another controller's or estimator's block
            cols[a.path] = [None] * n if a.is_text or a.is_int else np.full(n, np.nan)
    for k, m in enumerate(METRIC_NAMES):
        cols[m] = res.metrics[:, k]
    if res.grasp is not None:
        from gripforce.sim.grasp_engine import GRASP_METRICS

        for k, m in enumerate(GRASP_METRICS):
            cols[m] = res.grasp[:, k]
    for k, c in enumerate(_EST_COLUMNS):
        cols[c] = e[:, k]
    cols["k_w_err_pct"] = k_err
    cols["b_w_err_pct"] = b_err
    cols["ident_err_pct"] = ident
    cols["termination"] = [TERMINATIONS[int(t)] for t in res.termination]
    cols["steps"] = res.steps.astype(np.int64)
    table = pa.Table.from_pydict(cols, schema=_schema(spec))
    return table, (res.traces if n_traces > 0 else None)


# ----------------------------------------------------------------------------------------- file helpers
def _atomic_write_bytes(path: Path, data: bytes) -> None:
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    try:
        with open(tmp, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    finally:  # an interrupted write leaves nothing (a SIGKILL's temporary is cleaned on resume)
        tmp.unlink(missing_ok=True)


def _atomic_write_table(table: Any, path: Path) -> None:
    import pyarrow.parquet as pq

    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    try:
        pq.write_table(table, tmp)
        with open(tmp, "rb+") as fh:
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def _clean_temporaries(d: Path) -> None:
    for sub in (d, d / "parts", d / "traces"):
        if sub.is_dir():
            for p in sub.glob(".*.tmp-*"):
                p.unlink(missing_ok=True)


def _flatten(obj: Any, prefix: str = "") -> dict[str, Any]:
    if isinstance(obj, Mapping):
        out: dict[str, Any] = {}
        for k, v in obj.items():
            out.update(_flatten(v, f"{prefix}.{k}" if prefix else str(k)))
        return out
    return {prefix: obj}


def identity_diff(old: Mapping[str, Any], new: Mapping[str, Any]) -> list[str]:
    """Human-readable differences between two :meth:`SweepSpec.identity` objects."""
    a, b = _flatten(old), _flatten(new)
    lines = []
    for k in sorted(set(a) | set(b)):
        if a.get(k, "<absent>") != b.get(k, "<absent>"):
            lines.append(f"{k}: on disk {a.get(k, '<absent>')!r}, now {b.get(k, '<absent>')!r}")
    return lines


# --------------------------------------------------------------------------------------------- progress
class Progress:
    """A one-line progress bar on stderr: cases done, cases per second, ETA."""

    def __init__(self, total: int, done: int = 0, enabled: bool = True, stream: Any = None) -> None:
        self.stream = stream or sys.stderr
        self.total = total
        self.done = done
        self.start_done = done
        self.t0 = time.perf_counter()
        self.enabled = enabled
        self._last = 0.0
        self._draw(force=True)

    def update(self, n: int) -> None:
        self.done += n
        self._draw()

    def _draw(self, force: bool = False) -> None:
        if not self.enabled:
            return
        now = time.perf_counter()
        if not force and now - self._last < 0.2 and self.done < self.total:
            return
        self._last = now
        dt = now - self.t0
        rate = (self.done - self.start_done) / dt if dt > 0 else 0.0
        left = self.total - self.done
        eta = left / rate if rate > 0 else math.nan
        frac = self.done / self.total if self.total else 1.0
        bar = "#" * int(30 * frac) + "." * (30 - int(30 * frac))
        eta_s = "--:--" if not math.isfinite(eta) else time.strftime("%H:%M:%S", time.gmtime(eta))
        self.stream.write(f"\r[{bar}] {self.done}/{self.total} cases  {rate:7.1f} cases/s  ETA {eta_s} ")
        self.stream.flush()

    def close(self) -> None:
        if self.enabled:
            self._draw(force=True)
            self.stream.write("\n")
            self.stream.flush()


# ---------------------------------------------------------------------------------------------- backends
def _cpu_count() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover
        return os.cpu_count() or 1


def _connect(scheduler: str | None, workers: int | None, timeout_s: float) -> tuple[Any, Any, dict[str, Any]]:
    """``(client, cluster_or_None, info)`` for a Dask backend."""
    try:
        from distributed import Client, LocalCluster
    except ImportError:  # pragma: no cover
        raise ConfigError("the Dask backends need dask[distributed]: pip install 'gripforce[dask]'") from None
    if scheduler is not None:
        if not scheduler.startswith(("tcp://", "tls://", "inproc://", "ucx://")):
            raise ConfigError(f"--scheduler {scheduler!r}: expected tcp://HOST:PORT")
        try:
            client = Client(scheduler, timeout=timeout_s)
        except (OSError, TimeoutError) as exc:
            raise ConfigError(f"cannot reach the Dask scheduler {scheduler} within {timeout_s:g} s: {exc}") from None
        n_workers = len(client.scheduler_info().get("workers", {}))
        return client, None, {"backend": "dask", "scheduler": scheduler, "workers": n_workers}
    n = int(workers)  # type: ignore[arg-type]
    cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, host="127.0.0.1",
                           dashboard_address=None, silence_logs=40)
    client = Client(cluster, timeout=timeout_s)
    return client, cluster, {"backend": "dask-local", "workers": n}


def _run_chunks_in_process(spec: SweepSpec, todo: Sequence[Chunk], traces_for: Callable[[Chunk], int],
                           on_done: Callable[[Chunk, Any, Any], None]) -> dict[str, Any]:
    """One chunk per core at a time, each on the serial kernel in its own thread; or, with fewer chunks than
    cores, one chunk at a time over all cores (numba's parallel loop).

    Per core, a chunk beats the parallel loop: a chunk's Python part (building, packing, tabulating) then
    overlaps the other threads' kernels, and no core waits for the slowest case of a split. Parts are
    written by this thread as chunks finish; an interruption cancels the chunks not started and keeps those
    running.
    """
    import numba

    n = max(1, min(_cpu_count(), int(numba.get_num_threads())))  # honours numba.set_num_threads
    if n == 1 or len(todo) < n:
        for ch in todo:
            table, tr = run_chunk(spec, ch, traces_for(ch))
            on_done(ch, table, tr)
        return {"backend": "in-process", "threads": int(numba.get_num_threads()), "mode": "parallel loop"}
    from concurrent.futures import FIRST_COMPLETED, ThreadPoolExecutor, wait

    it = iter(todo)
    pending: dict[Any, Chunk] = {}
    with ThreadPoolExecutor(max_workers=n, thread_name_prefix="gripforce-chunk") as pool:
        try:
            for ch in itertools.islice(it, 2 * n):  # a bounded window: memory stays bounded
                pending[pool.submit(run_chunk, spec, ch, traces_for(ch), 1)] = ch
            while pending:
                finished, _ = wait(pending, return_when=FIRST_COMPLETED)
                for f in finished:
                    ch = pending[f]
                    table, tr = f.result()
                    on_done(ch, table, tr)
                    del pending[f]  # only once written: an interruption inside on_done writes it again below
                    nxt = next(it, None)
                    if nxt is not None:
                        pending[pool.submit(run_chunk, spec, nxt, traces_for(nxt), 1)] = nxt
        except BaseException:
            # Stop: drop the chunks not started, but keep those already running (a chunk's time at most).
            for f in pending:
                f.cancel()
            for f, ch in pending.items():
                if f.cancelled():
                    continue
                try:
                    table, tr = f.result()
                    on_done(ch, table, tr)
                except Exception:  # the first error is the one reported
                    pass
            raise
    return {"backend": "in-process", "threads": n, "mode": "chunk per thread"}


def _run_chunks(spec: SweepSpec, todo: Sequence[Chunk], traces_for: Callable[[Chunk], int],
                on_done: Callable[[Chunk, Any, Any], None], client: Any, info: dict[str, Any]) -> dict[str, Any]:
    if client is None:
        return _run_chunks_in_process(spec, todo, traces_for, on_done)
    from distributed import as_completed

    info = dict(info)
    n_workers = max(1, int(info.get("workers") or 1))
    threads = max(1, _cpu_count() // n_workers) if info["backend"] == "dask-local" else None
    info["threads_per_worker"] = threads
    if not todo:
        return info
    spec_f = client.scatter(spec, broadcast=True)
    it = iter(todo)
    pending: dict[str, Chunk] = {}
    ac = as_completed()

    def submit(ch: Chunk) -> None:
        f = client.submit(run_chunk, spec_f, ch, traces_for(ch), threads, pure=False)
        pending[f.key] = ch
        ac.add(f)

    for ch in itertools.islice(it, 2 * n_workers):  # a bounded window: memory stays bounded
        submit(ch)
    for f in ac:
        ch = pending.pop(f.key)
        table, tr = f.result()
        f.release()
        on_done(ch, table, tr)
        nxt = next(it, None)
        if nxt is not None:
            submit(nxt)
    return info


# -------------------------------------------------------------------------------------------------- API
class SweepResult:
    """A finished sweep on disk: ``results.parquet``, ``manifest.json``, optional ``traces/``."""

    def __init__(self, out_dir: str | Path, spec: SweepSpec | None = None, manifest: Mapping[str, Any] | None = None,
                 frame: Any = None) -> None:
        self.out_dir = Path(out_dir) if out_dir is not None else None
        self.spec = spec
        if manifest is None and self.out_dir is not None:
            manifest = json.loads((self.out_dir / "manifest.json").read_text())
        self.manifest = dict(manifest or {})
        self._df = frame

    def to_dataframe(self) -> Any:
        """One row per case (pandas): inputs, seeds, metrics, identified parameters, termination."""
        if self._df is None:
            import pandas as pd

            self._df = pd.read_parquet(self.out_dir / "results.parquet")
        return self._df

    @staticmethod
    def metric_name(metric: str) -> str:
        name = _ALIASES.get(metric, metric)
        if name not in (*METRIC_NAMES, "k_w_err_pct", "b_w_err_pct", "ident_err_pct"):
            raise ConfigError(f"unknown metric {metric!r}; valid: {', '.join((*METRIC_NAMES, 'ident_err_pct'))} "
                              f"or {', '.join(_ALIASES)}")
        return name

    def worst(self, metric: str, n: int = 1) -> Any:
        """The ``n`` worst cases of each controller for ``metric`` (largest |value|; a case that did not
        complete, hence has no metric, is worse than any that did)."""
        name = self.metric_name(metric)
        df = self.to_dataframe()
        key = df[name].abs().fillna(math.inf).where(df["termination"] == "completed", math.inf)
        if name in ("k_w_err_pct", "b_w_err_pct", "ident_err_pct"):
            key = df[name].abs()  # NaN: this estimator identifies nothing
        d = df.assign(_key=key).dropna(subset=["_key"])
        return (d.sort_values(["_key", "case"], ascending=[False, True], kind="stable").groupby(
            "controller", sort=False).head(n).drop(columns="_key").reset_index(drop=True))

    def heatmap(self, metric: str, path: str | Path | None = None, **options: Any) -> Any:
        """A figure with one (k_w, b_w) panel per controller; saved to ``path`` if given (needs matplotlib).

        ``options`` (``threshold``, ``format``, ``dpi``, ``title``, ``show``) are those of
        :func:`gripforce.plotting.sweep.plot_heatmap`; the condition line comes from the manifest.
        """
        from gripforce.plotting.sweep import plot_sweep_heatmap

        return plot_sweep_heatmap(self, self.metric_name(metric), path, **options)

    def summary(self, thresholds: Mapping[str, float] | None = None) -> dict[str, Any]:
        """Per controller: completed count, percentiles and worst case of the key metrics, and threshold checks."""
        return summarize(self.to_dataframe(), thresholds or {})


def summarize(df: Any, thresholds: Mapping[str, float]) -> dict[str, Any]:
    thr = {SweepResult.metric_name(k): float(v) for k, v in thresholds.items()}
    out: dict[str, Any] = {"controllers": {}, "pass": True}
    for c, d in df.groupby("controller", sort=False):
        done = d["termination"] == "completed"
        entry: dict[str, Any] = {"cases": len(d), "completed": int(done.sum()),
                                 "terminations": {str(k): int(v) for k, v in d["termination"].value_counts().items()},
                                 "metrics": {}, "checks": []}
        grasp = [m for m in GRASP_SUMMARY if m in d.columns]
        for name in dict.fromkeys((*KEY_METRICS.values(), "steady_state_error_N", *grasp, *thr)):
            v = d.loc[done, name].abs() if name == "steady_state_error_N" else d.loc[done, name]
            v = v.dropna()
            if v.empty:
                entry["metrics"][name] = None
                continue
            iw = v.idxmax()
            entry["metrics"][name] = {
                "p50": float(v.quantile(0.5)), "p95": float(v.quantile(0.95)), "max": float(v.max()),
                "worst": {"case": int(d.at[iw, "case"]), "k_w": float(d.at[iw, "workpiece.k_w"]),
                          "b_w": float(d.at[iw, "workpiece.b_w"])},
            }
        for name, limit in thr.items():
            vals = d[name].abs() if name == "steady_state_error_N" else d[name]
            is_ident = name in ("k_w_err_pct", "b_w_err_pct", "ident_err_pct")
            if is_ident and vals.isna().all():
                entry["checks"].append({"metric": name, "limit": limit, "status": "n/a", "failed": 0})
                continue
            bad = ~(vals <= limit) | ~done
            n_bad = int(bad.sum())
            entry["checks"].append({"metric": name, "limit": limit, "status": "FAIL" if n_bad else "PASS",
                                    "failed": n_bad, "max": float(vals[done].max()) if done.any() else None})
            if n_bad:
                out["pass"] = False
        out["controllers"][str(c)] = entry
    return out


def format_summary(s: Mapping[str, Any]) -> str:
    """The printed summary of :func:`summarize`."""
    lines = []
    for c, e in s["controllers"].items():
        term = ", ".join(f"{k} {v}" for k, v in e["terminations"].items())
        lines.append(f"{c}: {e['cases']} cases ({term})")
        for name, m in e["metrics"].items():
            if m is None:
                lines.append(f"  {name:22s} n/a")
                continue
            w = m["worst"]
            lines.append(f"  {name:22s} p50 {m['p50']:<10.4g} p95 {m['p95']:<10.4g} max {m['max']:<10.4g}"
                         f" (case {w['case']}: k_w = {w['k_w']:.4g}, b_w = {w['b_w']:.4g})")
        for ch in e["checks"]:
            if ch["status"] == "n/a":
                lines.append(f"  {ch['status']:4s} {ch['metric']} <= {ch['limit']:g}: not identified by this estimator")
            else:
                mx = "n/a" if ch["max"] is None else f"{ch['max']:.4g}"
                lines.append(f"  {ch['status']:4s} {ch['metric']} <= {ch['limit']:g}: {ch['failed']} of {e['cases']} "
                             f"cases fail (max {mx}; a case that did not complete fails)")
    if any(e["checks"] for e in s["controllers"].values()):
        lines.append("overall: " + ("PASS" if s["pass"] else "FAIL"))
    return "\n".join(lines)


def sweep(base: Any = None, *, controllers: Sequence[str] | str | None = None, estimator: str | None = None,
          grid: Mapping[str, Iterable[Any]] | None = None, k_w: Iterable[float] | str | None = None,
          b_w: Iterable[float] | str | None = None, monte_carlo: int = 0, box: Box = KNOWN_BOX, seed: int = 0,
          gripper_uncertainty: float = 0.0, out: str | Path | None = None, chunk_size: int | None = None,
          resume: bool = False, workers: int | None = None, scheduler: str | None = None, client: Any = None,
          scheduler_timeout_s: float = 10.0, save_traces: int = 0, progress: bool | None = None,
          spec: SweepSpec | None = None, log: Callable[[str], None] | None = None) -> SweepResult:
    """Run a robustness sweep and return its :class:`SweepResult`.

    Parameters
    ----------
    base : Scenario, optional
        The scenario every case starts from (default: the reference protocol).
    controllers : str or sequence of str, optional
        Controllers compared side by side (``"vss,vss-ao"`` works too).
    grid : mapping, optional
        Axis path to values, e.g. ``{"workpiece.k_w": [100, 1000], "controller.vss-ao.c": [10, 20]}``.
    k_w, b_w : values or ``"START:STOP:COUNT"`` (log-spaced), optional
        Shorthand for the ``workpiece.k_w`` and ``workpiece.b_w`` axes. Without any axis and without Monte Carlo
        the sweep is the known box, 20 x 10 log-spaced.
    monte_carlo, box, seed, gripper_uncertainty
        See :class:`SweepSpec`.
    out : path, optional
        Output directory (default: a temporary one, removed after the results are loaded into memory).
    chunk_size : int, optional
        Cases per kernel call and per Parquet part (default 256; on resume, the one on disk).
    resume : bool
        Keep the parts already in ``out`` (which must hold the same sweep, else :class:`ConfigError`).
    workers, scheduler, client
        Dask: a ``LocalCluster`` of ``workers`` processes, an existing scheduler address, or a connected
        ``distributed.Client``. Default: in-process.
    save_traces : int
        Keep the full traces of the first K cases of each controller in ``out/traces/``.
    progress : bool, optional
        Progress bar on stderr (default: only if stderr is a terminal).
    """
    if spec is None:
        axes: list[Axis] = []
        for path, v in (("workpiece.k_w", k_w), ("workpiece.b_w", b_w)):
            if v is not None:
                vals = parse_range(v, name=path) if isinstance(v, str) else tuple(float(x) for x in v)
                axes.append(Axis(path, vals))
        for path, vals in (grid or {}).items():
            axes.append(Axis(path, tuple(vals)))
        if not axes and not monte_carlo:
            axes = [Axis("workpiece.k_w", make_range(KNOWN_BOX.k_w_min, KNOWN_BOX.k_w_max, 20)),
                    Axis("workpiece.b_w", make_range(KNOWN_BOX.b_w_min, KNOWN_BOX.b_w_max, 10))]
        if isinstance(controllers, str):
            controllers = [c.strip() for c in controllers.split(",") if c.strip()]
        spec = SweepSpec(base=base, controllers=tuple(controllers or ()), estimator=estimator, axes=tuple(axes),
                         monte_carlo=int(monte_carlo), box=box, seed=int(seed),
                         gripper_uncertainty=float(gripper_uncertainty))
    if workers is not None and (isinstance(workers, bool) or int(workers) < 1):
        raise ParameterError("sweep.workers", workers, "an integer >= 1")
    if save_traces < 0:
        raise ParameterError("sweep.save_traces", save_traces, "an integer >= 0")
    if progress is None:
        progress = sys.stderr.isatty()
    tmp = None
    if out is None:
        if resume:
            raise ConfigError("resume needs an output directory")
        tmp = tempfile.TemporaryDirectory(prefix="gripforce-sweep-")
        out = tmp.name
    cluster = None
    own_client = False
    try:
        d = check_writable_dir(out)
        if client is not None:
            info = {"backend": "dask", "scheduler": str(client.scheduler.address),
                    "workers": len(client.scheduler_info().get("workers", {}))}
        elif workers is not None or scheduler is not None:
            client, cluster, info = _connect(scheduler, workers, scheduler_timeout_s)
            own_client = True
        else:
            info = {"backend": "in-process"}
        result = _sweep_into(spec, d, chunk_size=chunk_size, resume=resume, client=client, info=info,
                             save_traces=int(save_traces), progress=bool(progress), log=log or (lambda m: None))
        if tmp is not None:
            result.to_dataframe()
            result.out_dir = None
        return result
    finally:
        if own_client:
            client.close()
            if cluster is not None:
                cluster.close()
        if tmp is not None:
            tmp.cleanup()


def _sweep_into(spec: SweepSpec, d: Path, *, chunk_size: int | None, resume: bool, client: Any,
                info: dict[str, Any], save_traces: int, progress: bool, log: Callable[[str], None]) -> SweepResult:
    from gripforce import __version__

    t_start = time.perf_counter()
    mpath = d / "manifest.json"
    parts = d / "parts"
    ident = spec.identity()
    old = None
    if mpath.exists():
        if not resume:
            raise ConfigError(f"{d} already holds a sweep (manifest.json); pass --resume to continue it, or choose "
                              f"another output directory")
        try:
            old = json.loads(mpath.read_text())
        except (OSError, ValueError) as exc:
            raise ConfigError(f"{mpath} is unreadable ({exc}); cannot resume") from None
        diff = identity_diff(old.get("sweep", {}), ident)
        if diff:
            raise ConfigError(f"cannot resume: {d} holds a different sweep; differences:\n  " + "\n  ".join(diff))
        if chunk_size is not None and chunk_size != old["chunk_size"]:
            log(f"resume: keeping the chunk size on disk ({old['chunk_size']}), not {chunk_size}")
        chunk_size = int(old["chunk_size"])
    elif resume and parts.is_dir() and any(parts.glob("part-*.parquet")):
        raise ConfigError(f"cannot resume: {d} has parts but no manifest.json")
    chunk_size = int(chunk_size or DEFAULT_CHUNK_SIZE)
    plan = spec.chunk_plan(chunk_size)
    _clean_temporaries(d)
    parts.mkdir(exist_ok=True)
    if save_traces:
        (d / "traces").mkdir(exist_ok=True)
    done_ids: set[int] = set()
    if old is not None:
        import pyarrow.parquet as pq

        for ch in plan:
            p = parts / ch.file
            if p.exists():
                try:
                    ok = pq.read_metadata(p).num_rows == ch.n
                except Exception:  # a part is only ever made by rename, but be safe
                    ok = False
                if ok:
                    done_ids.add(ch.id)
                else:
                    p.unlink()
    manifest: dict[str, Any] = {
        "gripforce_version": __version__,
        "sweep": ident,
        "scenario_toml": spec.base.to_toml(),
        "n_cases": spec.n_cases,
        "cases_per_controller": spec.block_sizes(),
        "chunk_size": chunk_size,
        "chunks": [{"id": c.id, "controller": c.controller, "start": c.start, "stop": c.stop, "case0": c.case0,
                    "file": f"parts/{c.file}"} for c in plan],
        "save_traces": save_traces,
        "status": "running",
        "runs": (old or {}).get("runs", []),
    }
    _atomic_write_bytes(mpath, (json.dumps(manifest, indent=1) + "\n").encode())
    todo = [c for c in plan if c.id not in done_ids]
    bar = Progress(spec.n_cases, sum(c.n for c in plan if c.id in done_ids), enabled=progress)

    def traces_for(ch: Chunk) -> int:
        return max(0, min(save_traces - ch.start, ch.n)) if save_traces else 0

    def on_done(ch: Chunk, table: Any, tr: Any) -> None:
        if tr is not None and len(tr):
            import pyarrow as pa

            from gripforce.sim.engine import TRACE_SIGNALS

            Ts = spec.scenario(ch.block, ch.start).sample_period_s
            for i in range(tr.shape[0]):
                t = pa.table({"t_s": np.arange(tr.shape[1]) * Ts,
                              **{s: tr[i, :, k] for k, s in enumerate(TRACE_SIGNALS)}})
                _atomic_write_table(t, d / "traces" / f"trace-{ch.case0 + i:07d}.parquet")
        _atomic_write_table(table, parts / ch.file)
        bar.update(ch.n)

    t_run = time.perf_counter()
    try:
        info = _run_chunks(spec, todo, traces_for, on_done, client, info)
    finally:
        bar.close()
    t_sim = time.perf_counter() - t_run
    # assemble results.parquet from the parts, streaming (memory: one part)
    import pyarrow.parquet as pq

    schema = _schema(spec)
    final = d / "results.parquet"
    tmp = final.with_name(f".{final.name}.tmp-{os.getpid()}")
    with pq.ParquetWriter(tmp, schema) as w:
        for ch in plan:
            w.write_table(pq.read_table(parts / ch.file, schema=schema))
    with open(tmp, "rb+") as fh:
        os.fsync(fh.fileno())
    os.replace(tmp, final)
    total = time.perf_counter() - t_start
    run = {"backend": info, "chunks_run": len(todo), "cases_run": sum(c.n for c in todo),
           "chunks_resumed": len(done_ids), "simulate_s": t_sim, "total_s": total,
           "finished_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())}
    manifest["runs"] = [*manifest["runs"], run]
    manifest["timing"] = run
    manifest["status"] = "complete"
    _atomic_write_bytes(mpath, (json.dumps(manifest, indent=1) + "\n").encode())
    return SweepResult(d, spec, manifest)
