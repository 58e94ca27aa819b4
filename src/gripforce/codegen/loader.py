"""Build generated C into a shared library and drive it from Python (tests, conformance checks, benchmarks).

:func:`build_controller` writes a scenario's files, compiles ``gripforce_ctrl.c`` with the project's strict flags
into a shared library, and returns a :class:`GeneratedController` whose methods are the C API and whose
:attr:`~GeneratedController.state` is the C ``gf_state`` seen as numpy records, byte for byte.
"""

from __future__ import annotations

import ctypes
import shutil
import subprocess
from pathlib import Path
from typing import Any

import numpy as np

from gripforce.codegen.c_grasp import STATE as _GRASP_STATE
from gripforce.codegen.c_text import _STATE
from gripforce.codegen.generate import CodegenError, layouts, write
from gripforce.codegen.translate.build import STRICT_FLAGS

__all__ = ["GeneratedController", "build_controller", "compile_c"]


def compile_c(directory: Path, sources: list[str], output: str, *, shared: bool = False,
              flags: tuple[str, ...] = STRICT_FLAGS) -> Path:
    """Compile ``sources`` in ``directory`` with gcc and the strict flags; any diagnostic is a :class:`CodegenError`."""
    cc = shutil.which("gcc") or "cc"
    extra = ["-fPIC", "-shared"] if shared else []
    res = subprocess.run([cc, *flags, *extra, *sources, "-o", output, "-lm"], cwd=directory, capture_output=True,
                         text=True)
    if res.returncode != 0 or res.stderr.strip():
        raise CodegenError(f"{cc} {' '.join(flags)} failed on {', '.join(sources)} in {directory}:\n{res.stderr}")
    return directory / output


class GeneratedController:
    """The C API of a built ``gripforce_ctrl.c``; the state lives in a numpy buffer (:attr:`state`)."""

    def __init__(self, library: Path, prefix: str, state_dtype: np.dtype, *, grasp: bool = False) -> None:
        self.dll = ctypes.CDLL(str(library))
        self.grasp = grasp
        self.state = np.zeros(1, dtype=state_dtype)
        self._ptr = ctypes.c_void_p(self.state.ctypes.data)
        d, i, v = ctypes.c_double, ctypes.c_int, ctypes.c_void_p
        self._fns: dict[str, Any] = {}
        api = ((("init", [v], None), ("step", [v, d, ctypes.c_int64], d), ("phase", [v], i), ("freeze", [v, i], None),
                ("status", [v], i), ("clear_faults", [v], None)) if grasp else
               (("init", [v], None), ("observe", [v, d, d], d), ("freeze", [v, i], None), ("step", [v, d, d, d], d),
                ("status", [v], i), ("clear_faults", [v], None)))
        for name, args, res in api:
            fn = getattr(self.dll, prefix + name)
            fn.argtypes = args
            fn.restype = res
            self._fns[name] = fn
        self.init()

    def init(self) -> None:
        self._fns["init"](self._ptr)

    def observe(self, y_N: float, u_V: float) -> float:
        return float(self._fns["observe"](self._ptr, float(y_N), float(u_V)))

    def freeze(self, frozen: bool = True) -> None:
        self._fns["freeze"](self._ptr, 1 if frozen else 0)

    def step(self, y_N: float, y_ref_N: float | None = None, y_ref_dot_N_per_s: float = 0.0, *,
             encoder_count: int | None = None) -> float:
        """``gf_step``: ``(y, y_ref, y_ref_dot)``, or for a grasp scenario ``(y, encoder_count)``."""
        if self.grasp:
            return float(self._fns["step"](self._ptr, float(y_N), int(encoder_count or 0)))
        if y_ref_N is None:
            raise TypeError("step(y_N, y_ref_N): the reference force is needed outside the grasp protocol")
        return float(self._fns["step"](self._ptr, float(y_N), float(y_ref_N), float(y_ref_dot_N_per_s)))

    @property
    def phase(self) -> int:
        """``gf_phase`` (grasp scenarios): an index into :data:`gripforce.sim.supervisor.PHASES`."""
        return int(self._fns["phase"](self._ptr))

    @property
    def status(self) -> int:
        return int(self._fns["status"](self._ptr))

    def clear_faults(self) -> None:
        self._fns["clear_faults"](self._ptr)

    def part(self, member: str) -> np.ndarray:
        """A one-element record view of one member of the state (``"est"``, ``"estimate"``, ``"ctrl"`` ...)."""
        return self.state[member].reshape(1)


def build_controller(scenario: Any, directory: str | Path, *, precision: str = "double", prefix: str = "gf_"
                     ) -> GeneratedController:
    """Generate the scenario's C into ``directory``, build it as a shared library and load it."""
    d = Path(directory)
    write(scenario, d, prefix=prefix, precision=precision)
    lib = compile_c(d, ["gripforce_ctrl.c"], "libgripforce_ctrl.so", shared=True)
    parts = layouts(scenario, prefix=prefix, precision=precision)
    align = 4 if precision == "float" else 8
    names, formats, offsets = [], [], []
    off = 0
    grasp = getattr(scenario, "grasp", None) is not None
    for member, key, _ in (_GRASP_STATE if grasp else _STATE):
        dt = parts[key]
        off = -(-off // align) * align
        names.append(member)
        formats.append(dt)
        offsets.append(off)
        off += dt.itemsize
    state = np.dtype({"names": names, "formats": formats, "offsets": offsets, "itemsize": -(-off // align) * align})
    return GeneratedController(lib, prefix, state, grasp=grasp)
