"""Sphinx helpers of the gripforce documentation build (``docs/conf.py`` loads this as an extension).

- :func:`reexports` gives the autosummary module template the names a module's ``__all__`` takes from elsewhere,
  each as the full name where it is defined, so that every object is described once, where it is defined, and a
  package's page still lists (and links) what users import from it.
- :func:`check_nothing_compiled` fails the build if it compiled or loaded any numba function: the build imports
  every module (autodoc) and must run nothing.
"""

from __future__ import annotations

import gc
import importlib
from typing import Any


def _home(obj: Any, module: str, name: str) -> str:
    obj = getattr(obj, "py_func", obj)  # a numba dispatcher: the Python function it compiles
    home = getattr(obj, "__module__", None) or module
    return f"{home}.{getattr(obj, '__qualname__', name)}"


def reexports(module: str) -> list[str]:
    """Names, where defined, of the classes and functions in ``module.__all__`` defined in another module: full
    names, or relative to ``module`` for its own submodules."""
    mod = importlib.import_module(module)
    out = []
    for name in getattr(mod, "__all__", ()):
        obj = getattr(mod, name, None)
        if not (isinstance(obj, type) or callable(obj)) or getattr(obj, "__module__", module) == module:
            continue
        home = _home(obj, module, name)
        if home.startswith(module + "."):  # autosummary takes names below the current module relative to it
            out.append(home[len(module) + 1:])
        elif home.startswith("gripforce."):  # the package's own objects; third-party ones are not documented here
            out.append(home)
    return out


def check_nothing_compiled(app: Any, exception: BaseException | None) -> None:
    """``build-finished``: raise if any numba function was compiled or loaded from the cache during the build."""
    if exception is not None:
        return
    from numba.core.dispatcher import Dispatcher
    from sphinx.errors import ExtensionError

    used = sorted({f"{d.py_func.__module__}.{d.py_func.__qualname__}" for d in gc.get_objects()
                   if isinstance(d, Dispatcher) and d.overloads})
    if used:
        raise ExtensionError("the documentation build ran compiled code (a module does work at import): "
                             + ", ".join(used[:10]))


def setup(app: Any) -> dict[str, Any]:
    app.connect("build-finished", check_nothing_compiled)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
