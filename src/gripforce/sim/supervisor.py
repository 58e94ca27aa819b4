"""The grasp supervisor (issue #13): approach, contact, hand-over, hold and release, one sample at a time.

A small state machine on the measured force ``y`` [N] and the encoder count, written once in the restricted
subset that numba compiles and the C translator accepts: the simulator's grasp loop, the real-time
:class:`~gripforce.sim.runner.Runner` and the generated C all run :func:`grasp_sample`.

Phases (:data:`PHASES`, traced as the signal ``phase``):

``approach``
    A guarded move: the position reference ``x_ref = v_a t`` is tracked by a servo on the finger position
    (feed-forward ``B v_a / K_u``, the voltage that holds the speed in free motion, plus ``k_p (x_ref - x_hat)``
    and ``k_d (v_a - v_hat)``). ``x_hat`` and ``v_hat`` come from an observer of the rack on the encoder (the
    model ``M dv/dt = K_u u - B v - F`` with the measured force as an input). The estimator and the force
    controller are not called, so no pre-contact sample reaches the identification. It ends at the contact
    detection (see below).
``brake`` (with ``handover = "brake"``)
    From the contact on: ``u = -k_b v_hat + y / K_u`` (brake the finger, and hold the force reached) until
    ``v_hat <= 0`` or ``brake_max_s``. The estimator runs from the contact sample on.
``identify`` (with ``identification`` on: the controllers that need identified parameters, vss-ao)
    The reference protocol's identification input (spec §6: a multisine around an offset) in open loop for
    ``identify_s``: the paper's identification phase, started at the contact. The estimator adapts from
    ``identify_delay_s`` after the contact on (its filters' start-up transient has died out by then). The
    estimates then freeze for the force phase (as in the paper) unless ``adapt = "on"``.
``squeeze``, ``hold``
    Force control: the registered controller on the reference that rises from the force at hand-over to
    ``force_N`` over ``force_ramp_s`` (``squeeze``), then stays there for ``hold_s`` (``hold``). The controller's
    first call is the hand-over sample (its own bumpless start); an optional transfer term starts the command
    from the previous one and decays with ``bumpless_tau_s``.
``release``
    The servo opens at ``release_speed`` with the feed-forward ``y / K_u`` of the contact force, until the force
    stays below ``release_threshold_N`` for ``contact_samples`` samples.
``stopped``, ``no_contact``
    The servo holds the finger where the contact was lost (or where the approach gave up after ``max_travel_m``).
    A workpiece that pushes again on the stopped finger (the contact rule below: a viscous one relaxing behind
    the opening finger) sends the supervisor back to ``release``.

Contact detection: ``contact_samples`` consecutive measured forces of at least ``contact_threshold_N``, or one
measured force of at least ``contact_jump_N`` (the jump rule). Under Gaussian noise of standard deviation sigma
and no contact, a false detection at a given sample has probability at most
``Q(threshold / sigma) ^ contact_samples + Q(jump / sigma)`` (Q the normal tail): with the defaults (0.1 N,
2 samples, 1 N) at sigma = 0.01 N that is Q(10)^2 + Q(100) = 6e-47. The touch makes the force jump to
``b_s v_a`` (about 2 N at 0.1 m/s), so the jump rule detects at the first sample after the touch; waiting for a
second sample would let the force grow by about ``k_s v_a Ts`` more (5 N at Ts = 1 ms on a stiff, viscous
workpiece) before the brake acts.
"""

from __future__ import annotations

import logging
import math

import numba
import numpy as np

from gripforce import registry
from gripforce.errors import ParameterError
from gripforce.layout import new_record, record
from gripforce.plant import zoh
from gripforce.registry import controller_step, estimator_input, estimator_update
from gripforce.scenario.grasp import Grasp
from gripforce.scenario.types import Scenario
from gripforce.sim.protocol import multisine_at

_log = logging.getLogger(__name__)

__all__ = ["APPROACH", "BRAKE", "HOLD", "IDENTIFY", "NO_CONTACT", "PARAMS", "PHASES", "RELEASE", "SQUEEZE", "STATE",
           "STOPPED", "grasp_sample", "pack_supervisor", "runs_identification"]

APPROACH = 0
BRAKE = 1
IDENTIFY = 2
SQUEEZE = 3
HOLD = 4
RELEASE = 5
STOPPED = 6
NO_CONTACT = 7
PHASES = ("approach", "brake", "identify", "squeeze", "hold", "release", "stopped", "no_contact")

