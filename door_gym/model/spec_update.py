"""Building into a kept ``MjSpec``: the scene builders' calls, made once, then repeated as updates.

The builders (``add_mechanism``, ``add_walls``) take an ``MjSpec`` and call ``worldbody.add_body``,
``body.add_geom`` / ``add_joint`` / ``add_site`` / ``add_light``, ``spec.add_equality`` and
``spec.add_exclude``, always with ``name=``. :class:`RecordingSpec` stands in for the spec: the first
time (:meth:`RecordingSpec.creating`) it passes each call on and remembers the element it made by
kind and name; later (:meth:`RecordingSpec.updating`) the same calls find that element and set the
call's keyword arguments on it as attributes, which is what ``add_*`` does with them (a number
given to a vector attribute fills its first entry, as ``add_*`` does). The builders
stay the one description of a scene; a structure seen before costs attribute writes instead of a
spec copy and new elements (~0.3 ms of a reset). A call for an element that does not exist, or an
update that leaves an element untouched, raises :class:`StructureChanged` (the caller builds anew).
The spec then compiles to what a fresh build compiles to (tested: the saved models are equal byte
for byte, tests/door_gym/test_scene.py).
"""

from __future__ import annotations

from typing import Any

import mujoco
import numpy as np


class StructureChanged(RuntimeError):
    """The builders asked for other elements than the recorded ones: this is another structure."""


class RecordingSpec:
    """An ``MjSpec`` seen through the builders' calls (see the module docstring)."""

    def __init__(self, spec: mujoco.MjSpec, elements: dict[tuple[str, str], Any] | None) -> None:
        self._spec = spec
        self._elements = {} if elements is None else elements
        self._creating = elements is None
        self._touched = 0

    @classmethod
    def creating(cls, spec: mujoco.MjSpec) -> "RecordingSpec":
        return cls(spec, None)

    @classmethod
    def updating(cls, spec: mujoco.MjSpec, elements: dict[tuple[str, str], Any]) -> "RecordingSpec":
        return cls(spec, elements)

    @property
    def elements(self) -> dict[tuple[str, str], Any]:
        """The elements made, by (kind, name)."""
        return self._elements

    def finish(self) -> None:
        """After an update: every recorded element was made again (else :class:`StructureChanged`)."""
        if not self._creating and self._touched != len(self._elements):
            raise StructureChanged(f"{len(self._elements) - self._touched} recorded elements were not built again")

    # what the builders use of an MjSpec
    @property
    def worldbody(self) -> "_Body":
        return _Body(self._spec.worldbody, self)

    @property
    def compiler(self):
        return self._spec.compiler

    def add_equality(self, *, name: str, **kwargs):
        return self._element("equality", name, self._spec.add_equality, kwargs)

    def add_exclude(self, *, name: str, **kwargs):
        return self._element("exclude", name, self._spec.add_exclude, kwargs)

    def _element(self, kind: str, name: str, make, kwargs: dict):
        if self._creating:
            element = make(name=name, **kwargs)
            if (kind, name) in self._elements:
                raise ValueError(f"{kind} {name!r} built twice")
            self._elements[kind, name] = element
            return element
        element = self._elements.get((kind, name))
        if element is None:
            raise StructureChanged(f"no {kind} {name!r} was recorded")
        for key, value in kwargs.items():
            _set(element, key, value)
        self._touched += 1
        return element


def _set(element, key: str, value) -> None:
    """``setattr``, and for a number given to a vector attribute (MuJoCo 4's joint ``stiffness`` and
    ``damping`` are 3-vectors) what ``add_*`` makes of it: the number first, zeros after."""
    try:
        setattr(element, key, value)
    except TypeError:
        if not isinstance(value, (int, float)):
            raise
        vector = np.zeros(len(getattr(element, key)))
        vector[0] = value
        setattr(element, key, vector)


class _Body:
    """A body of the spec as the builders see it: the ``add_*`` calls go through the recording."""

    def __init__(self, body, recording: RecordingSpec) -> None:
        self._body = body
        self._rec = recording

    def add_body(self, *, name: str, **kwargs) -> "_Body":
        return _Body(self._rec._element("body", name, self._body.add_body, kwargs), self._rec)

    def add_geom(self, *, name: str, **kwargs):
        return self._rec._element("geom", name, self._body.add_geom, kwargs)

    def add_joint(self, *, name: str, **kwargs):
        return self._rec._element("joint", name, self._body.add_joint, kwargs)

    def add_site(self, *, name: str, **kwargs):
        return self._rec._element("site", name, self._body.add_site, kwargs)

    def add_light(self, *, name: str, **kwargs):
        return self._rec._element("light", name, self._body.add_light, kwargs)
