"""What every controller shares: the configuration base, the published output, and registration.

A controller is a discrete-time algorithm. Its step takes ``(p, s, out, est, y, y_ref, y_ref_dot)``: its own
parameter and state records, its output record (:data:`OUTPUT`), the estimator's output record
(:data:`gripforce.estimators.base.OUTPUT`, read only), the measured force ``y`` [N], the reference ``y_ref`` [N]
and its slope [N/s]; it returns the unsaturated voltage [V]. Its first call is the first closed-loop sample.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, ClassVar

import numba
import numpy as np

from gripforce import registry
from gripforce.layout import new_record, record
from gripforce.params import Params

__all__ = ["OUTPUT", "ControllerConfig", "new_output", "register", "sgn"]

OUTPUT = record(
    "controller-output",
    ("s", 1),  # sliding variable s = c integral(e0) + e0 [N]; NaN for a controller without one
    ("u_eq", 1),  # equivalent control [V]; NaN for a controller without one
)
"""The output record every controller publishes."""


@dataclass(frozen=True, kw_only=True)
class ControllerConfig(Params):
    """Base of the controller configurations."""

    section: ClassVar[str] = "controller"
    uses_estimator: ClassVar[bool] = False


def new_output() -> np.ndarray:
    """A one-element :data:`OUTPUT` record before the first closed-loop sample (NaN: no value yet)."""
    return new_record(OUTPUT, fill=np.nan)


@numba.njit(cache=True, inline="always")
def sgn(x: float) -> float:
    """The sign of ``x``: 1, -1 or 0."""
    if x > 0.0:
        return 1.0
    if x < 0.0:
        return -1.0
    return 0.0


def register(name: str, *, config: type, params: np.dtype, state: np.dtype,
             pack: Callable[[Any, registry.PackContext], tuple[np.ndarray, np.ndarray, np.ndarray]],
             step: Any, summary: str) -> registry.AlgorithmSpec:
    """Register a controller (see :mod:`gripforce.registry`).

    ``pack(config, ctx)`` returns ``(params, state, output)`` one-element records; whether the controller needs
    an estimator comes from ``config.uses_estimator``.
    """
    return registry.register(registry.AlgorithmSpec(
        family="controller", name=name, config=config, params=params, state=state, pack=pack, step=step,
        summary=summary, uses_estimator=bool(getattr(config, "uses_estimator", False)),
        module=getattr(step, "__module__", "")))
