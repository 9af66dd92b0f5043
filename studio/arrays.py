"""The array type of the engine: float arrays, shapes given in each docstring."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

__all__ = ["Array"]

Array = NDArray[np.float64]
"""A float64 numpy array; each function's docstring gives its shape."""
