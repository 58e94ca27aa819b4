"""Does calibration restore the controller? (issue #15, "It restores the controller"; docs/calibration.md)

For each of ``--seeds`` grippers with k_s, b_s, m_r, b_r, J_m, R_a and k_t scaled by U(0.7, 1.3):

1. a 2 s calibration log on a reference block (the recommended PRBS, 0.01 N noise) is simulated by the
   independent scipy model of tests/calib_reference.py, and ``calibrate`` fits the gripper from it, starting
   from the nominal (reference) gripper, as a user would;
2. vss-ao-online closes the loop on the perturbed plant over a 6 x 6 log grid of the known box, online from
   t = 0 (the protocol of docs/beyond-the-paper.md), with 0.01 N noise, with four models:
   ``nominal`` (plant and model the reference gripper: the values to restore), ``oracle`` (the perturbed
   plant with its true model), ``calibrated`` (the perturbed plant with the calibrated model) and
   ``fallback`` (the perturbed plant with the nominal model: no calibration).

Case ``(gripper i, workpiece j)`` draws the noise stream of case ``36 i + j`` in every row (common random
numbers), so rows differ only by plant and model. Prints the table of docs/calibration.md.

Usage: ``python examples/calibration_restore_study.py [--seeds 20]``
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
import calib_reference as ref
from gripforce.calibration import calibrate
from gripforce.calibration.excitation import calibration_excitation
from gripforce.logs import Log
from gripforce.metrics import METRIC_NAMES
from gripforce.params import HARD, KNOWN_BOX, Gripper, Workpiece
from gripforce.simulate import Protocol, Scenario, Sensor, simulate_batch

TS, T, NOISE = 1e-4, 2.0, 0.01
REFS = (Workpiece(k_w=2000.0, b_w=50.0, m_w=0.5), HARD, Workpiece(k_w=1e4, b_w=100.0, m_w=0.5))
SEED = 15
ONLINE = Protocol(identification_s=0.0, force_phase_s=1.0, adapt_during_force=True)
BASE = Scenario(controller="vss-ao-online", protocol=ONLINE, sensor=Sensor(noise_std_N=NOISE, seed=7))
GRID = [Workpiece(k_w=float(k), b_w=float(b)) for k in np.geomspace(KNOWN_BOX.k_w_min, KNOWN_BOX.k_w_max, 6)
        for b in np.geomspace(KNOWN_BOX.b_w_min, KNOWN_BOX.b_w_max, 6)]
ROWS = ("nominal", "oracle", "calibrated", "fallback")
UNCERTAIN = ("k_s", "b_s", "m_r", "b_r", "J_m", "R_a", "k_t")
METRICS = (("ripple_N", 1e3, "ripple [mN]"), ("overshoot_pct", 1.0, "overshoot [%]"))


def calibration_log(g: Gripper, w: Workpiece, rng: np.random.Generator) -> Log:
    """The calibration log of gripper ``g`` on block ``w``, from the scipy model (at rest at the first level)."""
    u, _ = calibration_excitation(TS, T)
    A, B, C = ref.contact(g, w)
    y = ref.simulate(A, B, C, u, TS, ref.at_rest(A, B, u[0]))
    return Log.from_samples(u_V=u, force_N=y + NOISE * rng.standard_normal(y.size), sample_period_s=TS)


def models(g: Gripper, calibrated: Gripper) -> dict[str, tuple[Gripper, Gripper | None]]:
    """(plant gripper, model gripper) of each row; None: the model is the plant's."""
    return {"nominal": (Gripper(), None), "oracle": (g, None), "calibrated": (g, calibrated),
            "fallback": (g, Gripper())}


def run(seeds: int) -> tuple[dict[str, np.ndarray], list[Gripper]]:
    out = {r: np.empty((seeds, len(GRID), 2)) for r in ROWS}
    errs: dict[str, float] = {}
    grippers = []
    t0 = time.perf_counter()
    for i in range(seeds):
        rng = np.random.default_rng(20_000 + i)
        g = ref.perturbed(rng)
        grippers.append(g)
        w = REFS[i % len(REFS)]
        cal = calibrate([calibration_log(g, w, rng)], reference=w, gripper=Gripper())
        truth = ref.lumped(g)
        for n in ("M", "B", "K_u", "k_s", "b_s"):
            errs[n] = max(errs.get(n, 0.0), abs(cal.values[n] / truth[n] - 1.0))
        idx = len(GRID) * i + np.arange(len(GRID))
        for row, (plant_g, model_g) in models(g, cal.gripper).items():
            scs = [BASE.replace(gripper=plant_g, model_gripper=model_g, workpiece=wp) for wp in GRID]
            res = simulate_batch(scs, case_index=idx, seed=SEED)
            if not np.all(res.termination == 0):
                raise RuntimeError(f"gripper {i}, {row}: {res.termination_names()}")
            out[row][i] = res.metrics[:, [METRIC_NAMES.index(m) for m, _, _ in METRICS]]
    print(f"{seeds} grippers x {len(GRID)} workpieces x {len(ROWS)} models in {time.perf_counter() - t0:.0f} s; "
          f"calibration errors at most " + ", ".join(f"{n} {100 * e:.3f} %" for n, e in errs.items()))
    return out, grippers


def table(out: dict[str, np.ndarray], grippers: list[Gripper]) -> None:
    seeds = len(grippers)
    n = seeds * len(GRID)
    print("\n| model | worst ripple [mN] | median ripple [mN] | worst overshoot [%] | median overshoot [%] | "
          "cases within 10 % of nominal (ripple / overshoot) |")
    print("|---|---|---|---|---|---|")
    nom = out["nominal"]
    for row in ROWS:
        x = out[row]
        within = [int(np.sum(x[:, :, k] <= 1.1 * nom[:, :, k] + 1e-12)) for k in range(2)]
        print(f"| {row} | {1e3 * x[:, :, 0].max():.2f} | {1e3 * np.median(x[:, :, 0]):.2f} | "
              f"{x[:, :, 1].max():.4f} | {np.median(x[:, :, 1]):.4f} | {within[0]}/{n} / {within[1]}/{n} |")
    for row in ("oracle", "calibrated", "fallback"):
        r = [out[row][:, :, k].max() / nom[:, :, k].max() for k in range(2)]
        print(f"- {row}: worst ripple {r[0]:.3f} x nominal's, worst overshoot {r[1]:.3f} x nominal's")
    for row in ("calibrated", "fallback"):
        q = out[row] / out["oracle"]
        print(f"- {row} / oracle, case by case: ripple max {q[:, :, 0].max():.3f}, median {np.median(q[:, :, 0]):.3f}, "
              f"within 10 % in {int(np.sum(q[:, :, 0] <= 1.1))}/{n}; overshoot max {q[:, :, 1].max():.3f}, "
              f"median {np.median(q[:, :, 1]):.3f}, within 10 % in {int(np.sum(q[:, :, 1] <= 1.1))}/{n}")
    i, j = np.unravel_index(np.argmax(out["oracle"][:, :, 0]), out["oracle"].shape[:2])
    g0, g = Gripper(), grippers[i]
    f = ", ".join(f"{k} x{getattr(g, k) / getattr(g0, k):.2f}" for k in UNCERTAIN)
    print(f"- the oracle's worst ripple: gripper {i} ({f}) on (k_w, b_w) = ({GRID[j].k_w:.0f}, {GRID[j].b_w:.0f})")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seeds", type=int, default=20, help="perturbed grippers (and noise seeds)")
    args = p.parse_args()
    out, grippers = run(args.seeds)
    table(out, grippers)


if __name__ == "__main__":
    main()
