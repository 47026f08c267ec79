"""``python -m scripts.tune_residual``: command line of :mod:`door_gym_lab.tune_residual` (see its docstring)."""

from door_gym_lab.tune_residual import main

if __name__ == "__main__":
    raise SystemExit(main())
