"""The grasp study of docs/grasp.md (issue #13, items 3-4): every controller through the whole grasp.

The realistic gripper (L_a = 0.24 mH, i_max = 5 A, a 2048-count encoder), 0.01 N of sensor noise, target 10 N:

1. ``worst``: every controller over the known box (a 3 x 3 log grid plus ``--mc`` log-uniform Monte Carlo
   workpieces), gaps 0, 2, 5 and 10 mm and 5.01-5.09 mm (the touch's phase in the sample period, in steps of
   0.1 ms at Ts = 1e-3 s), approach at 0.1 m/s, ``--seeds`` noise seeds per point, at Ts = 1e-4 s and 1e-3 s;
   worst cases over everything and the item-4 targets (band within 0.35 s, impact peak <= 10.2 N,
   at Ts = 1e-3 s <= 10.5 N, no contact loss in the hold, no false contact, current within i_max);
2. ``speed``: approach speed against impact peak and grasp time (gap 5 mm, the box corners and the soft and hard
   workpieces, ``--seeds`` seeds), the figure ``docs/img/grasp_speed.png``;
3. ``ablation``: the hand-over (``brake`` against ``direct``) for every controller, and vss-ao's identification
   phase at contact (``identification = on`` against ``off``) and its two changes for the grasp (the regression
   through the armature lag, the identification after the filters' start-up), on the corners, gaps 2-10 mm;
   the contact rule's jump (``contact_jump_N`` at its default against off) for every controller at Ts = 1e-3 s
   on the ``worst`` set.

Writes ``<out>/grasp_study.json`` and prints the markdown tables that docs/grasp.md quotes.

Usage: ``python examples/grasp_study.py [--seeds 20] [--mc 20] [--out docs] [--quick]``
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import time
from pathlib import Path
from typing import Any

import numpy as np

from gripforce import registry
from gripforce.estimators import PhysicalConfig
from gripforce.params import HARD, KNOWN_BOX, SOFT, Gripper, Workpiece
from gripforce.sim.grasp_engine import GRASP_METRICS
from gripforce.sim.supervisor import runs_identification
from gripforce.simulate import Grasp, Scenario, Sensor, SimulationConfig, simulate_batch

GRIPPER = Gripper(L_a=0.24e-3, i_max=5.0, counts_per_rev=2048)
F = 10.0
GAPS = (0.0, 0.002, 0.005, 0.01)
# The touch's phase in the sample period sets how far the force climbs before the first sample that sees it: at
# 0.1 m/s, 0.01 mm of gap is 0.1 ms, so 5.01-5.09 mm step the touch through one 1 ms period.
PHASE_GAPS = tuple(0.005 + 1e-5 * j for j in range(1, 10))
BOX_GAPS = GAPS + PHASE_GAPS
JUMP_OFF = 1e12  # contact_jump_N that no force reaches: the consecutive-samples rule alone (the former rule)
SPEEDS = (0.01, 0.02, 0.05, 0.1, 0.2, 0.3)
TARGET_T = 0.35
TARGET_PEAK = {1e-4: 10.2, 1e-3: 10.5}
_IDX = {m: i for i, m in enumerate(GRASP_METRICS)}


def box_workpieces(n_mc: int, seed: int = 0) -> list[Workpiece]:
    """A 3 x 3 log grid of the known box plus ``n_mc`` log-uniform draws (m_w = 0.1 kg)."""
    b = KNOWN_BOX
    ks = np.geomspace(b.k_w_min, b.k_w_max, 3)
    bs = np.geomspace(b.b_w_min, b.b_w_max, 3)
    out = [Workpiece(m_w=0.1, k_w=float(k), b_w=float(c)) for k in ks for c in bs]
    rng = np.random.default_rng(seed)
    for _ in range(n_mc):
        k = float(np.exp(rng.uniform(np.log(b.k_w_min), np.log(b.k_w_max))))
        c = float(np.exp(rng.uniform(np.log(b.b_w_min), np.log(b.b_w_max))))
        out.append(Workpiece(m_w=0.1, k_w=k, b_w=c))
    return out


def corners() -> list[Workpiece]:
    b = KNOWN_BOX
    return [SOFT, HARD] + [Workpiece(m_w=0.1, k_w=k, b_w=c) for k in (b.k_w_min, b.k_w_max)
                           for c in (b.b_w_min, b.b_w_max)]


def run(controller: str, Ts: float, wps: list[Workpiece], gaps: tuple[float, ...], speeds: tuple[float, ...],
        seeds: int, duration: float, estimator_config: Any = None, **grasp: Any) -> dict[str, np.ndarray]:
    """One batch: every workpiece x gap x speed x seed. Returns the grasp metrics, termination and case keys.

    ``duration`` [s] is that of a grasp without an identification phase; a controller that runs one (vss-ao) gets
    ``identify_s`` more, so that every controller has the same time for force control, hold and release.
    """
    g = Grasp(**grasp)
    if runs_identification(g, controller):
        duration += g.identify_s
    scs, keys = [], []
    for iw, w in enumerate(wps):
        for gap in gaps:
            for v in speeds:
                for s in range(seeds):
                    gr = Grasp(gap_m=gap, approach_speed_m_per_s=v, duration_s=duration, **grasp)
                    scs.append(Scenario(controller=controller, workpiece=w, gripper=GRIPPER,
                                        sensor=Sensor(noise_std_N=0.01, seed=s),
                                        simulation=SimulationConfig(sample_period_s=Ts), grasp=gr,
                                        estimator_config=estimator_config))
                    keys.append((iw, gap, v, s))
    r = simulate_batch(scs, seed=0, case_index=np.arange(len(scs)))
    return {"grasp": r.grasp, "term": r.termination, "keys": np.array(keys, dtype=float),
            "overshoot": r.metrics[:, 0]}


def worst(res: dict[str, np.ndarray], Ts: float) -> dict[str, Any]:
    """Worst cases of a batch, and the item-4 targets (a missing value counts as a miss)."""
    g = res["grasp"]
    done = res["term"] == 0
    col = {m: g[:, i] for m, i in _IDX.items()}
    t_grasp = np.where(np.isfinite(col["grasp_time_s"]), col["grasp_time_s"], np.inf)
    peak = np.where(np.isfinite(col["impact_peak_N"]), col["impact_peak_N"], np.inf)
    out = {
        "cases": int(len(done)), "completed": int(done.sum()),
        "grasp_time_max_s": float(t_grasp.max()), "grasp_in_band_by_0.35s": int((t_grasp <= TARGET_T).sum()),
        "grasp_in_band": int(np.isfinite(t_grasp).sum()),
        "impact_peak_max_N": float(peak.max()), "peak_ok": int((peak <= TARGET_PEAK[Ts]).sum()),
        "contact_losses_max": float(np.nanmax(col["contact_losses"])),
        "false_contacts_max": float(np.nanmax(col["false_contacts"])),
        "peak_current_max_A": float(np.nanmax(col["peak_current_A"])),
        "min_force_N": float(np.nanmin(col["min_force_N"])),
        "release_lost": int(np.isfinite(col["release_time_s"]).sum()),
    }
    i = int(np.argmax(t_grasp))
    out["worst_grasp_case"] = {"workpiece": int(res["keys"][i, 0]), "gap_m": float(res["keys"][i, 1]),
                               "seed": int(res["keys"][i, 3])}
    i = int(np.argmax(peak))
    out["worst_peak_case"] = {"workpiece": int(res["keys"][i, 0]), "gap_m": float(res["keys"][i, 1]),
                              "seed": int(res["keys"][i, 3]),
                              "contact_delay_s": float(col["contact_delay_s"][i])}
    out["contact_delay_max_s"] = float(np.nanmax(col["contact_delay_s"]))
    return out


def _fmt(v: float) -> str:
    return "n/a" if not np.isfinite(v) else f"{v:.4g}"


def table_worst(rows: dict[str, dict[float, dict[str, Any]]], wps: list[Workpiece]) -> str:
    lines = ["| controller | Ts [s] | completed | in band by 0.35 s | in band before the release "
             "| worst grasp time [s] | impact peak max [N] "
             "| peak within target | contact losses max | false contacts max | peak current max [A] "
             "| contact lost in release |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for c, by_ts in rows.items():
        for Ts, w in by_ts.items():
            n = w["cases"]
            wc = w["worst_grasp_case"]
            wp = wps[wc["workpiece"]]
            lines.append(f"| {c} | {Ts:g} | {w['completed']}/{n} | {w['grasp_in_band_by_0.35s']}/{n} "
                         f"| {w['grasp_in_band']}/{n} "
                         f"| {_fmt(w['grasp_time_max_s'])} (k_w {wp.k_w:.0f}, b_w {wp.b_w:.0f}, gap "
                         f"{1e3 * wc['gap_m']:g} mm) | {_fmt(w['impact_peak_max_N'])} "
                         f"| {w['peak_ok']}/{n} (<= {TARGET_PEAK[Ts]:g}) | {w['contact_losses_max']:g} "
                         f"| {w['false_contacts_max']:g} | {_fmt(w['peak_current_max_A'])} "
                         f"| {w['release_lost']}/{n} |")
    return "\n".join(lines)


def table_jump(abl: dict[str, Any], wps: list[Workpiece], controllers: list[str]) -> str:
    """The contact rule's jump, on and off, at Ts = 1e-3 s (the ``ablation`` part)."""
    on = f"contact_jump_N={Grasp().contact_jump_N:g}"
    lines = ["| controller | jump rule | impact peak max [N] (workpiece, gap, seed) | peak <= 10.5 N | detection delay "
             "max [ms] | in band by 0.35 s | contact losses max | false contacts max |",
             "|---|---|---|---|---|---|---|---|"]
    for c in controllers:
        for key, name in ((on, f"on ({on.split('=')[1]} N)"), (f"contact_jump_N={JUMP_OFF:g}", "off")):
            w = abl[f"{c} {key}"]
            n = w["cases"]
            pc = w["worst_peak_case"]
            wp = wps[pc["workpiece"]]
            lines.append(f"| {c} | {name} | {_fmt(w['impact_peak_max_N'])} (k_w {wp.k_w:.0f}, b_w {wp.b_w:.0f}, "
                         f"{1e3 * pc['gap_m']:g} mm, seed {pc['seed']}) | {w['peak_ok']}/{n} "
                         f"| {1e3 * w['contact_delay_max_s']:.3g} | {w['grasp_in_band_by_0.35s']}/{n} "
                         f"| {w['contact_losses_max']:g} | {w['false_contacts_max']:g} |")
    return "\n".join(lines)


