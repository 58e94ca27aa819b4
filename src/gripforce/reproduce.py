"""Reproduce the paper's Figs. 3 and 4 and the controller comparison table (``gripforce reproduce``)."""

from __future__ import annotations

import csv
from pathlib import Path

from gripforce.controllers import names as controller_names
from gripforce.errors import ConfigError
from gripforce.metrics import METRIC_NAMES
from gripforce.params import HARD, SOFT
from gripforce.simulate import Scenario, SimulationConfig, SimulationResult, simulate

__all__ = ["reproduce"]

WORKPIECES = {"soft": SOFT, "hard": HARD}


def run_all() -> dict[tuple[str, str], SimulationResult]:
    """Every controller on the soft and hard workpieces, reference protocol, noise-free."""
    out = {}
    for ctrl in controller_names():
        for label, wp in WORKPIECES.items():
            # The paper's model: the linear plant, always in contact (spec §2), the published table bit for bit.
            out[(ctrl, label)] = simulate(scenario=Scenario(controller=ctrl, workpiece=wp,
                                                            simulation=SimulationConfig(plant="linear")))
    return out


def format_table(results: dict[tuple[str, str], SimulationResult]) -> str:
    """A fixed-width table of the key metrics. ``OS %`` is step_info's overshoot on the step increment (from the
    force at the start of the force phase), ``OSabs %`` the overshoot on the absolute 10 N level that the spec's
    expected values use (see :data:`gripforce.sim.results.OVERSHOOT_CONVENTION`)."""
    cols = [("overshoot_pct", "OS %", "{:8.3f}"), ("overshoot_abs_pct", "OSabs %", "{:8.3f}"),
            ("settling_time_s", "ts2% s", "{:8.3f}"),
            ("steady_state_error_N", "sse N", "{:9.1e}"), ("ripple_N", "ripple N", "{:9.1e}"),
            ("u_hf_rms_V", "u>50Hz V", "{:9.3f}"), ("u_reversals_per_s", "rev/s", "{:7.0f}")]
    head = f"{'controller':13s} {'piece':5s} " + " ".join(f"{h:>{len(f.format(0.0))}s}" for _, h, f in cols)
    lines = [head, "-" * len(head)]
    for (ctrl, label), r in results.items():
        vals = " ".join(f.format(r.overshoot_abs_pct if k == "overshoot_abs_pct" else r.metrics[k]) for k, _, f in cols)
        lines.append(f"{ctrl:13s} {label:5s} {vals}")
    return "\n".join(lines)


def reproduce(out_dir: str | Path, *, format: str = "png", dpi: float = 300.0) -> tuple[list[Path], str]:
    """Write ``fig3.<format>``, ``fig4.<format>`` and ``metrics.csv`` into ``out_dir``; returns the paths and the
    table. ``format`` is ``"png"``, ``"svg"`` or ``"pdf"``; ``dpi`` applies to PNG."""
    from gripforce.plotting import FORMATS, plot_paper_figure

    if format not in FORMATS:
        raise ConfigError(f"figure format {format!r} is not supported; valid: {', '.join(FORMATS)}")
    d = Path(out_dir)
    d.mkdir(parents=True, exist_ok=True)
    results = run_all()
    # The titles say what is shown; the measured values are in the panels (no verdict in a title).
    fig3 = d / f"fig3.{format}"
    plot_paper_figure([results[("vss", "soft")], results[("vss", "hard")]],
                      "Fig. 3: switching VSS without observer (vss), soft and hard workpiece", fig3,
                      format=format, dpi=dpi)
    fig4 = d / f"fig4.{format}"
    plot_paper_figure([results[("vss-ao", "soft")], results[("vss-ao", "hard")]],
                      "Fig. 4: VSS with the adaptive observer (vss-ao, physical estimator), soft and hard workpiece",
                      fig4, format=format, dpi=dpi)
    csv_path = d / "metrics.csv"
    with csv_path.open("w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(["controller", "estimator", "workpiece", "k_w", "b_w", "termination", *METRIC_NAMES,
                    "overshoot_abs_pct"])
        for (ctrl, label), r in results.items():
            wp = r.scenario.workpiece
            w.writerow([ctrl, r.scenario.estimator, label, wp.k_w, wp.b_w, r.termination,
                        *(repr(r.metrics[m]) for m in METRIC_NAMES), repr(r.overshoot_abs_pct)])
    return [fig3, fig4, csv_path], format_table(results)
