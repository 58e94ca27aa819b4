"""The plant: the gripper, its force sensor and the workpiece (spec §2), propagated exactly between samples."""

from gripforce.plant.expm import expm
from gripforce.plant.linear import Plant, hold_weights, impedance_tf, zoh, zoh_foh

__all__ = ["Plant", "expm", "hold_weights", "impedance_tf", "zoh", "zoh_foh"]
