"""``python -m scripts.variants_quality``: the classical policy on the task variants (door_gym_lab.variants_quality)."""

from door_gym_lab.variants_quality import main

if __name__ == "__main__":
    raise SystemExit(main())
