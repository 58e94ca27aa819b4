"""Beyond the model (issue #14 item 4): every controller on what MuJoCo has and gripforce's plant lacks.

Each condition adds one piece of MuJoCo physics to the faithful model of docs/mujoco.md (``MujocoOptions``):
a soft contact whose impedance rises with the penetration (``solimp``), a heavier pad, dry friction on the rack
(``frictionloss``), rotor inertia the lumped M does not know (``armature``), and a flat pad on a tilted,
frictional face (box-box contact at an edge); the last condition has them all. The controllers keep their
defaults and the nominal gripper model: nothing is tuned to MuJoCo.

Every (condition, controller) runs the same 20 Monte Carlo cases through ``gripforce.sweep.sweep`` with
``plant=PlantSpec(kind="mujoco", ...)``: workpieces log-uniform over the known box and 0.01 N of sensor noise,
each case's workpiece and noise stream drawn from ``(seed, case)`` only (common random numbers: every
condition and controller meets the same cases). The reference protocol: 1 s identification, then a 10 N step
for 1 s. The exact engine runs the same cases as the first column. Prints the Markdown tables of
docs/mujoco.md, and first the static stiffness of the soft contact.

Usage: ``python examples/mujoco_beyond_study.py [--seeds 20] [--work DIR]`` (about 20 CPU-minutes; the sweeps
are resumable: run it again with the same ``--work`` to continue or to print the tables again).
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np

from gripforce.controllers import CONTROLLERS
from gripforce.cosim.mjcf import MujocoOptions
from gripforce.cosim.plantspec import PlantSpec
from gripforce.params import Gripper, Workpiece
from gripforce.simulate import Scenario, Sensor
from gripforce.sweep import sweep

SEED = 14
BASE = Scenario(sensor=Sensor(noise_std_N=0.01, seed=7))
M = Gripper().M
# RK4 at 2e-5 s instead of the default 1e-5 s: half the cost, and 5.7 uN from the pad model (docs/mujoco.md,
# "Convergence as the substep shrinks"), three orders below every effect studied here.
H = 2e-5
SOFT_CONTACT = dict(contact_timeconst_substeps=75.0, contact_impedance=0.99,
                    contact_impedance_touch_ratio=0.9 / 0.99, contact_width_m=5e-4)
GEOMETRY = dict(pad_geometry="box", contact_tilt_deg=2.0, contact_friction=1.0)
CONDITIONS: dict[str, MujocoOptions | None] = {
    "exact engine": None,
    "MuJoCo, faithful": MujocoOptions(substep_s=H),
    "soft contact (solimp)": MujocoOptions(substep_s=H, **SOFT_CONTACT),
    "pad 10 g": MujocoOptions(substep_s=H, pad_mass_kg=0.01),
    "friction 0.5 N": MujocoOptions(substep_s=H, rack_frictionloss_N=0.5),
    "armature +10 % M": MujocoOptions(substep_s=H, rack_armature_kg=0.1 * M),
    "flat pad, 2° tilt, μ = 1": MujocoOptions(substep_s=H, **GEOMETRY),
    "all of them": MujocoOptions(substep_s=H, **SOFT_CONTACT, **GEOMETRY, pad_mass_kg=0.01,
                                 rack_frictionloss_N=0.5, rack_armature_kg=0.1 * M),
}
SHORT = {"exact engine": "exact", "MuJoCo, faithful": "faithful", "soft contact (solimp)": "solimp",
         "pad 10 g": "pad", "friction 0.5 N": "friction", "armature +10 % M": "armature",
         "flat pad, 2° tilt, μ = 1": "geometry", "all of them": "all"}


def soft_contact_stiffness() -> None:
    """Force over penetration of the soft contact at rest (open loop, 1 s of a held voltage)."""
    from gripforce.cosim.mujoco import MujocoPlant

    wp = Workpiece(k_w=1234.0, b_w=345.0)
    K_u = Gripper().K_u
    print("\n### The soft contact at rest (open loop, 1 s held, (k_w, b_w) = (1234, 345))\n")
    print("| contact | force [N] | penetration [mm] | secant stiffness [N/m] | contacts |")
    print("|---|---|---|---|---|")
    for name, opts in (("soft, sphere pad", CONDITIONS["soft contact (solimp)"]),
                       ("soft, flat pad on 2° tilt", MujocoOptions(substep_s=H, **SOFT_CONTACT, **GEOMETRY)),
                       ("faithful (stiff)", CONDITIONS["MuJoCo, faithful"])):
        for force in (1.0, 5.0, 10.0, 20.0):
            p = MujocoPlant.from_params(workpiece=wp, options=opts)
            tr = p.run_open_loop(np.full(10_000, force / K_u), 1e-4)
            f, pen = tr["y_N"][-1], -tr["pad_gap_m"][-1]
            print(f"| {name} | {f:.3f} | {1e3 * pen:.4f} | {f / pen:.3g} | {p.data.ncon} |")


def run(work: Path, seeds: int) -> dict[str, object]:
    frames = {}
    for name, opts in CONDITIONS.items():
        plant = None if opts is None else PlantSpec(kind="mujoco", options=opts)
        out = work / SHORT[name]
        res = sweep(BASE, controllers=CONTROLLERS, monte_carlo=seeds, seed=SEED, plant=plant, out=out,
                    resume=(out / "manifest.json").exists(), progress=False)
        frames[name] = res.to_dataframe()
        t = res.manifest["timing"]
        print(f"{name}: {len(frames[name])} cases, ran {t['cases_run']} in {t['simulate_s']:.0f} s", flush=True)
    return frames


def _worst(x: np.ndarray, scale: float) -> str:
    if np.all(np.isnan(x)):
        return "n/a"
    w = np.nanmax(x) * scale
    nan = int(np.sum(np.isnan(x)))
    return f"{w:.3g}" + (f" ({nan} n.s.)" if nan else "")


def tables(frames: dict[str, object], seeds: int) -> None:
    names = list(CONDITIONS)
    head = "| controller | " + " | ".join(names) + " |\n|---|" + "---|" * len(names)
    metrics = (("overshoot_pct", 1.0, "Worst overshoot [%]"), ("ripple_N", 1e3, "Worst ripple p-p [mN]"),
               ("steady_state_error_N", 1e3, "Worst |steady-state error| [mN]"),
               ("settling_time_s", 1.0, "Worst 2 % settling time [s] (n.s.: not settled in the window)"),
               ("u_hf_rms_V", 1.0, "Worst RMS of u above 50 Hz [V]"))
    for col, scale, title in metrics:
        print(f"\n### {title}, over {seeds} cases\n")
        print(head)
        for c in CONTROLLERS:
            cells = []
            for n in names:
                df = frames[n]
                d = df[df["controller"] == c]
                done = d["termination"] == "completed"
                x = np.abs(d[col].to_numpy(float)) if col == "steady_state_error_N" else d[col].to_numpy(float)
                x = np.where(done.to_numpy(), x, math.inf)  # a run that did not complete is the worst case
                cell = _worst(x, scale) if done.all() else f"{int((~done).sum())} failed"
                cells.append(cell)
            print(f"| {c} | " + " | ".join(cells) + " |")
    print("\nTerminations other than completed:")
    for n in names:
        df = frames[n]
        bad = df[df["termination"] != "completed"]
        if len(bad):
            print(f"- {n}: " + ", ".join(f"{r.controller} {r.termination} (k_w {r['workpiece.k_w']:.0f}, "
                                          f"b_w {r['workpiece.b_w']:.0f})" for _, r in bad.iterrows()))


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seeds", type=int, default=20, help="Monte Carlo cases per condition and controller")
    p.add_argument("--work", type=Path, default=Path("out/mujoco_beyond"), help="sweep output directories")
    args = p.parse_args()
    soft_contact_stiffness()
    frames = run(args.work, args.seeds)
    tables(frames, args.seeds)


if __name__ == "__main__":
    main()
