"""Dependency-free C99 code for a scenario's estimator and controller (``gripforce codegen``).

:func:`generate` returns the text of ``gripforce_ctrl.h``, ``gripforce_ctrl.c`` and ``example_main.c``;
:func:`write` puts them in a directory. The C mirrors the compiled Python kernels
(``gripforce.estimators._kernel``, ``gripforce.controllers._kernel``, ``gripforce.engine.controller_sample``)
operation by operation, with every configuration value of the scenario baked in as a named constant and the
state laid out exactly as the kernels' ``es``/``cs`` vectors. The layouts are read from the kernel modules'
offset constants and checked field by field, so a layout change makes generation fail instead of silently
producing C that computes something else. See ``docs/codegen.md`` for the API and the fault codes.
"""

from __future__ import annotations

import math
import re
import string
import warnings
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from gripforce.codegen import _templates as T
from gripforce.controllers import _kernel as CK
from gripforce.errors import ConfigError
from gripforce.estimators import _kernel as EK

__all__ = [
    "FILES",
    "PRECISIONS",
    "SUPPORTED_CONTROLLERS",
    "SUPPORTED_ESTIMATORS",
    "CodegenError",
    "check_supported",
    "generate",
    "write",
]

SUPPORTED_CONTROLLERS: tuple[str, ...] = ("vss", "vss-ao", "sta", "pi")
SUPPORTED_ESTIMATORS: tuple[str, ...] = ("none", "rls", "physical")
PRECISIONS: tuple[str, ...] = ("double", "float")
FILES: tuple[str, ...] = ("gripforce_ctrl.h", "gripforce_ctrl.c", "example_main.c")

_PREFIX_RE = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")


class CodegenError(ConfigError):
    """The scenario or the options cannot be turned into C (unsupported controller, estimator or prefix)."""


