"""``python -m scripts.policy_quality``: command line of :mod:`door_gym_lab.policy_quality` (see its docstring)."""

from door_gym_lab.policy_quality import main

if __name__ == "__main__":
    raise SystemExit(main())
