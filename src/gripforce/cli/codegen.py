"""``gripforce codegen``: dependency-free C for a scenario's estimator and controller."""

from __future__ import annotations

import argparse
from typing import Any

from gripforce.cli.common import add_scenario_flags, scenario_from_args
from gripforce.cli.grasp_flags import add_grasp_flags, apply_grasp_flags
from gripforce.errors import UsageError
from gripforce.scenario import check_writable_dir

__all__ = ["register"]


def _cmd_codegen(args: argparse.Namespace) -> int:
    from gripforce import codegen

    sc, _ = apply_grasp_flags(args, scenario_from_args(args))
    codegen.check_supported(sc)
    precision = "float" if args.float else "double"
    files = codegen.generate(sc, prefix=args.prefix, precision=precision)
    out = check_writable_dir(args.out)
    try:
        for name, text in files.items():
            (out / name).write_text(text, encoding="utf-8")
    except OSError as exc:
        raise UsageError(f"cannot write into --out {args.out!r}: {exc.strerror or exc}") from None
    print(f"gripforce codegen: {sc.controller} with estimator {sc.estimator}, Ts = {sc.sample_period_s:g} s, "
          f"{precision} precision, prefix {args.prefix!r}")
    for name in files:
        print(f"  wrote {out / name}")
    return 0


def register(sub: Any) -> None:
    p = sub.add_parser("codegen", help="generate dependency-free C99 for the estimator and controller",
                       description="Generate gripforce_ctrl.h, gripforce_ctrl.c and example_main.c for any "
                                   "registered controller and estimator.")
    add_scenario_flags(p)
    add_grasp_flags(p)
    p.add_argument("--out", metavar="DIR", required=True, help="output directory (created if needed)")
    p.add_argument("--float", action="store_true", help="single-precision arithmetic (small MCUs)")
    p.add_argument("--prefix", default="gf_", metavar="PREFIX",
                   help="prefix of every generated identifier (default gf_; macros use it upper-cased)")
    p.set_defaults(func=_cmd_codegen)
