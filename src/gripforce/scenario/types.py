"""What defines one experiment: the scenario and its sections (protocol, sensor, simulation).

The default scenario is the spec's protocol (§6): a 1 s identification multisine in open loop with the
estimator adapting, then a 1 s, 10 N force step with the estimates frozen.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any, ClassVar

from gripforce import registry
from gripforce.errors import ConfigError, ParameterError
from gripforce.params import SOFT, Gripper, Params, Workpiece, choice, flag, integer, param
from gripforce.scenario.toml import dump_toml

__all__ = ["Protocol", "Scenario", "Sensor", "SimulationConfig", "check_phases"]


@dataclass(frozen=True, kw_only=True)
class Protocol(Params):
    """The experiment: an identification phase, then a force phase (spec §6)."""

    section: ClassVar[str] = "protocol"

    identification_s: float = param(1.0, "s", lo_open=False, doc="open-loop identification phase")
    force_phase_s: float = param(1.0, "s", lo_open=False, doc="closed-loop force phase")
    force_N: float = param(10.0, "N", doc="reference force level")
    reference: str = choice("step", ("step", "ramp", "trapezoid"), "shape of the force reference")
    ramp_s: float = param(0.1, "s", doc="rise time of the ramp and trapezoid references")
    hold_s: float = param(0.4, "s", doc="plateau of the trapezoid, before it ramps back down")
    excitation: str = choice("multisine", ("multisine", "prbs", "none"), "identification input")
    excitation_offset_V: float = param(0.5, "V", lo=-math.inf, doc="mean of the identification input")
    excitation_amplitude_V: float = param(0.12, "V", lo_open=False, doc="per-sine (or PRBS) amplitude")
    prbs_bit_s: float = param(0.002, "s", doc="PRBS bit duration")
    adapt_during_force: bool = flag(False, "keep adapting in the force phase (else the estimates freeze)")


@dataclass(frozen=True, kw_only=True)
class Sensor(Params):
    """Force-sensor model: noise, then quantisation, then delay."""

    section: ClassVar[str] = "sensor"

    noise_std_N: float = param(0.0, "N", lo_open=False, doc="Gaussian noise standard deviation")
    quantization_N: float = param(0.0, "N", lo_open=False, doc="ADC step (0: none)")
    delay_samples: int = integer(0, "samples", hi=10_000, doc="measurement delay")
    seed: int = integer(0, hi=2**63 - 1, doc="noise seed")


@dataclass(frozen=True, kw_only=True)
class SimulationConfig(Params):
    """Sample period, actuator limit and the termination criteria."""

    section: ClassVar[str] = "simulation"

    sample_period_s: float = param(1e-4, "s", lo=1e-6, lo_open=False,
                                   doc="controller and observer sample period Ts (at least 1 us: memory)")
    u_max_V: float = param(24.0, "V", doc="command saturation")
    force_limit_N: float = param(1e3, "N", doc="a case ends as force_limit above this true force")
    saturation_limit_s: float = param(0.2, "s", doc="a case ends as saturated after this long at the limit")


@dataclass(frozen=True, kw_only=True)
class Scenario:
    """Everything that defines one simulated experiment.

    ``estimator`` defaults to ``physical`` for controllers that use one and to ``none`` for the others.
    ``model_gripper`` is the gripper the controller and estimator assume; it defaults to the true
    ``gripper`` (a sweep with gripper uncertainty perturbs the plant alone).
    """

    gripper: Gripper = field(default_factory=Gripper)
    model_gripper: Gripper | None = None
    workpiece: Workpiece = SOFT
    controller: str = "vss-ao"
    controller_config: Any = None
    estimator: str | None = None
    estimator_config: Any = None
    protocol: Protocol = field(default_factory=Protocol)
    sensor: Sensor = field(default_factory=Sensor)
    simulation: SimulationConfig = field(default_factory=SimulationConfig)

    def __post_init__(self) -> None:
        for name, typ in (("gripper", Gripper), ("workpiece", Workpiece), ("protocol", Protocol), ("sensor", Sensor),
                          ("simulation", SimulationConfig)):
            if not isinstance(getattr(self, name), typ):
                raise ConfigError(f"Scenario.{name} must be a {typ.__name__}, got {type(getattr(self, name)).__name__}")
        if self.model_gripper is not None and not isinstance(self.model_gripper, Gripper):
            raise ConfigError(f"Scenario.model_gripper must be a Gripper or None, got "
                              f"{type(self.model_gripper).__name__}")
        for name in ("controller", "estimator"):
            value = getattr(self, name)
            if value is not None and not isinstance(value, str):
                raise ConfigError(f"Scenario.{name} must be a name (str), got {type(value).__name__}")
        ctrl = registry.get("controller", self.controller)
        if self.controller_config is None:
            object.__setattr__(self, "controller_config", ctrl.config())
        elif type(self.controller_config) is not ctrl.config:
            raise ConfigError(f"controller {self.controller!r} needs a {ctrl.config.__name__}")
        name = self.estimator
        if name is None:
            name = "physical" if ctrl.uses_estimator else "none"
            object.__setattr__(self, "estimator", name)
        est = registry.get("estimator", name)
        if name == "none":
            if ctrl.uses_estimator:
                others = [n for n in registry.names("estimator") if n != "none"]
                raise ConfigError(f"controller {self.controller!r} needs an estimator: {', '.join(others)}")
            object.__setattr__(self, "estimator_config", None)
        elif self.estimator_config is None:
            object.__setattr__(self, "estimator_config", est.config())
        elif type(self.estimator_config) is not est.config:
            raise ConfigError(f"estimator {name!r} needs a {est.config.__name__}")
        check_phases(self.protocol, self.simulation.sample_period_s)

    @property
    def sample_period_s(self) -> float:
        return self.simulation.sample_period_s

    def replace(self, **changes: Any) -> Scenario:
        """A copy with fields changed; a new controller or estimator name resets its configuration."""
        if "controller" in changes and "controller_config" not in changes:
            changes["controller_config"] = None
        if "estimator" in changes and "estimator_config" not in changes:
            changes["estimator_config"] = None
        return dataclasses.replace(self, **changes)

    def to_toml(self, header: str = "") -> str:
        """The scenario as a TOML file that :func:`load_scenario` reads back to an equal scenario."""
        tables: dict[str, Any] = {"gripper": self.gripper, "workpiece": self.workpiece}
        if self.model_gripper is not None:
            tables["model_gripper"] = self.model_gripper
        tables["controller"] = {"name": self.controller}
        tables[f'controller."{self.controller}"'] = self.controller_config
        tables["estimator"] = {"name": self.estimator}
        if self.estimator_config is not None:
            tables[f'estimator."{self.estimator}"'] = self.estimator_config
        tables.update(protocol=self.protocol, sensor=self.sensor, simulation=self.simulation)
        return dump_toml(tables, header)

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {
            "gripper": self.gripper.to_dict(),
            "workpiece": self.workpiece.to_dict(),
            "model_gripper": self.model_gripper.to_dict() if self.model_gripper else None,
            "controller": {"name": self.controller, **dataclasses.asdict(self.controller_config)},  # type: ignore[call-overload]
            "estimator": {"name": self.estimator,
                          **(dataclasses.asdict(self.estimator_config) if self.estimator_config else {})},
            "protocol": dataclasses.asdict(self.protocol),
            "sensor": dataclasses.asdict(self.sensor),
            "simulation": dataclasses.asdict(self.simulation),
        }
        return out


def check_phases(protocol: Protocol, Ts: float) -> None:
    """Each phase must be a whole number of sample periods (so that the hold instants are exact), and the whole
    protocol at most :data:`gripforce.limits.MAX_PROTOCOL_SAMPLES` samples (checked before any allocation)."""
    from gripforce.limits import MAX_PROTOCOL_SAMPLES, protocol_samples

    n_id = protocol_samples(protocol.identification_s, Ts)
    n_f = protocol_samples(protocol.force_phase_s, Ts)
    if n_id + n_f > MAX_PROTOCOL_SAMPLES:
        name, dur, other = (("force_phase_s", protocol.force_phase_s, n_id) if n_f >= n_id
                            else ("identification_s", protocol.identification_s, n_f))
        room = max(MAX_PROTOCOL_SAMPLES - round(other), 0) * Ts
        raise ParameterError(f"protocol.{name}", dur, f"[0, {room:g}] s at Ts = {Ts:g} s",
                             f"the protocol may have at most {MAX_PROTOCOL_SAMPLES:,} samples")
    for name in ("identification_s", "force_phase_s"):
        dur = getattr(protocol, name)
        n = dur / Ts
        if abs(n - round(n)) > 1e-6 * max(1.0, n):
            raise ParameterError(f"protocol.{name}", dur,
                                 f"a whole multiple of the sample period Ts = {Ts:g} s")
    if protocol.identification_s + protocol.force_phase_s < Ts:
        raise ParameterError("simulation.sample_period_s", Ts, "at most the protocol's duration")
