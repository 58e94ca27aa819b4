# PYTHON_ARGCOMPLETE_OK
"""The ``gripforce`` command line.

Usage errors (bad flags, bad values, bad scenario files, unwritable outputs, a full disk, a closed pipe) print one
line on stderr, ``gripforce COMMAND: error: ...``, and exit with status 2, never a traceback. Each command is a
module of this package with a ``register(subparsers)`` function. Messages other than errors go through the
``gripforce`` logger (``-v`` / ``-q``). Shell completion: install the ``completion`` extra (argcomplete) and run
``eval "$(register-python-argcomplete gripforce)"``.
"""

from __future__ import annotations

import argparse
import contextlib
import logging
import os
import re
import sys
from collections.abc import Sequence
from typing import NoReturn

from gripforce import __version__
from gripforce.cli import app, calibrate, codegen, identify, plant, simulate, sweep
from gripforce.cli.common import EXIT_USAGE
from gripforce.errors import REPR_CHARS, ConfigError, ParameterError, UsageError, short_repr

__all__ = ["build_parser", "main"]

_COMMANDS = (plant, simulate, sweep, identify, calibrate, codegen, app)
_MAX_MESSAGE = 1000  # a message longer than this is cut in the middle (values in it are cut already)
_QUOTED = re.compile("'([^']{" + str(REPR_CHARS - 1) + ",})'")


def _one_line(msg: str) -> str:
    """One line, every quoted value cut to :data:`~gripforce.errors.REPR_CHARS` characters, bounded length."""
    msg = " ".join(part.strip() for part in str(msg).splitlines() if part.strip())
    msg = _QUOTED.sub(lambda m: short_repr(m.group(1)), msg)
    if len(msg) > _MAX_MESSAGE:
        msg = msg[: _MAX_MESSAGE // 2] + " ... " + msg[-_MAX_MESSAGE // 2 :]
    return msg


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors (no usage block, long values cut) and no exit from ``parse_args``."""

    def error(self, message: str) -> NoReturn:
        exc = UsageError(f"{_one_line(message)} (see {self.prog} --help)")
        exc.prog = self.prog  # type: ignore[attr-defined]
        raise exc


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="gripforce",
        description="Grasp-force control of a robot gripper on unknown workpieces.",
    )
    parser.add_argument("--version", action="version", version=f"gripforce {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True

    for mod in _COMMANDS:
        mod.register(sub)
    return parser


class _StderrHandler(logging.StreamHandler):  # type: ignore[type-arg]
    """Writes to the ``sys.stderr`` of the moment (so that in-process callers can capture it)."""

    def __init__(self) -> None:
        super().__init__()
        self.command = ""

    def emit(self, record: logging.LogRecord) -> None:
        self.stream = sys.stderr  # not setStream: that flushes the previous stream, which may be closed by now
        super().emit(record)

    def flush(self) -> None:
        with contextlib.suppress(ValueError, OSError):  # a captured stream closed after its command
            super().flush()

    def format(self, record: logging.LogRecord) -> str:
        where = f"gripforce {self.command}" if self.command else "gripforce"
        level = f"{record.levelname.lower()}: " if record.levelno >= logging.WARNING else ""
        return f"{where}: {level}{record.getMessage()}"


_HANDLER = _StderrHandler()


def _setup_logging(command: str, verbose: int, quiet: int) -> None:
    logger = logging.getLogger("gripforce")
    if _HANDLER not in logger.handlers:
        logger.addHandler(_HANDLER)
    logger.propagate = False
    _HANDLER.command = command
    level = logging.DEBUG if verbose else (logging.INFO, logging.WARNING, logging.ERROR)[min(quiet, 2)]
    logger.setLevel(level)


def _autocomplete(parser: argparse.ArgumentParser) -> None:
    if "_ARGCOMPLETE" not in os.environ:  # argcomplete is imported only when the shell asks for completions
        return
    try:
        import argcomplete
    except ImportError:
        return
    argcomplete.autocomplete(parser)


def _check_flag_values(parser: argparse.ArgumentParser, args: argparse.Namespace) -> None:
    """``--flag=--`` reaches the namespace as a list (an argparse quirk): a usage error, not a value."""
    subparsers = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    sub = subparsers[0].choices.get(args.command) if subparsers else None
    for action in (sub._actions if sub is not None else []):
        if action.nargs is None and action.option_strings and isinstance(getattr(args, action.dest, None), list) \
                and not isinstance(action, argparse._AppendAction):
            raise UsageError(f"{action.option_strings[-1]}: expected a value, got '--'")
        if isinstance(action, argparse._AppendAction):
            for v in getattr(args, action.dest, None) or []:
                if isinstance(v, list):
                    raise UsageError(f"{action.option_strings[-1]}: expected a value, got '--'")


def _silence_stdout() -> None:
    """After a broken pipe: point fd 1 at /dev/null so that the interpreter's final flush cannot fail again."""
    with contextlib.suppress(OSError, ValueError, AttributeError):
        fd = os.open(os.devnull, os.O_WRONLY)
        os.dup2(fd, sys.stdout.fileno())
        os.close(fd)


def _error(command: str, msg: str) -> int:
    where = f"gripforce {command}" if command else "gripforce"
    print(f"{where}: error: {_one_line(msg)}", file=sys.stderr)
    return EXIT_USAGE


def main(argv: Sequence[str] | None = None) -> int:
    """Run the CLI on ``argv`` (default ``sys.argv[1:]``); returns the exit status (0, 1 for ``--strict``, 2)."""
    parser = build_parser()
    _autocomplete(parser)
    command = ""
    try:
        try:
            args = parser.parse_args(argv)
        except SystemExit as exc:  # --help, --version
            return int(exc.code) if isinstance(exc.code, int) else 0
        command = str(args.command)
        _check_flag_values(parser, args)
        _setup_logging(command, args.verbose, args.quiet)
        status = int(args.func(args))
        sys.stdout.flush()  # a closed pipe shows here, not in the interpreter's exit
        return status
    except (ParameterError, ConfigError, UsageError) as exc:
        prog = getattr(exc, "prog", None)  # an argparse error: the (sub)parser that saw it
        return _error(prog[len("gripforce "):] if prog and prog.startswith("gripforce ") else command, str(exc))
    except ModuleNotFoundError as exc:
        # The core needs numpy and numba; plotting, Parquet, Dask and python-control are extras.
        return _error(command, f"this needs the optional package {exc.name!r}; install it with: "
                               "pip install 'gripforce[all]'")
    except ImportError as exc:  # not a missing extra: a broken or half-updated installation
        return _error(command, f"internal error, the installation is inconsistent: {exc}")
    except BrokenPipeError:
        _silence_stdout()
        return _error(command, "standard output was closed before all output was written (broken pipe)")
    except OSError as exc:  # a full disk, an I/O error on an output path
        from gripforce.safeio import oserror_text

        where = f" ({short_repr(exc.filename)})" if exc.filename else ""
        hint = "; the parts already written are kept and --resume continues" if command == "sweep" else ""
        return _error(command, f"{oserror_text(exc)}{where}{hint}")
    except MemoryError:
        return _error(command, "out of memory; reduce the protocol length, the number of cases or --chunk-size")
    except RecursionError:
        return _error(command, "an input is nested too deeply")
    except KeyboardInterrupt:
        print(f"gripforce {command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
