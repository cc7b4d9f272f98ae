"""The main job: learned and planned grasp sequences on the same tasks and seeds, and the report.

    python -m train.compare [--budget small|full] [--tasks ID ...] [--seeds 0 1 2] [--algos bc sac ppo [ppo_bc]]
                            [--demos ID=DATASET ...] [--timesteps ALGO=N ...] [--train-seed 0] [--workers W]
                            [--runs runs/compare] [--out DIR] [--overwrite] [--quiet]
    python -m train.compare --suite test|ood|FILE.yaml|DIR [--suite-tasks N] [--agents NAME|RUN ...] [--out DIR]

The second form is the comparison across the task family (:mod:`train.compare.family`): the plan,
its expert and trained agents (run folders or shipped policies) on every task of a suite, per level.
The rest of this docstring is the first form, on the built-in crawls.

Per task: the plan (solved in this run, :func:`baselines.expert.rollout.solved_plan`), the executed expert
(:class:`baselines.expert.PlanExpert` with :func:`baselines.expert.rollout.expert_params`, one set for
every task), and per
algorithm one agent trained in ``RUNS/<budget>/<task>/<algo>_s<train_seed>``
(a finished run there with the same steps, dataset and today's hyperparameters,
:func:`train.run.is_finished_run`, is loaded, not retrained). Expert and agents
are evaluated on the same reset seeds with the same start perturbation
(:class:`baselines.expert.perturb.StartKick`, the expert benchmark's: a random torso twist within 1 cm/s
and 0.01 rad/s). Writes (``OUT``: ``results/compare`` for ``--budget full``, whose report is the
committed one; ``results/compare/small`` for ``small``) ``OUT/report.md``, ``OUT/metrics.json``, ``OUT/metrics.csv`` and per task
``OUT/timelines_<task>.png`` and ``OUT/paths_<task>.png``. An earlier report in ``OUT`` is refused
unless ``--overwrite``, and is replaced (those files only; other folders in ``OUT`` are kept) once
the new one is complete. A progress bar counts the stages (plan, each agent, each evaluated
episode, figures) on a terminal; ``--quiet``: none.

The agents:

- ``bc`` (the small budget's default): behaviour cloning on DART demonstrations that the run makes
  itself (:func:`train.dagger.train_dagger` with the ``bc`` preset, train/hyperparams/bc.yml: the
  expert executed with action noise, its clean actions cloned into a PPO policy). Its budget is
  its demonstration episodes (``--timesteps bc=N``: N), collected on ``--workers`` Ray workers.
- ``sac``, ``ppo`` (the full budget's default): ``train.run.train`` from scratch.
- ``ppo_bc`` (opt-in): PPO behaviour-cloned on a task's Minari dataset first, then fine-tuned
  (``train/hyperparams/demos.yml``); ``--demos`` names the dataset per task (default
  ``EvaHandrail-v0=eva/handrail-dart-v0``, made by ``python -m baselines.expert.demos --env EvaHandrail-v0
  --episodes 250 --action-noise 0.03 --out eva/handrail-dart-v0``); a task without one is refused
  before anything runs.

Budgets: ``small`` trains bc (and, when asked, SAC for 8,000 and PPO or PPO+BC for 40,000 env
steps: a smoke test of their pipeline, they do not crawl); ``full`` uses each algorithm's
``n_timesteps`` from train/hyperparams (the benchmark budgets) and bc.yml's demonstrations.
"""
from __future__ import annotations

import argparse
import csv
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

from baselines.expert.perturb import START_KICK
from eva_gym import cli
from eva_gym.cli import stage
from eva_gym.registration import ENV_SCENARIOS
from eva_gym.tasks import SUCCESS_ANGLE_RAD, SUCCESS_POSITION_M

from .report import draw_paths, draw_timelines, shown, write_report

PROG = "python -m train.compare"

