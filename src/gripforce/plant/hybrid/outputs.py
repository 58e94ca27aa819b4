"""Compiled outputs of the hybrid plant, read from the state after a step (all allocation-free)."""

from __future__ import annotations

import math

import numba

__all__ = ["compression", "current", "encoder_count", "encoder_position", "finger_position", "force"]


@numba.njit(cache=True, inline="always")
def force(p, s) -> float:
    """Sensor force F [N], never negative: ``C x`` in contact (today's output), 0 in free mode.

    In contact ``C x`` can sit in ``[-TOL_FORCE_N, 0)`` just before a release; the output reads 0 there.
    """
    return s.F


@numba.njit(cache=True)
def current(p, s) -> float:
    """Armature current i [A] at the end of the period.

    A state when ``L_a > 0`` (and ``+-i_max`` at a limit); with ``L_a = 0`` it is algebraic,
    ``(A_m u - k_e (n/r) v_r) / R_a`` for the held command ``u`` of the period, or ``+-i_max``. With a limit
    the output is clipped to ``+-i_max``: just before the limit engages the current can sit up to its
    hysteresis (``TOL_CURRENT_A``, or ``TOL_VOLTAGE_V / R_a``) past it, as the force can sit just below 0.
    """
    if p.has_L != 0 or (s.mode >> 1) != 0:
        i = s.x[5]
    else:
        i = (p.A_m * s.u - p.kv * s.x[2]) / p.R_a
    if p.has_limit != 0:
        i = min(max(i, -p.i_max), p.i_max)
    return i


@numba.njit(cache=True)
def finger_position(p, s) -> float:
    """True rack (finger) position x_r [m], 0 at the start, positive towards the workpiece."""
    return s.x[0] + p.gap


@numba.njit(cache=True)
def encoder_count(p, s) -> int:
    """Encoder count at the motor shaft: ``round(counts_per_rev * theta_m / 2 pi)``, ``theta_m = (n/r) x_r``.

    Rounded to the nearest count (half up), so the start position lies in the middle of count 0 and rest
    cannot flicker between counts. 0 when there is no encoder (``counts_per_rev = 0``).
    """
    return int(math.floor(p.enc_counts_per_m * (s.x[0] + p.gap) + 0.5))


@numba.njit(cache=True)
def encoder_position(p, s) -> float:
    """Finger position measured by the encoder [m]: the count times ``2 pi r / (n counts_per_rev)``.

    NaN when there is no encoder (``counts_per_rev = 0``).
    """
    if p.counts_per_rev == 0:
        return math.nan
    return encoder_count(p, s) / p.enc_counts_per_m


@numba.njit(cache=True)
def compression(p, s) -> float:
    """Sensor compression q [m]: ``X_r - x_w`` in contact, the relaxing state in free mode."""
    if (s.mode & 1) == 1:
        return s.x[0] - s.x[1]
    return s.x[4]
