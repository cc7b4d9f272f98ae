"""Train SAC or PPO on an eva_gym task.

    python -m train --algo {sac,ppo} --env ID --timesteps N --seed S [--demos DATASET | --init RUN] [--out DIR]
                    [--overwrite] [--hyperparams key=value ...] [--eval-freq N] [--eval-episodes K] [--no-progress]

Hyperparameters come from train/hyperparams/{algo}.yml (keyed by env id), with demos.yml's entry
on top when the run learns from demonstrations (--demos, --init); --hyperparams overrides.
--init RUN fine-tunes a behaviour clone (a `python -m train.dagger` run folder, e.g. `--preset bc`)
with PPO: its policy, its frozen observation statistics, and its labels as the demonstration term.
A bad argument or setting is refused in one line (exit status 2) before anything is built; an
existing run folder is refused unless --overwrite, and replaced only when the new run is complete.
"""
from __future__ import annotations

import sys

from eva_gym import cli
from train.config import ALGORITHMS, ConfigError, parse_override

PROG = "python -m train"


def parse_args(argv=None):
    p = cli.ArgumentParser(prog=PROG, description=__doc__.splitlines()[0])
    p.add_argument("--algo", required=True, choices=ALGORITHMS)
    p.add_argument("--env", required=True, help="e.g. EvaReach-v0, EvaHandrail-v0, EvaMultiHandrail-v0")
    p.add_argument("--timesteps", type=cli.integer(1), default=None, help="env steps (default: n_timesteps of the YAML)")
    p.add_argument("--seed", type=cli.integer(0), default=0)
    p.add_argument("--demos", default=None, help="local Minari dataset id: SAC keeps it in its replay buffer; "
                   "both algorithms are behaviour-cloned on it first")
    p.add_argument("--init", default=None, metavar="RUN",
                   help="PPO: start from a `python -m train.dagger` run (its policy and observation statistics; "
                   "its labels are the demonstration term of bc_interleave_batches)")
    p.add_argument("--out", default=None, help="run folder (default: runs/{algo}_{env}_s{seed})")
    p.add_argument("--overwrite", action="store_true", help="replace an existing run folder")
    p.add_argument("--hyperparams", nargs="*", default=[], metavar="KEY=VALUE")
    p.add_argument("--eval-freq", type=cli.integer(1), default=None,
                   help="env steps between evaluations (default: 1/10 of the run)")
    p.add_argument("--eval-episodes", type=cli.integer(1), default=10)
    p.add_argument("--no-progress", "--quiet", action="store_true", help="no progress bar")
    return p.parse_args(argv)


@cli.command(PROG, user_errors=(ConfigError,))
def main(argv=None) -> int:
    args = parse_args(argv)
    overrides = dict(parse_override(h) for h in args.hyperparams)

    from train.run import RunSpec, run_folder, train

    spec = RunSpec(args.algo, args.env, args.timesteps, args.seed, args.out, args.demos, overrides, args.eval_freq,
                   args.eval_episodes, progress_bar=not args.no_progress, overwrite=args.overwrite, init=args.init)
    cli.refuse_existing(run_folder(spec), args.overwrite)
    out = train(spec)
    print(f"run saved to {out}/ (model.zip, config.yml, evaluations.csv, eval_curve.png)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
