"""MuJoCo as a second, independent plant, with gripforce's compiled controller and estimator step in the loop.

A :class:`MujocoPlant` is a MuJoCo model with four named elements (the names of ``gripforce.cosim.mjcf``;
``names=`` maps them to other names):

- ``rack``: the slide joint of the finger (its position is traced as ``x_r_m``);
- ``motor``: the actuator whose ``ctrl`` is the amplifier command u [V] (one control);
- ``force``: the force sensor, a MuJoCo ``<sensor>`` element: a 3-axis ``force`` sensor, read along its site's
  z axis, which must point from the sensor towards the workpiece (compression reads positive), or any scalar
  sensor (``touch`` for instance), read as it is. MuJoCo's own sensor noise, delay and sampling interval must
  be off: the scenario's ``[sensor]`` model is applied, exactly as by the exact engine;
- ``workpiece``: the slide joint of the workpiece (traced as ``x_w_m``).

MuJoCo steps at a substep that divides the sample period Ts; the command is held over each sample (zero-order
hold) and the force is read at the sample instants (see ``gripforce.cosim._mjkernel``). :func:`simulate_mujoco`
runs a scenario through it and returns the :class:`~gripforce.simulate.SimulationResult` of
:func:`gripforce.simulate.simulate`, with the paper's model's signals and the same metrics, plus ``x_r_m``,
``x_w_m`` and ``pad_gap_m`` (the pad-workpiece distance, built models only); its lumped motor traces no armature
current (the engine's hybrid plant adds ``current_A``).
"""

from __future__ import annotations

import ctypes
import functools
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any, NamedTuple

import mujoco
import numpy as np

from gripforce.cosim import _mjkernel as MK
from gripforce.cosim.mjcf import ACTUATOR, PAD_JOINT, RACK_JOINT, SENSOR, WORKPIECE_JOINT, MujocoOptions, build_mjcf
from gripforce.errors import ConfigError, ParameterError
from gripforce.layout import new_record
from gripforce.metrics import METRIC_NAMES, hf_window_needs_fft
from gripforce.params import SOFT, Gripper, Workpiece
from gripforce.sim import engine
from gripforce.sim.engine import WINDOW_EXACT, WINDOW_FFT
from gripforce.sim.noise import case_seed
from gripforce.sim.results import identified_workpiece
from gripforce.simulate import Scenario, SimulationResult, pack_algorithms, protocol_arrays

__all__ = ["ELEMENTS", "MujocoCase", "MujocoPlant", "OpenLoopTrace", "run_mujoco_case", "simulate_mujoco"]

ELEMENTS = {"rack": RACK_JOINT, "actuator": ACTUATOR, "sensor": SENSOR, "workpiece": WORKPIECE_JOINT}
"""The element names a model must have, by role (``names=`` overrides them)."""

for _name, _value in (("mjINT_EULER", MK.INT_EULER), ("mjINT_RK4", MK.INT_RK4)):
    assert int(getattr(mujoco.mjtIntegrator, _name)) == _value, "MuJoCo's integrator enum changed"
assert int(mujoco.mjtStage.mjSTAGE_VEL) == MK.STAGE_VEL, "MuJoCo's stage enum changed"
assert [int(getattr(mujoco.mjtWarning, w)) for w in ("mjWARN_BADQPOS", "mjWARN_BADQVEL", "mjWARN_BADQACC")] == \
    list(MK.WARN_BAD), "MuJoCo's warning enum changed"
_INTEGRATORS = {int(mujoco.mjtIntegrator.mjINT_EULER), int(mujoco.mjtIntegrator.mjINT_RK4),
                int(mujoco.mjtIntegrator.mjINT_IMPLICIT), int(mujoco.mjtIntegrator.mjINT_IMPLICITFAST)}


@functools.cache
def _functions() -> tuple[Any, ...]:
    """MuJoCo's C entry points as ctypes function pointers, in the order the compiled loops unpack them."""
    pkg = Path(mujoco.__file__).parent
    libs = sorted(pkg.glob("libmujoco.so*")) + sorted(pkg.glob("libmujoco*.dylib")) + sorted(pkg.glob("mujoco.dll"))
    if not libs:
        raise ConfigError(f"MuJoCo's shared library is not in {pkg}: reinstall mujoco")
    # The same file the bindings loaded: the loader returns the loaded copy, with the bindings' global state.
    lib = ctypes.CDLL(str(libs[0]))
    p = ctypes.c_void_p
    md = ctypes.CFUNCTYPE(None, p, p)
    return (md(("mj_forward", lib)), ctypes.CFUNCTYPE(None, p, p, ctypes.c_int, ctypes.c_int)(("mj_forwardSkip", lib)),
            md(("mj_step", lib)), md(("mj_checkAcc", lib)), md(("mj_Euler", lib)), md(("mj_implicit", lib)),
            ctypes.CFUNCTYPE(None, p, p, ctypes.c_int)(("mj_RungeKutta", lib)))


