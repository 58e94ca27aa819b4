"""Conformance checks for registered algorithms, in the manner of Gymnasium's ``check_env``.

:func:`check_controller` and :func:`check_estimator` check that an algorithm keeps the contract every part of
gripforce relies on:

- its configuration is validated (a NaN in any real field is a ``ParameterError`` that names the field) and its
  ``pack`` returns one-element records of its declared layouts;
- its compiled step allocates no memory (no heap allocation in the LLVM IR of a call of it);
- a simulation is deterministic (two runs give the same bits) and its command is finite;
- ``Runner.reset`` restores the initial behaviour;
- the real-time runner, driven with the simulator's own samples, gives the simulator's commands bit for bit, on a
  ramp and a trapezoid reference, with sensor noise and with the estimator adapting in closed loop;
- the generated C, driven the same way, gives the same commands and ends in the same state, bit for bit (needs
  gcc; ``c=False`` skips it);
- the same for the grasp protocol (issue #13): the grasp supervisor with the algorithm inside, on the hybrid
  plant with armature inductance, a current limit, an encoder and sensor noise, replayed from the simulator's
  measured force and encoder counts through the Runner and the generated C.

Each check raises :class:`ConformanceError` saying what failed; the functions return a short report.
"""

from __future__ import annotations

import dataclasses
import math
import re
import tempfile
from pathlib import Path
from typing import Any

import numba
import numpy as np

from gripforce import registry
from gripforce.errors import ParameterError

__all__ = ["ConformanceError", "check_controller", "check_estimator"]


class ConformanceError(AssertionError):
    """An algorithm breaks the contract; the message says which part and how."""


def _fail(name: str, what: str) -> ConformanceError:
    return ConformanceError(f"{name}: {what}")


def _check_config(spec: registry.AlgorithmSpec) -> None:
    cfg = spec.config()
    for f in dataclasses.fields(cfg):
        meta = f.metadata
        if "lo" not in meta or meta.get("kind"):
            continue
        try:
            dataclasses.replace(cfg, **{f.name: math.nan})
        except ParameterError as exc:
            if f.name not in exc.field:
                raise _fail(spec.name, f"a NaN {f.name} raised an error naming {exc.field!r}") from None
        else:
            raise _fail(spec.name, f"config field {f.name} accepts NaN")


def _check_pack(spec: registry.AlgorithmSpec, recs: tuple[np.ndarray, ...], layouts: tuple[np.dtype, ...]) -> None:
    for rec, layout in zip(recs, layouts, strict=True):
        if not isinstance(rec, np.ndarray) or rec.dtype != layout or rec.shape != (1,):
            raise _fail(spec.name, f"pack must return one-element records of dtype {layout}, got {rec!r:.80}")


def _check_no_allocation(name: str, probe: Any, *args: Any) -> None:
    """No allocation in the compiled probe (the step inlined into it); its Python wrapper is not looked at."""
    probe(*args)
    # Only this algorithm's specialisation: the probe also holds those compiled earlier for other algorithms.
    ir = probe.inspect_llvm(tuple(numba.typeof(a) for a in args))
    body = re.findall(r"^define [^\n]*@(?!cpython|cfunc)[^\n]*_probe[^\n]*\{.*?^\}", ir, flags=re.M | re.S)
    if not body:
        raise _fail(name, "the compiled probe of its step was not found in the LLVM IR")
    for marker in ("NRT_MemInfo_alloc", "NRT_Allocate", "NRT_MemInfo_new", "NRT_MemInfo_varsize_alloc"):
        if any(f"@{marker}" in b for b in body):
            raise _fail(name, f"its compiled step allocates memory ({marker} in the LLVM IR)")


@numba.njit
def _controller_probe(p, s, out, est, y: float, yd: float, yd_dot: float) -> float:
    return registry.controller_step(p[0], s[0], out[0], est[0], y, yd, yd_dot)


@numba.njit
def _estimator_probe(p, s, out, y: float, u: float) -> None:
    registry.estimator_update(p[0], s[0], out[0], y, True)
    registry.estimator_input(p[0], s[0], out[0], u)


