"""The Python side: a function's source, its AST, its parameters and the values its names refer to."""

from __future__ import annotations

import ast
import builtins
import functools
import inspect
import textwrap
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from numba.core.dispatcher import Dispatcher

from gripforce.codegen.translate.errors import TranslateError

__all__ = ["MISSING", "Source", "load", "py_function"]

MISSING = object()


def py_function(obj: Any) -> tuple[Callable[..., Any], Dispatcher | None]:
    """``(python function, njit dispatcher or None)`` for a dispatcher or a plain function."""
    if isinstance(obj, Dispatcher):
        return obj.py_func, obj
    if inspect.isfunction(obj):
        return obj, None
    raise TranslateError(f"{obj!r} is neither an njit function nor a Python function")


@dataclass
class Source:
    """One function's parsed source."""

    func: Callable[..., Any]
    node: ast.FunctionDef
    text: str  # the dedented source the AST was parsed from
    name: str  # module.qualname
    line0: int  # node line + line0 = line in the file
    params: tuple[str, ...]
    defaults: dict[str, Any]

    def line(self, node: ast.AST | None) -> int | None:
        lineno = getattr(node, "lineno", None)
        return None if lineno is None else lineno + self.line0

    def excerpt(self, node: ast.AST | None) -> str:
        if node is None:
            return ""
        seg = ast.get_source_segment(self.text, node) or type(node).__name__
        seg = " ".join(seg.split())
        return seg if len(seg) <= 70 else seg[:67] + "..."

    def error(self, node: ast.AST | None, reason: str, construct: str | None = None) -> TranslateError:
        return TranslateError(reason, function=self.name, line=self.line(node),
                              construct=self.excerpt(node) if construct is None else construct)

    def lookup(self, name: str) -> Any:
        """The value of a free name (closure cell, module global or builtin), or MISSING."""
        code = self.func.__code__
        if name in code.co_freevars and self.func.__closure__ is not None:
            cell = self.func.__closure__[code.co_freevars.index(name)]
            try:
                return cell.cell_contents
            except ValueError:
                return MISSING
        if name in self.func.__globals__:
            return self.func.__globals__[name]
        return getattr(builtins, name, MISSING)


@functools.cache
def load(func: Callable[..., Any]) -> Source:
    """Parse ``func``'s source (cached per function)."""
    name = f"{func.__module__}.{func.__qualname__}"
    try:
        lines, first = inspect.getsourcelines(func)
    except (OSError, TypeError):
        raise TranslateError("its source code is not available", function=name) from None
    text = textwrap.dedent("".join(lines))
    tree = ast.parse(text)
    node = tree.body[0]
    if not isinstance(node, ast.FunctionDef):
        raise TranslateError("only plain `def` functions are translated", function=name)
    # The parsed text starts at the first decorator, which is line `first` of the file.
    src = Source(func, node, text, name, first - 1, (), {})
    a = node.args
    if a.vararg or a.kwarg or a.kwonlyargs:
        raise src.error(node, "*args, **kwargs and keyword-only parameters are not in the subset",
                        f"def {node.name}(...)")
    params = tuple(p.arg for p in a.posonlyargs + a.args)
    sig = inspect.signature(func)
    defaults = {p: sig.parameters[p].default for p in params
                if sig.parameters[p].default is not inspect.Parameter.empty}
    src.params = params
    src.defaults = defaults
    return src
