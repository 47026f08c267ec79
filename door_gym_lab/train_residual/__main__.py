"""``python -m door_gym_lab.train_residual``: the same command line as ``python -m scripts.train_residual``."""

import sys

from door_gym_lab.train_residual.cli import main

sys.exit(main())
