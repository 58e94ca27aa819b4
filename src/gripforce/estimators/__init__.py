"""Online estimators of the unknown workpiece (spec §4), one module each, listed by the registry.

Each estimator is a discrete-time algorithm that sees only the samples ``y[k]`` [N] and the held input ``u[k]``
[V] at period ``Ts``. It is built from a frozen configuration into parameter and state records; it publishes its
estimate in the output record :data:`gripforce.estimators.base.OUTPUT`. The same compiled step runs in the batch
simulator, the real-time runner and (translated) in the generated C.

Arguments come in one order everywhere: the force first, then the voltage.

>>> from gripforce.estimators import Estimator
>>> est = Estimator.create("physical", sample_period_s=1e-4)
>>> est.update(0.0, 0.5)  # one sample: force now [N], input held until the next sample [V]
"""

from __future__ import annotations

import dataclasses
import functools
import importlib
import math
from dataclasses import dataclass
from typing import Any

import numba
import numpy as np

from gripforce import registry
from gripforce.errors import ConfigError, ParameterError
from gripforce.estimators.base import NOMINAL_WORKPIECE, OUTPUT, EstimatorConfig, excitation_scale, register
from gripforce.layout import field_names
from gripforce.params import Gripper, Workpiece

# The built-ins register on import, in this (display) order.
none, paper, rls, physical = (importlib.import_module(f"gripforce.estimators.{m}")
                              for m in ("none", "paper", "rls", "physical"))

__all__ = [
    "NOMINAL_WORKPIECE",
    "OUTPUT",
    "BuiltEstimator",
    "Estimator",
    "EstimatorConfig",
    "build_estimator",
    "config_type",
    "excitation_scale",
    "make",
    "names",
    "register",
    *(m.SPEC.config.__name__ for m in (paper, rls, physical, none)),
]

PaperConfig = paper.PaperConfig
RLSConfig = rls.RLSConfig
PhysicalConfig = physical.PhysicalConfig
NoEstimatorConfig = none.NoEstimatorConfig


def names() -> tuple[str, ...]:
    """The registered estimator names (``none`` first)."""
    return registry.names("estimator")


def config_type(name: str) -> type:
    """The configuration class of estimator ``name``."""
    return registry.get("estimator", name).config


def make(name: str, **overrides: Any) -> Any:
    """The default configuration of estimator ``name`` with keyword overrides (validated)."""
    return dataclasses.replace(config_type(name)(), **overrides)


@dataclass(frozen=True)
class BuiltEstimator:
    """An estimator packed for a gripper model and a period: its records, ready for the compiled step."""

    name: str
    params: np.ndarray  # one-element record array of the estimator's parameter layout
    state0: np.ndarray  # initial state record
    output0: np.ndarray  # initial output record (OUTPUT): the nominal estimate
    config: Any
    gripper: Gripper
    sample_period_s: float


def _check_ts(Ts: object) -> float:
    if isinstance(Ts, bool) or not isinstance(Ts, (int, float)) or not (math.isfinite(Ts) and Ts > 0):
        raise ParameterError("sample_period_s", Ts, "(0, inf) s")
    return float(Ts)


def build_estimator(name: str, *, gripper: Gripper | None = None, sample_period_s: float = 1e-4,
                    config: Any = None) -> BuiltEstimator:
    """Pack estimator ``name`` for a gripper model (default: the reference gripper) and a sample period [s]."""
    Ts = _check_ts(sample_period_s)
    spec = registry.get("estimator", name)
    if gripper is not None and not isinstance(gripper, Gripper):
        raise ConfigError(f"gripper must be a gripforce.params.Gripper, got {type(gripper).__name__}")
    if config is not None and type(config) is not spec.config:
        raise ConfigError(f"estimator {name!r} needs a {spec.config.__name__}, got {type(config).__name__}")
    built = _build_cached(name, gripper if gripper is not None else Gripper(), Ts, config)
    # The cache shares one set of records: hand out copies.
    return dataclasses.replace(built, params=built.params.copy(), state0=built.state0.copy(),
                               output0=built.output0.copy())


