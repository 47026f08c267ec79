"""``python -m scripts.evaluate``: command line of :mod:`door_gym_lab.evaluate` (see its docstring)."""

from door_gym_lab.evaluate import main

if __name__ == "__main__":
    raise SystemExit(main())
