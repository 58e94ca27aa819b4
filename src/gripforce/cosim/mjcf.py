"""The MuJoCo model (MJCF text) of gripforce's gripper, sensor and workpiece, with an optional gap.

The faithful mapping (docs/mujoco.md, with the reasons), all along the world x axis:

==============================  ===================================================================
gripforce (spec §2, §3)          MJCF
==============================  ===================================================================
lumped finger mass M             body ``finger``: ``<inertial mass="M">``
lumped damping B (incl. EMF)     slide joint ``rack``: ``damping="B"``
stall force per volt K_u         ``<motor name="motor" joint="rack" gear="K_u" ctrlrange="-u_max u_max">``
command u [V]                    ``ctrl`` of the actuator ``motor``
sensor k_s, b_s                  body ``pad`` (a ``pad_mass_kg`` sphere), child of ``finger``, on the slide
                                 joint ``sensor``: ``stiffness="k_s" damping="b_s"``
sensor force F                   ``<force name="force" site="sensor">``, z component (the site's z axis is
                                 +x, towards the workpiece: compression reads positive)
workpiece m_w, k_w, b_w          body ``workpiece`` (box, mass m_w), slide joint ``workpiece``:
                                 ``stiffness="k_w" damping="b_w"``
unilateral contact               ``<pair geom1="pad" geom2="workpiece" condim="1">``, frictionless, with
                                 ``solref="tc 1"``, ``tc = contact_timeconst_substeps * substep_s``, and
                                 ``solimp="d d ..."``, ``d = contact_impedance``: a stiff one-sided contact
gap g                            the workpiece face starts at x = g, the pad tip at x = 0
==============================  ===================================================================

Beyond the model (docs/mujoco.md, "Beyond the model"): MuJoCo physics that gripforce's plant lacks, all off by
default. ``rack_frictionloss_N`` and ``rack_armature_kg`` go on the rack joint (``frictionloss``, ``armature``);
``contact_impedance_touch_ratio < 1`` makes the contact's impedance rise with the penetration (``solimp``
``d0 = ratio * d`` to ``d`` over ``contact_width_m``), a soft nonlinear contact when the time constant is long;
``pad_geometry = "box"`` gives the pad a flat face, ``contact_tilt_deg`` tilts the workpiece's face about the
vertical axis (the workpiece is shifted so that the first touch is still at the gap), and ``contact_friction > 0``
makes the contact frictional (``condim="3"``).

Gravity is off (the finger moves horizontally) and no other pair of geoms collides. The ``naive`` mapping,
kept to document why it is wrong, has no pad: the finger's own sphere touches the workpiece through a contact
with ``solref="-k_s -b_s"``, and the sensor is a ``touch`` sensor on that contact.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

from gripforce.errors import ConfigError
from gripforce.params import SOFT, Gripper, Params, Workpiece, choice, param

__all__ = ["ACTUATOR", "INTEGRATORS", "PAD_JOINT", "RACK_JOINT", "SENSOR", "WORKPIECE_JOINT", "MujocoOptions",
           "build_mjcf"]

# Names of the elements the co-simulation needs (a user's MJCF must have them, see gripforce.cosim.mujoco).
RACK_JOINT = "rack"
ACTUATOR = "motor"
SENSOR = "force"
WORKPIECE_JOINT = "workpiece"
# The built model's sensor joint (pad relative to finger): tracks the pad-workpiece distance.
PAD_JOINT = "sensor"

INTEGRATORS = ("RK4", "Euler", "implicitfast")

_PAD_RADIUS_M = 0.005
_WP_HALF_M = 0.01  # half thickness of the workpiece box along x


@dataclass(frozen=True, kw_only=True)
class MujocoOptions(Params):
    """How gripforce's plant is written as a MuJoCo model; the defaults are chosen in docs/mujoco.md."""

    section: ClassVar[str] = "mujoco"

    substep_s: float = param(1e-5, "s", doc="MuJoCo time step; it must divide the sample period")
    integrator: str = choice("RK4", INTEGRATORS, "MuJoCo integrator")
    pad_mass_kg: float = param(1e-3, "kg", doc="mass of the pad between the sensor element and the workpiece")
    contact_timeconst_substeps: float = param(
        2.0, "substeps", lo=2.0, lo_open=False, doc="pad-workpiece contact time constant (solref[0]) in substeps",
        why_lo="MuJoCo raises a time constant below two time steps to two (its refsafe rule)")
    contact_impedance: float = param(0.9999, "1", lo=0.0001, hi=0.9999, lo_open=False, hi_open=False,
                                     doc="solimp d of the contact: 0.9999, MuJoCo's maximum, is the stiffest")
    mapping: str = choice("faithful", ("faithful", "naive"), "faithful, or the naive sensor-as-contact mapping")
    # Beyond the model: physics gripforce's plant lacks (module docstring); the defaults leave it out.
    contact_impedance_touch_ratio: float = param(
        1.0, "1", hi=1.0, hi_open=False, doc="solimp d0 / d: impedance at touch relative to that at contact_width_m "
        "of penetration; 1 = constant")
    contact_width_m: float = param(0.001, "m", doc="solimp width: the penetration over which the impedance rises")
    rack_frictionloss_N: float = param(0.0, "N", lo_open=False, doc="dry friction of the rack joint (frictionloss)")
    rack_armature_kg: float = param(0.0, "kg", lo_open=False, doc="inertia added to the rack joint (armature), "
                                                                   "not in the lumped M")
    pad_geometry: str = choice("sphere", ("sphere", "box"), "the pad's contact geometry: sphere tip or flat face")
    contact_tilt_deg: float = param(0.0, "deg", lo_open=False, hi=45.0,
                                    doc="tilt of the workpiece face about the vertical axis")
    contact_friction: float = param(0.0, "1", lo_open=False,
                                    doc="friction coefficient of the contact; 0 = frictionless (condim 1)")

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.mapping == "naive":
            changed = [n for n in _CONTACT_OPTIONS if getattr(self, n) != _DEFAULTS[n]]
            if changed:
                raise ConfigError(f"mujoco.{changed[0]}: the naive mapping has MuJoCo's default contact and no pad; "
                                  f"the contact options ({', '.join(_CONTACT_OPTIONS)}) apply to the faithful one")


