"""Scenarios, the reference protocol, batch simulation, results and the real-time runner.

The default scenario is the spec's protocol (§6): a 1 s identification multisine in open loop with the
estimator adapting, then a 1 s, 10 N force step with the estimates frozen.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from gripforce import controllers as ctl
from gripforce import engine
from gripforce import estimators as est
from gripforce.canonical import DEFAULT_LAMBDAS
from gripforce.errors import ConfigError, ParameterError
from gripforce.metrics import METRIC_NAMES
from gripforce.params import SOFT, Gripper, Params, Workpiece, choice, flag, integer, param
from gripforce.plant import Plant
from gripforce.scenario import dump_toml, json_safe, read_toml, replace_checked

__all__ = [
    "ESTIMATOR_CHOICES",
    "BatchResult",
    "Protocol",
    "Runner",
    "Scenario",
    "Sensor",
    "SimulationConfig",
    "SimulationResult",
    "load_scenario",
    "protocol_arrays",
    "simulate",
    "simulate_batch",
]

ESTIMATOR_CHOICES = ("none", *est.ESTIMATORS)
MULTISINE_FREQS_HZ = (0.7, 2.3, 6.1, 15.7, 41.0, 107.0)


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
    controller_config: ctl.ControllerConfig | None = None
    estimator: str | None = None
    estimator_config: est.EstimatorConfig | None = None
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
        cls = ctl.config_type(self.controller)
        if self.controller_config is None:
            object.__setattr__(self, "controller_config", cls())
        elif type(self.controller_config) is not cls:
            raise ConfigError(f"controller {self.controller!r} needs a {cls.__name__}")
        name = self.estimator
        if name is None:
            name = "physical" if cls.uses_estimator else "none"
            object.__setattr__(self, "estimator", name)
        if name not in ESTIMATOR_CHOICES:
            raise ConfigError(f"unknown estimator {name!r}; valid estimators: {', '.join(ESTIMATOR_CHOICES)}")
        if name == "none":
            if cls.uses_estimator:
                raise ConfigError(f"controller {self.controller!r} needs an estimator: "
                                  f"{', '.join(est.ESTIMATORS)}")
            object.__setattr__(self, "estimator_config", None)
        elif self.estimator_config is None:
            object.__setattr__(self, "estimator_config", est.CONFIG_TYPES[name]())
        elif type(self.estimator_config) is not est.CONFIG_TYPES[name]:
            raise ConfigError(f"estimator {name!r} needs a {est.CONFIG_TYPES[name].__name__}")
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
    """Each phase must be a whole number of sample periods (so that the hold instants are exact)."""
    for name in ("identification_s", "force_phase_s"):
        dur = getattr(protocol, name)
        n = dur / Ts
        if abs(n - round(n)) > 1e-6 * max(1.0, n):
            raise ParameterError(f"protocol.{name}", dur,
                                 f"a whole multiple of the sample period Ts = {Ts:g} s")
    if protocol.identification_s + protocol.force_phase_s < Ts:
        raise ParameterError("simulation.sample_period_s", Ts, "at most the protocol's duration")


def load_scenario(path: str | Path, base: Scenario | None = None) -> Scenario:
    """Read a scenario TOML file; unknown tables or keys, wrong types and bad values are errors."""
    return scenario_from_dict(read_toml(path), base=base, source=str(path))


def _named_section(raw: Mapping[str, Any], key: str, default: str | None, valid: Sequence[str],
                   source: str) -> tuple[str | None, Mapping[str, Any] | None]:
    table = raw.get(key)
    if table is None:
        return default, None
    if not isinstance(table, Mapping):
        raise ConfigError(f"{source}: [{key}] must be a table")
    name = table.get("name", default)
    extra = sorted(set(table) - {"name", *valid})
    if extra:
        raise ConfigError(f"{source}: unknown key(s) in [{key}]: {', '.join(extra)}; valid: name, "
                          + ", ".join(f"[{key}.<name>] for <name> in {', '.join(valid)}"))
    if name is not None and name not in valid:
        raise ConfigError(f"{source}: unknown {key} {name!r}; valid: {', '.join(valid)}")
    sub = {k: v for k, v in table.items() if k != "name"}
    others = sorted(set(sub) - {name})
    if others:
        raise ConfigError(f"{source}: [{key}.{others[0]}] given but the {key} is {name!r}")
    return name, sub.get(name) if name else None


def scenario_from_dict(raw: Mapping[str, Any], *, base: Scenario | None = None, source: str = "scenario") -> Scenario:
    """Build a scenario from parsed TOML (see :func:`load_scenario`)."""
    sc = base if base is not None else Scenario()
    allowed = {"gripper", "model_gripper", "workpiece", "controller", "estimator", "protocol", "sensor", "simulation"}
    unknown = sorted(set(raw) - allowed)
    if unknown:
        raise ConfigError(f"{source}: unknown table(s) {', '.join(unknown)}; "
                          f"valid tables: {', '.join(sorted(allowed))}")
    ch: dict[str, Any] = {}
    for key in ("gripper", "workpiece", "protocol", "sensor", "simulation"):
        if key in raw:
            ch[key] = replace_checked(getattr(sc, key), key, raw[key])
    if "model_gripper" in raw:
        ch["model_gripper"] = replace_checked(sc.model_gripper or Gripper(), "model_gripper", raw["model_gripper"])
    cname, ctable = _named_section(raw, "controller", sc.controller, ctl.CONTROLLERS, source)
    assert cname is not None
    ccfg = sc.controller_config if cname == sc.controller else ctl.config_type(cname)()
    if ctable is not None:
        ccfg = replace_checked(ccfg, f"controller.{cname}", ctable)
    ename, etable = _named_section(raw, "estimator", None, ESTIMATOR_CHOICES, source)
    if ename is None:
        ename = sc.estimator if cname == sc.controller else None
    ecfg = None
    if ename not in (None, "none"):
        ecfg = sc.estimator_config if (ename == sc.estimator and sc.estimator_config) else est.CONFIG_TYPES[ename]()
        if etable is not None:
            ecfg = replace_checked(ecfg, f"estimator.{ename}", etable)
    return dataclasses.replace(sc, controller=cname, controller_config=ccfg, estimator=ename,
                               estimator_config=ecfg, **ch)


# ------------------------------------------------------------------------------------------ protocol
@dataclass(frozen=True)
class ProtocolArrays:
    """Per-sample protocol signals shared by every case of a batch."""

    mode: np.ndarray  # int8: 0 open loop, 1 closed loop
    u_open: np.ndarray  # open-loop input [V]
    shape: np.ndarray  # reference shape r(t) in [0, 1]: y_d = y_start + (F - y_start) r
    shape_dot: np.ndarray  # dr/dt [1/s]
    adapt: np.ndarray  # int8: estimator adapts at this sample
    k_force: int  # first sample of the force phase

    @property
    def n(self) -> int:
        return int(self.mode.shape[0])


def multisine(t: np.ndarray, offset_V: float = 0.5, amplitude_V: float = 0.12) -> np.ndarray:
    """The reference identification input of spec §6 [V]."""
    u = np.full_like(t, offset_V, dtype=float)
    for k, f in enumerate(MULTISINE_FREQS_HZ):
        u += amplitude_V * np.sin(2 * np.pi * f * t + 0.9 * k**2)
    return u


def prbs(n: int, Ts: float, bit_s: float, offset_V: float, amplitude_V: float) -> np.ndarray:
    """A maximal-length PRBS (9-bit LFSR, x^9 + x^5 + 1) of +-amplitude around offset, one bit per ``bit_s``."""
    reg = 0x1FF
    bits = np.empty(511, dtype=float)
    for i in range(511):
        b = ((reg >> 8) ^ (reg >> 4)) & 1
        reg = ((reg << 1) | b) & 0x1FF
        bits[i] = 1.0 if b else -1.0
    idx = (np.floor(np.arange(n) * Ts / bit_s).astype(np.int64)) % 511
    return offset_V + amplitude_V * bits[idx]


def protocol_arrays(protocol: Protocol, Ts: float, excitation: np.ndarray | None = None) -> ProtocolArrays:
    """Sample the protocol at period ``Ts``; ``excitation`` overrides the identification input.

    Without ``excitation`` the result is cached and shared: treat its arrays as read-only.
    """
    if excitation is None:
        return _protocol_arrays_cached(protocol, float(Ts))
    return _protocol_arrays(protocol, Ts, excitation)


@functools.lru_cache(maxsize=32)
def _protocol_arrays_cached(protocol: Protocol, Ts: float) -> ProtocolArrays:
    return _protocol_arrays(protocol, Ts, None)


def _protocol_arrays(protocol: Protocol, Ts: float, excitation: np.ndarray | None) -> ProtocolArrays:
    check_phases(protocol, Ts)
    n_id = int(round(protocol.identification_s / Ts))
    n_f = int(round(protocol.force_phase_s / Ts))
    n = n_id + n_f
    t = np.arange(n) * Ts
    mode = np.zeros(n, dtype=np.int8)
    mode[n_id:] = 1
    u_open = np.zeros(n)
    if excitation is not None:
        ex = np.asarray(excitation, dtype=float)
        if ex.shape != (n_id,) or not np.all(np.isfinite(ex)):
            raise ParameterError("excitation", f"array of shape {ex.shape}", f"{n_id} finite samples [V]")
        u_open[:n_id] = ex
    elif protocol.excitation == "multisine":
        u_open[:n_id] = multisine(t[:n_id], protocol.excitation_offset_V, protocol.excitation_amplitude_V)
    elif protocol.excitation == "prbs":
        u_open[:n_id] = prbs(n_id, Ts, protocol.prbs_bit_s, protocol.excitation_offset_V,
                             protocol.excitation_amplitude_V)
    shape = np.zeros(n)
    shape_dot = np.zeros(n)
    tf = t[n_id:] - n_id * Ts
    if protocol.reference == "step":
        shape[n_id:] = 1.0
    else:
        tr = protocol.ramp_s
        up = np.clip(tf / tr, 0.0, 1.0)
        dup = np.where(tf < tr, 1.0 / tr, 0.0)
        if protocol.reference == "ramp":
            shape[n_id:], shape_dot[n_id:] = up, dup
        else:
            t_down = tr + protocol.hold_s
            down = np.clip((tf - t_down) / tr, 0.0, 1.0)
            ddown = np.where((tf >= t_down) & (tf < t_down + tr), 1.0 / tr, 0.0)
            shape[n_id:], shape_dot[n_id:] = up - down, dup - ddown
    adapt = np.zeros(n, dtype=np.int8)
    adapt[:n_id] = 1
    if protocol.adapt_during_force:
        adapt[n_id:] = 1
    return ProtocolArrays(mode=mode, u_open=u_open, shape=shape, shape_dot=shape_dot, adapt=adapt, k_force=n_id)


# ------------------------------------------------------------------------------------------ results
def _version() -> str:
    from gripforce import __version__

    return __version__


@dataclass
class SimulationResult:
    """One simulated case: labelled signals, metrics, termination and identified workpiece."""

    scenario: Scenario
    time_s: np.ndarray
    signals: dict[str, np.ndarray]
    metrics: dict[str, float]
    termination: str
    steps: int
    identified: dict[str, float | None]
    theta_hat: np.ndarray
    k_force: int

    def to_dataframe(self) -> Any:
        """The trace as a ``pandas.DataFrame`` indexed by time [s] (requires pandas)."""
        import pandas as pd

        df = pd.DataFrame({"t_s": self.time_s, **self.signals})
        return df.set_index("t_s")

    def summary(self) -> dict[str, Any]:
        """The ``gripforce simulate --json`` object."""
        out: dict[str, Any] = {"controller": self.scenario.controller, "estimator": self.scenario.estimator,
                               "termination": self.termination}
        out.update(self.metrics)
        out.update(self.identified)
        return out

    def plot(self, path: str | Path | None = None) -> Any:
        """Force against reference and the control input; saved to ``path`` if given (requires matplotlib)."""
        from gripforce.plotting import plot_result

        return plot_result(self, path)

    def save(self, out_dir: str | Path, formats: Sequence[str] = ("csv", "parquet")) -> list[Path]:
        """Write the trace (CSV and/or Parquet), ``metrics.json`` and ``scenario.toml`` into ``out_dir``."""
        try:
            return self._save(Path(out_dir), formats)
        except OSError as exc:
            raise ConfigError(f"cannot write results into {str(out_dir)!r}: {exc.strerror or exc} "
                              f"({exc.filename})") from None

    def _save(self, out_dir: Path, formats: Sequence[str]) -> list[Path]:
        d = out_dir
        d.mkdir(parents=True, exist_ok=True)
        written = []
        df = self.to_dataframe()
        meta = {"gripforce_version": _version(), "scenario": self.scenario.to_dict()}
        if "csv" in formats:
            p = d / "trace.csv"
            with p.open("w", encoding="utf-8") as fh:
                fh.write(f"# gripforce {_version()}; scenario in scenario.toml\n")
                df.to_csv(fh)
            written.append(p)
        if "parquet" in formats:
            import pyarrow as pa
            import pyarrow.parquet as pq

            table = pa.Table.from_pandas(df)
            table = table.replace_schema_metadata({**(table.schema.metadata or {}),
                                                   b"gripforce": json.dumps(meta).encode()})
            p = d / "trace.parquet"
            pq.write_table(table, p)
            written.append(p)
        p = d / "metrics.json"
        p.write_text(json.dumps({**json_safe(self.summary()), **meta}, indent=2, allow_nan=False) + "\n")
        written.append(p)
        p = d / "scenario.toml"
        p.write_text(self.scenario.to_toml(header=f"gripforce {_version()} scenario"))
        written.append(p)
        return written


@dataclass
class BatchResult:
    """Metrics of many cases (no traces unless asked for)."""

    metrics: np.ndarray  # (nc, N_METRICS), columns METRIC_NAMES
    termination: np.ndarray  # (nc,) int8 index into engine.TERMINATIONS
    steps: np.ndarray
    estimates: np.ndarray  # (nc, 11): m_w, b_w, k_w, theta(8)
    traces: np.ndarray  # (n_trace, N, N_SIG)

    def termination_names(self) -> list[str]:
        return [engine.TERMINATIONS[int(t)] for t in self.termination]


# ------------------------------------------------------------------------------------------ batch
@dataclass(frozen=True)
class CaseArrays:
    """Packed per-case inputs of the batch kernel."""

    Ad: np.ndarray
    Bd: np.ndarray
    C: np.ndarray
    ep: np.ndarray
    es0: np.ndarray
    cp: np.ndarray
    cs0: np.ndarray
    est_kind: int
    ctrl_kind: int


def pack_cases(scenarios: Sequence[Scenario]) -> CaseArrays:
    """Pack scenarios that share a controller, an estimator, a sample period and a protocol."""
    first = scenarios[0]
    Ts = first.sample_period_s
    nc = len(scenarios)
    Ad = np.empty((nc, 4, 4))
    Bd = np.empty((nc, 4))
    C = np.empty((nc, 4))
    eps: list[np.ndarray] = []
    ess: list[np.ndarray] = []
    cps: list[np.ndarray] = []
    css: list[np.ndarray] = []
    est_cache: dict[Any, est.EstimatorSpec] = {}
    est_kind = -1
    ctrl_kind = 0
    shared = dataclasses.replace(first.protocol, force_N=1.0)
    for i, sc in enumerate(scenarios):
        if (sc.controller, sc.estimator, sc.sample_period_s, dataclasses.replace(sc.protocol, force_N=1.0)) != (
                first.controller, first.estimator, Ts, shared):
            raise ConfigError("a batch shares its controller, estimator, sample period and protocol timing")
        plant = Plant(gripper=sc.gripper, workpiece=sc.workpiece)
        Ad[i], Bd[i] = plant.discretize(Ts)
        C[i] = plant.C
        model = sc.model_gripper or sc.gripper
        if sc.estimator != "none":
            key = (sc.estimator, sc.estimator_config, model, Ts)
            if key not in est_cache:
                est_cache[key] = est.build_estimator(sc.estimator, gripper=model, sample_period_s=Ts,
                                                     config=sc.estimator_config)
            spec = est_cache[key]
            est_kind = spec.kind
            eps.append(spec.params)
            ess.append(spec.state0)
        else:
            eps.append(np.zeros(1))
            ess.append(_none_state())
        lambdas = sc.estimator_config.lambdas if sc.estimator_config is not None else DEFAULT_LAMBDAS
        ctrl_kind, cp, cs0 = ctl.build_controller(sc.controller, sc.controller_config, model, Ts, lambdas)
        cps.append(cp)
        css.append(cs0)
    return CaseArrays(Ad=Ad, Bd=Bd, C=C, ep=np.stack(eps), es0=np.stack(ess), cp=np.stack(cps),
                      cs0=np.stack(css), est_kind=est_kind, ctrl_kind=ctrl_kind)


def _none_state() -> np.ndarray:
    from gripforce.estimators import _kernel as EK

    es = np.zeros(EK.S_NCOMMON)
    es[EK.S_WP:EK.S_WP + 3] = np.nan
    es[EK.S_THETA:EK.S_THETA + 8] = np.nan
    return es


def simulate_batch(scenarios: Sequence[Scenario], *, case_index: np.ndarray | None = None, seed: int | None = None,
                   n_traces: int = 0, excitation: np.ndarray | None = None, parallel: bool = True) -> BatchResult:
    """Simulate many scenarios in one compiled call.

    The scenarios must share controller, estimator, sample period and protocol. Case ``i`` draws its noise
    from the stream of ``(seed, case_index[i])``; ``seed`` defaults to the first scenario's sensor seed and
    ``case_index`` to ``0..n-1``. ``parallel=False`` runs the cases on the calling thread (without the GIL),
    so that several threads can each run a batch at once; the results are the same bits either way.
    """
    if len(scenarios) == 0:
        raise ConfigError("simulate_batch needs at least one scenario")
    first = scenarios[0]
    Ts = first.sample_period_s
    pa = protocol_arrays(first.protocol, Ts, excitation)
    packed = pack_cases(scenarios)
    nc = len(scenarios)
    idx = np.arange(nc, dtype=np.int64) if case_index is None else np.asarray(case_index, dtype=np.int64)
    sd = first.sensor.seed if seed is None else int(seed)
    noise = np.array([sc.sensor.noise_std_N for sc in scenarios])
    quant = np.array([sc.sensor.quantization_N for sc in scenarios])
    delay = np.array([sc.sensor.delay_samples for sc in scenarios], dtype=np.int64)
    u_max = np.array([sc.simulation.u_max_V for sc in scenarios])
    force = np.array([sc.protocol.force_N for sc in scenarios])
    n_tr = min(int(n_traces), nc)
    traces = np.empty((n_tr, pa.n, engine.N_SIG))
    metrics = np.empty((nc, len(METRIC_NAMES)))
    est_out = np.empty((nc, engine.N_EST_OUT))
    term = np.empty(nc, dtype=np.int8)
    steps = np.empty(nc, dtype=np.int64)
    sat_steps = max(1, int(round(first.simulation.saturation_limit_s / Ts)))
    # A single case runs on the calling thread: starting the thread pool costs more than the case.
    kernel = engine.run_batch if parallel and nc > 1 else engine.run_batch_serial
    kernel(packed.Ad, packed.Bd, packed.C, packed.est_kind, packed.ep, packed.es0, packed.ctrl_kind,
                     packed.cp, packed.cs0, pa.mode, pa.u_open, pa.shape, pa.shape_dot, pa.adapt, force, noise,
                     quant, delay, sd, idx, u_max, Ts, first.simulation.force_limit_N, sat_steps, pa.k_force,
                     traces, metrics, est_out, term, steps)
    return BatchResult(metrics=metrics, termination=term, steps=steps, estimates=est_out, traces=traces)


def simulate(*, scenario: Scenario | None = None, excitation: np.ndarray | None = None, **changes: Any
             ) -> SimulationResult:
    """Simulate one scenario with full traces.

    Parameters
    ----------
    scenario : Scenario, optional
        The base scenario (default: the reference protocol, ``vss-ao`` with the physical estimator, soft
        workpiece).
    excitation : ndarray, optional
        A user-given identification input [V], one value per sample of the identification phase.
    **changes
        Scenario fields to replace, e.g. ``workpiece=HARD, controller="vss"``.
    """
    if scenario is not None and not isinstance(scenario, Scenario):
        raise ConfigError(f"simulate(scenario=...) must be a Scenario, got {type(scenario).__name__}")
    sc = (scenario or Scenario()).replace(**changes) if changes else (scenario or Scenario())
    batch = simulate_batch([sc], n_traces=1, excitation=excitation)
    Ts = sc.sample_period_s
    tr = batch.traces[0]
    signals = {name: tr[:, j].copy() for j, name in enumerate(engine.TRACE_SIGNALS)}
    metrics = {name: float(v) for name, v in zip(METRIC_NAMES, batch.metrics[0], strict=True)}
    e = batch.estimates[0]
    has_wp = sc.estimator == "physical"
    identified: dict[str, float | None] = {
        "k_w": float(e[2]) if has_wp else None,
        "b_w": float(e[1]) if has_wp else None,
        "m_w": float(e[0]) if has_wp else None,
    }
    n = tr.shape[0]
    return SimulationResult(scenario=sc, time_s=np.arange(n) * Ts, signals=signals, metrics=metrics,
                            termination=engine.TERMINATIONS[int(batch.termination[0])], steps=int(batch.steps[0]),
                            identified=identified, theta_hat=e[3:].copy(),
                            k_force=int(round(sc.protocol.identification_s / Ts)))


# ------------------------------------------------------------------------------------------ real time
class Runner:
    """The controller and estimator of a scenario as a real-time loop: ``reset()``, then ``step()`` per sample.

    It runs the same compiled step code as the simulator, so a loop driven with the simulator's samples
    reproduces its command sequence bit for bit.
    """

    def __init__(self, scenario: Scenario | None = None) -> None:
        self.scenario = scenario or Scenario()
        packed = pack_cases([self.scenario])
        self._kinds = (packed.est_kind, packed.ctrl_kind)
        self._ep = packed.ep[0]
        self._cp = packed.cp[0]
        self._es0 = packed.es0[0]
        self._cs0 = packed.cs0[0]
        self.u_max_V = self.scenario.simulation.u_max_V
        self.frozen = False
        self.reset()

    def reset(self) -> None:
        """Back to the initial estimator and controller state (estimates adapting, loop open)."""
        self.es = self._es0.copy()
        self.cs = self._cs0.copy()
        self.frozen = False

    @property
    def kernel_state(self) -> tuple[int, np.ndarray, np.ndarray, int, np.ndarray, np.ndarray]:
        """``(est_kind, ep, es, ctrl_kind, cp, cs)``: what :meth:`step` passes to ``engine.controller_sample``.

        For compiled loops that run this runner's step without Python per sample (``gripforce.cosim``);
        ``es`` and ``cs`` are the live state, updated in place.
        """
        return self._kinds[0], self._ep, self.es, self._kinds[1], self._cp, self.cs

    def freeze(self, frozen: bool = True) -> None:
        """Stop (or restart) adapting the estimates; the observer keeps running."""
        self.frozen = bool(frozen)

    def observe(self, y_measured_N: float, u_V: float) -> float:
        """One open-loop (identification) sample: the force now and the input held until the next sample."""
        _, u = engine.controller_sample(self._kinds[0], self._ep, self.es, self._kinds[1], self._cp, self.cs,
                                        float(y_measured_N), False, float(u_V), 0.0, 0.0, not self.frozen,
                                        self.u_max_V)
        return u

    def step(self, y_measured_N: float, y_ref_N: float, y_ref_dot_N_per_s: float = 0.0) -> float:
        """One closed-loop sample; returns the saturated voltage [V] to hold until the next sample."""
        _, u = engine.controller_sample(self._kinds[0], self._ep, self.es, self._kinds[1], self._cp, self.cs,
                                        float(y_measured_N), True, 0.0, float(y_ref_N), float(y_ref_dot_N_per_s),
                                        not self.frozen, self.u_max_V)
        return u
