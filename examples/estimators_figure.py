"""Figure and figures for docs/estimators.md: the three estimators compared honestly.

Writes ``estimators.png`` into ``--img-dir`` (default docs/img) and prints every number quoted on that page
(convergence times, final errors, noise sensitivity over the 5 x 5 box grid and ``--seeds`` noise seeds (default
20; the worst case is over all of them), regressor condition numbers, gradient-law time constants).

Run: ``.venv/bin/python examples/estimators_figure.py [--seeds 20] [--quick] [--img-dir DIR]``
"""

from __future__ import annotations

import time

import numpy as np
from _studies import check_args, parser

from gripforce import estimators
from gripforce.canonical import canonical_from_workpiece
from gripforce.estimators import Estimator, PaperConfig, PhysicalConfig
from gripforce.identify import identify, workpieces_from_thetas
from gripforce.params import HARD, KNOWN_BOX, SOFT, Gripper, Workpiece
from gripforce.plant import Plant
from gripforce.simulate import Protocol, Scenario, Sensor, multisine, simulate_batch

Ts = 1e-4
LAM = np.array([200.0, 5.0, 50.0, 500.0])  # lambda_1..4, the estimators' defaults (spec §4.1)
CASES = {"soft": SOFT, "hard": HARD}
ESTIMATORS = tuple(n for n in estimators.names() if n != "none")  # the registered ones that estimate
NOISES = (0.0, 0.001, 0.003, 0.01, 0.03)
GRID = [Workpiece(k_w=float(k), b_w=float(b)) for k in np.geomspace(KNOWN_BOX.k_w_min, KNOWN_BOX.k_w_max, 5)
        for b in np.geomspace(KNOWN_BOX.b_w_min, KNOWN_BOX.b_w_max, 5)]


def first_time_below(err: np.ndarray, tol: float) -> float | None:
    bad = ~(err < tol)
    if bad[-1]:
        return None
    idx = np.flatnonzero(bad)
    return 0.0 if idx.size == 0 else float((idx[-1] + 1) * Ts)


def regressors(wp: Workpiece, T: float = 1.0) -> dict[str, np.ndarray]:
    """The estimators' own regressors along the noise-free reference experiment (exact ZOH samples)."""
    plant = Plant(workpiece=wp)
    Ad, Bd = plant.discretize(Ts)
    C = plant.C
    n = int(round(T / Ts))
    u = multisine(np.arange(n) * Ts)
    rls = Estimator.create("rls", sample_period_s=Ts)
    phy = Estimator.create("physical", sample_period_s=Ts)
    r_map = phy.built.params["r"][0]
    out = {"omega": np.empty((n, 8)), "zeta": np.empty((n, 8)), "physical": np.empty((n, 3))}
    x = np.zeros(4)
    for k in range(n):
        y = float(C @ x)
        rls.update(y, u[k], adapt=False)
        phy.update(y, u[k], adapt=False)
        v, w = rls.output["v"][0], rls.output["w"][0]
        # The estimator's own zeta = omega/(s + lambda1) (partial fractions of the filter bank); omega's input
        # entry is the input held on the last interval, u[k-1], which after this sample's input is uprev2.
        out["zeta"][k] = rls.state["zeta"][0]
        out["omega"][k] = [y, *v[1:], rls.state["uprev2"][0], *w[1:]]
        # (phi_m, phi_b, phi_k): the regression is formed only when adapting, so form it from the chains here.
        out["physical"][k] = (r_map @ phy.state["chain"][0])[1:4]
        x = Ad @ x + Bd * u[k]
    out["u"] = u
    return out


def cond_normalised(phi: np.ndarray) -> float:
    """sigma_max / sigma_min of the regressor matrix with every column scaled to unit RMS."""
    p = phi / np.sqrt(np.mean(phi**2, axis=0))
    s = np.linalg.svd(p, compute_uv=False)
    return float(s[0] / s[-1])


def cond_plain(phi: np.ndarray) -> float:
    s = np.linalg.svd(phi, compute_uv=False)
    return float(s[0] / s[-1])