PARAMS = record(
    "supervisor:grasp",
    ("ts", 1),  # sample period [s]
    ("force", 1),  # target force [N]
    ("v_a", 1),  # approach speed [m/s]
    ("x_max", 1),  # travel after which the approach gives up [m]
    ("m_count", 1),  # finger travel per encoder count [m] (0: no encoder)
    ("thr_on", 1),  # contact threshold [N]
    ("thr_jump", 1),  # one measured force at least this is a detection by itself [N]
    ("thr_off", 1),  # contact-lost threshold [N]
    ("n_on", 1),  # consecutive samples for a detection
    ("brake", 1),  # 1: brake phase at the hand-over
    ("kb", 1),  # brake velocity gain [V*s/m]
    ("n_brake", 1),  # longest brake [samples]
    ("bump_decay", 1),  # per-sample decay of the transfer term (0: none)
    ("n_ramp", 1),  # samples of the force reference's rise
    ("n_hold", 1),  # samples of the hold
    ("adapt", 1),  # 1: the estimator adapts during force control
    ("n_id", 1),  # samples of the identification phase at contact (0: none)
    ("n_settle", 1),  # samples after the contact before the estimator adapts (its filters run from the contact)
    ("id_off", 1), ("id_amp", 1),  # its multisine: offset and amplitude per sine [V]
    ("v_r", 1),  # release speed [m/s]
    ("ku", 1),  # K_u of the model gripper [N/V]
    ("uff", 1),  # B / K_u [V*s/m]: the voltage that holds a speed in free motion
    ("kp", 1),  # servo position gain [V/m]
    ("kd", 1),  # servo velocity gain [V*s/m]
    ("phi", (2, 2)),  # observer: one-period transition of [x, v]
    ("gu", 2),  # its input map for u [V]
    ("gf", 2),  # its input map for the force [N]
    ("lx", 2),  # correction gains for the encoder position error
)
STATE = record(
    "supervisor:grasp/state",
    ("phase", 1),  # PHASES index
    ("k", 1),  # samples since the start
    ("k_phase", 1),  # samples since the phase began
    ("n_seen", 1),  # consecutive samples on the other side of the detection threshold
    ("x_ref", 1),  # servo position reference [m]
    ("xh", 1), ("vh", 1),  # observed finger position [m] and velocity [m/s] at this sample
    ("y_start", 1),  # measured force at the hand-over [N]
    ("yd", 1), ("yd_dot", 1),  # force reference and its slope at this sample [N], [N/s]
    ("bump", 1),  # transfer term [V]
    ("u_prev", 1),  # the command applied at the previous sample [V]
    ("k_contact", 1),  # sample of the contact detection (-1: none yet)
    ("k_release", 1),  # sample at which the release began (-1: not yet)
)


@numba.njit(cache=True, inline="always")
def _servo(gp, gs, v_ref: float) -> float:
    """The position servo's command for the reference ``gs.x_ref`` moving at ``v_ref`` [m/s]."""
    return gp.uff * v_ref + gp.kp * (gs.x_ref - gs.xh) + gp.kd * (v_ref - gs.vh)


@numba.njit(cache=True, inline="always")
def _enter(gs, phase: int) -> None:
    gs.phase = phase
    gs.k_phase = 0.0
    gs.n_seen = 0.0


@numba.njit(cache=True, inline="always")
def _contact_seen(gp, gs, y: float) -> bool:
    """The contact rule on the measured force ``y`` [N]: ``n_on`` samples in a row at or above ``thr_on``, or one
    at or above ``thr_jump``. Counts the run in ``gs.n_seen``."""
    if y >= gp.thr_on:
        gs.n_seen += 1.0
    else:
        gs.n_seen = 0.0
    return gs.n_seen >= gp.n_on or y >= gp.thr_jump


