"""What a sweep computes: :class:`SweepSpec`, its cases (numbering, seeds, scenarios), chunks and identity."""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from gripforce import registry
from gripforce.errors import ConfigError, ParameterError
from gripforce.params import KNOWN_BOX, Box, Gripper, Workpiece
from gripforce.scenario.types import Scenario
from gripforce.sweep.axes import Axis, apply_values, check_axis_path, typed_values

__all__ = ["DEFAULT_CHUNK_SIZE", "GRIPPER_FIELDS", "UNCERTAIN_GRIPPER_FIELDS", "WP_FIELDS", "Chunk", "SweepSpec"]

DEFAULT_CHUNK_SIZE = 256
UNCERTAIN_GRIPPER_FIELDS = ("k_s", "b_s", "m_r", "b_r", "J_m", "R_a", "k_t")
GRIPPER_FIELDS = tuple(f.name for f in dataclasses.fields(Gripper))
WP_FIELDS = tuple(f.name for f in dataclasses.fields(Workpiece))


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
        axes = tuple(typed_values(a, check_axis_path(a.path)) for a in self.axes)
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
                    apply_values(sc, {a.path: v})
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
        fixed = {f"workpiece.{f}" for f in WP_FIELDS} | {f"gripper.{f}" for f in GRIPPER_FIELDS} | {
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
        sc = apply_values(self._bases[block], vals)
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
        """A JSON object that is equal for two specs if and only if they compute the same results.

        Besides the cases it holds the numerical kernel (:func:`gripforce.sweep.identity.kernel_identity`): the
        same spec run by other code is another sweep.
        """
        from gripforce.sweep.identity import kernel_identity

        d = {
            "scenario": self.base.to_dict(),
            "controllers": list(self.controllers),
            "estimator": self.estimator,
            "axes": {a.path: list(a.values) for a in self.axes},
            "monte_carlo": int(self.monte_carlo),
            "box": dataclasses.asdict(self.box) if self.monte_carlo else None,
            "seed": int(self.seed),
            "gripper_uncertainty": self.gripper_uncertainty,
            "kernel": kernel_identity(),
        }
        return json.loads(json.dumps(d, default=_json_default))


def _json_default(o: Any) -> Any:
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, tuple):
        return list(o)
    raise TypeError(f"cannot serialise {type(o).__name__}")
