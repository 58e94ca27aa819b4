"""Running the CLI in-process for the tests: exit status, stdout, stderr, and any exception that escaped.

``gripforce.cli.main`` must return a status for every input; an exception escaping it is what a user would see
as a traceback, so :func:`run` records it instead of letting pytest report it as an error.
"""

from __future__ import annotations

import contextlib
import io
import traceback
from dataclasses import dataclass

from gripforce.cli import main

TINY = ["--identification-s", "0.001", "--force-phase-s", "0.001"]  # 20 samples: a run costs microseconds
TINY_SET = ["--set", "protocol.identification_s=0.001", "--set", "protocol.force_phase_s=0.001"]


@dataclass
class Result:
    rc: int | None
    out: str
    err: str
    escaped: str | None  # the traceback of an exception that escaped main(), else None

    @property
    def error_lines(self) -> list[str]:
        return [ln for ln in self.err.splitlines() if ": error: " in ln]


def run(argv: list[str]) -> Result:
    out, err = io.StringIO(), io.StringIO()
    escaped = None
    rc: int | None = None
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            rc = main(argv)
        except BaseException:  # anything escaping main is the failure under test
            escaped = traceback.format_exc()
    return Result(rc, out.getvalue(), err.getvalue(), escaped)


def assert_usage_error(r: Result, *names: str) -> str:
    """Exit 2, no traceback, exactly one error line, naming one of ``names``; returns that line."""
    assert r.escaped is None, r.escaped
    assert "Traceback" not in r.err
    assert r.rc == 2, (r.rc, r.err, r.out)
    lines = r.error_lines
    assert len(lines) == 1, r.err
    line = lines[0]
    assert line.startswith("gripforce"), line
    if names:
        assert any(n in line for n in names), (names, line)
    return line
