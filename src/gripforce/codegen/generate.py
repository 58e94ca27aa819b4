"""The generator: a scenario's board step, estimator and controller as dependency-free C99.

Nothing here writes an algorithm in C. The functions the real-time runner calls (:mod:`gripforce.sim.board`),
with the estimator and controller they dispatch to by type, are translated from their numba-compiled source by
:mod:`gripforce.codegen.translate`; the parameter records are baked in as ``static const`` structs; a thin API
(``gf_init``, ``gf_observe``, ``gf_step`` ...) passes them in. The example program's plant, noise and excitation
are translated from the simulator's own functions the same way.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import numba
import numpy as np

from gripforce import registry
from gripforce.codegen import c_grasp, c_text
from gripforce.codegen.translate import TranslateError, translate
from gripforce.codegen.translate.calls import GENERIC
from gripforce.errors import ConfigError
from gripforce.layout import new_record

__all__ = ["FILES", "PRECISIONS", "CodegenError", "check_supported", "generate", "layouts", "write"]

PRECISIONS: tuple[str, ...] = ("double", "float")
FILES: tuple[str, ...] = ("gripforce_ctrl.h", "gripforce_ctrl.c", "example_main.c")
_PREFIX_RE = re.compile(r"^[A-Za-z][A-Za-z0-9_]*$")
API = ("init", "observe", "freeze", "step", "status", "clear_faults", "state", "phase")


class CodegenError(ConfigError):
    """The scenario or the options cannot be turned into C."""


def _install_dispatch() -> None:
    """Let the translator resolve the registry's generic steps the way numba does: by the parameter record type."""
    if registry.controller_step in GENERIC:
        return

    def by_type(family: str, attr: str) -> Any:
        def resolve(argtypes: tuple[Any, ...]) -> Any:
            return getattr(registry._spec_of_type(argtypes[0], family), attr)

        return resolve

    GENERIC[registry.controller_step] = by_type("controller", "step")
    GENERIC[registry.estimator_update] = by_type("estimator", "step")
    GENERIC[registry.estimator_input] = by_type("estimator", "set_input")


def check_supported(scenario: Any) -> None:
    """Every registered controller and estimator generates C: this checks the names and the precision rules."""
    registry.get("controller", scenario.controller)
    registry.get("estimator", scenario.estimator or "none")


def _check_options(sc: Any, prefix: str, precision: str) -> None:
    if not isinstance(prefix, str) or not _PREFIX_RE.match(prefix):
        raise CodegenError(f"prefix {prefix!r} is not a C identifier prefix (a letter, then letters, digits and _)")
    if precision not in PRECISIONS:
        raise CodegenError(f"precision {precision!r} is not one of {', '.join(PRECISIONS)}")
    if precision == "float" and sc.estimator == "rls":
        raise CodegenError("the rls estimator cannot run in single precision (its 8-parameter regression has a "
                           "condition number of 1e7-1e9, beyond float's 7 digits: the loop fails); use "
                           "--estimator physical or double precision")


def _c_name(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9_]", "_", text)


def _records(sc: Any) -> dict[str, np.ndarray]:
    """Every record the board step reads or writes, packed for the scenario (as the Runner packs them)."""
    from gripforce.sim import board
    from gripforce.sim.case import pack_algorithms

    p = pack_algorithms(sc)
    bp = new_record(board.PARAMS, {"u_max": sc.simulation.u_max_V,
                                   "y_bound": board.PLAUSIBILITY_FACTOR * sc.simulation.force_limit_N})
    recs = {"bp": bp, "bs": new_record(board.STATE), "ep": p.ep, "es": p.es, "eo": p.eo, "cp": p.cp, "cs": p.cs,
            "co": p.co}
    if sc.grasp is not None:
        from gripforce.sim.supervisor import pack_supervisor

        recs["gp"], recs["gs"] = pack_supervisor(sc)
    return recs


def _order(sc: Any) -> tuple[str, ...]:
    """The record arguments of the translated board step, in order."""
    if sc.grasp is not None:
        return ("bp", "bs", "gp", "gs", "ep", "es", "eo", "cp", "cs", "co")
    return ("bp", "bs", "ep", "es", "eo", "cp", "cs", "co")