def gradient_time_constants(wp: Workpiece, reg: dict[str, np.ndarray]) -> np.ndarray:
    """Time constants [s] of the averaged gradient law d(theta~)/dt = -Gamma E[omega zeta'] theta~.

    e1 is (up to decaying terms) theta~' zeta, zeta = omega/(s + lambda1), so (20) averages to this linear
    system; its slowest mode is how long the paper's law needs."""
    gam = Estimator.create("paper", sample_period_s=Ts).built.params["gamma"][0]
    om, ze = reg["omega"][1000:], reg["zeta"][1000:]  # skip the first 0.1 s of filter start-up
    R = om.T @ ze / om.shape[0]
    ev = np.linalg.eigvals(gam[:, None] * R)
    return np.sort(1.0 / ev.real)


def main() -> None:
    ap = parser(__doc__, "1 s runs, a 2 x 2 box grid, 2 seeds, noise 0 and 0.01 N only (a smoke test)")
    args = ap.parse_args()
    check_args(ap, args)
    t_start = time.perf_counter()
    seeds_n = 2 if args.quick else args.seeds
    dur = 1.0 if args.quick else 3.0
    noises = (0.0, 0.01) if args.quick else NOISES
    grid = [w for w in GRID if w.k_w in (KNOWN_BOX.k_w_min, KNOWN_BOX.k_w_max)
            and w.b_w in (KNOWN_BOX.b_w_min, KNOWN_BOX.b_w_max)] if args.quick else GRID
    g = Gripper()

    # ---- single runs: convergence over time, noise-free and with 0.01 N -------------------------------
    runs = {}
    for est in ESTIMATORS:
        for noise in (0.0, 0.01):
            for case, wp in CASES.items():
                runs[est, noise, case] = identify(estimator=est, workpiece=wp, duration_s=dur, noise_std_N=noise,
                                                  seed=0)
    frozen = identify(estimator="paper", workpiece=SOFT, duration_s=dur, estimator_config=PaperConfig(gamma=1e-12))
    print(f"## Convergence (reference multisine, Ts = 1e-4 s, one {dur:g} s run per line, seed 0)")
    print("| estimator | case | noise [N] | t(k_w, b_w < 1 %) [s] | t(theta < 1e-4) [s] | k_w err @1 s | b_w err @1 s |"
          " theta err @1 s | theta err @3 s | e1 RMS last 1 s [N] |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    n1 = int(round(1.0 / Ts))
    for (est, noise, case), r in runs.items():
        wp = CASES[case]
        tr = r.tracked_workpiece()
        df = r.to_dataframe()
        th_err = df["theta_rel_error"].to_numpy()
        kerr = np.abs(tr[:, 2] / wp.k_w - 1)
        berr = np.abs(tr[:, 1] / wp.b_w - 1)
        t_th = first_time_below(th_err, 1e-4)
        e1 = r.signals["e1_N"]
        print(f"| {est} | {case} | {noise:g} | {r.time_to_1pct_s if r.time_to_1pct_s is not None else 'never'} | "
              f"{t_th if t_th is not None else 'never'} | {kerr[n1 - 1]:.2e} | {berr[n1 - 1]:.2e} | "
              f"{th_err[n1 - 1]:.2e} | {th_err[-1]:.2e} | {np.sqrt(np.mean(e1[-n1:] ** 2)):.2e} |")
    e1f = frozen.signals["e1_N"]
    print(f"\npaper, soft, not adapting (gamma = 1e-12): e1 RMS last 1 s = {np.sqrt(np.mean(e1f[-n1:] ** 2)):.3g} N")

    # ---- noise sensitivity: 1 s of excitation, whole 5x5 box grid, several seeds ----------------------
    print(f"\n## Noise sensitivity (1 s excitation, {len(grid)} workpieces of the box grid, seeds 0..{seeds_n - 1}; "
          "noise-free: deterministic, one run; max = worst over workpieces x seeds)")
    print("| estimator | noise [N] | median k_w err | max k_w err | median b_w err | max b_w err | median theta err |"
          " diverged |")
    print("|---|---|---|---|---|---|---|---|")
    proto = Protocol(identification_s=1.0, force_phase_s=0.0)  # identification only
    sens: dict[str, list[float]] = {est: [] for est in ESTIMATORS}
    sens_max: dict[str, list[float]] = {est: [] for est in ESTIMATORS}
    th_true = np.array([np.concatenate(canonical_from_workpiece(g, w)) for w in grid])
    kt = np.array([w.k_w for w in grid])
    bt = np.array([w.b_w for w in grid])
    # The last line: the physical estimator with its former filter pole, for the docs' comparison.
    lines = [(est, None, n) for est in ESTIMATORS for n in noises] + [("physical", 100.0, 0.01)]
    for est, lam_f, noise in lines:
        cfg = None if lam_f is None else PhysicalConfig(lambda_f=lam_f)
        seeds = range(seeds_n) if noise > 0 else range(1)
        ke, be, te, div = [], [], [], 0
        for seed in seeds:
            scs = [Scenario(controller="vss", estimator=est, estimator_config=cfg, workpiece=w, protocol=proto,
                            sensor=Sensor(noise_std_N=noise, seed=seed)) for w in grid]
            b = simulate_batch(scs)
            div += int(np.sum(b.termination != 0))
            th = b.estimates["theta"]
            wp = b.estimates["workpiece"] if est == "physical" else workpieces_from_thetas(th, g, (5.0, 50.0, 500.0))
            ke.append(np.abs(wp[:, 2] / kt - 1))
            be.append(np.abs(wp[:, 1] / bt - 1))
            te.append(np.max(np.abs(th - th_true) / np.abs(th_true), axis=1))
        ke_a, be_a, te_a = np.concatenate(ke), np.concatenate(be), np.concatenate(te)
        if lam_f is None:
            sens[est].append(float(np.nanmedian(ke_a)))
            sens_max[est].append(float(np.nanmax(ke_a)))
        label = est if lam_f is None else f"{est} (lambda_f = {lam_f:g}/s)"
        print(f"| {label} | {noise:g} | {np.nanmedian(ke_a):.2e} | {np.nanmax(ke_a):.2e} | {np.nanmedian(be_a):.2e} |"
              f" {np.nanmax(be_a):.2e} | {np.nanmedian(te_a):.2e} | {div} |")

    # ---- conditioning --------------------------------------------------------------------------------
    print("\n## Regressor conditioning (noise-free reference experiment, 1 s)")
    regs = {}
    for case, wp in CASES.items():
        reg = regressors(wp)
        regs[case] = reg
        sl = slice(1000, None)
        tc = gradient_time_constants(wp, reg)
        print(f"{case}: cond (columns at unit RMS): omega (paper's law) {cond_normalised(reg['omega'][sl]):.2e}, "
              f"zeta = omega/(s+l1) (rls) {cond_normalised(reg['zeta'][sl]):.2e}, "
              f"physical (phi_m, phi_b, phi_k) {cond_normalised(reg['physical'][sl]):.2e}, "
              f"physical (phi_b, phi_k) {cond_normalised(reg['physical'][sl, 1:]):.2e}")
        print(f"{case}: averaged gradient-law time constants [s]: " + ", ".join(f"{v:.3g}" for v in tc))
        # In relative-parameter coordinates (column i times |theta_i|): the sensitivity of the output to a
        # 1 % change of each parameter. This is what a gradient or RLS step on relative errors sees.
        th = np.concatenate(canonical_from_workpiece(g, wp))
        wpv = np.array([wp.m_w, wp.b_w, wp.k_w])
        print(f"{case}: cond (columns times |theta_i|): omega {cond_plain(reg['omega'][sl] * np.abs(th)):.2e}, "
              f"zeta {cond_plain(reg['zeta'][sl] * np.abs(th)):.2e}, "
              f"physical {cond_plain(reg['physical'][sl] * wpv):.2e}, "
              f"physical (b_w, k_w) {cond_plain(reg['physical'][sl, 1:] * wpv[1:]):.2e}")

    # ---- figure --------------------------------------------------------------------------------------
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 2, figsize=(11, 8), constrained_layout=True)
    t = np.arange(int(round(dur / Ts))) * Ts
    tp = np.where(t > 0, t, np.nan)
    colors = {"physical": "C0", "rls": "C1", "paper": "C3"}
    ax = axes[0, 0]
    for est in ESTIMATORS:
        for noise, ls in ((0.0, "-"), (0.01, "--")):
            r = runs[est, noise, "soft"]
            tr = r.tracked_workpiece()
            err = np.maximum(np.abs(tr[:, 2] / SOFT.k_w - 1), np.abs(tr[:, 1] / SOFT.b_w - 1))
            ax.plot(tp, err, ls, color=colors[est], lw=1.0, label=f"{est}, noise {noise:g} N")
    ax.axhline(0.01, color="k", ls=":", lw=0.8)
    ax.set(xscale="log", yscale="log", xlabel="time [s]", ylabel="relative error [-]", ylim=(1e-9, 1e3),
           title="soft, seed 0: max(|k̂_w/k_w − 1|, |b̂_w/b_w − 1|)\n(rls, paper: recovered from θ̂)")
    ax.legend(fontsize=7)
    ax = axes[0, 1]
    for est in ESTIMATORS:
        for case, ls in (("soft", "-"), ("hard", "--")):
            th_err = runs[est, 0.0, case].to_dataframe()["theta_rel_error"].to_numpy()
            ax.plot(tp, th_err, ls, color=colors[est], lw=1.0, label=f"{est}, {case}")
    ax.set(xscale="log", yscale="log", xlabel="time [s]", ylabel="relative error [-]",
           title="noise-free: max_i |θ̂_i − θ_i| / |θ_i|")
    ax.legend(fontsize=7)
    ax = axes[1, 0]
    w = 200

    def mov_rms(x: np.ndarray) -> np.ndarray:
        c = np.convolve(x**2, np.ones(w) / w, mode="same")
        return np.sqrt(c)

    ax.plot(tp, mov_rms(frozen.signals["e1_N"]), color="0.5", lw=1.0, label="paper, not adapting")
    ax.plot(tp, mov_rms(runs["paper", 0.0, "soft"].signals["e1_N"]), color=colors["paper"], lw=1.0,
            label="paper, γ = 1000")
    ax.plot(tp, mov_rms(runs["rls", 0.0, "soft"].signals["e1_N"]), color=colors["rls"], lw=1.0, label="rls")
    ax.plot(tp, mov_rms(runs["physical", 0.0, "soft"].signals["e1_N"]), color=colors["physical"], lw=1.0,
            label="physical")
    ax.set(xscale="log", yscale="log", xlabel="time [s]", ylabel="|e1| [N]",
           title="soft, noise-free: |e1| (20 ms moving RMS)")
    ax.legend(fontsize=7)
    ax = axes[1, 1]
    nz = np.array(noises[1:])
    for est in ESTIMATORS:
        ax.plot(nz, sens[est][1:], "o-", color=colors[est], label=f"{est}, median")
        ax.plot(nz, sens_max[est][1:], "s--", color=colors[est], ms=4, lw=0.8, label=f"{est}, max")
    ax.axhline(0.01, color="k", ls=":", lw=0.8)
    ax.set(xscale="log", yscale="log", xlabel="noise std [N]", ylabel="|k̂_w/k_w − 1| [-]",
           title=f"after 1 s: |k̂_w/k_w − 1|, median and worst over\n{len(grid)} box workpieces × {seeds_n} seeds")
    ax.legend(fontsize=7)
    fig.suptitle(f"Open-loop identification, reference multisine, Ts = 0.1 ms, {dur:g} s runs", fontsize=11)
    out = args.img_dir / "estimators.png"
    fig.savefig(out, dpi=150)
    print(f"\nwrote {out} ({time.perf_counter() - t_start:.0f} s)")


if __name__ == "__main__":
    main()
