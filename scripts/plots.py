"""``python -m scripts.plots``: command line of :mod:`door_gym_lab.plots` (see its docstring)."""

from door_gym_lab.plots import main

if __name__ == "__main__":
    raise SystemExit(main())