def speed_figure(data: dict[str, dict[str, np.ndarray]], seeds: int, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a1, a2) = plt.subplots(1, 2, figsize=(11, 4.2))
    for c, d in data.items():
        v = np.array(SPEEDS)
        a1.plot(v, d["peak_max"], "o-", label=c)
        a2.plot(v, np.where(np.isfinite(d["t_max"]), d["t_max"], np.nan), "o-", label=c)
    a1.axhline(10.2, color="k", ls="--", lw=0.8, label="target 10.2 N")
    a2.axhline(TARGET_T, color="k", ls="--", lw=0.8, label="target 0.35 s")
    a1.set(xlabel="approach speed [m/s]", ylabel="worst impact peak [N]", xscale="log", yscale="log")
    a2.set(xlabel="approach speed [m/s]", ylabel="worst grasp time (2 % band of 10 N) [s]", xscale="log")
    a2.set_title("not drawn: a controller whose worst case never settles in the band", fontsize=8)
    a1.legend(fontsize=7)
    fig.suptitle("Grasp from a 5 mm gap, Ts = 1e-4 s, L_a = 0.24 mH, i_max = 5 A, 0.01 N noise: worst case over "
                 f"6 workpieces (soft, hard, box corners) x {seeds} noise seeds, per controller", fontsize=9)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=150)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=20)
    ap.add_argument("--mc", type=int, default=20, help="Monte Carlo workpieces besides the 3 x 3 grid")
    ap.add_argument("--out", default="docs")
    ap.add_argument("--quick", action="store_true", help="2 seeds, 2 Monte Carlo workpieces (a smoke run)")
    ap.add_argument("--parts", default="worst,speed,ablation")
    a = ap.parse_args()
    if a.quick:
        a.seeds, a.mc = 2, 2
    out = Path(a.out)
    parts = set(a.parts.split(","))
    controllers = registry.names("controller")
    wps = box_workpieces(a.mc)
    result: dict[str, Any] = {"seeds": a.seeds, "workpieces": [dataclasses.asdict(w) for w in wps],
                              "load_before": os.getloadavg()}
    t0 = time.time()
    if "worst" in parts:
        rows: dict[str, dict[float, dict[str, Any]]] = {}
        for c in controllers:
            rows[c] = {}
            for Ts in (1e-4, 1e-3):
                rows[c][Ts] = worst(run(c, Ts, wps, BOX_GAPS, (0.1,), a.seeds, 1.2), Ts)
                print(f"# {c} Ts={Ts:g}: {rows[c][Ts]} ({time.time() - t0:.0f} s)", flush=True)
        result["worst"] = {c: {str(k): v for k, v in r.items()} for c, r in rows.items()}
        print(table_worst(rows, wps))
    if "speed" in parts:
        data = {}
        for c in controllers:
            r = run(c, 1e-4, corners(), (0.005,), SPEEDS, a.seeds, 1.5)
            g = r["grasp"]
            sp = r["keys"][:, 2]
            peak = np.array([np.nanmax(g[sp == v, _IDX["impact_peak_N"]]) for v in SPEEDS])
            tg = np.array([np.max(np.where(np.isfinite(g[sp == v, _IDX["grasp_time_s"]]),
                                           g[sp == v, _IDX["grasp_time_s"]], np.inf)) for v in SPEEDS])
            data[c] = {"peak_max": peak, "t_max": tg}
            print(f"# speed {c}: peaks {np.round(peak, 3).tolist()} grasp times {np.round(tg, 3).tolist()}",
                  flush=True)
        speed_figure(data, a.seeds, out / "img" / "grasp_speed.png")
        result["speed"] = {c: {k: v.tolist() for k, v in d.items()} for c, d in data.items()}
    if "ablation" in parts:
        abl: dict[str, Any] = {}
        for c in controllers:
            for handover in ("brake", "direct"):
                w = worst(run(c, 1e-4, corners(), (0.002, 0.005, 0.01), (0.1,), a.seeds, 1.2, handover=handover),
                          1e-4)
                abl[f"{c} handover={handover}"] = w
                print(f"# ablation {c} {handover}: {w}", flush=True)
        for ident in ("on", "off"):
            for adapt in ("auto", "on"):
                w = worst(run("vss-ao", 1e-4, corners(), (0.002, 0.005, 0.01), (0.1,), a.seeds, 1.5,
                              identification=ident, adapt=adapt), 1e-4)
                abl[f"vss-ao identification={ident} adapt={adapt}"] = w
                print(f"# ablation vss-ao identification={ident} adapt={adapt}: {w}", flush=True)
        # vss-ao's two changes for the grasp (docs/grasp.md): the regression through the armature lag, and the
        # identification that adapts only after the filters' start-up transient (identify_delay_s, identify_s).
        early = {"identify_delay_s": 0.1, "identify_s": 0.3}  # the former timing: adapt_delay_s, 0.2 s adapting
        for lag in (True, False):
            for timing, kw in (("late", {}), ("early", early)):
                w = worst(run("vss-ao", 1e-4, corners(), (0.002, 0.005, 0.01), (0.1,), a.seeds, 1.2,
                              estimator_config=PhysicalConfig(armature_lag=lag), **kw), 1e-4)
                abl[f"vss-ao armature_lag={lag} identify={timing}"] = w
                print(f"# ablation vss-ao armature_lag={lag} identify={timing}: {w}", flush=True)
        for c in controllers:
            for jump in (Grasp().contact_jump_N, JUMP_OFF):
                w = worst(run(c, 1e-3, wps, BOX_GAPS, (0.1,), a.seeds, 1.2, contact_jump_N=jump), 1e-3)
                abl[f"{c} contact_jump_N={jump:g}"] = w
                print(f"# ablation {c} contact_jump_N={jump:g}: {w}", flush=True)
        print(table_jump(abl, wps, controllers))
        result["ablation"] = abl
    result["load_after"] = os.getloadavg()
    result["wall_s"] = time.time() - t0
    out.mkdir(parents=True, exist_ok=True)
    (out / "grasp_study.json").write_text(json.dumps(result, indent=1, default=float))
    print(f"# wall {result['wall_s']:.0f} s, load {result['load_before']} -> {result['load_after']}")


if __name__ == "__main__":
    main()
