"""Compiling a spec into an existing ``MjModel``: MuJoCo's own compiler, without a new Python model.

``spec.compile()`` costs ~0.45 ms on a door_gym scene, about half of it in making the Python
``MjModel`` (its array views), not in MuJoCo's compiler (``spec.timer``: ~0.23 ms). A reset compiles
a scene of the same structure as an earlier one most of the time, so :class:`ModelCache` keeps one
``MjModel`` per structure and compiles into it through MuJoCo's C API: ``mj_compile`` to a new C
model, ``mj_copyModel`` into the kept model's memory (same buffer size: same structure), then
``mj_deleteModel``. The kept model's arrays then hold exactly what ``spec.compile()`` would have
returned (the same compiler on the same spec; tested field by field and as the saved binary in
tests/door_gym/test_scene.py), so no trajectory changes.

Where MuJoCo's shared library cannot be loaded (:func:`native_compiler` is None), every scene is
compiled by ``spec.compile()``.
"""

from __future__ import annotations

import ctypes
import functools
import glob
import os
from collections import OrderedDict
from typing import Hashable

import mujoco


class _Native:
    """The three C functions, from the ``libmujoco`` the ``mujoco`` package itself loaded."""

    def __init__(self, lib: ctypes.CDLL) -> None:
        ptr = ctypes.c_void_p
        self.compile = lib.mj_compile
        self.compile.restype, self.compile.argtypes = ptr, [ptr, ptr]
        self.copy = lib.mj_copyModel
        self.copy.restype, self.copy.argtypes = ptr, [ptr, ptr]
        self.delete = lib.mj_deleteModel
        self.delete.restype, self.delete.argtypes = None, [ptr]
        self.size = lib.mj_sizeModel
        self.size.restype, self.size.argtypes = ctypes.c_int64, [ptr]


@functools.lru_cache(maxsize=1)
def native_compiler() -> _Native | None:
    """MuJoCo's C compiler and model copy through ``ctypes`` (None where the library is not found)."""
    folder = os.path.dirname(mujoco.__file__)
    paths = sorted(glob.glob(os.path.join(folder, f"libmujoco.so.{mujoco.__version__}"))
                   + glob.glob(os.path.join(folder, "libmujoco*.dylib")) + glob.glob(os.path.join(folder, "mujoco.dll")))
    for path in paths:
        try:
            return _Native(ctypes.CDLL(path))
        except (OSError, AttributeError):
            continue
    return None


class ModelCache:
    """One compiled ``MjModel`` per scene structure (at most ``max_structures``, oldest dropped).

    :meth:`compile` returns ``spec.compile()``'s model for a structure not seen yet and keeps it;
    for a kept structure it compiles the spec into that same model object (its values change, its
    arrays stay where they are) and returns it. ``key`` must determine every size of the compiled
    model (the names and kinds of all elements); the buffer sizes are checked as well, and a
    mismatch compiles a new model."""

    def __init__(self, max_structures: int = 16) -> None:
        if max_structures < 1:
            raise ValueError(f"max_structures: must be >= 1, got {max_structures}")
        self.max_structures = int(max_structures)
        self._models: OrderedDict[Hashable, mujoco.MjModel] = OrderedDict()

    def __len__(self) -> int:
        return len(self._models)

    def compile(self, spec: mujoco.MjSpec, key: Hashable) -> mujoco.MjModel:
        kept = self._models.get(key)
        native = native_compiler()
        if kept is not None and native is not None:
            raw = native.compile(spec._address, None)
            if raw:
                try:
                    if native.size(raw) == native.size(kept._address):
                        native.copy(kept._address, raw)
                        return kept
                finally:
                    native.delete(raw)
        model = spec.compile()  # a new structure, or anything unusual: MuJoCo's errors as the bindings raise them
        self._models[key] = model
        self._models.move_to_end(key)
        while len(self._models) > self.max_structures:
            self._models.popitem(last=False)
        return model

    def __getstate__(self) -> dict:
        return {"max_structures": self.max_structures, "_models": OrderedDict()}  # rebuilt on demand
