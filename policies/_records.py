"""Fast construction of the pipeline's frozen dataclass records (control-step hot path).

A frozen dataclass's generated ``__init__`` sets every field through ``object.__setattr__``:
about 2k machine instructions a field, so the five records a control step builds (PlannerInput,
PlannerOutput, SplitResult, JointQPProblem, JointQPResult) cost ~80k instructions, ~7% of a c2
step. :func:`make` creates the same instance by filling its ``__dict__`` directly. Callers pass
every field (the records have no ``__post_init__``); tests/policies/test_speed_paths.py checks
that the result equals the regular constructor's.
"""

from __future__ import annotations

from typing import Any, TypeVar

T = TypeVar("T")
_new = object.__new__


def make(cls: type[T], **fields: Any) -> T:
    """``cls(**fields)`` for a frozen dataclass without ``__post_init__``, every field given."""
    obj = _new(cls)
    obj.__dict__.update(fields)
    return obj


_PIQP = None


def lazy_piqp():
    """piqp, imported on first use (the reference pipeline never needs it); shared by the splitter
    and the joint QP."""
    global _PIQP
    if _PIQP is None:
        import piqp

        _PIQP = piqp
    return _PIQP
