"""Train SAC or PPO on an eva_gym task.

    python -m train --algo {sac,ppo} --env ID --timesteps N --seed S [--demos DATASET] [--out DIR]
                    [--hyperparams key=value ...] [--eval-freq N] [--eval-episodes K]

Hyperparameters come from train/hyperparams/{algo}.yml (keyed by env id); --hyperparams overrides.
"""
from __future__ import annotations

import argparse
import sys

from train.config import ALGOS, ConfigError, parse_override


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m train", description=__doc__.splitlines()[0])
    p.add_argument("--algo", required=True, choices=ALGOS)
    p.add_argument("--env", required=True, help="e.g. EvaReach-v0, EvaHandrail-v0, EvaMultiHandrail-v0")
    p.add_argument("--timesteps", type=int, default=None, help="env steps (default: n_timesteps of the YAML)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--demos", default=None, help="local Minari dataset id: SAC keeps it in its replay buffer; "
                   "both algorithms are behaviour-cloned on it first")
    p.add_argument("--out", default=None, help="run folder (default: runs/{algo}_{env}_s{seed})")
    p.add_argument("--hyperparams", nargs="*", default=[], metavar="KEY=VALUE")
    p.add_argument("--eval-freq", type=int, default=None, help="env steps between evaluations (default: 1/10 of the run)")
    p.add_argument("--eval-episodes", type=int, default=10)
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    args = p.parse_args(argv)

    from train.run import RunSpec, train

    try:
        overrides = dict(parse_override(h) for h in args.hyperparams)
        out = train(RunSpec(args.algo, args.env, args.timesteps, args.seed, args.out, args.demos, overrides,
                            args.eval_freq, args.eval_episodes, progress_bar=not args.no_progress))
    except (ConfigError, ValueError, FileNotFoundError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    print(f"run saved to {out}/ (model.zip, config.yml, evaluations.csv, eval_curve.png)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