# ----------------------------------------------------------------------------------------------- layouts
# Sizes of the fields the generated C reads or writes (its loops hard-code them). The offsets, and any further
# fields, are discovered from the kernel modules' layout constants by _discover(); _check_used() then fails
# generation if a field the C uses has moved size or disappeared, so a layout change cannot silently
# desynchronise the C. (Changes of the kernels' arithmetic are caught by the equality tests.)
_USED_SIZES = {
    "S_THETA": 8, "S_XHAT": 4, "S_WP": 3, "S_NSAMP": 1, "S_DPREV": 1, "S_YPREV": 1, "S_YPREV2": 1, "S_UPREV": 1,
    "S_UPREV2": 1, "S_STATUS": 1, "S_V": 4, "S_W": 4, "S_EPS": 3, "S_QPREV": 1, "S_E1": 1, "S_SCR": 24,
    "S_RLS_VARTHETA": 8, "S_RLS_P": 64, "S_PHY_CHAIN": 10, "S_PHY_VARTHETA": 3, "S_PHY_P": 9, "S_PHY_REG": 4,
    "P_LAM": 4, "P_PHI": 4, "P_G0": 4, "P_G1": 4, "P_GC": 4, "P_H": 4, "P_THNOM": 8, "P_B1FLOOR": 1,
    "P_HFGAIN": 1, "P_TS": 1, "P_INVD": 3, "P_RLS_FORGET": 1, "P_RLS_PMAX": 1, "P_RLS_PMIN": 1, "P_RLS_INVZ": 1,
    "P_PHY_GRIP": 5, "P_PHY_LO": 3, "P_PHY_HI": 3, "P_PHY_NOM": 3, "P_PHY_FORGET": 1, "P_PHY_INVZ": 1,
    "P_PHY_AF": 25, "P_PHY_G0": 5, "P_PHY_G1": 5, "P_PHY_GC": 5, "P_PHY_AU": 25, "P_PHY_HU": 5, "P_PHY_R": 40,
    "P_CONF0": 1, "P_CONF1": 1, "S_CONF": 1, "S_CONFP": 1, "S_E1LP": 1, "P_E1A": 1, "P_E1OK": 1, "P_E1BAD": 1,
    "P_CONFL0": 1, "P_CONFL1": 1, "P_PHY_REFRESH": 1, "S_PHY_STALE": 1,
    "C_C": 1, "C_PSI1": 1, "C_PSI2": 1, "C_PSI3": 1, "C_PSI4": 1, "C_PSI5": 1, "C_KF": 1, "C_B1": 1,
    "C_B1FLOOR": 1, "C_K1": 1, "C_K2": 1, "C_KU": 1, "C_KP": 1, "C_KI": 1, "C_TS": 1,
    "CS_ACTIVE": 1, "CS_INT": 1, "CS_V": 1, "CS_S": 1, "CS_UEQ": 1,
}
# Per estimator kind: (prefix of its own state fields, end marker), (prefix of its own parameters, end marker).
_EST_LAYOUT = {
    EK.NONE: (("", "S_NCOMMON"), ("", None)),
    EK.RLS: (("S_RLS_", "S_RLS_N"), ("P_RLS_", "P_RLS_N")),
    EK.PHYSICAL: (("S_PHY_", "S_PHY_N"), ("P_PHY_", "P_PHY_N")),
}
_KIND_PREFIXES = ("S_RLS_", "S_PHY_", "P_RLS_", "P_PHY_")
_EST_KINDS = {"none": EK.NONE, "rls": EK.RLS, "physical": EK.PHYSICAL}
_CTRL_KINDS = {"vss": CK.VSS, "vss-ao": CK.VSS_AO, "sta": CK.STA, "pi": CK.PI}
_FIELD_DOC = {
    "P_LAM": "lambda1..4 [1/s]", "P_PHI": "exp(-lambda_j Ts)", "P_G0": "first-order-hold weight of y[k-1]",
    "P_G1": "first-order-hold weight of y[k]", "P_GC": "weight of the curvature estimate",
    "P_H": "zero-order-hold weight of u[k-1]", "P_THNOM": "nominal canonical theta (a1..4, b1..4)",
    "P_B1FLOOR": "projection floor on bhat1 [N/(V*s)]", "P_CONF0": "log10 of the variance at confidence 0",
    "P_CONF1": "log10 of the variance at confidence 1", "P_HFGAIN": "C_p B_p [N/(V*s)]", "P_TS": "Ts [s]",
    "P_RLS_FORGET": "forgetting factor", "P_RLS_PMAX": "trace bound of P", "P_RLS_PMIN": "floor of diag(P)",
    "P_RLS_P0": "initial P scale", "P_RLS_INVZ": "1 / regression scale [1/N]",
    "P_INVD": "1/(lambda1 - lambda_i), i = 2..4",
    "P_PHY_GRIP": "M [kg], B [N*s/m], K_u [N/V], k_s [N/m], b_s [N*s/m]",
    "P_PHY_LO": "box lower bounds m_w, b_w, k_w", "P_PHY_HI": "box upper bounds m_w, b_w, k_w",
    "P_PHY_NOM": "nominal workpiece m_w, b_w, k_w", "P_PHY_FORGET": "forgetting factor",
    "P_PHY_P0": "initial P scale", "P_PHY_INVZ": "1 / regression scale",
    "P_PHY_AF": "force chain 5x5 transition (row-major)", "P_PHY_G0": "force chain hold weights of y[k-1]",
    "P_PHY_G1": "force chain hold weights of y[k]", "P_PHY_GC": "force chain curvature weights",
    "P_PHY_AU": "input chain 5x5 transition (row-major)", "P_PHY_HU": "input chain ZOH weights",
    "P_PHY_R": "4x10 map chain states -> (z, phi_m, phi_b, phi_k)",
    "C_C": "sliding-surface gain c [1/s]", "C_PSI1": "psi1 [V/N]", "C_PSI2": "psi2 [V/N]", "C_PSI3": "psi3 [V/N]",
    "C_PSI4": "psi4 [V/N]", "C_PSI5": "psi5 [V/N]", "C_KF": "k_f [V]", "C_PHI": "boundary layer [N]",
    "C_B1": "fixed bhat1 [N/(V*s)] (0: estimated)", "C_B1FLOOR": "floor on estimated bhat1",
    "C_K1": "super-twisting k1", "C_K2": "super-twisting k2 [V/s]", "C_KU": "K_u [N/V]", "C_KP": "k_p [V/N]",
    "C_KI": "k_i [V/(N*s)]", "C_KA": "admittance gain [V/N]", "C_TS": "Ts [s]",
    "C_LPF_A": "force pre-filter coefficient", "C_BETA": "equivalent-control weight",
}


def _int_consts(module: Any, pattern: str) -> dict[str, int]:
    rx = re.compile(pattern)
    return {k: int(v) for k, v in vars(module).items()
            if rx.match(k) and isinstance(v, int) and not isinstance(v, bool)}


