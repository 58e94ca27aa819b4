"""The one list of algorithms: every controller and estimator registers here, and everything reads it.

The CLI's choices and help, the docs' tables, sweeps, the simulator, the real-time runner and the C generator
all come from this registry, in the manner of Gymnasium's ``register``/``make``. An algorithm is one module
that declares its configuration (a frozen dataclass), its parameter and state layouts
(:func:`gripforce.layout.record`), a ``pack`` function from configuration to records, and a compiled step in
the restricted Python that the C translator accepts; it then calls
:func:`gripforce.controllers.register` or :func:`gripforce.estimators.register`.

Dispatch is by type, at compile time. The engine calls the generic :func:`controller_step`,
:func:`estimator_update` and :func:`estimator_input`; when numba compiles a call, the numba type of the
parameter record selects the algorithm's own step, so a case compiles only the algorithms it uses and the
time loop has no branch on the algorithm.
"""

from __future__ import annotations

import dataclasses
import importlib
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numba
import numpy as np
from numba.core.registry import CPUDispatcher
from numba.extending import overload

from gripforce.errors import ConfigError

__all__ = [
    "FAMILIES",
    "AlgorithmSpec",
    "PackContext",
    "controller_step",
    "estimator_input",
    "estimator_update",
    "get",
    "names",
    "register",
    "unregister",
]

FAMILIES = ("controller", "estimator")
_ENTRY_POINT_GROUP = "gripforce.algorithms"  # third-party packages: a module that registers on import


@dataclass(frozen=True)
class PackContext:
    """What packing may depend on besides the algorithm's own configuration.

    Attributes
    ----------
    gripper : gripforce.params.Gripper
        The gripper model the algorithm assumes (the scenario's ``model_gripper``, else its gripper).
    sample_period_s : float
        Sample period Ts [s].
    estimator : object or None
        The configuration of the estimator that runs beside a controller (None without one): a controller
        may use its canonical-form poles.
    """

    gripper: Any
    sample_period_s: float
    estimator: Any = None


@dataclass(frozen=True)
class AlgorithmSpec:
    """A registered controller or estimator.

    Attributes
    ----------
    family : {"controller", "estimator"}
    name : str
        The name users type (``"vss-ao"``).
    config : type
        Its frozen configuration dataclass (a :class:`gripforce.params.Params`).
    params, state : numpy.dtype
        Its parameter and state layouts.
    pack : callable
        ``pack(config, ctx) -> (params, state)``: one-element record arrays for a :class:`PackContext`.
    step : numba dispatcher
        Controller: ``step(p, s, out, est, y, y_ref, y_ref_dot) -> u`` [V], with ``out`` the controller output
        record and ``est`` the estimator's. Estimator: ``step(p, s, out, y, adapt)``, taking the force sample.
    set_input : numba dispatcher or None
        Estimator only: ``set_input(p, s, out, u)``, the input [V] held from this sample to the next.
    summary : str
        One line for the CLI help and the docs.
    uses_estimator : bool
        Controller only: it reads the estimator's output, so it needs one.
    module : str
        The module that registered it.
    """

    family: str
    name: str
    config: type
    params: np.dtype
    state: np.dtype
    pack: Callable[[Any, PackContext], tuple[np.ndarray, np.ndarray]]
    step: Any
    summary: str
    set_input: Any = None
    uses_estimator: bool = False
    module: str = ""

    def default_config(self) -> Any:
        return self.config()


_REGISTRY: dict[str, dict[str, AlgorithmSpec]] = {f: {} for f in FAMILIES}
_BY_DTYPE: dict[np.dtype, AlgorithmSpec] = {}  # parameter record layout -> spec
_BY_TYPE: dict[Any, AlgorithmSpec] = {}  # its numba type -> spec, built on first dispatch (numba types cost ~4 ms)
_LOADED = False
_PLUGINS_LOADED = False


def _check_dispatcher(obj: Any, what: str) -> None:
    if numba.config.DISABLE_JIT and callable(obj):  # plain Python: njit returned the function itself
        return
    if not isinstance(obj, CPUDispatcher):
        raise TypeError(f"{what} must be a numba.njit function, got {type(obj).__name__}")


