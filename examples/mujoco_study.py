"""The figures of docs/mujoco.md (issue #14): MuJoCo against the exact engine, the naive mapping, the gap.

Prints Markdown tables:

1. convergence of the open-loop 1 V step on (k_w, b_w) = (1234, 345) as the substep shrinks, for each
   integrator, against the exact plant and against the exact plant of the pad model (m_w + m_pad);
2. the pad mass;
3. the closed loop of every controller on the soft and hard workpieces (and ramp and trapezoid references),
   MuJoCo against the exact engine;
4. the naive mapping (the sensor as MuJoCo's contact, ``solref = "-k_s -b_s"``);
5. the approach through a gap under a constant voltage: the contact time against scipy's ``solve_ivp`` with
   event location, and the impact peak.

Usage: ``python examples/mujoco_study.py [--quick]`` (needs ``pip install gripforce[mujoco]``).
"""

from __future__ import annotations

import argparse
import time
from concurrent.futures import ThreadPoolExecutor

import numpy as np
from scipy.integrate import solve_ivp

from gripforce.controllers import CONTROLLERS
from gripforce.cosim.mjcf import MujocoOptions
from gripforce.cosim.mujoco import MujocoPlant, simulate_mujoco
from gripforce.params import HARD, SOFT, Gripper, Workpiece
from gripforce.plant import Plant
from gripforce.simulate import Protocol, Scenario, simulate

TS = 1e-4
STEP_WP = Workpiece(k_w=1234.0, b_w=345.0)


def exact_step(wp: Workpiece, n: int, u: float = 1.0) -> np.ndarray:
    """The exact engine's sampled force under a held ``u`` [V] (the ZOH plant of spec §2)."""
    Ad, Bd = Plant(workpiece=wp).discretize(TS)
    C = Plant(workpiece=wp).C
    x = np.zeros(4)
    y = np.empty(n)
    for k in range(n):
        y[k] = C @ x
        x = Ad @ x + Bd * u
    return y


def with_pad(wp: Workpiece, pad_kg: float) -> Workpiece:
    """The pad model: a pad riding on the workpiece adds its mass to m_w (docs/mujoco.md)."""
    return Workpiece(m_w=wp.m_w + pad_kg, k_w=wp.k_w, b_w=wp.b_w)


def convergence(quick: bool) -> None:
    n = int(1.0 / TS)
    y_spec = exact_step(STEP_WP, n)
    y_pad = exact_step(with_pad(STEP_WP, 1e-3), n)
    print("\n### Convergence: 1 V step on (k_w, b_w) = (1234, 345), 1 s\n")
    print("| integrator | contact impedance d | substep [s] | max err vs exact engine [mN] | "
          "max err vs pad model [mN] | CPU time per co-simulated s [s] |")
    print("|---|---|---|---|---|---|")
    subs = (2e-5, 1e-5, 5e-6) if quick else (2e-5, 1e-5, 5e-6, 2e-6, 1e-6)
    rows = [("RK4", 0.9999, h) for h in subs] + [("Euler", 0.9, h) for h in subs]
    rows += [("Euler", 0.9999, h) for h in (2e-5, 1e-5, 5e-6)]
    for integ, d, h in rows:
        opts = MujocoOptions(substep_s=h, integrator=integ, contact_impedance=d)
        plant = MujocoPlant.from_params(workpiece=STEP_WP, options=opts)
        t0 = time.thread_time()
        y = plant.run_open_loop(np.ones(n), TS)["y_N"]
        dt = time.thread_time() - t0
        e1 = 1e3 * np.max(np.abs(y - y_spec))
        e2 = 1e3 * np.max(np.abs(y - y_pad))
        print(f"| {integ} | {d:g} | {h:g} | {e1:.4f} | {e2:.4f} | {dt:.2f} |")


def pad_mass() -> None:
    n = int(1.0 / TS)
    y_spec = exact_step(STEP_WP, n)
    print("\n### Pad mass (RK4, substep 1e-5 s; same step)\n")
    print("| pad mass [g] | max err vs exact engine [mN] | max err vs pad model [mN] |")
    print("|---|---|---|")
    for pad in (1e-4, 1e-3, 1e-2):
        plant = MujocoPlant.from_params(workpiece=STEP_WP, options=MujocoOptions(pad_mass_kg=pad))
        y = plant.run_open_loop(np.ones(n), TS)["y_N"]
        y_pad = exact_step(with_pad(STEP_WP, pad), n)
        print(f"| {1e3 * pad:g} | {1e3 * np.max(np.abs(y - y_spec)):.4f} | {1e3 * np.max(np.abs(y - y_pad)):.4f} |")


