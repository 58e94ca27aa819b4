"""One setting of the page: a scenario and its noise stream, and the two ways to take it away.

:func:`simulate_argv` gives the ``gripforce simulate`` command line that runs the same experiment: flags where the
CLI has them, else the exported scenario file. The command is checked before it is offered: it is parsed by the
CLI's own parser into a scenario, which must equal the setting's.
"""

from __future__ import annotations

import functools
import shlex
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from gripforce.app.fields import format_value
from gripforce.errors import ConfigError, ParameterError, UsageError
from gripforce.scenario import Scenario

__all__ = ["EXPORT_NAME", "Setting", "command_text", "scenario_of_argv", "simulate_argv"]

EXPORT_NAME = "gripforce-setting.toml"
"""The file name the page downloads the scenario as, and that its command line refers to."""

# Scenario fields that `gripforce simulate` has a flag for (cli/common.py, cli/simulate.py).
_FLAGS = (
    ("--k-w", "workpiece", "k_w"),
    ("--b-w", "workpiece", "b_w"),
    ("--m-w", "workpiece", "m_w"),
    ("--ts", "simulation", "sample_period_s"),
    ("--noise-std", "sensor", "noise_std_N"),
    ("--seed", "sensor", "seed"),
    ("--force", "protocol", "force_N"),
    ("--reference", "protocol", "reference"),
    ("--ramp-s", "protocol", "ramp_s"),
    ("--hold-s", "protocol", "hold_s"),
    ("--identification-s", "protocol", "identification_s"),
    ("--force-phase-s", "protocol", "force_phase_s"),
)


@dataclass(frozen=True)
class Setting:
    """What the live view runs.

    Attributes
    ----------
    scenario : Scenario
    case_index : int
        The sensor noise is the stream of ``(scenario.sensor.seed, case_index)``: 0 for a scenario's own, the case
        number when the setting is a sweep's case (whose seed is then the sweep's).
    origin : str
        Where the setting came from, for the page (``""``, or the sweep case it opened).
    """

    scenario: Scenario
    case_index: int = 0
    origin: str = ""

    def __post_init__(self) -> None:
        ci = self.case_index
        if isinstance(ci, bool) or not isinstance(ci, int) or not 0 <= ci < 2**63:
            raise ParameterError("case_index", ci, "an integer in [0, 2^63)")

    @property
    def portable(self) -> bool:
        """Whether a scenario file (and so the command line) reproduces this setting exactly.

        A scenario file has no case index: it runs the stream ``(seed, 0)``. That differs only with noise.
        """
        return self.case_index == 0 or self.scenario.sensor.noise_std_N == 0.0

    def replace(self, scenario: Scenario) -> Setting:
        return Setting(scenario, self.case_index, self.origin)

    def toml(self) -> str:
        """The scenario file of this setting (:func:`gripforce.scenario.load_scenario` reads it back equal)."""
        from gripforce import __version__

        head = f"gripforce {__version__} scenario, exported by gripforce app"
        if not self.portable:
            head += (f"\nnoise: the page ran the stream of sweep case {self.case_index}; this file runs the "
                     f"scenario's own stream (case 0)")
        return self.scenario.to_toml(header=head)


@functools.cache
def _parser() -> Any:
    from gripforce.cli import build_parser

    return build_parser()  # built once: building it takes longer than the rest of an update's server work


def scenario_of_argv(argv: Sequence[str]) -> Scenario:
    """The scenario a ``gripforce simulate ...`` command line describes, as the CLI builds it (no run)."""
    from gripforce.cli.simulate import scenario_of

    if list(argv[:2]) != ["gripforce", "simulate"]:
        raise UsageError(f"not a gripforce simulate command: {shlex.join(argv)}")
    try:
        args = _parser().parse_args(list(argv[1:]))
    except SystemExit:  # argparse has printed its message; the caller sees the command as unusable
        raise UsageError(f"gripforce simulate does not accept: {shlex.join(argv)}") from None
    return scenario_of(args)


def _value(sc: Scenario, section: str, name: str) -> Any:
    return getattr(getattr(sc, section), name)


def simulate_argv(sc: Scenario, *, config: str | None = None, base: Scenario | None = None,
                  export_name: str = EXPORT_NAME) -> list[str]:
    """The shortest ``gripforce simulate`` command line found that runs ``sc``.

    Parameters
    ----------
    sc : Scenario
        The setting's scenario.
    config : str, optional
        The scenario file the page started from (``gripforce app --config``): flags then override it.
    base : Scenario, optional
        That file's scenario, if already loaded (default: loaded from ``config``, or the default scenario).
    export_name : str
        The exported scenario file, used when flags cannot say everything (a gain, the gripper, ...).
    """
    if base is None:
        from gripforce.scenario import load_scenario

        base = load_scenario(config) if config else Scenario()
    head = ["gripforce", "simulate", *(["--config", config] if config else [])]
    flags: list[str] = []
    if sc.controller != base.controller:
        flags += ["--controller", sc.controller]
    for flag, section, name in _FLAGS:
        v = _value(sc, section, name)
        if v != _value(base, section, name):
            flags += [flag, format_value(v)]
    if sc.protocol.adapt_during_force and not base.protocol.adapt_during_force:
        flags.append("--keep-adapting")
    try:
        got = scenario_of_argv(head + flags)
        if got.estimator != sc.estimator:  # the CLI picked another estimator for this controller
            flags += ["--estimator", str(sc.estimator)]
            got = scenario_of_argv(head + flags)
    except (ConfigError, ParameterError, UsageError):
        got = None
    if got == sc:
        return head + flags
    return ["gripforce", "simulate", "--config", export_name]


def command_text(argv: Sequence[str]) -> str:
    """The command line as a shell would take it."""
    return shlex.join(argv)
