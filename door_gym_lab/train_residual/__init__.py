"""Train a residual RL agent (or an agent from scratch) on a door_gym task with Stable-Baselines3.

Usage (``python -m scripts.train_residual --help`` lists every field with its default)::

    # residual SAC on top of the classical pipeline (c2), hard task distribution
    python -m scripts.train_residual --set run.steps=100000 --out results/residual/sac
    # a configuration file and overrides (sections env, algorithm, run; see ``config``)
    python -m scripts.train_residual --config run.json --set algorithm.batch_size=128
    # the same budget from scratch (plain flat observation, the agent's action goes to the env)
    python -m scripts.train_residual --set env.residual=off --out results/residual/sac_scratch
    # TD3 / PPO, 2 envs in subprocesses, resume from the last checkpoint
    python -m scripts.train_residual --set algorithm.algo=td3 --set run.n_envs=2 --out results/residual/td3
    python -m scripts.train_residual --out results/residual/sac --resume

Residual tricks (on by default for residual runs, see ``docs/residual_rl.md``):

* ``algorithm.zero_init``: the actor's mean output layer (SAC/TD3 ``actor.mu``, PPO ``action_net``)
  gets zero weights and bias, so the untrained agent's residual is zero (the agent starts as the
  base policy); SAC's ``log_std`` layer starts at ``algorithm.init_std`` (PPO: ``log_std_init``).
* ``algorithm.critic_warmup N``: the first N gradient steps (PPO: epochs) update only the critic;
  the actor (and SAC's entropy coefficient) stay exactly fixed (their learning rate is 0 / no gradient).
* ``algorithm.policy_warmup``: during ``learning_starts`` the off-policy agent collects with its own
  (zero-mean) policy instead of uniform random actions, i.e. with the base policy plus small noise.

Outputs under ``--out``: ``config.json``, ``model.zip`` (final), ``best_model.zip`` (best periodic
evaluation), ``checkpoints/`` (``model_<steps>.zip``, ``last.zip`` + replay buffer), ``eval.csv``
and ``evaluations.npz`` (periodic seeded evaluations: success rate, return), ``monitor/``
(training episodes), ``tb/`` (TensorBoard: ``tensorboard --logdir OUT/tb``).

Evaluate a trained agent with the evaluation runner (it calls ``load_agent(PATH)``; PATH is the
run directory or a model ``.zip`` in it)::

    python -m scripts.evaluate --policy door_gym_lab.train_residual:load_agent --policy-arg results/residual/sac

Modules by role: ``config`` (:class:`TrainConfig` and its sections, files, ``--set``),
``algorithms`` (the SB3 subclasses, :func:`build_model`), ``envs`` (the wrapped envs, the base
policy), ``speed_rules`` (fixed speed rules around the base policy: the force brake),
``callbacks`` (seeded evaluation, curriculum, checkpoints), ``training`` (:func:`train`),
``agent`` (:class:`ResidualAgent`, :func:`load_agent`), ``cli`` (the command line).
"""

from door_gym_lab.train_residual.config import (AlgorithmSection, EnvSection, RunSection, TrainConfig,  # noqa: F401
                                                as_train_config, configure, field_names, field_path,
                                                parse_assignment, parse_value, resolve_config)
from door_gym_lab.train_residual.algorithms import (ALGOS, LayerNormCritic, LayerNormSACPolicy,  # noqa: F401
                                                    LayerNormTD3Policy, ResidualPPO, ResidualSAC, ResidualTD3,
                                                    build_model, zero_init_actor)
from door_gym_lab.train_residual.envs import make_base_policy, make_env_fn, make_vec_env, wrap_env  # noqa: F401
from door_gym_lab.train_residual.callbacks import (CheckpointSaver, ScaleCurriculum, SeededEvalCallback,  # noqa: F401
                                                   TqdmProgress, check_budget, evaluate, warmup_end_step)
from door_gym_lab.train_residual.training import train  # noqa: F401
from door_gym_lab.train_residual.agent import ResidualAgent, load_agent  # noqa: F401
from door_gym_lab.train_residual.cli import build_parser, main, parse_args  # noqa: F401
