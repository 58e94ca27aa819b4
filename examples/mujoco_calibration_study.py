"""Issue #15 on a plant gripforce did not write: calibrate, identify and control in MuJoCo (docs/calibration.md).

For each of ``--seeds`` grippers with k_s, b_s, m_r, b_r, J_m, R_a and k_t scaled by U(0.7, 1.3), MuJoCo's
faithful model of that gripper (docs/mujoco.md, with its 1 g pad) is the plant, and everything gripforce knows
comes from logs recorded in it (``SimulationResult.to_log()``), with 0.01 N of force noise:

1. **Calibration** (``calibrate``, starting from the nominal gripper) from a 2 s log of the recommended PRBS on a
   reference block, three ways: the block's own mass given (a user does not know the pad), the block's mass
   plus the pad's given, and no reference but a 2 s free-space encoder log (1 um noise, the finger 0.5 m from
   the workpiece).
2. **Identification** of a workpiece drawn inside the box, from the log of ``identify``'s experiment run in
   MuJoCo (the 1 s multisine), with the true, the calibrated and the nominal gripper model (``from_log``).
3. **Control** in MuJoCo: vss-ao-online, online from t = 0 for 1 s, on the 4 corners and the centre of the
   box, with the nominal gripper as plant and model (``nominal``), and on the perturbed plant with the true
   (``oracle``), the calibrated and the nominal (``fallback``) model.

Usage: ``python examples/mujoco_calibration_study.py [--seeds 20]`` (about 15 CPU-minutes).
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
import calib_reference as ref
from gripforce.calibration import calibrate
from gripforce.calibration.excitation import calibration_excitation
from gripforce.cosim.batch import simulate_batch_on
from gripforce.cosim.mujoco import MujocoPlant, simulate_mujoco
from gripforce.cosim.plantspec import PlantSpec
from gripforce.identify import from_log, identify
from gripforce.logs import Log
from gripforce.metrics import METRIC_NAMES
from gripforce.params import HARD, KNOWN_BOX, Gripper, Workpiece
from gripforce.simulate import Protocol, Scenario, Sensor

TS, NOISE, ENC, PAD = 1e-4, 0.01, 1e-6, 1e-3
PRE = 3000  # 0.3 s held at the first level before the log starts: MuJoCo starts at rest, at zero force
REFS = (Workpiece(k_w=2000.0, b_w=50.0, m_w=0.5), HARD, Workpiece(k_w=1e4, b_w=100.0, m_w=0.5))
LUMPED = ("M", "B", "K_u", "k_s", "b_s")
ONLINE = Protocol(identification_s=0.0, force_phase_s=1.0, adapt_during_force=True)
CORNERS = [Workpiece(k_w=k, b_w=b) for k in (KNOWN_BOX.k_w_min, KNOWN_BOX.k_w_max)
           for b in (KNOWN_BOX.b_w_min, KNOWN_BOX.b_w_max)] + [Workpiece(k_w=1000.0, b_w=math.sqrt(1e5))]
MUJOCO = PlantSpec(kind="mujoco")
ROUTE = {"block": "block's m_w given", "pad": "m_w + m_pad given"}


def mujoco_log(g: Gripper, w: Workpiece, u: np.ndarray, seed: int, gap_m: float = 0.0) -> tuple[Log, np.ndarray]:
    """``u`` played on MuJoCo's model of ``g`` squeezing ``w`` (or ``gap_m`` away), after PRE samples at ``u[0]``.

    Returns the log of the played part (``to_log()``, cut) and the true finger position over it.
    """
    exc = np.concatenate([np.full(PRE, u[0]), u])
    sc = Scenario(gripper=g, workpiece=w, controller="sta", sensor=Sensor(noise_std_N=NOISE, seed=seed),
                  protocol=Protocol(identification_s=exc.size * TS, force_phase_s=0.0, excitation="none"))
    res = simulate_mujoco(scenario=sc, plant=MujocoPlant.from_params(g, w, gap_m=gap_m), excitation=exc)
    if res.termination != "completed":
        raise RuntimeError(f"the MuJoCo log ended {res.termination}")
    log = res.to_log()
    return (Log.from_samples(u_V=log.u_V[PRE:], force_N=log.force_N[PRE:], sample_period_s=TS),
            res.signals["x_r_m"][PRE:])


def calibrations(g: Gripper, w: Workpiece, rng: np.random.Generator, i: int) -> dict[str, object]:
    u, _ = calibration_excitation(TS, 2.0)
    uf, _ = calibration_excitation(TS, 2.0, experiment="free")
    clog, _ = mujoco_log(g, w, u, 100 + i)
    _, x = mujoco_log(g, w, uf, 200 + i, gap_m=0.5)
    flog = Log.from_samples(u_V=uf, force_N=np.zeros(uf.size), position_m=x + ENC * rng.standard_normal(x.size),
                            sample_period_s=TS)
    nominal = Gripper()
    with_pad = Workpiece(k_w=w.k_w, b_w=w.b_w, m_w=w.m_w + PAD)
    return {"block's m_w given": calibrate([clog], reference=w, gripper=nominal),
            "m_w + m_pad given": calibrate([clog], reference=with_pad, gripper=nominal),
            "encoder, no reference": calibrate([clog], free_logs=[flog], gripper=nominal)}


def identification(g: Gripper, model: dict[str, Gripper], w: Workpiece, seed: int) -> dict[str, tuple]:
    """(k_w error, b_w error, k_w z, b_w z, bit-equal to the loop's estimate) per gripper model."""
    sc = Scenario(gripper=g, workpiece=w, estimator="physical", sensor=Sensor(noise_std_N=NOISE, seed=seed))
    out = {}
    for name, mg in model.items():
        run = identify(sc.replace(model_gripper=mg), duration_s=1.0, plant=MUJOCO)
        log = Log.from_samples(u_V=run.signals["u_V"], force_N=run.signals["y_meas_N"], sample_period_s=TS)
        s = from_log(log, gripper=mg)
        same = s.estimate["workpiece"][0].tobytes() == run.workpiece_hat.tobytes()
        ek, eb = s.summary()["k_w"] / w.k_w - 1, s.summary()["b_w"] / w.b_w - 1
        out[name] = (ek, eb, ek * w.k_w / s.workpiece_stderr[2], eb * w.b_w / s.workpiece_stderr[1], same)
    return out


def control(g: Gripper, calibrated: Gripper, case0: int) -> dict[str, np.ndarray]:
    rows = {"nominal": (Gripper(), None), "oracle": (g, None), "calibrated": (g, calibrated),
            "fallback": (g, Gripper())}
    base = Scenario(controller="vss-ao-online", protocol=ONLINE, sensor=Sensor(noise_std_N=NOISE, seed=7))
    cols = [METRIC_NAMES.index("ripple_N"), METRIC_NAMES.index("overshoot_pct")]
    out = {}
    for row, (pg, mg) in rows.items():
        scs = [base.replace(gripper=pg, model_gripper=mg, workpiece=w) for w in CORNERS]
        res = simulate_batch_on(MUJOCO, scs, case_index=case0 + np.arange(len(scs)), seed=15, threads=2)
        if not np.all(res.termination == 0):
            raise RuntimeError(f"{row}: {res.termination_names()}")
        out[row] = res.metrics[:, cols]
    return out


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seeds", type=int, default=20, help="perturbed grippers")
    p.add_argument("--calibrated-with", choices=tuple(ROUTE), default="block",
                   help="the calibration whose model identifies and controls: the block's mass (default) or the "
                        "block's mass plus the pad's given as the reference")
    args = p.parse_args()
    cal_err: dict[str, list] = {}
    ident: dict[str, list] = {}
    ctrl: dict[str, list] = {}
    t0 = time.perf_counter()
    for i in range(args.seeds):
        rng = np.random.default_rng(30_000 + i)
        g = ref.perturbed(rng)
        truth = ref.lumped(g)
        cals = calibrations(g, REFS[i % len(REFS)], rng, i)
        for route, c in cals.items():
            cal_err.setdefault(route, []).append(
                [(c.values[n] / truth[n] - 1, (c.values[n] - truth[n]) / c.stderr[n]) for n in LUMPED])
        calibrated = cals[ROUTE[args.calibrated_with]].gripper
        k = math.exp(rng.uniform(math.log(1.2 * KNOWN_BOX.k_w_min), math.log(0.8 * KNOWN_BOX.k_w_max)))
        b = math.exp(rng.uniform(math.log(1.2 * KNOWN_BOX.b_w_min), math.log(0.8 * KNOWN_BOX.b_w_max)))
        for name, r in identification(g, {"true": g, "calibrated": calibrated, "nominal": Gripper()},
                                      Workpiece(k_w=k, b_w=b), 300 + i).items():
            ident.setdefault(name, []).append(r)
        for row, m in control(g, calibrated, len(CORNERS) * i).items():
            ctrl.setdefault(row, []).append(m)
        print(f"gripper {i} done at {time.perf_counter() - t0:.0f} s", file=sys.stderr, flush=True)
    report(cal_err, ident, ctrl, args.seeds)


def report(cal_err: dict[str, list], ident: dict[str, list], ctrl: dict[str, list], seeds: int) -> None:
    print(f"\n### Calibration from MuJoCo logs ({seeds} grippers, 2 s, 0.01 N)\n")
    print("| route | " + " | ".join(f"{n}: max error, max abs z" for n in LUMPED) + " | estimates within 1 % and 3 "
          "standard errors |")
    print("|---|" + "---|" * (len(LUMPED) + 1))
    for route, rows in cal_err.items():
        a = np.array(rows)  # (seeds, 5, 2)
        ok = np.sum((np.abs(a[:, :, 0]) < 0.01) & (np.abs(a[:, :, 1]) < 3))
        print(f"| {route} | " + " | ".join(f"{100 * np.max(np.abs(a[:, j, 0])):.3f} %, {np.max(np.abs(a[:, j, 1])):.1f}"
                                          for j in range(len(LUMPED))) + f" | {ok}/{a.shape[0] * a.shape[1]} |")
    print(f"\n### Identification from a MuJoCo log ({seeds} workpieces inside the box, 1 s multisine)\n")
    print("| gripper model | max abs k_w error | max abs b_w error | within 3 standard errors (k_w, b_w) | "
          "from_log = the loop's estimate, bit for bit |")
    print("|---|---|---|---|---|")
    for name, rows in ident.items():
        a = np.array([r[:4] for r in rows])
        same = sum(r[4] for r in rows)
        print(f"| {name} | {100 * np.max(np.abs(a[:, 0])):.3f} % | {100 * np.max(np.abs(a[:, 1])):.3f} % | "
              f"{int(np.sum(np.abs(a[:, 2]) < 3))}/{seeds}, {int(np.sum(np.abs(a[:, 3]) < 3))}/{seeds} | "
              f"{same}/{seeds} |")
    n = seeds * len(CORNERS)
    print(f"\n### Control in MuJoCo: vss-ao-online, online, box corners and centre ({n} cases)\n")
    print("| model | worst ripple [mN] | median ripple [mN] | worst overshoot [%] | median overshoot [%] |")
    print("|---|---|---|---|---|")
    arr = {row: np.array(v) for row, v in ctrl.items()}  # (seeds, 5, 2)
    for row, a in arr.items():
        print(f"| {row} | {1e3 * a[:, :, 0].max():.2f} | {1e3 * np.median(a[:, :, 0]):.2f} | {a[:, :, 1].max():.4f} | "
              f"{np.median(a[:, :, 1]):.4f} |")
    for row in ("calibrated", "fallback"):
        q = arr[row] / arr["oracle"]
        print(f"- {row} / oracle, case by case: ripple max {q[:, :, 0].max():.3f} (within 10 % in "
              f"{int(np.sum(q[:, :, 0] <= 1.1))}/{n}), overshoot max {q[:, :, 1].max():.3f} (within 10 % in "
              f"{int(np.sum(q[:, :, 1] <= 1.1))}/{n})")


if __name__ == "__main__":
    main()