AGENT_ALGORITHMS = {"bc": "ppo", "sac": "sac", "ppo": "ppo", "ppo_bc": "ppo"}
"""--algos: agent name -> the algorithm of its policy (bc: a PPO policy behaviour-cloned on DART
demonstrations the run makes, :func:`train.dagger.train_dagger`'s ``bc`` preset; ppo_bc: PPO from
a demonstration dataset); the tasks (--tasks) are the crawl ids of one built-in scenario each,
:data:`eva_gym.registration.ENV_SCENARIOS`."""
DEFAULT_ALGOS = {"small": ["bc"], "full": ["sac", "ppo"]}
"""--algos default per budget: the small budget trains the agent that crawls within it (bc), the
full one the RL agents of the committed report."""
DEFAULT_TASKS = {"small": ["EvaHandrail-v0"], "full": list(ENV_SCENARIOS)}
"""--tasks default per budget. The small budget's is the task its bc crawls on: on
EvaMultiHandrail-v0, bc.yml's 160 demonstrations cloned on two seeds reached 0 of 8 kicked starts
each (mean final errors 7 and 15 cm; results/rl/bc_scaling/), and the quickstart has 10 minutes."""

DEFAULT_DEMOS = {"EvaHandrail-v0": "eva/handrail-dart-v0"}
"""--demos default: the dataset ppo_bc learns from per task."""
SMALL_STEPS = {"sac": 8_000, "ppo": 40_000, "ppo_bc": 40_000}
"""--budget small: env steps per agent (bc's budget, both budgets: its demonstration episodes,
``demo_episodes`` of train/hyperparams/bc.yml; ``--timesteps bc=N``: N episodes)."""
DEFAULT_OUT = {"full": Path("results/compare"), "small": Path("results/compare/small")}
"""--out default per budget: the committed report is the full run's; a quickstart (small) run
writes beside it instead of over it."""
REPORT_FILES = ("report.md", "metrics.json", "metrics.csv", "timelines_*.png", "paths_*.png")
"""What a run writes into --out (the folder may hold other reports' folders: those are kept)."""
KICK = dict(zip(("v_mps", "w_radps"), START_KICK))
"""Start perturbation of every evaluated episode (baselines.expert.perturb.StartKick)."""


def parse_steps(items: list[str], algos: list[str]) -> dict:
    """ALGO=N overrides of the per-agent budget."""
    from train.config import parse_pairs

    out = {}
    for it in items:  # one at a time: every item's N is checked, a repeated ALGO too
        ((a, n),) = parse_pairs([it], "--timesteps", "ALGO=N", "sac=2000", algos,
                                lambda k: f"algo {k!r} is not among --algos {algos}").items()
        try:
            out[a] = int(n)
        except ValueError:
            raise ValueError(f"--timesteps: {it!r}: N must be an integer") from None
        if out[a] < 1:
            raise ValueError(f"--timesteps: {it!r}: N must be >= 1")
    return out


def agent_steps(algo: str, env_id: str, budget: str, overrides: dict) -> int:
    """Env steps for one agent under a budget (bc: demonstration episodes)."""
    if algo in overrides:
        return overrides[algo]
    if algo == "bc":
        from train.dagger import resolve as resolve_bc

        return resolve_bc(env_id, preset="bc").demo_episodes
    if budget == "small":
        return SMALL_STEPS[algo]
    from train.config import resolve

    return int(resolve(AGENT_ALGORITHMS[algo], env_id, demos=algo == "ppo_bc")["n_timesteps"])


