"""``python -m benchmarks.fidelity``."""

import sys

from benchmarks.fidelity.cli import main

sys.exit(main())
