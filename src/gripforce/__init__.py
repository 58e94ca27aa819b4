"""gripforce: grasp-force control of a robot gripper on unknown workpieces."""

from typing import Any

from gripforce import _cache

_cache.configure()  # before any compiled function is defined: numba's cache is keyed to this source

from gripforce.params import HARD, KNOWN_BOX, SOFT, Box, Gripper, Workpiece  # noqa: E402
from gripforce.plant import Plant  # noqa: E402

__all__ = ["HARD", "KNOWN_BOX", "SOFT", "Box", "Gripper", "Plant", "Workpiece", "__version__"]


def __getattr__(name: str) -> Any:
    # __version__ on first use: importlib.metadata costs ~50 ms of every start, and most commands never ask.
    if name == "__version__":
        from importlib.metadata import PackageNotFoundError, version

        try:
            v = version("gripforce")
        except PackageNotFoundError:  # pragma: no cover - running from a source tree without install
            v = "0.0.0+unknown"
        globals()["__version__"] = v
        return v
    raise AttributeError(f"module 'gripforce' has no attribute {name!r}")