def _replay_inputs(sc: Any) -> tuple[Any, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Simulate ``sc`` and return (result, measured force, open-loop input, reference, reference slope)."""
    from gripforce.simulate import protocol_arrays, simulate

    res = simulate(scenario=sc)
    pa = protocol_arrays(sc.protocol, sc.sample_period_s)
    y = res.signals["y_meas_N"]
    yd = res.signals["y_ref_N"]
    y_start = y[pa.k_force] if pa.k_force < pa.n else 0.0
    yd_dot = (sc.protocol.force_N - y_start) * pa.shape_dot
    return res, y, pa.u_open, yd, yd_dot


def _drive(loop: Any, sc: Any, y: np.ndarray, u_open: np.ndarray, yd: np.ndarray, yd_dot: np.ndarray) -> np.ndarray:
    """Drive a Runner or a generated controller through the protocol; returns the commands."""
    from gripforce.simulate import protocol_arrays

    pa = protocol_arrays(sc.protocol, sc.sample_period_s)
    u = np.empty(pa.n)
    for k in range(pa.n):
        if k < pa.k_force:
            u[k] = loop.observe(y[k], u_open[k])
        else:
            if k == pa.k_force and not sc.protocol.adapt_during_force:
                loop.freeze(True)
            u[k] = loop.step(y[k], yd[k], yd_dot[k])
    return u


def _scenarios(controller: str, estimator: str | None) -> list[Any]:
    """The replay scenarios: a ramp with the estimator adapting in closed loop, a trapezoid with it frozen."""
    from gripforce.params import HARD
    from gripforce.simulate import Protocol, Scenario, Sensor

    noise = Sensor(noise_std_N=0.01, seed=5)
    short: dict[str, Any] = {"identification_s": 0.3, "force_phase_s": 0.7, "ramp_s": 0.1, "hold_s": 0.2}
    return [Scenario(controller=controller, estimator=estimator, sensor=noise,
                     protocol=Protocol(reference="ramp", adapt_during_force=True, **short)),
            Scenario(controller=controller, estimator=estimator, sensor=noise, workpiece=HARD,
                     protocol=Protocol(reference="trapezoid", **short))]


def _check_loops(name: str, controller: str, estimator: str | None, c: bool, workdir: Path | None) -> list[str]:
    from gripforce.simulate import Runner, simulate

    notes = []
    for sc in _scenarios(controller, estimator):
        res, y, u_open, yd, yd_dot = _replay_inputs(sc)
        again = simulate(scenario=sc)
        for key, v in res.signals.items():
            if not np.array_equal(v, again.signals[key], equal_nan=True):
                raise _fail(name, f"two simulations of the same scenario differ in {key}")
        u_sim = res.signals["u_V"]
        if res.termination == "completed" and not np.all(np.isfinite(u_sim)):
            raise _fail(name, "a completed simulation has a non-finite command")
        run = Runner(sc)
        u_run = _drive(run, sc, y, u_open, yd, yd_dot)
        run.reset()
        if not np.array_equal(_drive(run, sc, y, u_open, yd, yd_dot), u_run):
            raise _fail(name, "Runner.reset does not restore the initial behaviour")
        n = res.steps
        if not np.array_equal(u_run[:n], u_sim[:n]):
            k = int(np.argmax(u_run[:n] != u_sim[:n]))
            raise _fail(name, f"the Runner's command differs from the simulator's at sample {k} "
                              f"({u_run[k]!r} vs {u_sim[k]!r}; {sc.protocol.reference} reference)")
        notes.append(f"runner = simulator ({sc.protocol.reference}, {n} samples)")
        if c:
            from gripforce.codegen.loader import build_controller

            with tempfile.TemporaryDirectory(dir=workdir) as d:
                gen = build_controller(sc, d)
                u_c = _drive(gen, sc, y, u_open, yd, yd_dot)
                if not np.array_equal(u_c[:n], u_sim[:n]):
                    k = int(np.argmax(u_c[:n] != u_sim[:n]))
                    raise _fail(name, f"the generated C's command differs from the simulator's at sample {k} "
                                      f"({u_c[k]!r} vs {u_sim[k]!r}; {sc.protocol.reference} reference)")
                if n == len(u_sim):
                    for member, rec in (("est", run._es), ("estimate", run._eo), ("ctrl", run._cs),
                                        ("control", run._co)):
                        if gen.part(member).tobytes() != rec.tobytes():
                            raise _fail(name, f"the generated C's {member} state differs from the Runner's")
            notes.append(f"C = simulator ({sc.protocol.reference})")
    return notes


def _grasp_scenario(controller: str, estimator: str | None) -> Any:
    from gripforce.params import HARD, Gripper
    from gripforce.simulate import Grasp, Scenario, Sensor

    return Scenario(controller=controller, estimator=estimator, workpiece=HARD,
                    gripper=Gripper(L_a=0.24e-3, i_max=5.0, counts_per_rev=2048),
                    sensor=Sensor(noise_std_N=0.01, seed=5),
                    # a short identification (vss-ao: 0.2 s adapting) so that force control runs within 0.4 s
                    grasp=Grasp(gap_m=0.002, approach_speed_m_per_s=0.1, hold_s=0.1, release_speed_m_per_s=0.1,
                                identify_s=0.3, identify_delay_s=0.1, duration_s=0.4))


def _check_grasp(name: str, controller: str, estimator: str | None, c: bool, workdir: Path | None) -> list[str]:
    """Runner and C replay the simulator's grasp (force and encoder samples) with the same commands, bit for bit."""
    from gripforce.simulate import Runner, simulate

    sc = _grasp_scenario(controller, estimator)
    res = simulate(scenario=sc)
    n = res.steps
    y, cnt, u_sim = res.signals["y_meas_N"], res.signals["encoder_count"], res.signals["u_V"]
    run = Runner(sc)
    u_run = np.array([run.step(y[k], encoder_count=int(cnt[k])) for k in range(n)])
    if not np.array_equal(u_run, u_sim[:n]):
        k = int(np.argmax(u_run != u_sim[:n]))
        raise _fail(name, f"the Runner's grasp command differs from the simulator's at sample {k}")
    notes = [f"grasp: runner = simulator ({n} samples, final phase {run.phase})"]
    if c:
        from gripforce.codegen.loader import build_controller

        with tempfile.TemporaryDirectory(dir=workdir) as d:
            gen = build_controller(sc, d)
            u_c = np.array([gen.step(y[k], encoder_count=int(cnt[k])) for k in range(n)])
            if not np.array_equal(u_c, u_sim[:n]):
                k = int(np.argmax(u_c != u_sim[:n]))
                raise _fail(name, f"the generated C's grasp command differs from the simulator's at sample {k}")
            for member, rec in (("grasp", run._gs), ("est", run._es), ("estimate", run._eo), ("ctrl", run._cs),
                                ("control", run._co)):
                if gen.part(member).tobytes() != rec.tobytes():
                    raise _fail(name, f"the generated C's grasp {member} state differs from the Runner's")
        notes.append("grasp: C = simulator")
    return notes


def check_controller(name: str, *, c: bool = True, workdir: str | Path | None = None) -> list[str]:
    """Check registered controller ``name`` (see the module docstring); returns what was checked."""
    from gripforce.estimators import build_estimator

    spec = registry.get("controller", name)
    _check_config(spec)
    estimator = "physical" if spec.uses_estimator else "none"
    est = build_estimator(estimator)
    cp, cs, co = spec.pack(spec.config(), registry.PackContext(gripper=est.gripper, sample_period_s=1e-4,
                                                                   estimator=est.config))
    from gripforce.controllers.base import OUTPUT

    _check_pack(spec, (cp, cs, co), (spec.params, spec.state, OUTPUT))
    _check_no_allocation(name, _controller_probe, cp, cs.copy(), co.copy(), est.output0.copy(), 1.0, 10.0, 0.0)
    wd = Path(workdir) if workdir is not None else None
    return ["config validated", "pack", "no allocation", *_check_loops(name, name, None, c, wd),
            *_check_grasp(name, name, None, c, wd)]


def check_estimator(name: str, *, c: bool = True, workdir: str | Path | None = None) -> list[str]:
    """Check registered estimator ``name`` (see the module docstring); returns what was checked."""
    from gripforce.controllers import RECOMMENDED
    from gripforce.estimators import Estimator, build_estimator
    from gripforce.estimators.base import OUTPUT

    spec = registry.get("estimator", name)
    _check_config(spec)
    est = build_estimator(name)
    _check_pack(spec, (est.params, est.state0, est.output0), (spec.params, spec.state, OUTPUT))
    _check_no_allocation(name, _estimator_probe, est.params, est.state0.copy(), est.output0.copy(), 1.0, 0.5)
    a, b = Estimator(est), Estimator(est)
    rng = np.random.default_rng(3)
    for _ in range(2000):
        y, u = rng.uniform(0.0, 10.0), rng.uniform(-1.0, 1.0)
        a.update(y, u)
        b.update(y, u)
    if a.state.tobytes() != b.state.tobytes() or a.output.tobytes() != b.output.tobytes():
        raise _fail(name, "two estimators fed the same samples differ")
    a.reset()
    if a.state.tobytes() != est.state0.tobytes() or a.output.tobytes() != est.output0.tobytes():
        raise _fail(name, "Estimator.reset does not restore the initial state")
    controller = RECOMMENDED if name != "none" else "sta"
    wd = Path(workdir) if workdir is not None else None
    return ["config validated", "pack", "no allocation", "deterministic", "reset",
            *_check_loops(name, controller, name, c, wd), *_check_grasp(name, controller, name, c, wd)]