def _tile(fields: dict[str, int], start: int, end: int, n: int, what: str) -> list[tuple[str, int, int]]:
    """Sort fields by offset and give each the size up to the next; they must tile ``[start, end)``."""
    items = sorted(fields.items(), key=lambda kv: kv[1])
    offs = [o for _, o in items]
    if len(set(offs)) != len(offs) or (items and offs[0] != start) or end != n or (offs and offs[-1] >= end):
        raise CodegenError(f"codegen out of date: cannot read the {what} layout "
                           f"({dict(items)}, end {end}, vector length {n})")
    bounds = [*offs, end]
    return [(name, off, bounds[i + 1] - off) for i, (name, off) in enumerate(items)]


def _discover(ekind: int, n_es: int, n_ep: int, n_cp: int, n_cs: int) -> tuple[list, list, list, list]:
    """The ``(name, offset, size)`` layouts of es, ep, cp and cs, read from the kernel modules."""
    (s_pre, s_end), (p_pre, p_end) = _EST_LAYOUT[ekind]
    s_all = _int_consts(EK, r"^S_[A-Z0-9_]+$")
    common = {k: v for k, v in s_all.items() if not k.startswith(_KIND_PREFIXES) and v < EK.S_NCOMMON}
    es_lay = _tile(common, 0, EK.S_NCOMMON, EK.S_NCOMMON, "estimator state")
    if s_pre:
        own = {k: v for k, v in s_all.items() if k.startswith(s_pre) and k != s_end}
        es_lay += _tile(own, EK.S_NCOMMON, s_all[s_end], n_es, "estimator state")
    elif n_es != EK.S_NCOMMON:
        raise CodegenError(f"codegen out of date: estimator state has {n_es} entries, S_NCOMMON = {EK.S_NCOMMON}")
    ep_lay: list[tuple[str, int, int]] = []
    if p_pre:
        p_all = _int_consts(EK, r"^P_[A-Z0-9_]+$")
        common = {k: v for k, v in p_all.items() if not k.startswith(_KIND_PREFIXES) and v < EK.P_NCOMMON}
        ep_lay = _tile(common, 0, EK.P_NCOMMON, EK.P_NCOMMON, "estimator configuration")
        own = {k: v for k, v in p_all.items() if k.startswith(p_pre) and k != p_end}
        ep_lay += _tile(own, EK.P_NCOMMON, p_all[p_end], n_ep, "estimator configuration")
    cp_all = {k: v for k, v in _int_consts(CK, r"^C_[A-Z0-9_]+$").items() if k != "C_N"}
    cp_lay = _tile(cp_all, 0, CK.C_N, n_cp, "controller configuration")
    cs_all = {k: v for k, v in _int_consts(CK, r"^CS_[A-Z0-9_]+$").items() if k != "CS_N"}
    cs_lay = _tile(cs_all, 0, CK.CS_N, n_cs, "controller state")
    return es_lay, ep_lay, cp_lay, cs_lay


def _check_used(code: str, layouts: Sequence[Sequence[tuple[str, int, int]]]) -> None:
    """Every layout name the C uses must exist with the size the C assumes."""
    have = {name: size for lay in layouts for name, _, size in lay}
    for name, size in _USED_SIZES.items():
        if re.search(rf"\b{name}\b", code) and have.get(name) != size:
            raise CodegenError(f"codegen out of date: the C uses {name} of size {size}, the kernel layout has "
                               f"{'no such field' if name not in have else f'size {have[name]}'}")


# ------------------------------------------------------------------------------------------- formatting
def _lit(x: float, precision: str) -> str:
    """A C literal that is exactly ``x`` (double) or ``x`` rounded to single precision (float)."""
    x = float(x)
    if precision == "float":
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            x = float(np.float32(x))
    if math.isnan(x):
        return "NAN"
    if math.isinf(x):
        return "INFINITY" if x > 0 else "(-INFINITY)"
    if precision == "float":
        text = str(np.float32(x))  # shortest decimal that rounds back to this float
        return (text if ("." in text or "e" in text) else text + ".0") + "f"
    return repr(x)


_FLOAT_LIT = re.compile(r"(?<![\w.])(\d+\.\d+)(?![\w.])")
_COMMENT = re.compile(r"/\*.*?\*/", re.DOTALL)


