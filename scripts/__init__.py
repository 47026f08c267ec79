"""Command-line entry points (run from the repository: ``python -m scripts.<name>``); the code
lives in the importable package ``door_gym_lab``. Not installed."""
