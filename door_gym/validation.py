"""Type checks shared by the configuration dataclasses (clear ``ValueError``s, never a ``TypeError``
from a comparison deep inside)."""

from __future__ import annotations

import dataclasses
import numbers
from typing import Any

import numpy as np


def check_real(owner: str, name: str, value: Any) -> None:
    """``ValueError`` unless ``value`` is a real number (not a bool, not a string)."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ValueError(f"{owner}.{name} must be a real number, got {value!r} ({type(value).__name__})")


def check_reals(obj: Any) -> None:
    """Type check of every float/int field and every (lo, hi) tuple field of a config dataclass."""
    owner = type(obj).__name__
    for f in dataclasses.fields(obj):
        value = getattr(obj, f.name)
        if f.type in ("float", "int", float, int):
            check_real(owner, f.name, value)
        elif isinstance(f.type, str) and f.type.startswith("tuple[float"):
            if not isinstance(value, (tuple, list, np.ndarray)):
                raise ValueError(f"{owner}.{f.name} must be a tuple of numbers, got {value!r}")
            for v in value:
                check_real(owner, f.name, v)


def check_range(obj: Any, name: str, low: float = 0.0, strict: bool = True) -> None:
    """``ValueError`` naming the field unless it is a (lo, hi) range with low < lo <= hi (or low <= lo)."""
    lo, hi = getattr(obj, name)
    if not (lo <= hi and (lo > low if strict else lo >= low)):
        bound = f"> {low}" if strict else f">= {low}"
        raise ValueError(f"{type(obj).__name__}.{name} must be a (low, high) range with {bound} low <= high, got {(lo, hi)}")