def _single_literals(code: str) -> str:
    """Append ``f`` to the decimal literals of template code, leaving comments alone."""
    parts = []
    pos = 0
    for m in _COMMENT.finditer(code):
        parts.append(_FLOAT_LIT.sub(r"\1f", code[pos:m.start()]))
        parts.append(m.group(0))
        pos = m.end()
    parts.append(_FLOAT_LIT.sub(r"\1f", code[pos:]))
    return "".join(parts)


def _wrap(values: Sequence[str], indent: str = "    ", width: int = 110) -> str:
    lines: list[str] = []
    cur = indent
    for i, v in enumerate(values):
        item = v + ("," if i < len(values) - 1 else "")
        if len(cur) + len(item) + 1 > width and cur.strip():
            lines.append(cur.rstrip())
            cur = indent
        cur += item + " "
    if cur.strip():
        lines.append(cur.rstrip())
    return "\n".join(lines)


def _consts(layout: Sequence[tuple[str, int, int]], vec: np.ndarray, precision: str, used: set[str]) -> str:
    lines = []
    for name, off, size in layout:
        doc = _FIELD_DOC.get(name, "layout field")
        vals = [_lit(v, precision) for v in vec[off:off + size]]
        if name not in used:
            lines.append(f"/* {name} (not used by this controller) = {{{', '.join(vals)}}} -- {doc} */")
        elif size == 1:
            lines.append(f"static const real {name} = {vals[0]}; /* {doc} */")
        else:
            lines.append(f"static const real {name}[{size}] = {{ /* {doc} */\n{_wrap(vals)}\n}};")
    return "\n".join(lines)


def _derived(layout: Sequence[tuple[str, int, int]], ep: np.ndarray, precision: str, code: str) -> str:
    """Constants derived from ``ep`` in double precision for the single-precision code."""
    if "P_PHI_M1" not in code:
        return ""
    off = {name: o for name, o, _ in layout}["P_PHI"]
    vals = [_lit(ep[off + j] - 1.0, precision) for j in range(4)]
    return (f"\nstatic const real P_PHI_M1[4] = {{ /* P_PHI - 1, computed in double */\n{_wrap(vals)}\n}};")


def _offset_macros(layout: Sequence[tuple[str, int, int]]) -> str:
    return "\n".join(f"#define {name} {off} /* size {size} */" for name, off, size in layout)


# Scratch areas inside S_SCR: (name, size); their offsets come from the kernel module.
_SCRATCH = {"SCR_ZETA": 8, "SCR_PHI": 8, "SCR_PPHI": 8, "SCR_POLY": 9}


def _scratch_macros(es_lay: Sequence[tuple[str, int, int]]) -> str:
    scr = {name: (off, size) for name, off, size in es_lay}["S_SCR"]
    lines = []
    for name, size in _SCRATCH.items():
        off = int(getattr(EK, name))
        if not (scr[0] <= off and off + size <= scr[0] + scr[1]):
            raise CodegenError(f"codegen out of date: scratch {name} [{off}, {off + size}) is outside S_SCR")
        lines.append(f"#define {name} {off} /* scratch, size {size} */")
    return "\n" + "\n".join(lines)


def _comment_block(text: str) -> str:
    lines = text.replace("*/", "* /").rstrip("\n").splitlines()
    return "".join(f" *   {line}".rstrip() + "\n" for line in lines)


# ------------------------------------------------------------------------------------------- generation
def check_supported(scenario: Any) -> None:
    """Raise :class:`CodegenError` unless the scenario's controller and estimator can be generated."""
    if scenario.controller not in SUPPORTED_CONTROLLERS:
        raise CodegenError(f"controller {scenario.controller!r} is not supported by codegen; supported: "
                           f"{', '.join(SUPPORTED_CONTROLLERS)}")
    if scenario.estimator not in SUPPORTED_ESTIMATORS:
        raise CodegenError(f"estimator {scenario.estimator!r} is not supported by codegen; supported: "
                           f"{', '.join(SUPPORTED_ESTIMATORS)}")


def _check_prefix(prefix: str) -> str:
    if not isinstance(prefix, str) or not _PREFIX_RE.match(prefix):
        raise CodegenError(f"prefix {prefix!r} is not a C identifier prefix (letters, digits, _; "
                           "not starting with a digit)")
    return prefix


