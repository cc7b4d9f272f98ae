"""Evaluate a saved run: success rate, return, final position and yaw errors, grasp counts.

    python -m train.evaluate RUN_DIR [--episodes 20] [--video] [--start-kick [V W]] [--out DIR]
    python -m train.evaluate RUN_DIR --suite test|ood|train|FILE.yaml|FOLDER [--tasks N] [--out DIR]

RUN_DIR: a finished ``python -m train`` run folder, or the name of a policy that ships with
eva-gym (:mod:`train.policies`, e.g. ``ppo_bc-EvaHandrail-v0``). The evaluation files are written
into the run folder, or into ``--out DIR`` (default for a shipped policy: ``eval/<name>/``).

``--start-kick``: every episode starts with a random torso twist (uniform within +/- V m/s and
+/- W rad/s per axis, default 0.01 and 0.01, the demonstrations' start perturbation), drawn from
its seed; the crawl tasks otherwise start identically on every seed, so a deterministic policy's
episodes there are one episode repeated.

``--suite``: one episode per task of a suite (eva_gym.suites: ``test``, ``ood``, ``train``, a
folder of Scenario YAML files or one file), in EvaCrawl-v0 (or v1) for a run trained there, else in the
run's env id with each task as its ``scenario=``; prints the success rate per level and the
failures, writes RUN_DIR/evaluation_suite_{name}.json. ``--tasks N``: the first N tasks.
"""
from __future__ import annotations

import sys
from pathlib import Path

from eva_gym import cli

PROG = "python -m train.evaluate"


def parse_args(argv=None):
    p = cli.ArgumentParser(prog=PROG, description=__doc__.splitlines()[0])
    p.add_argument("run_dir", metavar="RUN_DIR", help="a run folder, or a shipped policy's name (train.policies)")
    p.add_argument("--episodes", type=cli.integer(1), default=20)
    p.add_argument("--video", action="store_true", help="also write RUN_DIR/rollout.mp4 (gif without ffmpeg)")
    p.add_argument("--start-kick", nargs="*", type=cli.number(0), default=None, metavar="V W",
                   help="random start twist within +/- V m/s, +/- W rad/s (default 0.01 0.01); writes evaluation_kicked.json")
    p.add_argument("--suite", default=None, metavar="NAME|FILE",
                   help="evaluate on a suite: test, ood, train, a Scenario YAML file or a folder of them")
    p.add_argument("--tasks", type=cli.integer(1), default=None, metavar="N", help="with --suite: the first N tasks")
    p.add_argument("--out", type=Path, default=None, metavar="DIR",
                   help="write the evaluation files here (default: the run folder; eval/NAME for a shipped policy)")
    args = p.parse_args(argv)
    if args.tasks is not None and args.suite is None:
        p.error("--tasks: only with --suite")
    if args.suite is not None and (args.video or args.start_kick is not None):
        p.error("--suite: not with --video or --start-kick (one episode per task, unperturbed)")
    if args.start_kick is not None and len(args.start_kick) not in (0, 2):
        p.error(f"--start-kick: expected nothing or two finite numbers >= 0 (V m/s, W rad/s), got {args.start_kick}")
    if args.out is not None and args.out.exists() and not args.out.is_dir():
        p.error(f"--out {args.out}: exists and is not a folder")
    from train.policies import SHIPPED_DIR, resolve_run

    try:
        args.run_dir = resolve_run(args.run_dir)
    except ValueError as e:
        p.error(f"RUN_DIR: {e}")
    if args.out is None and args.run_dir.resolve().parent == SHIPPED_DIR:
        args.out = Path("eval") / args.run_dir.name  # the installed package is not written into
    return args


@cli.command(PROG)
def main(argv=None) -> int:
    args = parse_args(argv)
    if args.suite is not None:
        from train.run import evaluate_run_on_suite, suite_evaluation_file

        s = evaluate_run_on_suite(args.run_dir, args.suite, args.tasks, out_dir=args.out)
        rates = ", ".join(f"{lv} {r:.0%}" for lv, r in s["success_rate"].items())
        print(f"{s['algo']} ({s['env_id']}) on suite {args.suite}: {s['tasks']} tasks, success {rates}; "
              f"median final error {s['final_position_error_m_median']:.3f} m, "
              f"{s['final_yaw_error_rad_median']:.3f} rad; failures {s['failures'] or 'none'}")
        print(f"wrote {suite_evaluation_file(args.out or args.run_dir, args.suite)}")
        return 0
    from baselines.expert.perturb import START_KICK

    kick = None
    if args.start_kick is not None:
        kick = tuple(args.start_kick) if args.start_kick else START_KICK
    from train.run import evaluate_run, evaluation_file

    s = evaluate_run(args.run_dir, args.episodes, args.video, start_kick=kick, out_dir=args.out)
    print(f"{s['algo']} on {s['env_id']}{f' (start kick {kick[0]} m/s, {kick[1]} rad/s)' if kick else ''}: {s['episodes']} episodes, success {s['success_rate']:.0%}, "
          f"return {s['return_mean']:.2f} +/- {s['return_std']:.2f}, final position error "
          f"{s['final_position_error_m']:.3f} m, yaw error {s['final_yaw_error_rad']:.3f} rad, "
          f"grasps L/R {s['grasps_left']:.1f}/{s['grasps_right']:.1f}, failures {s['failures'] or 'none'}")
    print(f"wrote {evaluation_file(args.out or args.run_dir, kick)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
