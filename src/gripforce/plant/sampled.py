"""The in-contact plant as the compiled loops run it: exact zero-order-hold propagation over one sample period.

The layout :data:`LINEAR` holds the exact ZOH transition ``Ad``, input map ``Bd`` and force output ``C`` of one
plant (spec §2). The simulator's engine and the example program of the generated C run these same functions.
"""

from __future__ import annotations

import numba
import numpy as np

from gripforce.layout import new_record, record
from gripforce.params import Gripper, Workpiece
from gripforce.plant.linear import Plant

__all__ = ["LINEAR", "force", "pack_linear", "zoh_step"]

LINEAR = record("plant:linear",
                ("Ad", (4, 4)),  # exact ZOH transition over Ts, state [x_r, x_w, dx_r/dt, dx_w/dt]
                ("Bd", 4),  # exact ZOH input map [m/V, m/V, m/(V*s), m/(V*s)]
                ("C", 4))  # force output map [N/m, N/m, N*s/m, N*s/m]


@numba.njit(cache=True, inline="always")
def force(pl, x0: float, x1: float, x2: float, x3: float) -> float:
    """The sensor force ``C x`` [N]."""
    return pl.C[0] * x0 + pl.C[1] * x1 + pl.C[2] * x2 + pl.C[3] * x3


@numba.njit(cache=True, inline="always")
def zoh_step(pl, x0: float, x1: float, x2: float, x3: float, u: float) -> tuple[float, float, float, float]:
    """The state after one period under the held ``u`` [V]: ``Ad x + Bd u`` (exact zero-order hold)."""
    return (
        pl.Bd[0] * u + pl.Ad[0, 0] * x0 + pl.Ad[0, 1] * x1 + pl.Ad[0, 2] * x2 + pl.Ad[0, 3] * x3,
        pl.Bd[1] * u + pl.Ad[1, 0] * x0 + pl.Ad[1, 1] * x1 + pl.Ad[1, 2] * x2 + pl.Ad[1, 3] * x3,
        pl.Bd[2] * u + pl.Ad[2, 0] * x0 + pl.Ad[2, 1] * x1 + pl.Ad[2, 2] * x2 + pl.Ad[2, 3] * x3,
        pl.Bd[3] * u + pl.Ad[3, 0] * x0 + pl.Ad[3, 1] * x1 + pl.Ad[3, 2] * x2 + pl.Ad[3, 3] * x3,
    )


def pack_linear(gripper: Gripper, workpiece: Workpiece, sample_period_s: float) -> np.ndarray:
    """The :data:`LINEAR` record of a plant at a sample period [s]."""
    plant = Plant(gripper=gripper, workpiece=workpiece)
    Ad, Bd = plant.discretize(sample_period_s)
    return new_record(LINEAR, {"Ad": Ad, "Bd": Bd, "C": plant.C})
