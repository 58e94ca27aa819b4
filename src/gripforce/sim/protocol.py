"""The protocol sampled at the controller's period: open/closed loop, excitation, reference, adaptation."""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numba
import numpy as np

from gripforce.errors import ParameterError
from gripforce.scenario.types import Protocol, check_phases

__all__ = ["MULTISINE_FREQS_HZ", "ProtocolArrays", "multisine", "multisine_at", "prbs", "protocol_arrays"]

MULTISINE_FREQS_HZ = (0.7, 2.3, 6.1, 15.7, 41.0, 107.0)


@dataclass(frozen=True)
class ProtocolArrays:
    """Per-sample protocol signals shared by every case of a batch."""

    mode: np.ndarray  # int8: 0 open loop, 1 closed loop
    u_open: np.ndarray  # open-loop input [V]
    shape: np.ndarray  # reference shape r(t) in [0, 1]: y_d = y_start + (F - y_start) r
    shape_dot: np.ndarray  # dr/dt [1/s]
    adapt: np.ndarray  # int8: estimator adapts at this sample
    k_force: int  # first sample of the force phase

    @property
    def n(self) -> int:
        return int(self.mode.shape[0])


@numba.njit(cache=True)
def multisine_at(t: float, offset_V: float, amplitude_V: float) -> float:
    """The reference identification input of spec §6 at time ``t`` [s], in [V].

    ``u = offset + amplitude * sum_k sin(2 pi f_k t + 0.9 (k - 1)^2)``, summed in the order of
    :data:`MULTISINE_FREQS_HZ` (the generated C evaluates this same function).
    """
    u = offset_V
    for k in range(6):
        u += amplitude_V * math.sin(2.0 * math.pi * MULTISINE_FREQS_HZ[k] * t + 0.9 * (k * k))
    return u


@numba.njit(cache=True)
def _multisine_fill(t: np.ndarray, offset_V: float, amplitude_V: float, out: np.ndarray) -> None:
    for j in range(t.shape[0]):
        out[j] = multisine_at(t[j], offset_V, amplitude_V)


def multisine(t: np.ndarray, offset_V: float = 0.5, amplitude_V: float = 0.12) -> np.ndarray:
    """The reference identification input of spec §6 [V] at the times ``t`` [s]."""
    tt = np.ascontiguousarray(t, dtype=float)
    out = np.empty_like(tt)
    _multisine_fill(tt.reshape(-1), float(offset_V), float(amplitude_V), out.reshape(-1))
    return out


def prbs(n: int, Ts: float, bit_s: float, offset_V: float, amplitude_V: float) -> np.ndarray:
    """A maximal-length PRBS (9-bit LFSR, x^9 + x^5 + 1) of +-amplitude around offset, one bit per ``bit_s``."""
    reg = 0x1FF
    bits = np.empty(511, dtype=float)
    for i in range(511):
        b = ((reg >> 8) ^ (reg >> 4)) & 1
        reg = ((reg << 1) | b) & 0x1FF
        bits[i] = 1.0 if b else -1.0
    idx = (np.floor(np.arange(n) * Ts / bit_s).astype(np.int64)) % 511
    return offset_V + amplitude_V * bits[idx]


def protocol_arrays(protocol: Protocol, Ts: float, excitation: np.ndarray | None = None) -> ProtocolArrays:
    """Sample the protocol at period ``Ts``; ``excitation`` overrides the identification input.

    Without ``excitation`` the result is cached and shared: treat its arrays as read-only.
    """
    if excitation is None:
        return _protocol_arrays_cached(protocol, float(Ts))
    return _protocol_arrays(protocol, Ts, excitation)


@functools.lru_cache(maxsize=32)
def _protocol_arrays_cached(protocol: Protocol, Ts: float) -> ProtocolArrays:
    return _protocol_arrays(protocol, Ts, None)


def _protocol_arrays(protocol: Protocol, Ts: float, excitation: np.ndarray | None) -> ProtocolArrays:
    check_phases(protocol, Ts)
    n_id = int(round(protocol.identification_s / Ts))
    n_f = int(round(protocol.force_phase_s / Ts))
    n = n_id + n_f
    t = np.arange(n) * Ts
    mode = np.zeros(n, dtype=np.int8)
    mode[n_id:] = 1
    u_open = np.zeros(n)
    if excitation is not None:
        ex = np.asarray(excitation, dtype=float)
        if ex.shape != (n_id,) or not np.all(np.isfinite(ex)):
            raise ParameterError("excitation", f"array of shape {ex.shape}", f"{n_id} finite samples [V]")
        u_open[:n_id] = ex
    elif protocol.excitation == "multisine":
        u_open[:n_id] = multisine(t[:n_id], protocol.excitation_offset_V, protocol.excitation_amplitude_V)
    elif protocol.excitation == "prbs":
        u_open[:n_id] = prbs(n_id, Ts, protocol.prbs_bit_s, protocol.excitation_offset_V,
                             protocol.excitation_amplitude_V)
    shape = np.zeros(n)
    shape_dot = np.zeros(n)
    tf = t[n_id:] - n_id * Ts
    if protocol.reference == "step":
        shape[n_id:] = 1.0
    else:
        tr = protocol.ramp_s
        up = np.clip(tf / tr, 0.0, 1.0)
        dup = np.where(tf < tr, 1.0 / tr, 0.0)
        if protocol.reference == "ramp":
            shape[n_id:], shape_dot[n_id:] = up, dup
        else:
            t_down = tr + protocol.hold_s
            down = np.clip((tf - t_down) / tr, 0.0, 1.0)
            ddown = np.where((tf >= t_down) & (tf < t_down + tr), 1.0 / tr, 0.0)
            shape[n_id:], shape_dot[n_id:] = up - down, dup - ddown
    adapt = np.zeros(n, dtype=np.int8)
    adapt[:n_id] = 1
    if protocol.adapt_during_force:
        adapt[n_id:] = 1
    return ProtocolArrays(mode=mode, u_open=u_open, shape=shape, shape_dot=shape_dot, adapt=adapt, k_force=n_id)
