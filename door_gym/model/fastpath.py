"""Helpers for the hot paths (a reset, an env step), where numpy's general functions cost more in
Python than the arithmetic: small-vector and small-matrix algebra, and index arrays as slices.

Each gives exactly the numbers of the numpy function it stands in for (tested for equality in
tests/door_gym/test_fastpath.py): :func:`cross3` is ``np.cross``'s arithmetic on 3-vectors; :func:`solve`
and :func:`det` call the same LAPACK gufuncs as ``np.linalg.solve`` / ``np.linalg.det`` for
float64 input, without their argument checks and ``errstate`` (where numpy's private
``_umath_linalg`` module is not there, they are ``np.linalg``'s functions).
"""

from __future__ import annotations

import numpy as np

try:  # numpy >= 2 and 1.x both have it; private, so checked
    from numpy.linalg import _umath_linalg

    _SOLVE1, _DET = _umath_linalg.solve1, _umath_linalg.det
except (ImportError, AttributeError):  # pragma: no cover - other numpy builds
    _SOLVE1 = _DET = None


class DataArrays:
    """Numpy views of the ``MjData`` arrays the step reads and writes, fetched once per ``MjData``:
    each ``data.qpos`` makes a new array object through the bindings (~0.1 us, several times that
    right after ``mj_step``), and MuJoCo never moves these arrays. Views, so they are rebuilt (not
    pickled) with their ``MjData``. Only arrays: ``ncon``, ``contact`` and ``warning`` are read from
    the ``MjData`` itself."""

    NAMES = ("qpos", "qvel", "act", "ctrl", "qfrc_actuator", "qfrc_gravcomp", "qfrc_applied", "qfrc_bias",
             "site_xpos", "site_xmat", "sensordata", "subtree_com", "xaxis", "xanchor")
    __slots__ = NAMES

    def __init__(self, data) -> None:
        for name in self.NAMES:
            setattr(self, name, getattr(data, name))


def as_slice(index) -> slice | np.ndarray:
    """A contiguous ascending index array as a slice (the same elements; slicing costs a fraction of
    fancy indexing), else the array."""
    index = np.asarray(index)
    values = index.ravel().tolist()
    if values and index.ndim == 1 and values == list(range(values[0], values[0] + len(values))):
        return slice(values[0], values[0] + len(values))
    return index


def cross3(a, b) -> np.ndarray:
    """3-vector cross product, the same numbers as ``np.cross`` (which costs ~20-30 us a call)."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


def solve(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``np.linalg.solve(a, b)`` for a float64 (n, n) ``a`` that is not singular (here: J J^T plus a
    positive damping) and a float64 (n,) ``b``."""
    if _SOLVE1 is None:
        return np.linalg.solve(a, b)
    return _SOLVE1(a, b, signature="dd->d")


def det(a: np.ndarray) -> float:
    """``np.linalg.det(a)`` of a float64 (n, n) ``a``."""
    if _DET is None:
        return float(np.linalg.det(a))
    return float(_DET(a, signature="d->d"))