def run_length(algo: str, env_id: str, steps: int) -> int:
    """The env steps an agent's training of ``steps`` really runs: PPO collects whole rollouts
    (n_steps x n_envs of today's YAML), so it runs ``steps`` rounded up to one; SAC runs ``steps``."""
    if AGENT_ALGORITHMS[algo] != "ppo":
        return steps
    from train.config import resolve

    cfg = resolve("ppo", env_id, demos=algo == "ppo_bc")
    rollout = int(cfg["n_steps"]) * int(cfg.get("n_envs", 1))
    return -(-steps // rollout) * rollout


def _bc_agent(env_id: str, episodes: int, seed: int, run_dir: Path, workers: int, show: bool) -> tuple[bool, dict]:
    """bc: reuse the run in ``run_dir`` if it was made with today's bc settings and ``episodes``
    demonstrations, else clone one there (:func:`train.dagger.train_dagger`, preset ``bc``, its
    demonstrations on ``workers`` Ray workers; ``show``: its bars, episodes then epochs); (reused, extra facts)."""
    from train.dagger import is_finished_run, train_dagger

    over = {"demo_episodes": episodes, "eval_episodes": 0}  # this job evaluates it itself
    reused = is_finished_run(run_dir, env_id, seed, over, preset="bc")
    if not reused:
        train_dagger(env_id, run_dir, seed, over, overwrite=True, progress=show, preset="bc", workers=workers)
    rows = json.loads((run_dir / "dagger.json").read_text())
    return reused, {"demo_episodes": episodes, "labels": int(sum(r["labels"] for r in rows)),
                    "demo_success": int(rows[0]["success"])}


def get_agent(algo: str, env_id: str, steps: int, seed: int, run_dir: Path, demos: str | None = None,
              workers: int = 0, show: bool = False) -> dict:
    """Train the agent (from ``demos`` for ppo_bc; bc: from its own demonstrations, ``steps`` episodes
    of them on ``workers`` Ray workers; ``show``: the training's own progress bars), or reuse a finished run with the same steps, dataset and
    hyperparameters (today's train/hyperparams); returns its facts and policy."""
    from train.policy_eval import sb3_policy
    from train.run import RunSpec, is_finished_run, load_run, train

    extra = {}
    if algo == "bc":
        reused, extra = _bc_agent(env_id, steps, seed, run_dir, workers, show)
    else:
        reused = is_finished_run(run_dir, AGENT_ALGORITHMS[algo], env_id, steps, demos)
    if not reused and algo != "bc":
        small = steps <= 50_000
        # periodic evaluation is the learning curve; a small run only needs its start and end points
        # (the run's real end: an eval_freq of `steps` evaluated PPO every `steps` inside its whole
        # rollouts, 10 times for 200 steps of a 2048-step rollout)
        train(RunSpec(AGENT_ALGORITHMS[algo], env_id, steps, seed, run_dir, demos,
                      eval_freq=run_length(algo, env_id, steps) if small else max(steps // 10, 1),
                      eval_episodes=2 if small else 10, progress_bar=show, overwrite=True))
    model, vecnorm, cfg = load_run(run_dir)
    act = sb3_policy(model, vecnorm)
    return {"algo": algo, "steps": steps, "seed": seed, "run": str(run_dir), "reused": bool(reused), "demos": demos,
            "train_wall_time_s": float(cfg["wall_time_s"]), **extra, "policy": lambda obs, info: act(obs)}


def _derived(row: dict) -> dict:
    row["final_position_error_mm"] = 1e3 * row["final_position_error_m"]
    d = row.get("grasp_point_distance_m", np.nan)
    row["grasp_point_distance_mm"] = 1e3 * d if d is not None else np.nan
    row["single_support_s"] = row["left_support_s"] + row["right_support_s"]
    # the env's success tolerances without its speed condition
    row["at_goal"] = bool(row["final_position_error_m"] <= SUCCESS_POSITION_M
                          and row["final_yaw_error_rad"] <= SUCCESS_ANGLE_RAD)
    return row


def task_stages(algos: list[str], seeds: list[int]) -> int:
    """How many progress stages :func:`evaluate_task` and the figures count per task."""
    return 1 + len(algos) + (1 + len(algos)) * len(seeds) + 1


def evaluate_task(env_id: str, seeds: list[int], algos: list[str], budget: str, steps_over: dict, train_seed: int,
                  runs: Path, demos: dict | None = None, bar=None, workers: int = 0) -> dict:
    """Plan, expert and agents on one task: metric rows, sequences and paths per policy and seed
    (``bar``: a progress bar, advanced once per stage, see :func:`task_stages`; ``workers``: Ray
    workers for bc's demonstrations, 0: in this process)."""
    import gymnasium as gym

    import eva_gym  # noqa: F401
    from baselines.expert import PlanExpert
    from baselines.expert.perturb import StartKick
    from baselines.expert.rollout import expert_params, plan_sequence, solved_plan

    from .scoring import plan_metrics, record_episode, rollout_metrics

    scen = ENV_SCENARIOS[env_id]
    t0 = time.perf_counter()
    with stage(bar, f"{env_id}: plan (solving)"):  # results/ is an output: never read back as a plan
        plan = solved_plan(scen)
    plan_seq = plan_sequence(plan)
    plan_row = _derived(plan_metrics(plan))
    plan_wall = time.perf_counter() - t0
    rows, seqs, paths = [], {"plan": plan_seq}, {}
    for s in seeds:
        rows.append({"task": env_id, "policy": "plan", "seed": s, **plan_row})

    agents = {}
    for algo in algos:
        steps = agent_steps(algo, env_id, budget, steps_over)
        what = f"{steps:,} DART demonstrations" if algo == "bc" else f"{steps:,} steps"
        with stage(bar, f"{env_id}: {shown(algo)} ({what}; trained unless a finished run is there)"):
            agents[algo] = get_agent(algo, env_id, steps, train_seed, runs / budget / env_id / f"{algo}_s{train_seed}",
                                     (demos or {}).get(env_id) if algo == "ppo_bc" else None, workers,
                                     show=bar is not None and not bar.disable)

    env = StartKick(gym.make(env_id), **KICK)
    eval_wall = {}
    try:
        policies = {"expert": None, **{a: agents[a]["policy"] for a in algos}}
        for name, pol in policies.items():
            t1 = time.perf_counter()
            for s in seeds:
                with stage(bar, f"{env_id}: {shown(name)} episode, seed {s}"):
                    if name == "expert":
                        ex = PlanExpert(plan, env, expert_params(scen))
                        rec = record_episode(env, ex, s, on_reset=ex.reset)
                    else:
                        rec = record_episode(env, pol, s)
                rows.append({"task": env_id, "policy": name, "seed": s, **_derived(rollout_metrics(rec, plan_seq))})
                seqs[(name, s)] = rec.episode.sequence
                paths[(name, s)] = rec.torso_position_W[:, :2]
            eval_wall[name] = time.perf_counter() - t1
    finally:
        env.close()
    facts = {"scenario": scen, "plan_wall_s": plan_wall, "plan_status": plan.status.get("reason"),
             "agents": {a: {k: v for k, v in agents[a].items() if k != "policy"} for a in algos},
             "eval_wall_s": eval_wall}
    return {"rows": rows, "seqs": seqs, "paths": paths, "plan": plan, "facts": facts}


def _jsonable(x):
    if isinstance(x, (np.floating, float)):
        return None if not np.isfinite(x) else float(x)
    if isinstance(x, (np.integer,)):
        return int(x)
    if isinstance(x, (np.bool_,)):
        return bool(x)
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    return x


def check_demos(tasks: list[str], demos: dict) -> None:
    """ppo_bc needs a local Minari dataset for every task: refuse before any physics runs."""
    import minari

    local = set(minari.list_local_datasets())
    for t in tasks:
        if t not in demos:
            raise ValueError(f"--algos ppo_bc: no --demos dataset for {t} (give {t}=DATASET, or leave ppo_bc out)")
        if demos[t] not in local:
            raise ValueError(f"--demos {t}={demos[t]}: no such local Minari dataset; make it with `python -m baselines.expert.demos "
                             f"--env {t} --episodes 250 --action-noise 0.03 --out {demos[t]}` (local: {sorted(local)})")


def parse_args(argv=None) -> argparse.Namespace:
    """The command line, with ``--out`` defaulting per budget (DEFAULT_OUT)."""
    p = cli.ArgumentParser(prog=PROG, description=__doc__.splitlines()[0])
    p.add_argument("--budget", choices=("small", "full"), default=None, help="small (the default) or full")
    p.add_argument("--suite", default=None,
                   help="the family comparison instead: a suite (train, test, ood), a YAML file or a folder of them "
                   "(task k from reset seed k; --seeds, --runs, --train-seed and --workers are the built-in comparison's)")
    p.add_argument("--suite-tasks", type=cli.integer(1), default=None, help="--suite: its first N tasks (default: all)")
    p.add_argument("--agents", nargs="*", default=None, metavar="NAME|RUN",
                   help="--suite: trained agents, run folders or shipped policies (default: the shipped crawl-family ones)")
    p.add_argument("--tasks", nargs="*", default=None,
                   help=f"task ids, of {list(ENV_SCENARIOS)} (default: {DEFAULT_TASKS['small']} for --budget small, all for full)")
    p.add_argument("--seeds", nargs="*", type=cli.integer(0), default=[0, 1, 2], help="evaluation reset seeds")
    p.add_argument("--algos", nargs="*", default=None, choices=list(AGENT_ALGORITHMS),
                   help=f"agents (default: {DEFAULT_ALGOS['small']} for --budget small, {DEFAULT_ALGOS['full']} for full)")
    p.add_argument("--demos", nargs="*", default=[], metavar="ID=DATASET",
                   help=f"ppo_bc's Minari dataset per task (default {DEFAULT_DEMOS})")
    p.add_argument("--timesteps", nargs="*", default=[], metavar="ALGO=N", help="override the budget's steps per agent")
    p.add_argument("--train-seed", type=cli.integer(0), default=0)
    p.add_argument("--runs", type=Path, default=Path("runs/compare"))
    p.add_argument("--out", type=Path, default=None,
                   help=f"report folder (default: {DEFAULT_OUT['full']} for --budget full, {DEFAULT_OUT['small']} for small)")
    p.add_argument("--overwrite", action="store_true", help="replace an earlier report in --out")
    p.add_argument("--workers", type=cli.integer(0), default=min(os.cpu_count() or 1, 8),
                   help="Ray workers (embedded Ray) for bc's demonstrations; 0 or 1: in this process (default: the CPUs, at most 8)")
    p.add_argument("--quiet", action="store_true", help="no progress bar nor per-task lines")
    args = p.parse_args(argv)
    if args.suite is not None:
        mixed = [f for f, v in (("--budget", args.budget), ("--tasks", args.tasks), ("--algos", args.algos),
                                ("--timesteps", args.timesteps), ("--demos", args.demos)) if v]
        if mixed:
            p.error(f"--suite compares trained agents (--agents) on a suite's tasks; {', '.join(mixed)} "
                    "belong to the built-in crawls' comparison")
        return args
    if args.suite_tasks is not None or args.agents is not None:
        p.error("--suite-tasks and --agents belong to the family comparison: give --suite too")
    args.budget = args.budget or "small"
    if args.out is None:
        args.out = DEFAULT_OUT[args.budget]
    if args.algos is None:
        args.algos = list(DEFAULT_ALGOS[args.budget])
    if args.tasks is None:
        args.tasks = list(DEFAULT_TASKS[args.budget])
    return args


@cli.command(PROG)
def main(argv=None) -> int:
    from train.config import parse_demos

    args = parse_args(argv)
    if args.suite is not None:
        return _family_main(args, argv)
    try:
        bad = [t for t in args.tasks if t not in ENV_SCENARIOS]
        if bad or not args.tasks:
            raise ValueError(f"--tasks: expected one or more of {list(ENV_SCENARIOS)}, got {args.tasks}")
        if not args.seeds:
            raise ValueError("--seeds: expected at least one seed")
        if not args.algos:
            raise ValueError(f"--algos: expected one or more of {list(AGENT_ALGORITHMS)}")
        steps_over = parse_steps(args.timesteps, args.algos)
        demos = {**DEFAULT_DEMOS, **parse_demos(args.demos, ENV_SCENARIOS)}
        if "ppo_bc" in args.algos:
            check_demos(args.tasks, demos)
    except ValueError as e:
        raise cli.UsageError(str(e)) from None
    cli.refuse_file(args.runs, "--runs")
    cli.refuse_existing(args.out, args.overwrite, owned=REPORT_FILES)
    command = "python -m train.compare " + " ".join(argv if argv is not None else sys.argv[1:])
    t0 = time.perf_counter()
    policies = ["plan", "expert", *args.algos]
    results = {}
    total = len(args.tasks) * task_stages(args.algos, args.seeds)
    with cli.atomic_dir(args.out, args.overwrite, owned=REPORT_FILES) as out, \
            cli.progress(total=total, desc="compare", unit="stage", quiet=args.quiet) as bar:
        for env_id in args.tasks:
            if not args.quiet:
                bar.write(f"[compare] {env_id}")
            res = evaluate_task(env_id, args.seeds, args.algos, args.budget, steps_over, args.train_seed, args.runs,
                                demos, bar, args.workers if args.workers > 1 else 0)
            with stage(bar, f"{env_id}: figures"):
                draw_timelines(env_id, res, args.seeds[0], policies, out)
                draw_paths(env_id, res, args.seeds, policies, out)
            results[env_id] = res
        wall = time.perf_counter() - t0
        rows = [r for res in results.values() for r in res["rows"]]
        seqs = {env: {(k if isinstance(k, str) else f"{k[0]}_seed{k[1]}"): v.to_dict() for k, v in res["seqs"].items()}
                for env, res in results.items()}
        (out / "metrics.json").write_text(json.dumps(_jsonable(
            {"command": command.strip(), "wall_time_s": wall, "budget": args.budget, "seeds": args.seeds, "kick": KICK,
             "rows": rows, "facts": {e: r["facts"] for e, r in results.items()}, "grasp_sequences": seqs}), indent=1))
        keys = list(dict.fromkeys(k for r in rows for k in r))
        with open(out / "metrics.csv", "w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=keys)
            w.writeheader()
            w.writerows(rows)
        write_report(out, results, args.seeds, args.algos, args.budget, command.strip(), wall, KICK)
    print(f"[compare] wrote {args.out / 'report.md'} in {wall:.0f} s")
    return 0


def _family_main(args, argv) -> int:
    """``--suite``: :func:`train.compare.family.run_family`, every input checked before any physics."""
    from eva_gym.suites import load_suite
    from train.policies import resolve_run

    from .family import FAMILY_FILES, FAMILY_OUT, default_agents, run_family, suite_name

    try:
        load_suite(args.suite, 1)
        agents = default_agents() if args.agents is None else list(args.agents)
        from eva_gym.registration import CRAWL_IDS
        import yaml

        for a in agents:
            env_id = (yaml.safe_load((resolve_run(a) / "config.yml").read_text()) or {}).get("env_id")
            if env_id not in (*CRAWL_IDS, *ENV_SCENARIOS):
                raise ValueError(f"--agents {a}: trained on {env_id}, which takes no crawl task; expected a run "
                                 f"of {', '.join((*CRAWL_IDS, *ENV_SCENARIOS))}")
    except (ValueError, FileNotFoundError) as e:
        raise cli.UsageError(str(e)) from None
    out = args.out or FAMILY_OUT / suite_name(args.suite)
    cli.refuse_existing(out, args.overwrite, owned=FAMILY_FILES)
    command = "python -m train.compare " + " ".join(argv if argv is not None else sys.argv[1:])
    t0 = time.perf_counter()
    report = run_family(args.suite, args.suite_tasks, agents, out, args.overwrite, command.strip(), args.quiet)
    print(f"[compare] wrote {report} in {time.perf_counter() - t0:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
