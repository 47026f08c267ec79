"""``python -m scripts.study``: command line of :mod:`door_gym_lab.study` (see its docstring)."""

from door_gym_lab.study import main

if __name__ == "__main__":
    raise SystemExit(main())
