"""What every estimator shares: the configuration base, the published output, and registration.

An estimator is a discrete-time algorithm on the force samples ``y[k]`` [N] and the held input ``u[k]`` [V]
at period ``Ts``. Its step takes ``(p, s, out, y, adapt)``: its own parameter and state records, and the
**output record** it publishes (:data:`OUTPUT`). Controllers, traces, identification reports and the C
generator read only that output, by name, never an estimator's state.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from gripforce import registry
from gripforce.canonical import DEFAULT_LAMBDAS, check_lambdas
from gripforce.errors import ParameterError
from gripforce.layout import record
from gripforce.params import Params, Workpiece, param

__all__ = ["NOMINAL_WORKPIECE", "OUTPUT", "EstimatorConfig", "excitation_scale", "register"]

OUTPUT = record(
    "estimator-output",
    ("theta", 8),  # canonical estimate (ahat_1..4, bhat_1..4), spec §4.1
    ("xhat", 4),  # canonical state estimate; xhat_1 is the predicted force [N]
    ("v", 4),  # regressor filters y/(s + lambda_j), j = 1..4
    ("w", 4),  # regressor filters u/(s + lambda_j)
    ("workpiece", 3),  # box-projected (m_w [kg], b_w [N*s/m], k_w [N/m]); NaN where the estimator has none
    ("e1", 1),  # observer output error xhat_1 - y [N]
    ("confidence", 1),  # 0..1: trust in the estimate (covariance times model consistency)
    ("status", 1),  # 0 ok, 1 diverged (a non-finite estimate: adaptation stops)
)
"""The output record every estimator publishes (its fields are the estimator's interface)."""

NOMINAL_WORKPIECE = Workpiece(m_w=0.1, k_w=1000.0, b_w=math.sqrt(100.0 * 1000.0))
"""Log-centre of the known box: the initial estimate and the scaling point."""

# The reference multisine's frequencies and amplitude (spec §6) set the signal scales of the regressions.
REF_FREQS_HZ = np.array([0.7, 2.3, 6.1, 15.7, 41.0, 107.0])
REF_AMP_V = 0.12


@dataclass(frozen=True, kw_only=True)
class EstimatorConfig(Params):
    """Settings shared by every canonical-form estimator: the filter bank (spec §4.1–4.2)."""

    section: ClassVar[str] = "estimator"

    lambda1: float = param(200.0, "1/s", doc="observer pole lambda_1")
    lambda2: float = param(DEFAULT_LAMBDAS[0], "1/s", doc="canonical-form pole lambda_2")
    lambda3: float = param(DEFAULT_LAMBDAS[1], "1/s", doc="canonical-form pole lambda_3")
    lambda4: float = param(DEFAULT_LAMBDAS[2], "1/s", doc="canonical-form pole lambda_4")
    b1_floor: float = param(10.0, "N/(V*s)", lo_open=False, doc="projection floor on bhat_1")
    confidence_from: float = param(1.0, "1", doc="scaled covariance at which the confidence starts to rise, "
                                   "at Ts = 1e-4 s (the thresholds scale with Ts: fewer samples, less information)")
    confidence_full: float = param(0.03, "1", doc="scaled covariance at which the confidence is 1, at Ts = 1e-4 s")
    consistency_ok_N: float = param(0.1, "N", doc="observer-error bias below which the model is consistent, at "
                                    "Ts = 1e-4 s (scaled with Ts: the observer's own sampling error grows with it)")
    consistency_bad_N: float = param(1.0, "N",
                                     doc="observer-error bias above which the confidence is 0, at Ts = 1e-4 s")
    consistency_tau_s: float = param(0.02, "s", doc="time constant of the low-passed observer error")

    def __post_init__(self) -> None:
        super().__post_init__()
        check_lambdas((self.lambda2, self.lambda3, self.lambda4))
        if not self.consistency_ok_N < self.consistency_bad_N:
            raise ParameterError(f"{self.section}.consistency_bad_N", self.consistency_bad_N,
                                 f"> consistency_ok_N = {self.consistency_ok_N:g} N")
        if not self.confidence_full < self.confidence_from:
            raise ParameterError(f"{self.section}.confidence_full", self.confidence_full,
                                 f"(0, confidence_from = {self.confidence_from:g})")
        if self.lambda1 in (self.lambda2, self.lambda3, self.lambda4):
            raise ParameterError(f"{self.section}.lambda1", self.lambda1, "(0, inf) 1/s, distinct from lambda2..4")

    @property
    def lambdas(self) -> tuple[float, float, float]:
        """The canonical-form poles ``(lambda_2, lambda_3, lambda_4)`` [1/s]."""
        return (self.lambda2, self.lambda3, self.lambda4)


def excitation_scale(transfer: Any, sample_freqs_Hz: np.ndarray, amplitude_V: float) -> float:
    """RMS of ``transfer(s) u`` for a multisine of the given frequencies and amplitude per sine."""
    s = 2j * np.pi * np.asarray(sample_freqs_Hz)
    return float(np.sqrt(np.sum(np.abs(transfer(s)) ** 2) * amplitude_V**2 / 2.0))


def new_output(values: dict[str, Any] | None = None) -> np.ndarray:
    """A one-element :data:`OUTPUT` record: no estimate (NaN theta and workpiece), zero elsewhere."""
    out = np.zeros(1, dtype=OUTPUT).view(np.recarray)
    out["theta"] = np.nan
    out["workpiece"] = np.nan
    for name, v in (values or {}).items():
        out[name][0] = v
    return out


def register(name: str, *, config: type, params: np.dtype, state: np.dtype,
             pack: Callable[[Any, registry.PackContext], tuple[np.ndarray, np.ndarray, np.ndarray]],
             update: Any, set_input: Any, summary: str) -> registry.AlgorithmSpec:
    """Register an estimator (see :mod:`gripforce.registry`).

    ``pack(config, ctx)`` returns ``(params, state, output)``: one-element record arrays of the estimator's
    layouts and of :data:`OUTPUT`, holding the initial estimate. ``update(p, s, out, y, adapt)`` takes the force
    sample ``y`` [N] at this instant (the input held since the last sample was given to ``set_input``) and
    advances the estimate when ``adapt``; ``set_input(p, s, out, u)`` records the input [V] held until the next.
    """
    return registry.register(registry.AlgorithmSpec(
        family="estimator", name=name, config=config, params=params, state=state, pack=pack, step=update,
        set_input=set_input, summary=summary, module=getattr(update, "__module__", "")))
