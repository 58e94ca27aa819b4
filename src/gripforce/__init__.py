"""gripforce: grasp-force control of a robot gripper on unknown workpieces."""

from importlib.metadata import PackageNotFoundError, version

from gripforce.params import HARD, KNOWN_BOX, SOFT, Box, Gripper, Workpiece
from gripforce.plant import Plant

try:
    __version__ = version("gripforce")
except PackageNotFoundError:  # pragma: no cover - running from a source tree without install
    __version__ = "0.0.0+unknown"

__all__ = ["HARD", "KNOWN_BOX", "SOFT", "Box", "Gripper", "Plant", "Workpiece", "__version__"]