def _rename(code: str, internal_lower: Sequence[str], internal_upper: Sequence[str], prefix: str) -> str:
    """Prefix internal identifiers, then map the public ``gf_``/``GF_`` spelling to ``prefix``."""
    upper = prefix.upper()
    names = {n: "gf_" + n for n in internal_lower}
    names.update({n: "GF_" + n for n in internal_upper})
    if names:
        pat = re.compile(r"\b(" + "|".join(sorted(map(re.escape, names), key=len, reverse=True)) + r")\b")
        code = pat.sub(lambda m: names[m.group(1)], code)
    code = re.sub(r"\bgf_", prefix, code)
    return re.sub(r"\bGF_", upper, code)


_INTERNAL_FUNCS = ("pymax", "pymin", "est_update", "finite8", "zeta_from_bank", "prediction", "rls_update",
                   "polyval_at", "confidence", "canonical_closed_form_at", "canonical_from_physical",
                   "physical_regression", "sgn", "ctrl_step", "est_set_input", "controller_sample", "real")


def generate(scenario: Any = None, prefix: str = "gf_", precision: str = "double") -> dict[str, str]:
    """The C files for ``scenario`` (a :class:`gripforce.simulate.Scenario`, default: the reference one).

    ``prefix`` starts every generated identifier (upper-cased for macros), so that controllers generated
    with different prefixes link into one program. ``precision`` is ``"double"`` (bit-equal to the Python
    kernels) or ``"float"`` (single precision arithmetic; the API stays ``double``).
    """
    from gripforce import __version__
    from gripforce.simulate import Scenario, pack_cases

    sc = scenario if scenario is not None else Scenario()
    check_supported(sc)
    _check_prefix(prefix)
    if precision not in PRECISIONS:
        raise CodegenError(f"precision {precision!r} is not one of {', '.join(PRECISIONS)}")
    if precision == "float" and sc.estimator == "rls":
        raise CodegenError("the rls estimator cannot run in single precision (its 8-parameter regression has a "
                           "condition number of 1e7-1e9, beyond float's 7 digits: the loop fails); use "
                           "--estimator physical or double precision")
    packed = pack_cases([sc])
    ekind = _EST_KINDS[sc.estimator]
    ckind = _CTRL_KINDS[sc.controller]
    if packed.est_kind != ekind or packed.ctrl_kind != ckind:
        raise CodegenError(f"codegen out of date: kinds ({packed.est_kind}, {packed.ctrl_kind}) for "
                           f"({sc.estimator}, {sc.controller})")
    ep, es0, cp, cs0 = packed.ep[0], packed.es0[0], packed.cp[0], packed.cs0[0]
    es_lay, ep_lay, cp_lay, cs_lay = _discover(ekind, es0.shape[0], ep.shape[0], cp.shape[0], cs0.shape[0])

    single = precision == "float"
    real = "float" if single else "double"
    fabs, sqrt = ("fabsf", "sqrtf") if single else ("fabs", "sqrt")

    # --- the code body, specialised to the estimator and controller kinds
    if ekind == EK.NONE:
        est = T.EST_NONE
    else:
        if ekind == EK.RLS:
            decls, body, regression, helpers = "    real invz, z, p_worst;\n", T.EST_ADAPT_RLS, "", ""
            after_adapt = ""
        else:
            decls, body, helpers = "    real invz, v;\n", T.EST_ADAPT_PHYSICAL, T.EST_PHYSICAL_HELPERS
            regression = "    physical_regression(es, y, curv, adapt);\n"
            after_adapt = T.EST_PHYSICAL_FROZEN_REFRESH
        bank = T.BANK_INCREMENT if single else T.BANK_MIRROR
        est = T.EST_COMMON.replace("LOG10(", "log10f(" if single else "log10(") + helpers
        est += string.Template(T.EST_UPDATE).substitute(
            adapt_decls=decls, adapt_body=body.lstrip("\n"), regression=regression, bank_update=bank, fabs=fabs,
            after_adapt=after_adapt)
    ctrl = string.Template(T.CTRL).substitute(
        ctrl_decls=T.CTRL_DECLS.get(sc.controller, ""),
        ctrl_start=T.CTRL_START_PI if sc.controller == "pi" else T.CTRL_START_SMC,
        ctrl_law=string.Template(T.CTRL_LAW[sc.controller]).substitute(fabs=fabs, sqrt=sqrt))
    code = est + (T.SGN if "sgn(" in ctrl else "") + ctrl + T.API
    _check_used(code, (es_lay, ep_lay, cp_lay, cs_lay))
    used = {name for name, _, _ in ep_lay + cp_lay if re.search(rf"\b{name}\b", code)}
    uses_pmax = "PHY_PMAX" in code

    u_max = float(sc.simulation.u_max_V)
    Ts = float(sc.sample_period_s)
    common = {
        "version": __version__, "controller": sc.controller, "estimator": sc.estimator, "ts": repr(Ts),
        "precision": precision, "prefix": prefix,
    }
    head = string.Template(T.SOURCE_HEAD).substitute(
        common,
        es_layout=_offset_macros(es_lay) + _scratch_macros(es_lay), cs_layout=_offset_macros(cs_lay),
        ep_consts=(_consts(ep_lay, ep, precision, used) + _derived(ep_lay, ep, precision, code)) if ep_lay
        else "/* no estimator: no constants */",
        cp_consts=_consts(cp_lay, cp, precision, used),
        u_max_real=_lit(u_max, precision), phy_pmax=_lit(1e300, precision),
        es0=_wrap([_lit(v, precision) for v in es0]), cs0=_wrap([_lit(v, precision) for v in cs0]))
    if not uses_pmax:
        head = re.sub(r"static const real PHY_PMAX = [^\n]*\n", "", head)
    source = head + code
    if single:
        source = _single_literals(source)
    upper_names = (["SAT_MAX", "PHY_PMAX", "ES0", "CS0", "P_PHI_M1", *_SCRATCH]
                   + [n for n, _, _ in es_lay + ep_lay + cp_lay + cs_lay])
    source = _rename(source, _INTERNAL_FUNCS, upper_names, prefix)

    header = string.Template(T.HEADER).substitute(
        common, u_max=f"{u_max:g}", scenario_comment=_comment_block(sc.to_toml()),
        ts_literal=repr(Ts), u_max_literal=repr(u_max), single="1" if single else "0",
        es_n=str(es0.shape[0]), cs_n=str(cs0.shape[0]), real=real)
    header = _rename(header, (), (), prefix)

    files = {"gripforce_ctrl.h": header, "gripforce_ctrl.c": source,
             "example_main.c": _example(sc, packed, common, prefix)}
    return files


