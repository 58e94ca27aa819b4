"""The ``[grasp]`` section: the whole grasp (issue #13) as a scenario's protocol.

With a ``[grasp]`` table a scenario no longer runs the reference protocol (identification, then a force step):
the fingers start open at ``gap_m`` from the workpiece, approach at a set speed in a guarded move on the
encoder, detect the contact from the force, hand over to the force controller (the estimator starts there),
hold ``protocol.force_N``, then open at a set speed until the contact is lost, and stop there. The supervisor that does
this is :mod:`gripforce.sim.supervisor`; the target force is the protocol's ``force_N``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from gripforce.errors import ParameterError
from gripforce.params import Params, choice, integer, param

__all__ = ["HANDOVERS", "Grasp"]

HANDOVERS = ("direct", "brake")
"""How force control takes over at contact: at once (``direct``), or after braking the finger (``brake``)."""


@dataclass(frozen=True, kw_only=True)
class Grasp(Params):
    """Approach, contact, hold and release (see the module docstring). SI units throughout."""

    section: ClassVar[str] = "grasp"

    gap_m: float = param(0.005, "m", lo_open=False, hi=0.1, hi_open=False,
                         doc="gap between the sensor face and the workpiece at t = 0 (unknown to the supervisor)")
    approach_speed_m_per_s: float = param(0.05, "m/s", hi=1.0, hi_open=False, doc="speed of the guarded move")
    max_travel_m: float = param(0.02, "m", hi=0.5, hi_open=False,
                                doc="the approach gives up (phase no_contact) after this travel without contact")
    contact_threshold_N: float = param(0.1, "N", doc="contact when the measured force is at least this ...")
    contact_samples: int = integer(2, "samples", lo=1, hi=1000, doc="... for this many consecutive samples")
    contact_jump_N: float = param(1.0, "N", doc="... or when one measured force is at least this (the touch's jump "
                                  "b_s v_a: about 2 N at 0.1 m/s), so the brake acts one sample period earlier")
    handover: str = choice("brake", HANDOVERS, "direct: force control takes over at the contact; brake: the finger "
                           "is first braked to rest (velocity servo with force feed-forward), then force control")
    brake_gain_V_s_per_m: float = param(200.0, "V*s/m", lo_open=False,
                                        doc="velocity gain of the brake (the command saturates at +-u_max)")
    brake_max_s: float = param(0.01, "s", doc="longest brake before force control takes over anyway")
    bumpless_tau_s: float = param(0.0, "s", lo_open=False,
                                  doc="time constant of the transfer term that starts the force controller's "
                                      "command from the previous command and decays (0: none)")
    force_ramp_s: float = param(0.0, "s", lo_open=False,
                                doc="the force reference rises from the force at hand-over to force_N in this time "
                                    "(0: a step)")
    hold_s: float = param(0.3, "s", lo_open=False, doc="hold at force_N before the release")
    identification: str = choice("auto", ("auto", "on", "off"),
                                 "an open-loop identification phase at the contact (the reference multisine) before "
                                 "force control; auto: for the controllers that need identified parameters (vss-ao)")
    identify_s: float = param(1.3, "s", doc="duration of that identification phase (it starts after the brake); "
                              "the estimator adapts from identify_delay_s after the contact on, so the defaults leave "
                              "about the reference protocol's 1 s of adaptation")
    identify_delay_s: float = param(0.3, "s", lo_open=False,
                                    doc="with an identification phase, the estimator adapts only this long after "
                                        "the contact (in place of adapt_delay_s): the estimates freeze after it, so "
                                        "the start-up transient of its filters must have died out (docs/grasp.md)")
    identify_offset_V: float = param(0.5, "V", lo=-24.0, doc="mean of its input (spec §6: 0.5 V)")
    identify_amplitude_V: float = param(0.12, "V", lo_open=False, hi=24.0, doc="its amplitude per sine (0.12 V)")
    adapt_delay_s: float = param(0.1, "s", lo_open=False,
                                 doc="the estimator filters from the contact on but adapts only after this delay: "
                                     "the initial-condition transient of its filters, started on a moving plant, "
                                     "carries no information about the workpiece")
    adapt: str = choice("auto", ("auto", "on", "off"),
                        "the estimator adapts during force control; auto: on, off after an identification phase "
                        "(the paper's protocol freezes the estimates)")
    release_speed_m_per_s: float = param(0.05, "m/s", hi=1.0, hi_open=False, doc="opening speed of the release")
    release_threshold_N: float = param(0.05, "N",
                                       doc="contact lost when the measured force stays below this for "
                                           "contact_samples samples")
    duration_s: float = param(0.8, "s", hi=100.0, hi_open=False,
                              doc="simulated time (phases not reached by then are not run)")
    servo_bandwidth_rad_s: float = param(60.0, "rad/s", doc="position-servo bandwidth of approach and release")
    observer_bandwidth_rad_s: float = param(600.0, "rad/s",
                                            doc="bandwidth of the finger position and velocity observer")

    def __post_init__(self) -> None:
        super().__post_init__()
        if not self.contact_jump_N >= self.contact_threshold_N:
            raise ParameterError("grasp.contact_jump_N", self.contact_jump_N,
                                 f"[contact_threshold_N = {self.contact_threshold_N:g}, 1e12] N")
        if not self.release_threshold_N <= self.contact_threshold_N:
            raise ParameterError("grasp.release_threshold_N", self.release_threshold_N,
                                 f"(0, contact_threshold_N = {self.contact_threshold_N:g}] N")
