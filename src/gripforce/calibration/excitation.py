"""The recommended calibration input: a maximum-length binary sequence (PRBS) sized for the user's gripper.

A two-level input is what most amplifiers reproduce best, and a maximum-length sequence has a flat spectrum
from ``1 / duration`` up to about ``0.44 / bit`` (its first spectral zero is at ``1 / bit``). With a 1 ms bit
that covers the plant's slow workpiece pole (a few rad/s), the finger-sensor resonance (hundreds of rad/s) and
the sensor zero ``-k_s/b_s`` (2500 rad/s); docs/calibration.md shows the standard errors it gives.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numba
import numpy as np

from gripforce.errors import ConfigError, ParameterError
from gripforce.safeio import oserror_text

__all__ = ["EXPERIMENTS", "calibration_excitation", "mls", "write_excitation"]

EXPERIMENTS = ("contact", "free")

# Feedback taps of a Fibonacci LFSR with a primitive polynomial of each degree (Xilinx XAPP052, table 3);
# tests/test_calibrate.py proves each sequence has the maximal period through its two-valued autocorrelation.
_TAPS = {5: (5, 3), 6: (6, 5), 7: (7, 6), 8: (8, 6, 5, 4), 9: (9, 5), 10: (10, 7), 11: (11, 9), 12: (12, 6, 4, 1),
         13: (13, 4, 3, 1), 14: (14, 5, 3, 1), 15: (15, 14), 16: (16, 15, 13, 4), 17: (17, 14), 18: (18, 11),
         19: (19, 6, 2, 1), 20: (20, 17)}


@numba.njit(cache=True)
def _lfsr(degree: int, mask: int, n: int) -> np.ndarray:
    reg = (1 << degree) - 1  # any non-zero start; all ones
    out = np.empty(n)
    for k in range(n):
        out[k] = 1.0 if reg & 1 else -1.0
        fb = 0
        m = reg & mask
        while m:
            fb ^= m & 1
            m >>= 1
        reg = (reg >> 1) | (fb << (degree - 1))
    return out


def mls(degree: int) -> np.ndarray:
    """One period (``2**degree - 1`` values) of the maximum-length sequence of that degree, as +-1."""
    if degree not in _TAPS:
        raise ParameterError("degree", degree, f"an integer in [{min(_TAPS)}, {max(_TAPS)}]")
    # The register shifts right and outputs bit 0; tap t of the table is bit degree - t (tap degree is bit 0).
    mask = sum(1 << (degree - t) for t in _TAPS[degree])
    return _lfsr(degree, mask, 2**degree - 1)


def _positive(name: str, v: Any, unit: str) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not (math.isfinite(v) and v > 0):
        raise ParameterError(name, v, f"(0, inf) {unit}")
    return float(v)


def calibration_excitation(sample_period_s: float, duration_s: float = 2.0, *, experiment: str = "contact",
                           gripper: Any = None, force_N: float = 10.0, swing: float = 0.8,
                           speed_m_per_s: float = 0.02, bit_s: float = 1e-3, u_max_V: float = 24.0
                           ) -> tuple[np.ndarray, dict[str, Any]]:
    """The recommended input [V], one value per sample, and a description of it.

    Parameters
    ----------
    sample_period_s, duration_s : float
        Ts of the user's loop [s] and the length of the experiment [s].
    experiment : {"contact", "free"}
        ``contact``: squeezing the reference workpiece; the input switches between
        ``(1 -+ swing) force_N / K_u``, so the force swings around ``force_N`` and stays positive.
        ``free``: moving in free space; zero mean, amplitude ``speed_m_per_s * B / K_u`` (the finger's
        terminal speed), so the finger wanders by millimetres, not the stroke.
    gripper : Gripper, optional
        The user's (nominal) gripper: its ``K_u`` and ``B`` size the levels (default: the reference gripper).
    bit_s : float
        Bit length [s], rounded to a whole number of samples (at least one).
    u_max_V : float
        The amplifier limit [V]; levels beyond it are an error.
    """
    from gripforce.params import Gripper

    Ts = _positive("sample_period_s", sample_period_s, "s")
    T = _positive("duration_s", duration_s, "s")
    if experiment not in EXPERIMENTS:
        raise ConfigError(f"unknown experiment {experiment!r}; valid: {', '.join(EXPERIMENTS)}")
    g = gripper if gripper is not None else Gripper()
    n = int(round(T / Ts))
    if n < 1:
        raise ParameterError("duration_s", duration_s, f"at least one sample period ({Ts:g} s)")
    bit = max(1, int(round(_positive("bit_s", bit_s, "s") / Ts)))
    n_bits = -(-n // bit)
    degree = next((d for d in sorted(_TAPS) if 2**d - 1 >= n_bits), max(_TAPS))
    seq = mls(degree)
    bits = np.resize(seq, n_bits)  # repeats only beyond 2**20 - 1 bits
    if experiment == "contact":
        if not 0 < swing < 1:
            raise ParameterError("swing", swing, "(0, 1): the force must stay positive")
        offset = _positive("force_N", force_N, "N") / g.K_u
        amplitude = swing * offset
    else:
        offset = 0.0
        amplitude = _positive("speed_m_per_s", speed_m_per_s, "m/s") * g.B / g.K_u
    if abs(offset) + amplitude > _positive("u_max_V", u_max_V, "V"):
        raise ParameterError("u_max_V", u_max_V, f">= the largest level {abs(offset) + amplitude:g} V",
                             "lower force_N or speed_m_per_s")
    u = offset + amplitude * np.repeat(bits, bit)[:n]
    info = {"experiment": experiment, "sample_period_s": Ts, "duration_s": n * Ts, "samples": n,
            "levels_V": [offset - amplitude, offset + amplitude], "bit_samples": bit, "bit_s": bit * Ts,
            "mls_degree": degree, "repeats": n_bits > seq.shape[0], "K_u_N_per_V": g.K_u, "B_N_s_per_m": g.B}
    return u, info


def write_excitation(path: str | Path, u: np.ndarray, info: dict[str, Any]) -> Path:
    """Write ``u`` one value per line, with a ``#`` header (the format of ``identify --excitation-file``)."""
    from gripforce import __version__

    lo, hi = info["levels_V"]
    header = "\n".join([
        f"gripforce {__version__} calibration excitation ({info['experiment']} experiment): u [V], one value per "
        "sample",
        f"sample_period_s = {info['sample_period_s']!r}; samples = {info['samples']}; duration_s = "
        f"{info['duration_s']!r}",
        f"levels {lo:.6g} V and {hi:.6g} V; maximum-length sequence of degree {info['mls_degree']}, "
        f"{info['bit_samples']} sample(s) per bit",
        "apply value k from sample k until sample k+1 and log time_s, u_V, force_N (and position_m) as in "
        "docs/logs.md",
    ])
    p = Path(path)
    try:
        np.savetxt(p, u, fmt="%.17g", header=header)
    except OSError as exc:
        raise ConfigError(f"cannot write {str(p)!r}: {oserror_text(exc)}") from None
    return p
