"""Identification: the simulated open-loop experiment (:func:`identify`) and identification from a recorded log
(:func:`from_log`)."""

from gripforce.identify.experiment import (
    CONVERGED_CRITERION,
    EXCITATIONS,
    IdentificationResult,
    _time_to_tol,
    identify,
    workpieces_from_thetas,
)
from gripforce.identify.from_log import LogIdentification, from_log

__all__ = [
    "CONVERGED_CRITERION",
    "EXCITATIONS",
    "IdentificationResult",
    "LogIdentification",
    "_time_to_tol",
    "from_log",
    "identify",
    "workpieces_from_thetas",
]