@functools.lru_cache(maxsize=256)
def _build_cached(name: str, gripper: Gripper, Ts: float, config: Any) -> BuiltEstimator:
    spec = registry.get("estimator", name)
    cfg = config if config is not None else spec.config()
    p, s, out = spec.pack(cfg, registry.PackContext(gripper=gripper, sample_period_s=Ts))
    for rec, layout in ((p, spec.params), (s, spec.state), (out, OUTPUT)):
        if rec.dtype != layout or rec.shape != (1,):
            raise TypeError(f"estimator {name!r}: pack must return one-element records of its layouts")
    return BuiltEstimator(name=name, params=p, state0=s, output0=out, config=cfg, gripper=gripper,
                          sample_period_s=Ts)


@numba.njit(cache=True)
def _sample(p, s, out, y: float, u: float, adapt: bool) -> None:
    registry.estimator_update(p[0], s[0], out[0], y, adapt)
    registry.estimator_input(p[0], s[0], out[0], u)


class Estimator:
    """A running estimator with the ``reset``/``update`` contract (one call per sample).

    Parameters
    ----------
    built : BuiltEstimator
        From :func:`build_estimator`.
    """

    def __init__(self, built: BuiltEstimator) -> None:
        self.built = built
        self.reset()

    @classmethod
    def create(cls, name: str = "physical", *, gripper: Gripper | None = None, sample_period_s: float = 1e-4,
               config: Any = None) -> Estimator:
        return cls(build_estimator(name, gripper=gripper, sample_period_s=sample_period_s, config=config))

    @property
    def name(self) -> str:
        return self.built.name

    def reset(self, x_hat0: Any = None) -> None:
        """Back to the initial state; ``x_hat0`` (4 values) sets the observer's initial canonical state."""
        self.state = self.built.state0.copy()
        self.output = self.built.output0.copy()
        if x_hat0 is None:
            return
        try:
            x0 = np.asarray(x_hat0, dtype=float)
        except (TypeError, ValueError):
            raise ParameterError("x_hat0", x_hat0, "4 finite numbers (xhat_1..4)") from None
        if x0.shape != (4,) or not np.all(np.isfinite(x0)):
            raise ParameterError("x_hat0", x_hat0, "4 finite numbers (xhat_1..4)")
        if "eps" not in field_names(self.state.dtype):
            raise ConfigError(f"estimator {self.name!r} has no observer state to set")
        self.output["xhat"][0, 0] = x0[0]
        self.state["eps"][0] = x0[1:4]

    def update(self, y: float, u: float, *, adapt: bool = True) -> None:
        """Take the force ``y`` [N] sampled now and the input ``u`` [V] held from now to the next sample."""
        _sample(self.built.params, self.state, self.output, float(y), float(u), bool(adapt))

    @property
    def theta(self) -> np.ndarray:
        """Canonical estimate ``(ahat_1..4, bhat_1..4)``."""
        return self.output["theta"][0].copy()

    @property
    def a(self) -> np.ndarray:
        return self.theta[:4]

    @property
    def b(self) -> np.ndarray:
        return self.theta[4:]

    @property
    def x_hat(self) -> np.ndarray:
        """Canonical state estimate ``xhat_1..4`` (xhat_1 estimates y)."""
        return self.output["xhat"][0].copy()

    @property
    def e1(self) -> float:
        """Observer output error ``xhat_1 - y`` [N] at the last sample."""
        return float(self.output["e1"][0])

    @property
    def workpiece(self) -> Workpiece | None:
        """Estimated (box-projected) workpiece, or None for the canonical-only estimators."""
        wp = self.output["workpiece"][0]
        if not np.all(np.isfinite(wp)):
            return None
        return Workpiece(m_w=float(wp[0]), b_w=float(wp[1]), k_w=float(wp[2]))

    @property
    def confidence(self) -> float:
        """Confidence in the estimate, 0..1, from the least-squares covariance (1 for the gradient law)."""
        return float(self.output["confidence"][0])

    @property
    def diverged(self) -> bool:
        return bool(self.output["status"][0] != 0.0)
