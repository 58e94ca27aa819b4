"""The translator's error: where (function, line), what (the construct) and why."""

from __future__ import annotations

__all__ = ["TranslateError"]


class TranslateError(ValueError):
    """A function cannot be translated to C: it leaves the accepted subset or is ill-typed.

    Attributes
    ----------
    function : str
        Qualified name of the Python function (``module.qualname``), empty if not known.
    line : int or None
        Line number in the function's source file.
    construct : str
        The offending construct (a source excerpt or a short description).
    reason : str
        Why it is refused.
    """

    def __init__(self, reason: str, *, function: str = "", line: int | None = None, construct: str = "") -> None:
        self.function = function
        self.line = line
        self.construct = construct
        self.reason = reason
        where = function or "translate"
        if line is not None:
            where += f", line {line}"
        what = f" `{construct}`" if construct else ""
        super().__init__(f"{where}:{what} {reason}")
