"""3-vector helpers for the hot paths (a reset, an env step), where numpy's general functions cost
more than the arithmetic."""

from __future__ import annotations

import numpy as np


def cross3(a, b) -> np.ndarray:
    """3-vector cross product, the same numbers as ``np.cross`` (which costs ~20-30 us a call)."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])
