"""Compiling a spec into an existing ``MjModel``: MuJoCo's own compiler, without a new Python model.

``spec.compile()`` costs ~0.45 ms on a door_gym scene, about half of it in making the Python
``MjModel`` (its array views), not in MuJoCo's compiler (``spec.timer``: ~0.23 ms). A reset compiles
a scene of the same structure as an earlier one most of the time, so the scene cache
(``door_gym.model.scene.SceneCache``) keeps one ``MjModel`` per structure and :func:`compile_into`
compiles into it through MuJoCo's C API: ``mj_compile`` to a new C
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


def compile_into(spec: mujoco.MjSpec, model: mujoco.MjModel) -> bool:
    """Compile ``spec`` into ``model`` (its values replaced, its arrays where they were); True on
    success. False, with ``model`` unchanged, where the spec does not compile, its model's buffer
    differs in size (another structure) or MuJoCo's library is not loaded: then use
    ``spec.compile()``, which also raises MuJoCo's compiler errors."""
    native = native_compiler()
    if native is None:
        return False
    raw = native.compile(spec._address, None)
    if not raw:
        return False
    try:
        if native.size(raw) != native.size(model._address):
            return False
        native.copy(model._address, raw)
        return True
    finally:
        native.delete(raw)
