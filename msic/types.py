"""Array type names shared by every module (numpy's typing, spelled once)."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

__all__ = ["FloatArray", "IntArray"]

FloatArray = NDArray[np.float64]
"""Samples, times, frequencies (rad/s): float64 arrays."""
IntArray = NDArray[np.int64]
"""Ticks and counts: int64 arrays."""
