"""Exceptions raised by gripforce for invalid input."""

from __future__ import annotations

__all__ = ["REPR_CHARS", "ConfigError", "ParameterError", "UsageError", "short_repr"]

REPR_CHARS = 80
"""Longest echo of a rejected value in an error message (a 20 MB string must not give a 20 MB line)."""


def short_repr(value: object, limit: int = REPR_CHARS) -> str:
    """``repr(value)`` cut to at most ``limit`` characters (the cut marked with ``...``).

    Integers too long for ``repr`` (over Python's 4,300-digit limit) are described by their size instead.
    """
    try:
        text = repr(value)
    except ValueError:  # int-to-str conversion limit
        text = f"<an integer of {value.bit_length()} bits>" if isinstance(value, int) else f"<{type(value).__name__}>"
    except RecursionError:
        text = f"<a {type(value).__name__} nested too deeply to print>"
    if len(text) > limit:
        keep = max(limit - 3, 1)
        text = text[: keep - keep // 4] + "..." + text[len(text) - keep // 4 :]
    return text


class ParameterError(ValueError):
    """A parameter is non-finite, of the wrong type, or outside its valid domain.

    Attributes
    ----------
    field : str
        Qualified field name, e.g. ``"workpiece.k_w"``.
    value : object
        The rejected value.
    domain : str
        Human-readable valid domain, with unit.
    """

    def __init__(self, field: str, value: object, domain: str, reason: str = "") -> None:
        self.field = field
        self.value = value
        self.domain = domain
        self.reason = reason
        msg = f"{field} = {short_repr(value)} is invalid: valid domain is {domain}"
        if reason:
            msg += f" ({reason})"
        super().__init__(msg)


class ConfigError(ValueError):
    """A scenario file or command line is malformed (unknown key, wrong type, bad syntax)."""


class UsageError(ValueError):
    """A command-line usage error: reported on stderr with exit status 2."""