def _translate_board(sc: Any, recs: dict[str, np.ndarray], prefix: str, precision: str) -> Any:
    from gripforce.sim import board

    _install_dispatch()
    T = {k: numba.from_dtype(v.dtype) for k, v in recs.items()}
    f8 = numba.float64
    order = _order(sc)
    est, ctl = _c_name(sc.estimator or "none"), _c_name(sc.controller)
    names = {recs["bp"].dtype: f"{prefix}board_params", recs["bs"].dtype: f"{prefix}board_state",
             recs["ep"].dtype: f"{prefix}{est}_params", recs["es"].dtype: f"{prefix}{est}_state",
             recs["eo"].dtype: f"{prefix}estimate", recs["cp"].dtype: f"{prefix}{ctl}_params",
             recs["cs"].dtype: f"{prefix}{ctl}_state", recs["co"].dtype: f"{prefix}control_output"}
    if sc.grasp is not None:
        from gripforce.sim import grasp_board

        names[recs["gp"].dtype] = f"{prefix}grasp_params"
        names[recs["gs"].dtype] = f"{prefix}grasp_state"
        sigs: dict[Any, tuple[Any, ...]] = {grasp_board.grasp_step: (*(T[k] for k in order), f8, numba.int64),
                                            grasp_board.phase: (T["gs"],), board.status: (T["bs"], T["eo"])}
    else:
        sigs = {board.observe: (*(T[k] for k in order), f8, f8),
                board.step: (*(T[k] for k in order), f8, f8, f8), board.status: (T["bs"], T["eo"])}
    try:
        return translate(list(sigs), sigs, precision=precision, prefix=prefix, struct_names=names, export=False,
                         check_numba=False, reserved=[prefix + a for a in API])
    except TranslateError as exc:
        raise CodegenError(f"cannot translate {sc.controller} with estimator {sc.estimator} to C: {exc}") from None


def _translate_example(prefix: str) -> Any:
    from gripforce.plant import sampled
    from gripforce.sim import noise, protocol

    f8, i8 = numba.float64, numba.int64
    lin = numba.from_dtype(sampled.LINEAR)
    sigs: dict[Any, tuple[Any, ...]] = {noise.case_seed: (i8, i8),
                                        noise.next_normal: (numba.types.Array(numba.uint64, 1, "C"),),
                                        protocol.multisine_at: (f8, f8, f8), sampled.force: (lin, f8, f8, f8, f8),
                                        sampled.zoh_step: (lin, f8, f8, f8, f8, f8)}
    return translate(list(sigs), sigs, precision="double", prefix=prefix + "ex_",
                     struct_names={sampled.LINEAR: prefix + "ex_plant"}, export=False, check_numba=False)


def generate(scenario: Any = None, prefix: str = "gf_", precision: str = "double") -> dict[str, str]:
    """The C files for ``scenario`` (a :class:`gripforce.simulate.Scenario`; default: the reference one).

    ``prefix`` starts every generated identifier (upper-cased for macros), so that controllers generated with
    different prefixes link into one program. ``precision`` is ``"double"`` (bit-equal to the Python kernels)
    or ``"float"`` (single-precision arithmetic; the API stays ``double``).
    """
    from gripforce import __version__
    from gripforce.plant import sampled
    from gripforce.scenario import Scenario

    sc = scenario if scenario is not None else Scenario()
    check_supported(sc)
    _check_options(sc, prefix, precision)
    recs = _records(sc)
    tr = _translate_board(sc, recs, prefix, precision)
    ex = _translate_example(prefix) if sc.grasp is None else None
    info = c_text.Info(version=__version__, controller=sc.controller, estimator=sc.estimator or "none",
                       Ts=float(sc.sample_period_s), precision=precision, prefix=prefix,
                       u_max=float(sc.simulation.u_max_V), y_bound=float(recs["bp"]["y_bound"][0]),
                       scenario_toml=sc.to_toml())
    if sc.grasp is not None:
        structs = {k: tr.entries["grasp_step"].structs[i] for i, k in enumerate(_order(sc))}
        return {
            "gripforce_ctrl.h": c_grasp.header(info, tr, structs),
            "gripforce_ctrl.c": c_grasp.source(info, tr, structs, recs),
            "example_main.c": c_grasp.example(info),
        }
    structs = {k: tr.entries["step"].structs[i] for i, k in enumerate(_order(sc))}
    plant = sampled.pack_linear(sc.gripper, sc.workpiece, sc.sample_period_s)
    return {
        "gripforce_ctrl.h": c_text.header(info, tr, structs),
        "gripforce_ctrl.c": c_text.source(info, tr, structs, recs),
        "example_main.c": c_text.example(info, ex, plant, sc.protocol, sc.sensor),
    }


def layouts(scenario: Any = None, prefix: str = "gf_", precision: str = "double") -> dict[str, np.dtype]:
    """The numpy dtypes of the C structs of the generated code, by record key (``"bs"``, ``"es"``, ``"eo"`` ...).

    In double precision they are the records' own dtypes; in single precision float32 fields at C's offsets.
    """
    from gripforce.scenario import Scenario

    sc = scenario if scenario is not None else Scenario()
    _check_options(sc, prefix, precision)
    recs = _records(sc)
    tr = _translate_board(sc, recs, prefix, precision)
    names = tr.entries["grasp_step" if sc.grasp is not None else "step"].structs
    return {k: tr.structs[names[i]] for i, k in enumerate(_order(sc))}


def write(scenario: Any = None, out_dir: str | Path = ".", prefix: str = "gf_", precision: str = "double"
          ) -> list[Path]:
    """Generate and write the files into ``out_dir`` (created if needed); returns their paths."""
    files = generate(scenario, prefix=prefix, precision=precision)
    d = Path(out_dir)
    d.mkdir(parents=True, exist_ok=True)
    paths = []
    for name, text in files.items():
        path = d / name
        path.write_text(text, encoding="utf-8")
        paths.append(path)
    return paths
