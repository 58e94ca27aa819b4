"""The grasp protocol through MuJoCo, one case at a time: the same supervisor, sensor model and metrics as the
exact plant's grasp engine (the loop itself is :func:`gripforce.cosim._mjgrasp.grasp_loop`).

:func:`run_mujoco_grasp_case` returns the raw arrays; :func:`gripforce.cosim.mujoco.simulate_mujoco` labels one,
and :func:`gripforce.cosim.batch.simulate_batch_on` stacks many (a sweep of grasps on MuJoCo).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from gripforce.errors import ConfigError
from gripforce.layout import new_record
from gripforce.metrics import METRIC_NAMES, hf_window_needs_fft
from gripforce.sim import engine
from gripforce.sim.engine import WINDOW_EXACT, WINDOW_FFT
from gripforce.sim.noise import case_seed
from gripforce.sim.results import identified_workpiece
from gripforce.simulate import Scenario, SimulationResult, pack_algorithms

if TYPE_CHECKING:
    from gripforce.cosim.mujoco import MujocoPlant

__all__ = ["MujocoGraspCase", "check_grasp_gripper", "grasp_result", "run_mujoco_grasp_case"]


class MujocoGraspCase(NamedTuple):
    """The raw arrays of one grasp co-simulation."""

    termination: int
    steps: int
    trace: np.ndarray  # (N, engine.N_SIG), the engine's trace columns (the phase included)
    extra: np.ndarray  # (N, 3): gripforce.cosim._mjkernel.EXTRA_SIGNALS
    metrics: np.ndarray  # (N_METRICS,)
    grasp: np.ndarray  # (N_GRASP,): gripforce.sim.grasp_engine.GRASP_METRICS
    estimate: np.ndarray  # the estimator's one-element output record at the end
    supervisor: np.ndarray  # the supervisor's one-element state record at the end


def check_grasp_gripper(sc: Scenario) -> None:
    """Refuse a gripper that MuJoCo's lumped motor cannot represent (before any case runs)."""
    g = sc.gripper
    if g.L_a > 0.0 or g.i_max > 0.0:
        raise ConfigError("the MuJoCo model's motor is the lumped one of spec §2 (force K_u u, back-EMF in the "
                          "joint damping): it has no armature inductance or current limit; set L_a = i_max = 0")


def run_mujoco_grasp_case(sc: Scenario, plant: MujocoPlant, *, case_index: int = 0,
                          seed: int | None = None) -> MujocoGraspCase:
    """One grasp scenario through ``plant`` (reset first); the noise stream of ``(seed, case_index)``, ``seed``
    defaulting to the scenario's sensor seed, as the exact plant's grasp batch draws it.

    The gap is the plant's own (:meth:`MujocoPlant.from_params` with ``gap_m``, or the user's MJCF): the
    scenario's ``grasp.gap_m`` reaches MuJoCo through the model, not through this call.
    """
    from gripforce.cosim import _mjgrasp
    from gripforce.cosim import _mjkernel as MK
    from gripforce.cosim.mujoco import _functions
    from gripforce.sim.grasp_case import grasp_samples
    from gripforce.sim.grasp_engine import N_GRASP
    from gripforce.sim.supervisor import pack_supervisor

    if sc.grasp is None:
        raise ConfigError("run_mujoco_grasp_case needs a scenario with a [grasp] section")
    check_grasp_gripper(sc)
    g = sc.gripper
    Ts = sc.sample_period_s
    n = grasp_samples(sc)
    pk = pack_algorithms(sc)
    es, eo, cs, co = pk.es.copy(), pk.eo.copy(), pk.cs.copy(), pk.co.copy()
    gp, gs = pack_supervisor(sc)
    lay, contact = plant._prepare(Ts)
    trace = np.empty((n, engine.N_SIG))
    extra = np.empty((n, len(MK.EXTRA_SIGNALS)))
    metrics = np.empty(len(METRIC_NAMES))
    grasp = np.empty(N_GRASP)
    window = new_record(WINDOW_FFT if hf_window_needs_fft(n, Ts, engine.METRIC_OPTIONS[0], engine.METRIC_OPTIONS[1])
                        else WINDOW_EXACT)
    ctrl, sdata, qpos, qvel, warn = plant._views()
    sim = sc.simulation
    amp = np.array([g.A_m, g.k_e * g.n / g.r, g.R_a])
    base_seed = sc.sensor.seed if seed is None else int(seed)
    term, steps = _mjgrasp.grasp_loop(
        _functions(), lay, plant.substep_s, plant.gap_m, ctrl, sdata, qpos, qvel, warn, pk.ep, es, eo, pk.cp, cs, co,
        gp, gs, n, sc.protocol.force_N, sc.sensor.noise_std_N, sc.sensor.quantization_N, sc.sensor.delay_samples,
        np.uint64(case_seed(base_seed, int(case_index))), sim.u_max_V, Ts, sim.force_limit_N,
        max(1, int(round(sim.saturation_limit_s / Ts))), g.counts_per_rev * g.n / (2.0 * math.pi * g.r), amp,
        window, trace, extra, metrics, grasp, contact)
    return MujocoGraspCase(int(term), int(steps), trace, extra, metrics, grasp, eo, gs)


def grasp_result(sc: Scenario, raw: MujocoGraspCase) -> SimulationResult:
    """The labelled result of one grasp co-simulation."""
    from gripforce.cosim import _mjkernel as MK
    from gripforce.sim.grasp_case import hand_over_index
    from gripforce.sim.grasp_engine import GRASP_METRICS

    trace, n = raw.trace, raw.trace.shape[0]
    signals = {name: trace[:, j].copy() for j, name in enumerate(engine.TRACE_SIGNALS)}
    signals.update({name: raw.extra[:, j].copy() for j, name in enumerate(MK.EXTRA_SIGNALS)})
    return SimulationResult(scenario=sc, time_s=np.arange(n) * sc.sample_period_s, signals=signals,
                            metrics={k: float(v) for k, v in zip(METRIC_NAMES, raw.metrics, strict=True)},
                            termination=engine.TERMINATIONS[raw.termination], steps=raw.steps,
                            identified=identified_workpiece(raw.estimate), theta_hat=raw.estimate["theta"][0].copy(),
                            k_force=hand_over_index(signals["phase"]),
                            grasp={k: float(v) for k, v in zip(GRASP_METRICS, raw.grasp, strict=True)})
