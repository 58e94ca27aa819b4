"""Build a translation into a shared library and call its entry points from Python through ctypes.

For tests and conformance checks (C equal to Python): :func:`build` compiles with the strict flags of the
project, :class:`CLibrary` calls an entry point with numpy arguments (arrays and records by pointer, in
place) and returns what it returns (a tuple for out-pointer results).
"""

from __future__ import annotations

import ctypes
import shutil
import subprocess
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numba.core import types as nt

from gripforce.codegen.translate.emit import Entry, Translation
from gripforce.codegen.translate.types import BOOL, INT, NONE, REAL, UINT, unlit

__all__ = ["STRICT_FLAGS", "BuildError", "CLibrary", "build"]

STRICT_FLAGS: tuple[str, ...] = ("-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-O2", "-ffp-contract=off")


class BuildError(RuntimeError):
    """The C compiler failed (or warned): its diagnostics are the message."""


def build(tr: Translation, directory: str | Path, name: str = "translated", cc: str | None = None,
          flags: Sequence[str] = STRICT_FLAGS) -> CLibrary:
    """Write ``name.h``/``name.c`` into ``directory``, compile them into ``lib<name>.so`` and load it.

    Any compiler output (a warning too) is a :class:`BuildError`.
    """
    d = Path(directory)
    d.mkdir(parents=True, exist_ok=True)
    (d / f"{name}.h").write_text(tr.header(), encoding="utf-8")
    (d / f"{name}.c").write_text(tr.source(f"{name}.h"), encoding="utf-8")
    compiler = cc or shutil.which("gcc") or "cc"
    lib = d / f"lib{name}.so"
    res = subprocess.run([compiler, *flags, "-fPIC", "-shared", f"{name}.c", "-o", lib.name, "-lm"], cwd=d,
                         capture_output=True, text=True)
    if res.returncode != 0 or res.stderr.strip():
        raise BuildError(f"{compiler} {' '.join(flags)} failed on {d / (name + '.c')}:\n{res.stderr}")
    return CLibrary(tr, lib)


class CLibrary:
    """The entry points of a built translation, callable with numpy arguments."""

    def __init__(self, tr: Translation, path: str | Path) -> None:
        self.translation = tr
        self.path = Path(path)
        self.dll = ctypes.CDLL(str(self.path))
        self._real = ctypes.c_float if tr.precision == "float" else ctypes.c_double
        self._np_real = np.float32 if tr.precision == "float" else np.float64
        self._calls = {name: self._wrap(e) for name, e in tr.entries.items()}

    def __getattr__(self, name: str) -> Callable[..., Any]:
        calls = self.__dict__.get("_calls", {})
        if name in calls:
            return calls[name]
        raise AttributeError(name)

    def __getitem__(self, name: str) -> Callable[..., Any]:
        """The entry point ``name`` (also when it is shadowed by an attribute, e.g. ``path``)."""
        return self._calls[name]

    def _scalar(self, t: Any) -> Any:
        return {REAL: self._real, INT: ctypes.c_int64, UINT: ctypes.c_uint64, BOOL: ctypes.c_int}[unlit(t)]

    def _elem_dtype(self, t: Any) -> np.dtype:
        return np.dtype({REAL: self._np_real, INT: np.int64, UINT: np.uint64, BOOL: np.bool_}[unlit(t)])

    def _wrap(self, e: Entry) -> Callable[..., Any]:
        fn = getattr(self.dll, e.c_name)
        conv: list[Callable[[Any], Any]] = []
        argtypes: list[Any] = []
        for i, t in enumerate(e.argtypes):
            if isinstance(t, nt.Record):
                st = e.structs[i]
                assert st is not None  # the translation names the struct of every record argument
                dt = self.translation.structs[st]
                conv.append(self._pointer(dt, f"argument {i} of {e.name}", record=True))
                argtypes.append(ctypes.c_void_p)
            elif isinstance(t, nt.Array):
                conv.append(self._pointer(self._elem_dtype(t.dtype), f"argument {i} of {e.name}"))
                argtypes.append(ctypes.c_void_p)
            else:
                conv.append(float if unlit(t) == REAL else int)  # numpy scalars too
                argtypes.append(self._scalar(t))
        outs = list(e.ret) if isinstance(e.ret, tuple) else []
        fn.argtypes = argtypes + [ctypes.c_void_p] * len(outs)
        fn.restype = None if e.ret == NONE or outs else self._scalar(e.ret)
        ret_bool = e.ret == BOOL

        def call(*args: Any) -> Any:
            if len(args) != len(conv):
                raise TypeError(f"{e.name} takes {len(conv)} arguments, {len(args)} given")
            cargs = [c(a) for c, a in zip(conv, args, strict=True)]
            cells = [self._scalar(t)() for t in outs]
            r = fn(*cargs, *[ctypes.addressof(c) for c in cells])
            if outs:
                return tuple(bool(c.value) if unlit(t) == BOOL else c.value for c, t in zip(cells, outs, strict=True))
            return bool(r) if ret_bool else r

        return call

    @staticmethod
    def _pointer(dtype: np.dtype, what: str, record: bool = False) -> Callable[[Any], int]:
        def conv(a: Any) -> int:
            if (not isinstance(a, np.ndarray) or a.dtype != dtype or not a.flags.c_contiguous
                    or (record and a.size != 1)):
                raise TypeError(f"{what} must be a C-contiguous numpy array of dtype {dtype}"
                                + (" (one record: an array of shape (1,) or ())" if record else ""))
            return a.ctypes.data

        return conv