_CONTACT_OPTIONS = ("contact_impedance_touch_ratio", "contact_width_m", "pad_geometry", "contact_tilt_deg",
                    "contact_friction")
_DEFAULTS = {"contact_impedance_touch_ratio": 1.0, "contact_width_m": 0.001, "pad_geometry": "sphere",
             "contact_tilt_deg": 0.0, "contact_friction": 0.0}


def _f(x: float) -> str:
    # repr is the shortest text that parses back to the same double: the MJCF carries the exact values.
    return repr(float(x))


def build_mjcf(gripper: Gripper | None = None, workpiece: Workpiece = SOFT, gap_m: float = 0.0,
               options: MujocoOptions | None = None, u_max_V: float = 24.0) -> str:
    """The MJCF text of the gripper, sensor and workpiece with a gap of ``gap_m`` [m] (module docstring).

    Parameters
    ----------
    gripper, workpiece : Gripper, Workpiece
        The plant (default: the reference gripper and the soft workpiece).
    gap_m : float
        Distance between the pad tip and the workpiece face at t = 0 [m], at least 0.
    options : MujocoOptions, optional
        Substep, integrator, pad mass, contact stiffness and mapping.
    u_max_V : float
        The actuator's control range is ``[-u_max_V, u_max_V]`` [V].
    """
    from gripforce.params import check_value

    g = gripper if gripper is not None else Gripper()
    o = options if options is not None else MujocoOptions()
    gap = check_value("gap_m", gap_m, {"lo": 0.0, "hi": float("inf"), "lo_open": False, "hi_open": True,
                                       "unit": "m"})
    u_max = check_value("u_max_V", u_max_V, {"lo": 0.0, "hi": float("inf"), "lo_open": True, "hi_open": True,
                                             "unit": "V"})
    h = o.substep_s
    R = _PAD_RADIUS_M
    rack_extra = "".join(f' {attr}="{_f(v)}"' for attr, v in (("frictionloss", o.rack_frictionloss_N),
                                                                  ("armature", o.rack_armature_kg)) if v != 0.0)
    wp_geom_at = f'pos="{_f(_WP_HALF_M)} 0 0"'
    condim = "1"
    if o.mapping == "faithful":
        pad_shape = "sphere" if o.pad_geometry == "sphere" else "box"
        pad_size = _f(R) if o.pad_geometry == "sphere" else f"{_f(R)} {_f(R)} {_f(R)}"
        finger_inside = (
            f'      <body name="pad">\n'
            f'        <joint name="{PAD_JOINT}" type="slide" axis="1 0 0" stiffness="{_f(g.k_s)}" '
            f'damping="{_f(g.b_s)}"/>\n'
            f'        <geom name="pad" type="{pad_shape}" size="{pad_size}" pos="{_f(-R)} 0 0" '
            f'mass="{_f(o.pad_mass_kg)}" contype="0" conaffinity="0"/>\n'
            f'        <site name="sensor" zaxis="1 0 0"/>\n'
            f'      </body>\n')
        solref = f"{_f(o.contact_timeconst_substeps * h)} 1"
        d = _f(o.contact_impedance)
        d0 = d if o.contact_impedance_touch_ratio == 1.0 else _f(o.contact_impedance_touch_ratio * o.contact_impedance)
        solimp = f"{d0} {d} {_f(o.contact_width_m)} 0.5 2"
        if o.contact_tilt_deg != 0.0:
            # The face turns about the vertical axis through its centre; the workpiece then moves back by what
            # the pad's corner (box) or sphere would otherwise penetrate, so the first touch stays at the gap.
            th = math.radians(o.contact_tilt_deg)
            back = R * math.tan(th) if o.pad_geometry == "box" else R * (1.0 / math.cos(th) - 1.0)
            wp_geom_at = (f'pos="{_f(_WP_HALF_M * math.cos(th) + back)} {_f(_WP_HALF_M * math.sin(th))} 0" '
                          f'euler="0 0 {_f(o.contact_tilt_deg)}"')
        if o.contact_friction > 0.0:
            mu = _f(o.contact_friction)
            condim = f'3" friction="{mu} {mu} 0.005 0.0001 0.0001'
        sensor = f'    <force name="{SENSOR}" site="sensor"/>\n'
    else:
        # The sensor is the contact itself; the touch site encloses the finger's sphere.
        finger_inside = (
            f'      <geom name="pad" type="sphere" size="{_f(R)}" pos="{_f(-R)} 0 0" mass="0" '
            f'contype="0" conaffinity="0"/>\n'
            f'      <site name="sensor" type="sphere" size="{_f(1.01 * R)}" pos="{_f(-R)} 0 0"/>\n')
        solref = f"{_f(-g.k_s)} {_f(-g.b_s)}"
        solimp = "0.9 0.95 0.001 0.5 2"  # MuJoCo's default
        sensor = f'    <touch name="{SENSOR}" site="sensor"/>\n'
    return (
        f'<mujoco model="gripforce-{o.mapping}">\n'
        f'  <option timestep="{_f(h)}" integrator="{o.integrator}" gravity="0 0 0"/>\n'
        f'  <worldbody>\n'
        f'    <body name="finger">\n'
        f'      <joint name="{RACK_JOINT}" type="slide" axis="1 0 0" damping="{_f(g.B)}"{rack_extra}/>\n'
        f'      <inertial pos="0 0 0" mass="{_f(g.M)}" diaginertia="1e-3 1e-3 1e-3"/>\n'
        f'{finger_inside}'
        f'    </body>\n'
        f'    <body name="workpiece" pos="{_f(gap)} 0 0">\n'
        f'      <joint name="{WORKPIECE_JOINT}" type="slide" axis="1 0 0" stiffness="{_f(workpiece.k_w)}" '
        f'damping="{_f(workpiece.b_w)}"/>\n'
        f'      <geom name="workpiece" type="box" size="{_f(_WP_HALF_M)} 0.02 0.02" {wp_geom_at} '
        f'mass="{_f(workpiece.m_w)}" contype="0" conaffinity="0"/>\n'
        f'    </body>\n'
        f'  </worldbody>\n'
        f'  <contact>\n'
        f'    <pair geom1="pad" geom2="workpiece" condim="{condim}" solref="{solref}" solimp="{solimp}"/>\n'
        f'  </contact>\n'
        f'  <actuator>\n'
        f'    <motor name="{ACTUATOR}" joint="{RACK_JOINT}" gear="{_f(g.K_u)}" ctrlrange="{_f(-u_max)} {_f(u_max)}"/>\n'
        f'  </actuator>\n'
        f'  <sensor>\n'
        f'{sensor}'
        f'  </sensor>\n'
        f'</mujoco>\n')
