"""``gripforce codegen``: dependency-free C for a scenario's estimator and controller."""

from __future__ import annotations

import argparse
from typing import Any

from gripforce.cli.common import add_log_flags, add_scenario_flags, numeric_guard, print_json, scenario_from_args
from gripforce.safeio import atomic_path, check_output_dir

__all__ = ["register"]


def _cmd_codegen(args: argparse.Namespace) -> int:
    out = check_output_dir(args.out, "--out")
    sc = scenario_from_args(args)
    from gripforce import codegen

    codegen.check_supported(sc)
    precision = "float" if args.float else "double"
    with numeric_guard(sc):
        files = codegen.generate(sc, prefix=args.prefix, precision=precision)
    written = []
    for name, text in files.items():
        with atomic_path(out / name, "--out") as tmp:  # a full disk leaves no truncated source file
            tmp.write_text(text, encoding="utf-8")
        written.append(out / name)
    if args.json:
        print_json({"controller": sc.controller, "estimator": sc.estimator, "sample_period_s": sc.sample_period_s,
                    "precision": precision, "prefix": args.prefix, "out": str(out),
                    "files": [str(p) for p in written]})
        return 0
    print(f"gripforce codegen: {sc.controller} with estimator {sc.estimator}, Ts = {sc.sample_period_s:g} s, "
          f"{precision} precision, prefix {args.prefix!r}")
    for p in written:
        print(f"  wrote {p}")
    return 0


def register(sub: Any) -> None:
    p = sub.add_parser("codegen", help="generate dependency-free C99 for the estimator and controller",
                       description="Generate gripforce_ctrl.h, gripforce_ctrl.c and example_main.c for any "
                                   "registered controller and estimator.")
    add_scenario_flags(p)
    p.add_argument("--out", metavar="DIR", required=True, help="output directory (created if needed)")
    p.add_argument("--float", action="store_true", help="single-precision arithmetic (small MCUs)")
    p.add_argument("--prefix", default="gf_", metavar="PREFIX",
                   help="prefix of every generated identifier (default gf_; macros use it upper-cased)")
    p.add_argument("--json", action="store_true", help="print one JSON object: the files written")
    add_log_flags(p)
    p.set_defaults(func=_cmd_codegen)
