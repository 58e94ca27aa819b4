"""A translator from restricted, numba-compiled Python to C99 (see ``docs/translator.md``).

:func:`translate` turns njit functions (and every njit function they call) into one C99 translation unit
that, compiled with ``-ffp-contract=off`` and without ``-ffast-math``, computes bit for bit what numba
computes in double precision. The accepted subset is checked: anything outside it raises
:class:`TranslateError` naming the function, the line and the construct.
"""

from __future__ import annotations

import re
from collections.abc import Callable, Iterable, Mapping
from typing import Any

from numba.core import types as nt
from numba.core.typing.templates import Signature

from gripforce.codegen.translate.emit import Entry, Program, Translation
from gripforce.codegen.translate.errors import TranslateError
from gripforce.codegen.translate.frontend import py_function

__all__ = ["PRECISIONS", "Entry", "TranslateError", "Translation", "translate"]

PRECISIONS = ("double", "float")
_PREFIX = re.compile(r"^[A-Za-z][A-Za-z0-9_]*$")


def _argtypes(func: Any, disp: Any, sig: Any) -> tuple[Any, ...]:
    name = getattr(func, "__qualname__", repr(func))
    if sig is None:
        if disp is None:
            raise TranslateError(f"{name} is a plain Python function: pass its argument types")
        if len(disp.signatures) != 1:
            raise TranslateError(f"{name} has {len(disp.signatures)} compiled signatures; pass the argument types "
                                 "of the one to translate")
        return tuple(disp.signatures[0])
    if isinstance(sig, Signature):
        return tuple(sig.args)
    if isinstance(sig, (tuple, list)) and all(isinstance(t, nt.Type) for t in sig):
        return tuple(sig)
    raise TranslateError(f"the signature of {name} must be a tuple of numba types or a numba Signature, not {sig!r}")


def translate(functions: Callable[..., Any] | Iterable[Callable[..., Any]],
              signatures: Mapping[Any, Any] | Iterable[Any] | None = None, precision: str = "double",
              prefix: str = "gf_", *, struct_names: Mapping[Any, str] | None = None, export: bool = True,
              check_numba: bool = True, reserved: Iterable[str] = ()) -> Translation:
    """Translate the njit ``functions`` (and the njit functions they call) to C99.

    Parameters
    ----------
    functions
        The entry points: njit dispatchers (or plain functions, if ``signatures`` gives their types).
    signatures
        The numba argument types of each entry point: a mapping from function to types, or a sequence in the
        order of ``functions``; each a tuple of numba types or a numba ``Signature``. None (or a None entry)
        takes the dispatcher's only compiled signature.
    precision
        ``"double"`` (``real`` is ``double``: bit-equal to numba) or ``"float"`` (single precision: literals
        with an ``f`` suffix, the ``f`` variants of the math functions).
    prefix
        Starts every file-scope C name (functions, structs, constants, helpers, the ``real`` typedef).
    struct_names
        C names of record structs by numpy dtype; default ``<prefix><function>_<parameter>`` of the first
        parameter of that dtype.
    export
        True: the entry points have external linkage and prototypes. False: they are ``static`` too (the code
        that includes the translation must call them, or the compiler warns).
    check_numba
        Compile every translated function with numba for the inferred argument types and require numba's result
        type (a second, independent typing of the whole call tree).
    reserved
        File-scope C names the translation must not use (those of the code it is linked with).

    Returns
    -------
    Translation
        ``source()``/``header()`` texts, the entry points and the struct layouts.
    """
    if precision not in PRECISIONS:
        raise TranslateError(f"precision {precision!r} is not one of {', '.join(PRECISIONS)}")
    if not isinstance(prefix, str) or not _PREFIX.match(prefix):
        raise TranslateError(f"prefix {prefix!r} is not the start of a C identifier (a letter, then letters, digits "
                             "and _)")
    funcs = [functions] if callable(functions) else list(functions)
    if isinstance(signatures, Mapping):
        sigs = [signatures.get(f) for f in funcs]
    elif signatures is None:
        sigs = [None] * len(funcs)
    else:
        sigs = list(signatures)
        if len(sigs) != len(funcs):
            raise TranslateError(f"{len(sigs)} signatures for {len(funcs)} functions")
    program = Program(precision, prefix, struct_names, check_numba, tuple(reserved))
    entries = []
    for f, sig in zip(funcs, sigs, strict=True):
        py, disp = py_function(f)
        entries.append(program.function(py, disp, _argtypes(f, disp, sig), entry=export))
    return program.assemble(entries)
