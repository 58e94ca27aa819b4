"""Shared by the study scripts in ``examples/``: the command-line options, sweeps repeated over seeds, the force at
the start of the force phase (for the absolute-level overshoot) and Markdown table cells.

A worst case is taken over at least 20 seeds (the developers' rule). In a sweep the noise stream of a case is
``(sweep seed, sample index)`` and ``sensor.seed`` is not sweepable, so "over N seeds" means the same sweep run
with N sweep seeds (for a Monte Carlo sweep the seed also redraws the workpieces and the gripper samples).
"""

from __future__ import annotations

import argparse
import tempfile
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np

DOCS_IMG = Path(__file__).resolve().parents[1] / "docs" / "img"
CONVENTION = ("overshoot is python-control's step_info on the step increment (from the force y0 at the start of "
              "the force phase to the 10 N reference); the absolute level is 100 (max y - r)/r = inc (r - y0)/r")


def parser(doc: str | None, quick_help: str) -> argparse.ArgumentParser:
    """The options every study takes: ``--seeds``, ``--quick``, ``--img-dir`` and ``--work``."""
    ap = argparse.ArgumentParser(description=(doc or "").splitlines()[0])
    ap.add_argument("--seeds", type=int, default=20, help="noise seeds per condition (default 20, at least 1)")
    ap.add_argument("--quick", action="store_true", help=quick_help)
    ap.add_argument("--img-dir", type=Path, default=DOCS_IMG, help="where the figures go (default docs/img)")
    ap.add_argument("--work", type=Path, default=None, help="directory for the sweeps (default: a temporary one)")
    return ap


def check_args(ap: argparse.ArgumentParser, args: argparse.Namespace) -> None:
    """Usage errors exit with status 2 and one line (argparse's ``error``)."""
    if args.seeds < 1:
        ap.error(f"--seeds must be at least 1, got {args.seeds}")
    args.img_dir.mkdir(parents=True, exist_ok=True)


@contextmanager
def workdir(path: Path | None) -> Iterator[Path]:
    """``path`` (created) or a temporary directory removed afterwards."""
    if path is not None:
        path.mkdir(parents=True, exist_ok=True)
        yield path
        return
    with tempfile.TemporaryDirectory() as tmp:
        yield Path(tmp)


def sweep_seeds(seeds: Sequence[int], out: Path, **kw: Any) -> Any:
    """:func:`gripforce.sweep.sweep` once per seed, the result tables concatenated (a ``seed`` column tells them
    apart)."""
    import pandas as pd

    from gripforce.sweep import sweep

    frames = [sweep(seed=int(s), out=out / f"seed{s}", progress=False, **kw).to_dataframe() for s in seeds]
    return pd.concat(frames, ignore_index=True)


def force_at_start(df: Any, base: Any) -> np.ndarray:
    """The true force [N] at the first sample of the force phase, per row of a sweep table ``df``.

    Noise-free runs of each distinct (k_w, b_w, m_w) with the gripper of ``base`` (the plant's nominal gripper):
    the identification phase is open loop, so this force depends on the workpiece only, not on the controller.
    The engine's y0 is the measured force there; with sensor noise it differs from this one by one noise sample
    (0.01 N against about 4 N, i.e. 0.3 % of the increment), which we neglect.
    """
    import dataclasses

    from gripforce.params import Workpiece
    from gripforce.simulate import Sensor, protocol_arrays, simulate

    keys = list(zip(df["workpiece.k_w"], df["workpiece.b_w"], df["workpiece.m_w"], strict=True))
    proto = dataclasses.replace(base.protocol, force_phase_s=10 * base.sample_period_s)
    k0 = protocol_arrays(proto, base.sample_period_s).k_force
    y0: dict[tuple[float, float, float], float] = {}
    for key in dict.fromkeys(keys):
        r = simulate(scenario=base, controller="pi", estimator=None, protocol=proto, sensor=Sensor(),
                     workpiece=Workpiece(k_w=float(key[0]), b_w=float(key[1]), m_w=float(key[2])))
        y0[key] = float(r.signals["y_true_N"][k0])
    return np.array([y0[k] for k in keys])


def add_abs_overshoot(df: Any, base: Any) -> Any:
    """``df`` with a column ``overshoot_abs_pct`` = overshoot_pct (r - y0) / r (the relation of
    :data:`gripforce.sim.results.OVERSHOOT_CONVENTION`), y0 from :func:`force_at_start`."""
    r = base.protocol.force_N
    if base.protocol.identification_s == 0.0:
        y0 = np.zeros(len(df))  # the force phase starts from rest: both conventions coincide
    else:
        y0 = force_at_start(df, base)
    df = df.copy()
    df["overshoot_abs_pct"] = df["overshoot_pct"].to_numpy(float) * (r - y0) / r
    return df


def fmt(v: float) -> str:
    """A table cell: 3 significant digits, ``nan`` kept."""
    return "nan" if not np.isfinite(v) else f"{v:.3g}"
