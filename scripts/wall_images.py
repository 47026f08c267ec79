"""``python -m scripts.wall_images``: command line of :mod:`door_gym_lab.wall_images` (see its docstring)."""

from door_gym_lab.wall_images import main

if __name__ == "__main__":
    raise SystemExit(main())