def _compare(sc: Scenario, options: MujocoOptions | None = None) -> dict[str, float | str]:
    ex = simulate(scenario=sc)
    pad = simulate(scenario=sc.replace(workpiece=with_pad(sc.workpiece, 1e-3)))
    mj = simulate_mujoco(scenario=sc, options=options)
    d = mj.signals["y_true_N"] - ex.signals["y_true_N"]
    out: dict[str, float | str] = {"term": mj.termination, "rms_mN": 1e3 * float(np.sqrt(np.mean(d**2))),
                                   "max_mN": 1e3 * float(np.max(np.abs(d))),
                                   "pad_mN": 1e3 * float(np.max(np.abs(mj.signals["y_true_N"]
                                                                       - pad.signals["y_true_N"])))}
    for key in ("overshoot_pct", "ripple_N", "settling_time_s"):
        out[f"{key}_mj"] = mj.metrics[key]
        out[f"{key}_ex"] = ex.metrics[key]
    for key in ("k_w", "b_w"):
        a, b = mj.identified[key], ex.identified[key]
        out[f"{key}_rel"] = abs(a / b - 1) if a is not None and b is not None else float("nan")
    return out


def closed_loop(quick: bool) -> None:
    cases = [(c, wp, "step") for c in CONTROLLERS for wp in ((SOFT,) if quick else (SOFT, HARD))]
    cases += [("sta", HARD, "ramp"), ("vss-ao", SOFT, "trapezoid"), ("vss-ao-online", HARD, "trapezoid"),
              ("vss-ao", STEP_WP, "step")]
    scs = [Scenario(controller=c, workpiece=wp, protocol=Protocol(reference=ref)) for c, wp, ref in cases]
    with ThreadPoolExecutor(2) as pool:  # the compiled loops release the GIL
        rows = list(pool.map(_compare, scs))
    print("\n### Closed loop, reference protocol (1 s identification, 1 s force phase), MuJoCo vs exact engine\n")
    print("| controller | workpiece | reference | RMS diff [mN] | max diff [mN] | max diff to pad model [mN] | "
          "overshoot % MuJoCo / exact | ripple [mN] MuJoCo / exact | identified k_w, b_w rel. diff |")
    print("|---|---|---|---|---|---|---|---|---|")
    for (c, wp, ref), r in zip(cases, rows, strict=True):
        wname = {SOFT: "soft", HARD: "hard"}.get(wp, f"({wp.k_w:g}, {wp.b_w:g})")
        ident = "" if np.isnan(r["k_w_rel"]) else f"{100 * r['k_w_rel']:.1e} %, {100 * r['b_w_rel']:.1e} %"
        print(f"| {c} | {wname} | {ref} | {r['rms_mN']:.3f} | {r['max_mN']:.3f} | {r['pad_mN']:.2g} | "
              f"{r['overshoot_pct_mj']:.4f} / {r['overshoot_pct_ex']:.4f} | "
              f"{1e3 * r['ripple_N_mj']:.3f} / {1e3 * r['ripple_N_ex']:.3f} | {ident} |")