class OpenLoopTrace(dict):
    """Samples of an open-loop run: ``time_s``, ``u_V``, ``y_N`` (force), ``x_r_m``, ``x_w_m``, ``pad_gap_m``;
    ``contact_time_s`` is the first pad-workpiece touch, interpolated within a substep (NaN if none)."""

    @property
    def contact_time_s(self) -> float:
        return float(self["contact_time_s"])


class MujocoPlant:
    """A MuJoCo model with the named rack joint, actuator, sensor and workpiece joint (module docstring).

    Parameters
    ----------
    model : mujoco.MjModel
        The compiled model; ``substep_s`` replaces its time step.
    names : mapping, optional
        Element names by role (``rack``, ``actuator``, ``sensor``, ``workpiece``) replacing :data:`ELEMENTS`.
    gap_m : float, optional
        For models built by :meth:`from_params` only: the gap, which lets the loops track the pad-workpiece
        distance.
    source : str
        How to name the model in error messages.
    """

    def __init__(self, model: mujoco.MjModel, *, substep_s: float | None = None,
                 names: Mapping[str, str] | None = None, gap_m: float | None = None, source: str = "MJCF") -> None:
        self.model = model
        self.source = source
        self.xml: str | None = None  # the MJCF text, when the plant was made from one
        unknown = sorted(set(names or {}) - set(ELEMENTS))
        if unknown:
            raise ConfigError(f"unknown element role(s) {', '.join(unknown)}; valid roles: {', '.join(ELEMENTS)}")
        self.names = {**ELEMENTS, **(names or {})}
        if substep_s is not None:
            h = float(substep_s)
            if not (math.isfinite(h) and h > 0):
                raise ParameterError("mujoco.substep_s", substep_s, "(0, inf) s")
            model.opt.timestep = h
        if int(model.opt.integrator) not in _INTEGRATORS:
            raise ConfigError(f"{source}: integrator {mujoco.mjtIntegrator(model.opt.integrator).name} is not "
                              f"supported; use Euler, RK4, implicit or implicitfast")
        self._lay = np.zeros(MK.L_N, dtype=np.int64)
        self._lay[MK.L_INTEGRATOR] = int(model.opt.integrator)
        self._lay[MK.L_RACK], self._lay[MK.L_RACK_V] = self._slide("rack")
        self._lay[MK.L_WP], self._lay[MK.L_WP_V] = self._slide("workpiece")
        self._lay[MK.L_CTRL] = self._actuator_ctrl()
        self._lay[MK.L_SENSOR] = self._sensor_index()
        self.gap_m = math.nan if gap_m is None else float(gap_m)
        self._lay[MK.L_PAD] = -1
        if gap_m is not None:
            pad = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, PAD_JOINT)
            if pad < 0:
                raise ConfigError(f"{source}: gap_m needs the built model's pad joint {PAD_JOINT!r}")
            self._lay[MK.L_PAD], self._lay[MK.L_PAD_V] = int(model.jnt_qposadr[pad]), int(model.jnt_dofadr[pad])
        self.data = mujoco.MjData(model)
        self._lay[MK.L_MODEL] = model._address
        self._lay[MK.L_DATA] = self.data._address
        self.reset()

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_params(cls, gripper: Gripper | None = None, workpiece: Workpiece = SOFT, *, gap_m: float = 0.0,
                    options: MujocoOptions | None = None, u_max_V: float = 24.0) -> MujocoPlant:
        """The model of ``gripforce.cosim.mjcf.build_mjcf`` (faithful mapping unless ``options`` say naive)."""
        xml = build_mjcf(gripper, workpiece, gap_m, options, u_max_V)
        o = options or MujocoOptions()
        plant = cls(mujoco.MjModel.from_xml_string(xml), source="built MJCF",
                    gap_m=gap_m if o.mapping == "faithful" else None)
        plant.xml = xml
        return plant

    @classmethod
    def from_xml(cls, xml: str, *, substep_s: float | None = None, names: Mapping[str, str] | None = None,
                 source: str = "MJCF") -> MujocoPlant:
        """A user's model from MJCF text; a malformed file or a missing element is a :class:`ConfigError`."""
        try:
            model = mujoco.MjModel.from_xml_string(xml)
        except ValueError as exc:
            raise ConfigError(f"{source}: MuJoCo cannot load it: {str(exc).strip()}") from None
        plant = cls(model, substep_s=substep_s, names=names, source=source)
        plant.xml = xml
        return plant

    @classmethod
    def from_file(cls, path: str | Path, *, substep_s: float | None = None,
                  names: Mapping[str, str] | None = None) -> MujocoPlant:
        """A user's model from an MJCF file."""
        try:
            xml = Path(path).read_text(encoding="utf-8")
        except OSError as exc:
            raise ConfigError(f"cannot read MJCF file {str(path)!r}: {exc.strerror or exc}") from None
        return cls.from_xml(xml, substep_s=substep_s, names=names, source=str(path))

    def _find(self, role: str, obj: mujoco.mjtObj, kind: str) -> int:
        name = self.names[role]
        i = mujoco.mj_name2id(self.model, obj, name)
        if i < 0:
            present = [mujoco.mj_id2name(self.model, obj, j) for j in range(_count(self.model, obj))]
            raise ConfigError(f"{self.source}: no {kind} named {name!r} (the {role}); the co-simulation needs "
                              f"joints {self.names['rack']!r} and {self.names['workpiece']!r}, actuator "
                              f"{self.names['actuator']!r} and sensor {self.names['sensor']!r}; "
                              f"{kind}s present: {', '.join(repr(p) for p in present if p) or 'none'}")
        return i

    def _slide(self, role: str) -> tuple[int, int]:
        j = self._find(role, mujoco.mjtObj.mjOBJ_JOINT, "joint")
        if int(self.model.jnt_type[j]) != int(mujoco.mjtJoint.mjJNT_SLIDE):
            raise ConfigError(f"{self.source}: joint {self.names[role]!r} (the {role}) must be a slide joint")
        return int(self.model.jnt_qposadr[j]), int(self.model.jnt_dofadr[j])

    def _actuator_ctrl(self) -> int:
        a = self._find("actuator", mujoco.mjtObj.mjOBJ_ACTUATOR, "actuator")
        m = self.model
        if hasattr(m, "actuator_ctrladr"):  # MuJoCo 4: an actuator may take several controls
            if int(m.actuator_ctrlnum[a]) != 1:
                raise ConfigError(f"{self.source}: actuator {self.names['actuator']!r} must take one control (u)")
            return int(m.actuator_ctrladr[a])
        return a

    def _sensor_index(self) -> int:
        s = self._find("sensor", mujoco.mjtObj.mjOBJ_SENSOR, "sensor")
        m = self.model
        name = self.names["sensor"]
        for attr, what in (("sensor_noise", "noise"), ("sensor_delay", "delay"), ("sensor_interval", "interval")):
            if hasattr(m, attr) and np.any(np.asarray(getattr(m, attr)[s]) != 0):
                raise ConfigError(f"{self.source}: sensor {name!r} has a MuJoCo {what}; remove it and set the "
                                  f"scenario's [sensor] instead (applied as by the exact engine)")
        adr, dim = int(m.sensor_adr[s]), int(m.sensor_dim[s])
        if int(m.sensor_type[s]) == int(mujoco.mjtSensor.mjSENS_FORCE):
            return adr + 2  # the component along the site's z axis
        if dim != 1:
            raise ConfigError(f"{self.source}: sensor {name!r} must be a 'force' sensor or a scalar sensor, "
                              f"not of dimension {dim}")
        return adr

    # ------------------------------------------------------------------ stepping
    @property
    def substep_s(self) -> float:
        return float(self.model.opt.timestep)

    def substeps(self, sample_period_s: float) -> int:
        """The number of substeps per sample; a substep that does not divide Ts is a :class:`ParameterError`."""
        h = self.substep_s
        n = sample_period_s / h
        if not (n >= 1.0 - 1e-9 and abs(n - round(n)) <= 1e-9 * n):
            raise ParameterError("mujoco.substep_s", h, f"a divisor of the sample period Ts = {sample_period_s:g} s "
                                                        f"(Ts / substep = {n:.6g} is not a whole number)")
        return int(round(n))

    def reset(self) -> None:
        """Back to the model's initial state, with the forward pass of t = 0 done."""
        mujoco.mj_resetData(self.model, self.data)
        mujoco.mj_forward(self.model, self.data)

    def _prepare(self, Ts: float) -> tuple[np.ndarray, np.ndarray]:
        self._lay[MK.L_NSUB] = self.substeps(Ts)
        self.reset()
        # The first substep's interpolation starts from the distance at t = 0; touching at t = 0 is a contact.
        d0 = MK.pad_gap(self._lay, self.data.qpos, self.gap_m) if self._lay[MK.L_PAD] >= 0 else math.nan
        contact = np.array([0.0 if d0 <= 0.0 else math.nan, d0, 0.0])
        return self._lay, contact

    def _views(self) -> tuple[np.ndarray, ...]:
        d = self.data
        return d.ctrl, d.sensordata, d.qpos, d.qvel, d.warning.number

    def run_open_loop(self, u_V: np.ndarray, sample_period_s: float) -> OpenLoopTrace:
        """Hold ``u_V[k]`` over sample ``k`` from the initial state; the force etc. at the sample instants."""
        u = np.ascontiguousarray(u_V, dtype=float)
        if u.ndim != 1 or not np.all(np.isfinite(u)):
            raise ParameterError("u_V", f"array of shape {u.shape}", "a 1-D array of finite voltages [V]")
        Ts = float(sample_period_s)
        lay, contact = self._prepare(Ts)
        out = np.full((u.size, 4), np.nan)
        ctrl, sdata, qpos, qvel, warn = self._views()
        done = MK.open_loop(_functions(), lay, self.substep_s, self.gap_m, ctrl, sdata, qpos, qvel, warn, u, Ts, out,
                            contact)
        out[done:] = np.nan
        return OpenLoopTrace(time_s=np.arange(u.size) * Ts, u_V=u, y_N=out[:, 0], x_r_m=out[:, 1], x_w_m=out[:, 2],
                             pad_gap_m=out[:, 3], contact_time_s=contact[0], samples=done)


