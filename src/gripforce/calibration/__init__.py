"""Calibration of the gripper model from recorded logs: a grey-box output-error fit (docs/calibration.md).

:func:`calibrate` fits the identifiable lumped gripper parameters (M, B, K_u, k_s, b_s, and L_a when the plant
has armature inductance) to force logs on a reference workpiece of known parameters and/or encoder logs of
free-space motion, over the exact sampled-data plant; :func:`calibration_excitation` makes the voltage to
record them with.
"""

from gripforce.calibration.excitation import EXPERIMENTS, calibration_excitation, mls, write_excitation
from gripforce.calibration.fit import (
    LUMPED,
    MIN_CALIBRATION_SAMPLES,
    CalibrationProblem,
    CalibrationResult,
    calibrate,
    write_gripper_toml,
)

__all__ = ["EXPERIMENTS", "LUMPED", "MIN_CALIBRATION_SAMPLES", "CalibrationProblem", "CalibrationResult",
           "calibrate", "calibration_excitation", "mls", "write_excitation", "write_gripper_toml"]