def _example(sc: Any, packed: Any, common: Mapping[str, str], prefix: str) -> str:
    from gripforce.simulate import MULTISINE_FREQS_HZ

    p = sc.protocol
    Ts = sc.sample_period_s
    n_id = int(round(p.identification_s / Ts))
    n_f = int(round(p.force_phase_s / Ts))
    amp = p.excitation_amplitude_V if p.excitation != "none" else 0.0
    Ad, Bd, C = packed.Ad[0], packed.Bd[0], packed.C[0]
    text = string.Template(T.EXAMPLE).substitute(
        common,
        id_s=f"{p.identification_s:g}", force_s=f"{p.force_phase_s:g}", force_N=f"{p.force_N:g}",
        exc_offset=f"{p.excitation_offset_V:g}", exc_amp=f"{amp:g}",
        freeze_force="0" if p.adapt_during_force else "1",
        noise_std=f"{sc.sensor.noise_std_N:g}", seed=str(int(sc.sensor.seed)),
        n_id=str(n_id), n_force=str(n_f), ts_literal=repr(float(Ts)), force_literal=repr(float(p.force_N)),
        exc_offset_literal=repr(float(p.excitation_offset_V)), exc_amp_literal=repr(float(amp)),
        ad=",\n".join("    {" + ", ".join(repr(float(v)) for v in row) + "}" for row in Ad),
        bd=", ".join(repr(float(v)) for v in Bd), cy=", ".join(repr(float(v)) for v in C),
        freqs=", ".join(repr(float(f)) for f in MULTISINE_FREQS_HZ),
        noise_std_literal=repr(float(sc.sensor.noise_std_N)))
    if p.excitation == "prbs" or p.reference != "step":
        note = (f" * Note: the scenario's protocol ({p.excitation} excitation, {p.reference} reference) is not "
                "reproduced here;\n * this example runs the multisine identification and the force step.\n")
        text = text.replace(" * Not modelled here:", note + " * Not modelled here:", 1)
    return _rename(text, (), (), prefix)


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
