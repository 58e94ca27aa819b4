"""The ``gripforce`` command line.

Usage errors (bad flags, bad values, bad scenario files) print one clear line on stderr and exit with status 2,
never a traceback. Each command is a module of this package with a ``register(subparsers)`` function.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from gripforce import __version__
from gripforce.cli import app, calibrate, codegen, identify, plant, simulate, sweep
from gripforce.cli.common import EXIT_USAGE
from gripforce.errors import ConfigError, ParameterError, UsageError

__all__ = ["build_parser", "main"]

_COMMANDS = (plant, simulate, sweep, identify, calibrate, codegen, app)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="gripforce",
        description="Grasp-force control of a robot gripper on unknown workpieces.",
    )
    parser.add_argument("--version", action="version", version=f"gripforce {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True

    for mod in _COMMANDS:
        mod.register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the CLI; returns the exit status."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args))
    except (ParameterError, ConfigError, UsageError) as exc:
        print(f"gripforce {args.command}: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except ModuleNotFoundError as exc:
        # The core needs numpy and numba; plotting, Parquet, Dask and python-control are extras.
        print(f"gripforce {args.command}: error: this needs the optional package {exc.name!r}; "
              "install it with: pip install 'gripforce[all]'", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print(f"gripforce {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())

