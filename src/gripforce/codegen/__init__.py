"""Dependency-free C99 for a scenario's estimator and controller, generated from the compiled Python source.

:func:`generate` returns the text of ``gripforce_ctrl.h``, ``gripforce_ctrl.c`` and ``example_main.c``;
:func:`write` puts them in a directory. The C is translated (:mod:`gripforce.codegen.translate`) from the same
numba-compiled functions the simulator and the real-time runner execute, so every registered controller and
estimator generates C, and in double precision the C computes the simulator's numbers bit for bit. See
``docs/codegen.md`` for the API and the fault codes.
"""

from gripforce.codegen.generate import FILES, PRECISIONS, CodegenError, check_supported, generate, write

__all__ = ["FILES", "PRECISIONS", "CodegenError", "check_supported", "generate", "write"]