def naive() -> None:
    n = int(1.0 / TS)
    y_spec = exact_step(STEP_WP, n)
    nv = MujocoOptions(mapping="naive")
    y = MujocoPlant.from_params(workpiece=STEP_WP, options=nv).run_open_loop(np.ones(n), TS)["y_N"]
    print("\n### The naive mapping (sensor = MuJoCo contact, solref = \"-k_s -b_s\")\n")
    print(f"Open loop, 1 V step on (1234, 345): max error {1e3 * np.max(np.abs(y - y_spec)):.1f} mN, final force "
          f"{y[-1]:.4f} N against {y_spec[-1]:.4f} N.\n")
    k_s = Gripper().k_s
    for u in (0.2, 1.0, 3.0):  # static stiffness of the naive contact: force over penetration after 3 s at rest
        tr = MujocoPlant.from_params(workpiece=STEP_WP, options=nv).run_open_loop(np.full(int(3.0 / TS), u), TS)
        pen = tr["x_r_m"][-1] - tr["x_w_m"][-1]
        print(f"- static stiffness at {tr['y_N'][-1]:.2f} N: {tr['y_N'][-1] / pen / k_s:.3f} k_s")
    print()
    print("| controller | workpiece | overshoot % naive / faithful / exact | ripple [mN] naive / faithful / exact | "
          "max diff to exact [mN] naive / faithful |")
    print("|---|---|---|---|---|")
    for c, wp in (("sta", SOFT), ("sta", HARD), ("vss-ao", SOFT), ("pi", SOFT)):
        sc = Scenario(controller=c, workpiece=wp)
        ex = simulate(scenario=sc)
        nr = simulate_mujoco(scenario=sc, options=nv)
        fr = simulate_mujoco(scenario=sc)
        dn = np.nanmax(np.abs(nr.signals["y_true_N"] - ex.signals["y_true_N"]))
        df = np.nanmax(np.abs(fr.signals["y_true_N"] - ex.signals["y_true_N"]))
        m = [r.metrics for r in (nr, fr, ex)]
        print(f"| {c} ({nr.termination}) | {'soft' if wp == SOFT else 'hard'} | "
              f"{m[0]['overshoot_pct']:.3f} / {m[1]['overshoot_pct']:.4f} / {m[2]['overshoot_pct']:.4f} | "
              f"{1e3 * m[0]['ripple_N']:.2f} / {1e3 * m[1]['ripple_N']:.3f} / {1e3 * m[2]['ripple_N']:.3f} | "
              f"{1e3 * dn:.1f} / {1e3 * df:.2f} |")


def free_contact_time(g: Gripper, pad_kg: float, u: float, gap: float) -> float:
    """The touch instant of the free finger and pad, by ``solve_ivp`` with event location (rtol 1e-12)."""
    M, B, F = g.M, g.B, g.K_u * u

    def rhs(t: float, x: np.ndarray) -> list[float]:
        _, s, vr, vs = x  # finger; pad displacement relative to the finger (the sensor joint)
        f_s = -g.k_s * s - g.b_s * vs  # the sensor joint's force on the pad
        # Finger and pad: M a_r = F - B v_r - f_s; m_p (a_r + a_s) = f_s.
        ar = (F - B * vr - f_s) / M
        return [vr, vs, ar, f_s / pad_kg - ar]

    def touch(t: float, x: np.ndarray) -> float:
        return x[0] + x[1] - gap

    touch.terminal = True  # type: ignore[attr-defined]
    sol = solve_ivp(rhs, (0.0, 10.0), [0.0, 0.0, 0.0, 0.0], method="Radau", rtol=1e-12, atol=1e-15, events=touch)
    return float(sol.t_events[0][0])


def gap_study() -> None:
    print("\n### Approach through a gap, constant voltage, open loop (RK4, substep 1e-5 s, Ts = 1e-4 s)\n")
    print("The contact time is the pad-workpiece touch in MuJoCo's trajectory; the reference is scipy's "
          "`solve_ivp` (Radau, rtol 1e-12) with event location on the free finger and pad. The impact peak is the "
          "first local maximum of the sampled force after contact (none: the force rises monotonically).\n")
    print("| workpiece | gap [mm] | u [V] | contact time MuJoCo [s] | solve_ivp [s] | diff [s] | "
          "first sample in contact | its force [N] | impact peak [N] at [s] | force at 0.5 s [N] |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    g = Gripper()
    for wname, wp in (("soft", SOFT), ("hard", HARD)):
        for gap in (2e-3, 5e-3):
            for u in (1.0, 2.4):
                plant = MujocoPlant.from_params(workpiece=wp, gap_m=gap)
                tr = plant.run_open_loop(np.full(int(0.5 / TS) + 1, u), TS)
                tc = tr.contact_time_s
                ref = free_contact_time(g, 1e-3, u, gap)
                y = tr["y_N"]
                kc = int(np.ceil(tc / TS - 1e-9))
                falls = np.nonzero(np.diff(y[kc:]) < 0)[0]
                peak = f"{y[kc + falls[0]]:.4f} at {(kc + falls[0]) * TS:.4f}" if falls.size else "none"
                print(f"| {wname} | {1e3 * gap:g} | {u:g} | {tc:.9f} | {ref:.9f} | {tc - ref:.1e} | {kc} | "
                      f"{y[kc]:.4f} | {peak} | {y[-1]:.4f} |")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer substeps and workpieces")
    args = ap.parse_args()
    convergence(args.quick)
    pad_mass()
    closed_loop(args.quick)
    naive()
    gap_study()


if __name__ == "__main__":
    main()