def register(spec: AlgorithmSpec) -> AlgorithmSpec:
    """Add an algorithm; registering a name again from the same module replaces it (a reload)."""
    if spec.family not in FAMILIES:
        raise ValueError(f"family must be one of {FAMILIES}, got {spec.family!r}")
    if not isinstance(spec.name, str) or not spec.name or spec.name.strip() != spec.name or "," in spec.name:
        raise ValueError(f"invalid {spec.family} name {spec.name!r}")
    if not (dataclasses.is_dataclass(spec.config) and isinstance(spec.config, type)):
        raise TypeError(f"{spec.family} {spec.name!r}: config must be a dataclass type")
    for layout in (spec.params, spec.state):
        if not isinstance(layout, np.dtype) or layout.names is None:
            raise TypeError(f"{spec.family} {spec.name!r}: layouts must be record dtypes (gripforce.layout.record)")
    _check_dispatcher(spec.step, f"{spec.family} {spec.name!r} step")
    if spec.family == "estimator":
        _check_dispatcher(spec.set_input, f"estimator {spec.name!r} set_input")
    old = _REGISTRY[spec.family].get(spec.name)
    if old is not None and old.module != spec.module:
        raise ValueError(f"{spec.family} {spec.name!r} is already registered by {old.module}")
    other = _BY_DTYPE.get(spec.params)
    if other is not None and (other.family, other.name) != (spec.family, spec.name):
        raise ValueError(f"{spec.family} {spec.name!r} reuses the parameter layout of {other.family} {other.name!r}")
    if old is not None:
        _BY_DTYPE.pop(old.params, None)
    _REGISTRY[spec.family][spec.name] = spec
    _BY_DTYPE[spec.params] = spec
    _BY_TYPE.clear()
    return spec


def unregister(family: str, name: str) -> AlgorithmSpec:
    """Remove a registered algorithm (plug-ins in tests; the built-ins come back only by re-import)."""
    spec = get(family, name)
    del _REGISTRY[family][name]
    _BY_DTYPE.pop(spec.params, None)
    _BY_TYPE.clear()
    return spec


def _load(*, plugins: bool = True) -> None:
    """Import the built-in algorithms (once), then, if asked, any installed plug-ins (once)."""
    global _LOADED, _PLUGINS_LOADED
    if not _LOADED:
        _LOADED = True
        importlib.import_module("gripforce.estimators")
        importlib.import_module("gripforce.controllers")
    if plugins and not _PLUGINS_LOADED:
        # Scanning the installed distributions costs ~60 ms (importlib.metadata included), so a built-in name
        # never pays it: get() looks at the plug-ins only for a name the built-ins do not have.
        from importlib.metadata import entry_points

        _PLUGINS_LOADED = True
        for ep in entry_points(group=_ENTRY_POINT_GROUP):
            ep.load()


def names(family: str) -> tuple[str, ...]:
    """The registered names of a family (built-ins and installed plug-ins), in registration order."""
    _load()
    return tuple(_REGISTRY[family])


def get(family: str, name: str) -> AlgorithmSpec:
    """The spec of a registered algorithm; :class:`ConfigError` naming the valid ones if unknown."""
    if not isinstance(name, str):
        raise ConfigError(f"{family} name must be a str, got {type(name).__name__}")
    _load(plugins=False)
    spec = _REGISTRY[family].get(name)
    if spec is None:
        _load()
        spec = _REGISTRY[family].get(name)
    if spec is None:
        raise ConfigError(f"unknown {family} {name!r}; valid {family}s: {', '.join(_REGISTRY[family])}")
    return spec


def spec_of_record(dtype: np.dtype) -> AlgorithmSpec:
    """The algorithm whose parameter layout is ``dtype``."""
    return _BY_DTYPE[dtype]


def _spec_of_type(typ: Any, family: str) -> AlgorithmSpec:
    if not _BY_TYPE:
        _BY_TYPE.update((numba.from_dtype(dt), sp) for dt, sp in _BY_DTYPE.items())
    spec = _BY_TYPE.get(typ)
    if spec is None or spec.family != family:
        raise TypeError(f"no registered {family} has the parameter record type {typ}")
    return spec


# ---------------------------------------------------------------------------------------------- dispatch
# The plain-Python bodies run with NUMBA_DISABLE_JIT=1; compiled callers get the overloads below.
def controller_step(p: Any, s: Any, out: Any, est: Any, y: float, yd: float, yd_dot: float) -> float:
    """One step of the controller whose parameter record is ``p``; returns the unsaturated voltage [V]."""
    return spec_of_record(p.dtype).step(p, s, out, est, y, yd, yd_dot)


def estimator_update(p: Any, s: Any, out: Any, y: float, adapt: bool) -> None:
    """Take the force sample ``y`` [N] into the estimator whose parameter record is ``p``."""
    spec_of_record(p.dtype).step(p, s, out, y, adapt)


def estimator_input(p: Any, s: Any, out: Any, u: float) -> None:
    """Record the input ``u`` [V] held from this sample to the next."""
    spec_of_record(p.dtype).set_input(p, s, out, u)


@overload(controller_step, inline="always")
def _controller_step(p, s, out, est, y, yd, yd_dot):
    step = _spec_of_type(p, "controller").step

    def impl(p, s, out, est, y, yd, yd_dot):
        return step(p, s, out, est, y, yd, yd_dot)

    return impl


@overload(estimator_update, inline="always")
def _estimator_update(p, s, out, y, adapt):
    step = _spec_of_type(p, "estimator").step

    def impl(p, s, out, y, adapt):
        step(p, s, out, y, adapt)

    return impl


@overload(estimator_input, inline="always")
def _estimator_input(p, s, out, u):
    set_input = _spec_of_type(p, "estimator").set_input

    def impl(p, s, out, u):
        set_input(p, s, out, u)

    return impl
