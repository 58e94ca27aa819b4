"""The numerical kernel's part of a sweep's identity, and readable differences between two identities.

A result on disk is only reusable by code that would compute the same bits. The kernel identity therefore holds:

``gripforce_version``
    The installed distribution's version, for a readable diff between releases.
``source_hash``
    :func:`gripforce._cache.source_hash`: SHA-256 over every source file of the package and the Python, numba
    and NumPy versions. It is the key of the compiled-code cache, so two runs agree on it exactly when they run
    the same compiled code. It is deliberately strict: an edit anywhere in the package (even outside the
    kernel) refuses a resume, because the package cannot tell which edits leave the numbers alone.
``metric_options``, ``metric_names``, ``terminations``, ``trace_signals``
    The engine's metric settings (steady fraction, high-frequency cutoff [Hz], settling band) and its output
    vocabulary: the metric columns, the termination reasons written into ``termination`` and the trace
    columns. The source hash already covers them; they are named so that the refusal says *what* changed
    rather than only that a hash did.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

__all__ = ["identity_diff", "kernel_identity"]


def kernel_identity() -> dict[str, Any]:
    """The code and settings that compute a sweep's numbers (see the module docstring)."""
    import gripforce
    from gripforce import _cache
    from gripforce.metrics import METRIC_NAMES, U_REVERSAL_DEADBAND_V
    from gripforce.sim.engine import METRIC_OPTIONS, TERMINATIONS, TRACE_SIGNALS

    return {
        "gripforce_version": gripforce.__version__,
        "source_hash": _cache.source_hash(),
        "metric_options": {"steady_fraction": METRIC_OPTIONS[0], "hf_cutoff_Hz": METRIC_OPTIONS[1],
                           "settling_band": METRIC_OPTIONS[2], "u_reversal_deadband_V": U_REVERSAL_DEADBAND_V},
        "metric_names": list(METRIC_NAMES),
        "terminations": list(TERMINATIONS),
        "trace_signals": list(TRACE_SIGNALS),
    }


def _flatten(obj: Any, prefix: str = "") -> dict[str, Any]:
    if isinstance(obj, Mapping):
        out: dict[str, Any] = {}
        for k, v in obj.items():
            out.update(_flatten(v, f"{prefix}.{k}" if prefix else str(k)))
        return out
    return {prefix: obj}


def _cut(v: Any, n: int = 80) -> str:
    r = repr(v)
    return r if len(r) <= n else r[: n - 3] + "..."


def identity_diff(old: Mapping[str, Any], new: Mapping[str, Any]) -> list[str]:
    """Human-readable differences between two :meth:`SweepSpec.identity` objects."""
    a, b = _flatten(old), _flatten(new)
    lines = []
    for k in sorted(set(a) | set(b)):
        if a.get(k, "<absent>") != b.get(k, "<absent>"):
            lines.append(f"{k}: on disk {_cut(a.get(k, '<absent>'))}, now {_cut(b.get(k, '<absent>'))}")
    return lines