@numba.njit(cache=True)
def grasp_sample(gp, gs, ep, es, eo, cp, cs, co, y: float, count: int, u_max: float, adapt: bool
                 ) -> tuple[float, float]:
    """One sample of the grasp: measured force ``y`` [N] and encoder ``count`` now; returns ``(u_raw, u)`` [V].

    ``u`` is ``u_raw`` saturated to ``+-u_max`` (0 V if ``u_raw`` is not finite), held until the next sample.
    The estimator adapts from the contact to the release if ``grasp.adapt`` and ``adapt`` (a board's freeze).
    ``gs.phase``, ``gs.yd`` and ``gs.yd_dot`` are the phase and the force reference of this sample.
    """
    # The estimator's filters start at the contact from zero while the plant is moving: their initial-condition
    # transient is no information about the workpiece, so adaptation waits n_settle samples (filtering goes on).
    settled = gs.k_contact >= 0.0 and gs.k - gs.k_contact >= gp.n_settle
    learn = gp.adapt != 0.0 and adapt and settled
    # The observer's correction with the encoder position measured now (no encoder: prediction only).
    if gp.m_count > 0.0:
        err = count * gp.m_count - gs.xh
        gs.xh += gp.lx[0] * err
        gs.vh += gp.lx[1] * err
    phase = int(gs.phase)
    u_raw = 0.0
    ran = False  # the estimator took this sample
    if phase == APPROACH:
        gs.x_ref = gp.v_a * gs.k * gp.ts
        if _contact_seen(gp, gs, y):
            gs.k_contact = gs.k
            gs.y_start = y
            if gp.brake != 0.0:
                _enter(gs, BRAKE)
            else:
                _enter(gs, IDENTIFY if gp.n_id > 0.0 else SQUEEZE)
            phase = int(gs.phase)
        elif gs.xh > gp.x_max:
            gs.x_ref = gs.xh
            _enter(gs, NO_CONTACT)
            phase = NO_CONTACT
        else:
            u_raw = _servo(gp, gs, gp.v_a)
    if phase == BRAKE:
        estimator_update(ep, es, eo, y, (learn or gp.n_id > 0.0) and adapt and settled)
        ran = True
        if gs.vh <= 0.0 or gs.k_phase >= gp.n_brake:
            gs.y_start = y
            _enter(gs, IDENTIFY if gp.n_id > 0.0 else SQUEEZE)
            phase = int(gs.phase)
        else:
            u_raw = -gp.kb * gs.vh + y / gp.ku
    if phase == IDENTIFY:
        if not ran:
            estimator_update(ep, es, eo, y, adapt and settled)
            ran = True
        if gs.k_phase >= gp.n_id:
            gs.y_start = y
            _enter(gs, SQUEEZE)
            phase = SQUEEZE
        else:
            u_raw = multisine_at(gs.k_phase * gp.ts, gp.id_off, gp.id_amp)
    if phase == SQUEEZE or phase == HOLD:
        if not ran:
            estimator_update(ep, es, eo, y, learn)
            ran = True
        first = gs.k_phase == 0.0 and phase == SQUEEZE
        if phase == SQUEEZE:
            if gs.k_phase >= gp.n_ramp:
                _enter(gs, HOLD)
                phase = HOLD
                gs.yd = gp.force
                gs.yd_dot = 0.0
            else:
                gs.yd = gs.y_start + (gp.force - gs.y_start) * (gs.k_phase / gp.n_ramp)
                gs.yd_dot = (gp.force - gs.y_start) / (gp.n_ramp * gp.ts)
        if phase == HOLD and gs.k_phase >= gp.n_hold:
            gs.x_ref = gs.xh
            gs.k_release = gs.k
            _enter(gs, RELEASE)
            phase = RELEASE
        else:
            u_c = controller_step(cp, cs, co, eo, y, gs.yd, gs.yd_dot)
            if first:
                gs.bump = gs.u_prev - u_c if gp.bump_decay > 0.0 else 0.0
            else:
                gs.bump *= gp.bump_decay
            u_raw = u_c + gs.bump
    if phase == STOPPED:
        # A viscous workpiece follows the opening finger with almost no force (compressed by about b_w v_r / k_w)
        # and then pushes on the stopped finger again: if it does, the release goes on.
        if _contact_seen(gp, gs, y):
            gs.x_ref = gs.xh
            _enter(gs, RELEASE)
            phase = RELEASE
    if phase == RELEASE:
        gs.x_ref -= gp.v_r * gp.ts
        if y < gp.thr_off:
            gs.n_seen += 1.0
        else:
            gs.n_seen = 0.0
        if gs.n_seen >= gp.n_on:
            gs.x_ref = gs.xh
            _enter(gs, STOPPED)
            phase = STOPPED
        else:
            u_raw = _servo(gp, gs, -gp.v_r) + y / gp.ku
    if phase == STOPPED or phase == NO_CONTACT:
        u_raw = _servo(gp, gs, 0.0)
    if math.isfinite(u_raw):
        u = min(max(u_raw, -u_max), u_max)
    else:
        u = 0.0
    if ran:
        estimator_input(ep, es, eo, u)
    # The observer's prediction to the next sample under the held command and the force measured now.
    xh = gs.xh
    vh = gs.vh
    f = y if phase != APPROACH else 0.0  # no contact force is possible before the contact is detected
    gs.xh = gp.phi[0, 0] * xh + gp.phi[0, 1] * vh + gp.gu[0] * u + gp.gf[0] * f
    gs.vh = gp.phi[1, 0] * xh + gp.phi[1, 1] * vh + gp.gu[1] * u + gp.gf[1] * f
    gs.u_prev = u
    gs.k += 1.0
    gs.k_phase += 1.0
    return u_raw, u


def runs_identification(g: Grasp, controller: str) -> bool:
    """Whether a grasp runs the identification phase at the contact: ``identification = "on"``, or ``"auto"`` for a
    controller that needs identified parameters (its config's ``grasp_identification``: vss-ao)."""
    return g.identification == "on" or (
        g.identification == "auto" and bool(getattr(registry.get("controller", controller).config,
                                                    "grasp_identification", False)))


