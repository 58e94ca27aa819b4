"""gripforce: grasp-force control of a robot gripper on unknown workpieces."""

from importlib.metadata import PackageNotFoundError, version

from gripforce import _cache

_cache.configure()  # before any compiled function is defined: numba's cache is keyed to this source

from gripforce.params import HARD, KNOWN_BOX, SOFT, Box, Gripper, Workpiece  # noqa: E402
from gripforce.plant import Plant  # noqa: E402

try:
    __version__ = version("gripforce")
except PackageNotFoundError:  # pragma: no cover - running from a source tree without install
    __version__ = "0.0.0+unknown"

__all__ = ["HARD", "KNOWN_BOX", "SOFT", "Box", "Gripper", "Plant", "Workpiece", "__version__"]
