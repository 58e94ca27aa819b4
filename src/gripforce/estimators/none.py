"""``none``: no estimator. Its output holds no estimate (NaN theta and workpiece) and never changes."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numba
import numpy as np

from gripforce.estimators.base import new_output, register
from gripforce.layout import new_record, record
from gripforce.params import Params
from gripforce.registry import PackContext


@dataclass(frozen=True, kw_only=True)
class NoEstimatorConfig(Params):
    """No settings: nothing is estimated."""

    section: ClassVar[str] = "estimator.none"


PARAMS = record("estimator:none", ("unused", 1))
STATE = record("estimator:none/state", ("unused", 1))


@numba.njit(cache=True)
def update(p, s, out, y: float, adapt: bool) -> None:
    """Nothing to do: the output keeps its initial values."""
    return


@numba.njit(cache=True)
def set_input(p, s, out, u: float) -> None:
    """Nothing to record."""
    return


def pack(cfg: NoEstimatorConfig, ctx: PackContext) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    return new_record(PARAMS), new_record(STATE), new_output()


SPEC = register("none", config=NoEstimatorConfig, params=PARAMS, state=STATE, pack=pack, update=update,
                set_input=set_input, summary="no estimator (for controllers that need none)")