def _count(model: mujoco.MjModel, obj: mujoco.mjtObj) -> int:
    return {mujoco.mjtObj.mjOBJ_JOINT: model.njnt, mujoco.mjtObj.mjOBJ_ACTUATOR: model.nu,
            mujoco.mjtObj.mjOBJ_SENSOR: model.nsensor}[obj]


class MujocoCase(NamedTuple):
    """The raw arrays of one closed-loop co-simulation (what :func:`simulate_mujoco` labels)."""

    termination: int
    steps: int
    trace: np.ndarray  # (N, engine.N_SIG), the engine's trace columns
    extra: np.ndarray  # (N, 3): EXTRA_SIGNALS
    metrics: np.ndarray  # (N_METRICS,)
    estimate: np.ndarray  # the estimator's one-element output record at the end
    k_force: int


def run_mujoco_case(sc: Scenario, plant: MujocoPlant, *, excitation: np.ndarray | None = None,
                    case_index: int = 0, seed: int | None = None) -> MujocoCase:
    """One scenario through ``plant`` (reset first); the noise stream of ``(seed, case_index)``, where ``seed``
    defaults to the scenario's sensor seed (a batch's case ``case_index`` draws the same)."""
    if sc.grasp is not None:
        raise ConfigError("run_mujoco_case runs the reference protocol; a grasp runs through "
                          "gripforce.cosim.mjgrasp_case.run_mujoco_grasp_case")
    Ts = sc.sample_period_s
    pa = protocol_arrays(sc.protocol, Ts, excitation)
    # The records the Runner and the engine run: the same compiled step (sim.sample.controller_sample).
    pk = pack_algorithms(sc)
    es, eo, cs, co = pk.es.copy(), pk.eo.copy(), pk.cs.copy(), pk.co.copy()
    lay, contact = plant._prepare(Ts)
    n = pa.n
    trace = np.full((n, engine.N_SIG), np.nan)
    extra = np.empty((n, len(MK.EXTRA_SIGNALS)))
    metrics = np.empty(len(METRIC_NAMES))
    window = new_record(WINDOW_FFT if hf_window_needs_fft(n - pa.k_force, Ts, engine.METRIC_OPTIONS[0],
                                                          engine.METRIC_OPTIONS[1]) else WINDOW_EXACT)
    ctrl, sdata, qpos, qvel, warn = plant._views()
    sim = sc.simulation
    sat_steps = max(1, int(round(sim.saturation_limit_s / Ts)))
    base_seed = sc.sensor.seed if seed is None else int(seed)
    term, steps = MK.closed_loop(
        _functions(), lay, plant.substep_s, plant.gap_m, ctrl, sdata, qpos, qvel, warn, pk.ep, es, eo, pk.cp, cs, co,
        pa.mode, pa.u_open, pa.shape, pa.shape_dot, pa.adapt, sc.protocol.force_N, sc.sensor.noise_std_N,
        sc.sensor.quantization_N, sc.sensor.delay_samples, np.uint64(case_seed(base_seed, int(case_index))),
        sim.u_max_V, Ts, sim.force_limit_N, sat_steps, pa.k_force, window, trace, extra, metrics, contact)
    return MujocoCase(int(term), int(steps), trace, extra, metrics, eo, int(pa.k_force))


