"""Exceptions raised by gripforce for invalid input."""

from __future__ import annotations

__all__ = ["ConfigError", "ParameterError", "UsageError"]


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
        msg = f"{field} = {value!r} is invalid: valid domain is {domain}"
        if reason:
            msg += f" ({reason})"
        super().__init__(msg)


class ConfigError(ValueError):
    """A scenario file or command line is malformed (unknown key, wrong type, bad syntax)."""


class UsageError(ValueError):
    """A command-line usage error: reported on stderr with exit status 2."""
