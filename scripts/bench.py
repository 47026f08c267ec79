"""``python -m scripts.bench``: a policy on a benchmark suite, its score card (``door_gym_lab.bench.run``)."""

from door_gym_lab.bench.run import main

if __name__ == "__main__":
    raise SystemExit(main())
