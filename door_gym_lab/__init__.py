"""door_gym_lab: what composes ``door_gym`` (the environments) and ``policies`` (the classical
pipeline) into experiments: the one episode runner and its outcome vocabulary (``episode``), the
evaluation and its thesis metrics (``evaluate`` and its parts by role, ``metrics``),
reports and plots (``plots``, ``study``, ``policy_quality``) and residual-RL training
(``train_residual``, ``tune_residual``; the residual-RL experiments are ``experiments/residual_rl``).

Nothing in ``door_gym`` or ``policies`` imports it. The command lines are thin modules in the
repository's ``scripts/`` folder (``python -m scripts.evaluate`` from a checkout) and the installed
``door-gym-eval`` entry point.
"""
