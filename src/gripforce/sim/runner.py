"""The controller and estimator of a scenario as a real-time loop, one call per sample."""

from __future__ import annotations

import math
from typing import Any

import numba
import numpy as np

from gripforce.errors import ConfigError, ParameterError
from gripforce.layout import new_record
from gripforce.scenario.types import Scenario
from gripforce.sim import board
from gripforce.sim.case import pack_algorithms

__all__ = ["Runner"]


@numba.njit(cache=True)
def _observe(bp, bs, ep, es, eo, cp, cs, co, y: float, u: float) -> float:
    return board.observe(bp[0], bs[0], ep[0], es[0], eo[0], cp[0], cs[0], co[0], y, u)


@numba.njit(cache=True)
def _step(bp, bs, ep, es, eo, cp, cs, co, y: float, yd: float, yd_dot: float) -> float:
    return board.step(bp[0], bs[0], ep[0], es[0], eo[0], cp[0], cs[0], co[0], y, yd, yd_dot)


def _real(name: str, value: object) -> float:
    try:
        return float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise ParameterError(name, value, "a real number") from None


class Runner:
    """The controller and estimator of a scenario as a real-time loop: ``reset()``, then one call per sample.

    It runs the same compiled step code as the simulator (and, translated, as the generated C), so a loop driven
    with the simulator's samples reproduces its command sequence bit for bit. Arguments come force first, then
    voltage. A non-finite or implausible input (``|y|`` or ``|y_ref|`` above :attr:`y_bound_N`) is not applied:
    the last voltage is held and :attr:`status` shows ``FAULT_INPUT`` until :meth:`clear_faults`.
    """

    FAULT_INPUT = board.FAULT_INPUT
    FAULT_DIVERGED = board.FAULT_DIVERGED
    FAULT_OUTPUT = board.FAULT_OUTPUT

    def __init__(self, scenario: Scenario | None = None, *, record: bool = False) -> None:
        self.scenario = scenario if scenario is not None else Scenario()
        self.record = bool(record)  # keep every accepted (force, voltage) pair for :meth:`log`
        self._packed = pack_algorithms(self.scenario)
        sim = self.scenario.simulation
        self.u_max_V = sim.u_max_V
        self.y_bound_N = board.PLAUSIBILITY_FACTOR * sim.force_limit_N
        self._bp = new_record(board.PARAMS, {"u_max": self.u_max_V, "y_bound": self.y_bound_N})
        self.reset()

    def reset(self) -> None:
        """Back to the initial estimator and controller state (estimates adapting, loop open, no fault)."""
        p = self._packed
        self._samples: list[tuple[float, float]] = []
        self._bs = new_record(board.STATE)
        self._es, self._eo = p.es.copy(), p.eo.copy()
        self._cs, self._co = p.cs.copy(), p.co.copy()

    def freeze(self, frozen: bool = True) -> None:
        """Stop (or restart) adapting the estimates; the observer keeps running."""
        self._bs["frozen"] = 1.0 if frozen else 0.0

    @property
    def frozen(self) -> bool:
        return bool(self._bs["frozen"][0] != 0.0)

    def observe(self, y_measured_N: float, u_V: float) -> float:
        """One open-loop (identification) sample: the force now and the input held until the next sample.

        Returns the voltage applied (``u_V`` saturated, or the held one if the sample was rejected).
        """
        p = self._packed
        y = _real("y_measured_N", y_measured_N)
        u = _observe(self._bp, self._bs, p.ep, self._es, self._eo, p.cp, self._cs, self._co, y, _real("u_V", u_V))
        if self.record and abs(y) <= self.y_bound_N and math.isfinite(u_V):  # a sample the board accepted
            self._samples.append((y, u))
        return u

    def step(self, y_measured_N: float, y_ref_N: float, y_ref_dot_N_per_s: float = 0.0) -> float:
        """One closed-loop sample; returns the saturated voltage [V] to hold until the next sample."""
        p = self._packed
        y = _real("y_measured_N", y_measured_N)
        yd = _real("y_ref_N", y_ref_N)
        u = _step(self._bp, self._bs, p.ep, self._es, self._eo, p.cp, self._cs, self._co, y, yd,
                  _real("y_ref_dot_N_per_s", y_ref_dot_N_per_s))
        if self.record and abs(y) <= self.y_bound_N and abs(yd) <= self.y_bound_N:  # a sample the board accepted
            self._samples.append((y, u))
        return u

    def log(self, note: str = "") -> Any:
        """The samples since :meth:`reset` as a log (:class:`gripforce.logs.Log`); needs ``record=True``."""
        from gripforce.logs import Log

        if not self.record:
            raise ConfigError("Runner(record=True) keeps the samples for a log")
        if not self._samples:
            raise ConfigError("no sample recorded since reset")
        arr = np.array(self._samples)
        sc = self.scenario
        return Log.from_samples(u_V=arr[:, 1], force_N=arr[:, 0], sample_period_s=sc.sample_period_s,
                                gripper=sc.gripper, u_max_V=self.u_max_V, note=note or "gripforce Runner")

    @property
    def status(self) -> int:
        """Latched faults, a bit set of ``FAULT_INPUT | FAULT_DIVERGED | FAULT_OUTPUT``; 0 is OK."""
        return int(board.status(self._bs[0], self._eo[0]))

    def clear_faults(self) -> None:
        """Clear the latched input and output faults (an estimator divergence stays until :meth:`reset`)."""
        self._bs["fault_input"] = 0.0
        self._bs["fault_output"] = 0.0

    @property
    def estimate(self) -> np.ndarray:
        """A copy of the estimator's output record (``theta``, ``xhat``, ``workpiece``, ``confidence``...)."""
        return self._eo.copy()

    @property
    def controller_output(self) -> np.ndarray:
        """A copy of the controller's output record (sliding variable ``s``, equivalent control ``u_eq``)."""
        return self._co.copy()
