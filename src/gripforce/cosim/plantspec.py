"""Which plant closes the loop: gripforce's exact sampled plant, or MuJoCo (``--plant exact|mujoco``).

A :class:`PlantSpec` is a small, picklable value: the sweep stores it in its identity and ships it to Dask
workers, and the commands build it from their flags. Nothing here imports ``mujoco``; :meth:`PlantSpec.build`
does, on use.

- ``PlantSpec()`` (``kind="exact"``): the exact zero-order-hold plant of the compiled simulator.
- ``PlantSpec(kind="mujoco", options=MujocoOptions(...))``: the MJCF of :func:`gripforce.cosim.mjcf.build_mjcf`,
  built per case from the scenario's (true) gripper and workpiece.
- ``PlantSpec.from_file(path, names=..., substep_s=...)``: a user's MJCF with its element names
  (:class:`gripforce.cosim.mujoco.MujocoPlant`). The file *is* the plant: the scenario's gripper and workpiece
  are then only the controller's and estimator's model, so nothing that varies the plant (a workpiece or
  gripper axis, Monte Carlo, gripper uncertainty) can be swept on it.
"""

from __future__ import annotations

import dataclasses
import hashlib
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from gripforce.cosim.mjcf import MujocoOptions
from gripforce.errors import ConfigError, ParameterError

__all__ = ["PLANTS", "ROLES", "PlantSpec", "parse_names"]

PLANTS = ("exact", "mujoco")
ROLES = ("rack", "actuator", "sensor", "workpiece")
"""The element roles of a user's MJCF (``gripforce.cosim.mujoco.ELEMENTS``), repeated here without MuJoCo."""


def parse_names(text: str) -> tuple[tuple[str, str], ...]:
    """``"rack=slider,sensor=load"`` as ``(("rack", "slider"), ("sensor", "load"))``; a bad item is an error."""
    out: list[tuple[str, str]] = []
    for item in (t.strip() for t in text.split(",")):
        role, eq, name = item.partition("=")
        role, name = role.strip(), name.strip()
        if not eq or not role or not name:
            raise ConfigError(f"mujoco.names: {item!r} is not ROLE=NAME (roles: {', '.join(ROLES)})")
        out.append((role, name))
    return tuple(out)


