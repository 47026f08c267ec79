import os

# Offscreen rendering: must be set before anything imports mujoco (Mesa's EGL needs no GPU).
os.environ.setdefault("MUJOCO_GL", "egl")