_warned: set[tuple[float, float]] = set()


def _check_identification(g: Grasp, controller: str) -> None:
    """The identification phase must adapt at all; warn (once per setting) when the run ends before the hold."""
    if not g.identify_delay_s < g.identify_s:
        # The estimator would never adapt in the identification phase: its estimate would stay the nominal one.
        raise ParameterError("grasp.identify_delay_s", g.identify_delay_s, f"[0, identify_s = {g.identify_s:g}) s")
    # The earliest the hold can end: the free approach over the gap, the longest brake, the identification, the
    # ramp and the hold (the touch time is not known before the run; this bound ignores the servo's start).
    need = g.gap_m / g.approach_speed_m_per_s + g.brake_max_s + g.identify_s + g.force_ramp_s + g.hold_s
    key = (g.duration_s, need)
    if g.duration_s < need and key not in _warned:
        _warned.add(key)
        _log.warning("grasp.duration_s = %g s ends before the hold does: %s first runs an identification phase of "
                     "identify_s = %g s, so the grasp needs at least %.3g s (set grasp.duration_s)",
                     g.duration_s, controller, g.identify_s, need)


def pack_supervisor(sc: Scenario) -> tuple[np.ndarray, np.ndarray]:
    """The supervisor's parameter and state records for a grasp scenario (the model gripper's view)."""
    g = sc.grasp
    if g is None:
        raise ValueError("pack_supervisor needs a scenario with a [grasp] section")
    m = sc.model_gripper or sc.gripper
    Ts = sc.sample_period_s
    M, B, K_u = m.M, m.B, m.K_u
    # Rack model with the force as a second input: d/dt [x, v] = [[0, 1], [0, -B/M]] [x, v] + [0, K_u/M] u
    # - [0, 1/M] F, discretised exactly under held inputs.
    A = np.array([[0.0, 1.0], [0.0, -B / M]])
    Bm = np.array([[0.0, 0.0], [K_u / M, -1.0 / M]])
    phi, gam = zoh(A, Bm, Ts)
    # Correction gains placing both eigenvalues of the error dynamics (I - L C) phi at exp(-w_o Ts), C = [1, 0]:
    # trace 1 - l1 + phi22 - l2 phi12 = 2 p, determinant (1 - l1) phi22 = p^2.
    p = math.exp(-g.observer_bandwidth_rad_s * Ts)
    l1 = 1.0 - p * p / phi[1, 1]
    l2 = (1.0 - l1 + phi[1, 1] - 2.0 * p) / phi[0, 1]
    # Servo: M s^2 + (B + K_u k_d) s + K_u k_p with a double pole at the servo bandwidth (k_d >= 0: B alone may
    # already damp it more).
    w = g.servo_bandwidth_rad_s
    kp = M * w * w / K_u
    kd = max(0.0, (2.0 * M * w - B) / K_u)
    m_count = 2.0 * math.pi * m.r / (m.n * m.counts_per_rev) if m.counts_per_rev > 0 else 0.0
    identify = runs_identification(g, sc.controller)
    n_id = float(round(g.identify_s / Ts)) if identify else 0.0
    if identify:
        _check_identification(g, sc.controller)
    adapt = g.adapt == "on" or (g.adapt == "auto" and n_id == 0.0)
    # The estimates freeze after an identification phase, so it waits longer for the filters' start-up transient.
    settle_s = g.identify_delay_s if identify else g.adapt_delay_s
    vals = {
        "ts": Ts, "force": sc.protocol.force_N, "v_a": g.approach_speed_m_per_s, "x_max": g.max_travel_m,
        "m_count": m_count, "thr_on": g.contact_threshold_N, "thr_jump": g.contact_jump_N,
        "thr_off": g.release_threshold_N,
        "n_on": float(g.contact_samples), "brake": 1.0 if g.handover == "brake" else 0.0,
        "kb": g.brake_gain_V_s_per_m, "n_brake": float(round(g.brake_max_s / Ts)),
        "bump_decay": math.exp(-Ts / g.bumpless_tau_s) if g.bumpless_tau_s > 0.0 else 0.0,  # 0: no transfer
        "n_ramp": float(round(g.force_ramp_s / Ts)), "n_hold": float(round(g.hold_s / Ts)),
        "adapt": 1.0 if adapt else 0.0, "n_id": n_id, "n_settle": float(round(settle_s / Ts)),
        "id_off": g.identify_offset_V, "id_amp": g.identify_amplitude_V, "v_r": g.release_speed_m_per_s, "ku": K_u,
        "uff": B / K_u,
        "kp": kp, "kd": kd, "phi": phi, "gu": gam[:, 0], "gf": gam[:, 1], "lx": np.array([l1, l2]),
    }
    return new_record(PARAMS, vals), new_record(STATE, {"k_contact": -1.0, "k_release": -1.0})