@dataclass(frozen=True, kw_only=True)
class PlantSpec:
    """The plant of a run (module docstring).

    Parameters
    ----------
    kind : {"exact", "mujoco"}
        gripforce's exact sampled plant, or MuJoCo.
    options : MujocoOptions, optional
        The built MuJoCo model's options (default: ``MujocoOptions()``); not for a user's MJCF.
    mjcf_xml : str, optional
        A user's MJCF text; ``mjcf_source`` names it in messages.
    names : tuple of (role, name)
        A user's element names by role, replacing the defaults.
    substep_s : float, optional
        A user's MJCF only: replaces the file's time step [s] (else the file's own is used).
    """

    kind: str = "exact"
    options: MujocoOptions | None = None
    mjcf_xml: str | None = None
    mjcf_source: str = ""
    names: tuple[tuple[str, str], ...] = ()
    substep_s: float | None = None

    def __post_init__(self) -> None:
        if self.kind not in PLANTS:
            raise ParameterError("plant", self.kind, "one of " + ", ".join(map(repr, PLANTS)))
        user = self.mjcf_xml is not None
        if self.kind == "exact" and (user or self.options is not None or self.names or self.substep_s is not None):
            raise ConfigError("plant: the MuJoCo options (substep, integrator, pad mass, MJCF file, element names) "
                              "need --plant mujoco")
        if self.options is not None and not isinstance(self.options, MujocoOptions):
            raise ConfigError(f"plant options must be MujocoOptions, got {type(self.options).__name__}")
        if user and self.options is not None:
            raise ConfigError(f"{self.mjcf_source or 'MJCF'}: a user's MJCF sets its own integrator, pad and "
                              "contact; only the substep and the element names apply to it")
        if not user and (self.names or self.substep_s is not None):
            raise ConfigError("plant: element names and a substep override apply to a user's MJCF (--mjcf); the "
                              "built model's substep is mujoco.substep_s")
        names = tuple((str(r), str(n)) for r, n in self.names)
        bad = sorted({r for r, _ in names} - set(ROLES))
        if bad:
            raise ConfigError(f"mujoco.names: unknown element role(s) {', '.join(bad)}; valid roles: "
                              f"{', '.join(ROLES)}")
        if len({r for r, _ in names}) != len(names):
            raise ConfigError("mujoco.names: a role is named twice")
        object.__setattr__(self, "names", names)
        if self.substep_s is not None:
            h = self.substep_s
            if isinstance(h, bool) or not isinstance(h, (int, float)) or not (0.0 < h < float("inf")):
                raise ParameterError("mujoco.substep_s", h, "(0, inf) s")
            object.__setattr__(self, "substep_s", float(h))
        if self.kind == "mujoco" and not user and self.options is None:
            object.__setattr__(self, "options", MujocoOptions())

    @classmethod
    def from_file(cls, path: str | Path, *, names: Mapping[str, str] | tuple[tuple[str, str], ...] = (),
                  substep_s: float | None = None) -> PlantSpec:
        """A user's MJCF file as the plant (read now: the spec carries the text, so workers need no file)."""
        from gripforce.safeio import read_input_file

        # bounded, regular files only: a FIFO or /dev/zero given as --mjcf must not hang or exhaust memory
        data = read_input_file(str(path) if isinstance(path, Path) else path, "MJCF file")
        try:
            xml = data.decode("utf-8")
        except UnicodeDecodeError:
            raise ConfigError(f"MJCF file {str(path)!r} is not UTF-8 text") from None
        pairs = tuple(names.items()) if isinstance(names, Mapping) else tuple(names)
        return cls(kind="mujoco", mjcf_xml=xml, mjcf_source=str(path), names=pairs, substep_s=substep_s)

    @property
    def is_exact(self) -> bool:
        return self.kind == "exact"

    @property
    def fixed(self) -> bool:
        """True for a user's MJCF: the plant does not follow the scenario's gripper and workpiece."""
        return self.mjcf_xml is not None

    def identity(self) -> dict[str, Any]:
        """What determines the plant's numbers: kind, options or the MJCF's SHA-256, names, MuJoCo's version."""
        if self.is_exact:
            return {"kind": "exact"}
        import mujoco

        out: dict[str, Any] = {"kind": "mujoco", "mujoco_version": mujoco.__version__}
        if self.fixed:
            out.update(mjcf_sha256=hashlib.sha256(self.mjcf_xml.encode("utf-8")).hexdigest(),  # type: ignore[union-attr]
                       mjcf_source=self.mjcf_source, names=dict(self.names), substep_s=self.substep_s)
        else:
            out["options"] = dataclasses.asdict(self.options)  # type: ignore[arg-type]
        return out

    def describe(self) -> str:
        """One line for a command's report."""
        if self.is_exact:
            return "exact"
        if self.fixed:
            return f"mujoco ({self.mjcf_source or 'user MJCF'})"
        o = self.options
        return f"mujoco ({o.integrator}, substep {o.substep_s:g} s, pad {o.pad_mass_kg:g} kg)"  # type: ignore[union-attr]

    def build(self, scenario: Any) -> Any:
        """The :class:`~gripforce.cosim.mujoco.MujocoPlant` of ``scenario`` (needs the ``mujoco`` package)."""
        from gripforce.cosim.mujoco import MujocoPlant

        if self.is_exact:
            raise ConfigError("the exact plant is the simulator's own; there is no MuJoCo model to build")
        if self.fixed:
            return MujocoPlant.from_xml(self.mjcf_xml, substep_s=self.substep_s,  # type: ignore[arg-type]
                                        names=dict(self.names), source=self.mjcf_source or "MJCF")
        # A grasp starts at its gap; the reference protocol in contact (gap 0). A user's MJCF carries its own gap.
        gap = scenario.grasp.gap_m if scenario.grasp is not None else 0.0
        return MujocoPlant.from_params(scenario.gripper, scenario.workpiece, gap_m=gap, options=self.options,
                                       u_max_V=scenario.simulation.u_max_V)

    def check(self, scenario: Any) -> None:
        """Fail early (before a long run) on a model MuJoCo cannot load or a substep that does not divide Ts."""
        if not self.is_exact:
            self.build(scenario).substeps(scenario.sample_period_s)
