"""``python -m scripts.train_residual``: a training run from a configuration file and overrides.

Usage::

    # residual SAC on top of the classical pipeline (c2), hard task distribution, the defaults
    python -m scripts.train_residual --out results/residual/sac
    # a configuration file (sections env, algorithm, run; any field left out keeps its default) and overrides
    python -m scripts.train_residual --config run.json --set algorithm.batch_size=128 --set run.steps=50000
    # the same budget from scratch (plain flat observation, the agent's action goes to the env)
    python -m scripts.train_residual --set env.residual=off --out results/residual/sac_scratch
    # TD3, 2 envs in subprocesses; resume from the last checkpoint (the run's config.json, then --set)
    python -m scripts.train_residual --set algorithm.algo=td3 --set run.n_envs=2 --out results/residual/td3
    python -m scripts.train_residual --out results/residual/sac --resume --set run.steps=200000
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from door_gym_lab.train_residual.config import TrainConfig, configure, fields_help


def default_out(cfg: TrainConfig) -> str:
    """``results/residual/<env>_<algo>_<residual|scratch>_s<seed>``."""
    return (f"results/residual/{cfg.env.env_id.split('/')[-1]}_{cfg.algorithm.algo}_"
            f"{'residual' if cfg.env.residual else 'scratch'}_s{cfg.run.seed}")


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m scripts.train_residual", description=__doc__.split("\n\n")[0],
                                epilog="fields (FIELD = default  meaning):\n" + fields_help(),
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--config", action="append", default=[], metavar="FILE",
                   help="a JSON training configuration ({\"env\": {...}, \"algorithm\": {...}, \"run\": {...}}, or the "
                        "flat layout of an older config.json); repeatable, each sets the fields it names")
    p.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE",
                   help="one field (section.name or the bare name, see below), after --config; repeatable; "
                        "bools as on/off, optional fields as none, tuples/dicts as JSON")
    p.add_argument("--out", default=None,
                   help="output directory (default results/residual/<env>_<algo>_<residual|scratch>_s<seed>)")
    p.add_argument("--resume", nargs="?", const="auto", default=None,
                   help="resume from OUT/checkpoints/last.zip (or the given checkpoint) with its replay buffer; "
                        "the configuration is then OUT/config.json with the --set fields on top")
    return p


def parse_args(argv=None) -> tuple[TrainConfig, str, Any]:
    """(config, output directory, --resume value). With ``--resume`` and an ``OUT/config.json``,
    that saved configuration (the original run's) is the base of ``--set``, not ``--config``."""
    a = build_parser().parse_args(argv)
    cfg = configure(a.config, a.set)
    out = a.out or default_out(cfg)
    saved = Path(out) / "config.json"
    if a.resume and saved.exists():  # keep the original run's settings (--set may raise run.steps)
        cfg = configure((), a.set, base=TrainConfig.load(saved))
    return cfg, out, a.resume


def main(argv=None) -> int:
    from door_gym_lab.train_residual.training import train

    cfg, out, resume = parse_args(argv)
    model = train(cfg, out, resume=resume)
    print(f"saved {out}/model.zip after {model.num_timesteps} steps", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
