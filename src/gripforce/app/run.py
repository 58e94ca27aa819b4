"""One run of the live view: the compiled engine on a setting, timed, with the truth its estimates aim at."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

from gripforce.app.setting import Setting
from gripforce.errors import ParameterError
from gripforce.sim.results import SimulationResult

__all__ = ["MAX_SAMPLES", "Estimates", "LiveRun", "check_size", "estimates_of", "run_setting"]

MAX_SAMPLES = 1_000_000
"""The live view runs at most this many samples (a trace of 18 signals is then 144 MB); longer runs are for
``gripforce simulate``."""


@dataclass(frozen=True)
class Estimates:
    """What the estimator's plot shows: estimate over truth for each identified quantity.

    ``names`` label the lines, ``signals`` are the trace columns, ``truth`` the true values they estimate.
    """

    names: tuple[str, ...]
    signals: tuple[str, ...]
    truth: tuple[float, ...]


@dataclass(frozen=True)
class LiveRun:
    """A finished run: the result, its estimates' truth, and the wall time of the engine call [s]."""

    setting: Setting
    result: SimulationResult
    estimates: Estimates
    compute_s: float


def check_size(setting: Setting) -> None:
    """:class:`ParameterError` if the protocol at this sample period has more than :data:`MAX_SAMPLES` samples."""
    sc = setting.scenario
    p = sc.protocol
    n = round((p.identification_s + p.force_phase_s) / sc.sample_period_s)
    if n > MAX_SAMPLES:
        raise ParameterError("simulation.sample_period_s", sc.sample_period_s,
                             f"at least {(p.identification_s + p.force_phase_s) / MAX_SAMPLES:g} s here",
                             f"the live view runs at most {MAX_SAMPLES} samples, this protocol has {n}; "
                             f"use gripforce simulate")


def estimates_of(setting: Setting) -> Estimates:
    """The plotted estimates: the workpiece for the physical estimator, else the canonical parameters theta of
    spec §4.1 against those of the true plant; none without an estimator."""
    sc = setting.scenario
    cfg = sc.estimator_config
    if cfg is None:
        return Estimates((), (), ())
    if sc.estimator == "physical":
        wp = sc.workpiece
        return Estimates(("k_w", "b_w", "m_w"), ("k_w_hat_N_per_m", "b_w_hat_N_s_per_m", "m_w_hat_kg"),
                         (wp.k_w, wp.b_w, wp.m_w))
    lambdas = getattr(cfg, "lambdas", None)
    if lambdas is None:  # an estimator without the canonical form: nothing to compare with
        return Estimates((), (), ())
    from gripforce.canonical import canonical_from_tf
    from gripforce.plant import Plant

    a, b = canonical_from_tf(*Plant(gripper=sc.gripper, workpiece=sc.workpiece).tf, lambdas)
    names = (*(f"a{i + 1}" for i in range(4)), *(f"b{i + 1}" for i in range(4)))
    truth = tuple(float(v) for v in (*a, *b))
    keep = [i for i, t in enumerate(truth) if t != 0.0 and math.isfinite(t)]  # a ratio needs a true value
    return Estimates(tuple(names[i] for i in keep), tuple(f"{names[i]}_hat" for i in keep),
                     tuple(truth[i] for i in keep))


def run_setting(setting: Setting) -> LiveRun:
    """Run ``setting`` through :func:`gripforce.simulate.simulate` (its noise stream included) and time it."""
    from gripforce.simulate import simulate

    check_size(setting)
    t0 = time.perf_counter()
    res = simulate(scenario=setting.scenario, case_index=setting.case_index)
    dt = time.perf_counter() - t0
    return LiveRun(setting, res, estimates_of(setting), dt)
