"""Recorded logs of a gripper: the documented CSV/Parquet format, read and checked, and written (docs/logs.md)."""

from gripforce.logs.log import *  # noqa: F403 - the module defines __all__
from gripforce.logs.log import __all__  # noqa: F401
