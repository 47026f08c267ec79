"""``python -m scripts.residual_experiment``: command line of :mod:`door_gym_lab.residual_experiment` (see its docstring)."""

from door_gym_lab.residual_experiment import main

if __name__ == "__main__":
    raise SystemExit(main())