def simulate_mujoco(*, scenario: Scenario | None = None, plant: MujocoPlant | None = None, gap_m: float = 0.0,
                    options: MujocoOptions | None = None, excitation: np.ndarray | None = None, case_index: int = 0,
                    seed: int | None = None, **changes: Any) -> SimulationResult:
    """Simulate one scenario with MuJoCo as the plant, through the compiled step of the simulator and the Runner.

    Parameters
    ----------
    scenario : Scenario, optional
        As for :func:`gripforce.simulate.simulate`; ``**changes`` replace its fields.
    plant : MujocoPlant, optional
        A model to use; by default :meth:`MujocoPlant.from_params` of the scenario's (true) gripper and
        workpiece, with ``gap_m`` [m] and ``options``, and the scenario's ``u_max_V`` as control range.
    excitation : ndarray, optional
        A user-given identification input [V], one value per sample of the identification phase.
    case_index : int
        The noise stream is that of case ``case_index`` of a batch seeded with ``seed``: 0 is the one
        :func:`gripforce.simulate.simulate` draws.
    seed : int, optional
        The batch seed of the noise stream (default: the sensor's seed), as in
        :func:`gripforce.simulate.simulate_batch`.
    """
    if scenario is not None and not isinstance(scenario, Scenario):
        raise ConfigError(f"simulate_mujoco(scenario=...) must be a Scenario, got {type(scenario).__name__}")
    sc = (scenario or Scenario()).replace(**changes) if changes else (scenario or Scenario())
    if sc.grasp is not None:
        from gripforce.cosim.mjgrasp_case import check_grasp_gripper

        check_grasp_gripper(sc)  # before building a model it cannot run
    if plant is None:
        gap = sc.grasp.gap_m if sc.grasp is not None else gap_m  # a grasp starts at its own gap
        plant = MujocoPlant.from_params(sc.gripper, sc.workpiece, gap_m=gap, options=options,
                                        u_max_V=sc.simulation.u_max_V)
    elif options is not None or gap_m != 0.0:
        raise ConfigError("simulate_mujoco: give either a plant or gap_m/options to build one, not both")
    if sc.grasp is not None:
        from gripforce.cosim.mjgrasp_case import grasp_result, run_mujoco_grasp_case

        return grasp_result(sc, run_mujoco_grasp_case(sc, plant, case_index=case_index, seed=seed))
    raw = run_mujoco_case(sc, plant, excitation=excitation, case_index=case_index, seed=seed)
    trace, extra, eo, n = raw.trace, raw.extra, raw.estimate, raw.trace.shape[0]
    signals = {name: trace[:, j].copy() for j, name in enumerate(engine.TRACE_SIGNALS[:engine.N_SIG_REFERENCE])}
    signals.update({name: extra[:, j].copy() for j, name in enumerate(MK.EXTRA_SIGNALS)})
    identified = identified_workpiece(eo)
    return SimulationResult(scenario=sc, time_s=np.arange(n) * sc.sample_period_s, signals=signals,
                            metrics={k: float(v) for k, v in zip(METRIC_NAMES, raw.metrics, strict=True)},
                            termination=engine.TERMINATIONS[raw.termination], steps=raw.steps, identified=identified,
                            theta_hat=eo["theta"][0].copy(), k_force=raw.k_force)
