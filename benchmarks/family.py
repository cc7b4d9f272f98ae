"""The task family (issue 21): EvaCrawl-v0's reset and step cost, and the planner and the expert on the test suite.

Keys (``python -m benchmarks --only family``):

- ``crawl_reset_ms``: median wall time of ``EvaCrawl-v0``'s reset (levels 0-2 drawn in turn: the
  generator's draws and screen, the rails placed, the IK start), beside ``EvaHandrail-v0``'s
  reset in the same run (``handrail_reset_ms``). Target <= 5 ms.
- ``crawl_env_steps_per_s``: both hands held (the welded physics every step), drawn tasks
  (levels 0-2), beside ``EvaHandrail-v0``'s (``handrail_env_steps_per_s``), interleaved repeats;
  ``crawl_same_task_steps_per_s``: EvaCrawl-v0 running along_rail (``options``), the same task
  as EvaHandrail-v0: ``crawl_to_handrail_step_ratio`` is that one's ratio (target >= 0.9; the
  drawn tasks' own physics differs: other holds, other contacts).
- ``family_planner_success_rate``: per level, the planner
  (:func:`baselines.planner.solve.plan_scenario`) on the first tasks of the ``test`` suite
  (``--quick``: 1 per level; full: 10 per level), with ``family_planner_solve_s`` (median wall time
  per task, solver builds included: one process, the solver cache warm after the first of a
  structure).
- ``family_expert_success_rate``: per level, the hand-yaw expert (:func:`baselines.expert.rollout.rollout` on
  ``EvaHandrail-v0`` with the task as ``scenario=`` and ``hand_yaw=True``, StartKick, seed 1000 + k;
  planned with ``planner_parameters(hand_yaw=True)``) on the same tasks:
  success = :func:`baselines.expert.rollout.reached` (final torso error <= 3 cm and yaw <= 0.05 rad, no
  slip, no env failure); ``family_expert_failures``: the episodes that did not, per failure class
  (:func:`baselines.expert.rollout.failure_class`; ``missed_grasp`` there: a grasp missed or latched
  more than 2 cm off its planned point, and the goal not reached).
- ``python -m benchmarks.family [--per-level N] [--workers W] [--costs NAME ...] [--final-hold S] [--expert
  NAME=VALUE ...] [--servo [--yaw-hold] | --free-hand-tilt T]``: the planner and expert figures alone with a planner variant
  (optional cost families such as ``box_centre`` added, ``final_hold_min_s``) and an expert
  variant (ExpertParams fields, e.g. ``clock=true``; ``--servo``: the expert on the 8-entry action,
  with the default planner; ``--yaw-hold``: with the servo tracker's single-support yaw hold;
  ``--free-hand-tilt torso``: the hand-yaw env with its free hands' grippers parallel to the
  torso's z, as before 2026-12-21's levelling),
  as JSON: the levers of issue 21, measured by one command. ``--costs`` and ``--final-hold`` add to
  the hand-yaw expert's planner settings (or the default's with ``--servo``).
- ``labelled_episodes_per_min`` (full only): ``baselines.expert.labelling.run`` on EvaCrawl-v1 (the hand-yaw expert) with 1
  and 2 Ray workers (embedded Ray, fresh workers: their solver builds included), 4 episodes each.
"""
from __future__ import annotations

import statistics
import tempfile
import time
from pathlib import Path

import gymnasium as gym
import numpy as np

import eva_gym  # noqa: F401
from baselines.planner.parameters import PlannerParameterError
from eva_gym.cli import command


def _hold(env):
    a = np.zeros(env.action_space.shape, np.float32)
    a[[3, 7]] = 1.0
    return a


def _reset_ms(env, n: int, options_of=None) -> float:
    ts = []
    for k in range(n):
        t = time.perf_counter()
        env.reset(seed=k, options=None if options_of is None else options_of(k))
        ts.append(time.perf_counter() - t)
    return 1e3 * statistics.median(ts)


def _steps_per_s(env, n: int, options=None) -> float:
    env.reset(seed=0, options=options)
    a = _hold(env)
    t = time.perf_counter()
    for _ in range(n):
        _, _, term, trunc, _ = env.step(a)
        if term or trunc:
            env.reset(options=options)
    return n / (time.perf_counter() - t)


def env_figures(quick: bool) -> dict:
    crawl = gym.make("EvaCrawl-v0", level=[0, 1, 2])
    ref = gym.make("EvaHandrail-v0")
    # short interleaved repeats, the median of their ratios: a shared machine's speed drifts
    # over seconds, and each ratio compares two runs a fraction of a second apart
    n_reset, n_step, rep = (20, 200, 3) if quick else (100, 300, 15)
    crawl_ms = _reset_ms(crawl, n_reset)
    ref_ms = _reset_ms(ref, n_reset)
    c, same, r = [], [], []
    for _ in range(rep):
        c.append(_steps_per_s(crawl, n_step))
        same.append(_steps_per_s(crawl, n_step, {"scenario": "along_rail"}))
        r.append(_steps_per_s(ref, n_step))
    crawl.close(), ref.close()
    return {"crawl_reset_ms": crawl_ms, "handrail_reset_ms": ref_ms,
            "crawl_env_steps_per_s": statistics.median(c), "crawl_same_task_steps_per_s": statistics.median(same),
            "handrail_env_steps_per_s": statistics.median(r),
            "crawl_to_handrail_step_ratio": statistics.median([a / b for a, b in zip(same, r)])}


def _task_figures(k: int, scenario, planner_params, expert_overrides, yaw_hold: bool, hand_yaw: bool,
                  free_hand_tilt: str | None = None, paper: str | None = None) -> dict:
    """One test task of :func:`family_figures`: planned, then executed (seed 1000 + k); plain data
    (a worker process returns it)."""
    from baselines.expert.perturb import StartKick
    from baselines.expert.rollout import expert_params, plan_for, rollout
    from baselines.planner.solve import plan_scenario
    from eva_gym.trackers import JointServoTracker

    t = time.perf_counter()
    res = plan_for(scenario, hand_yaw) if planner_params is None else plan_scenario(scenario, planner_params)
    plan_s = time.perf_counter() - t
    if yaw_hold:
        env_kwargs = {"tracker": JointServoTracker(hold_yaw_weight_m=1.0)}
    else:
        env_kwargs = {"hand_yaw": hand_yaw}
        if free_hand_tilt is not None:
            env_kwargs["tracker"] = JointServoTracker(free_hand_tilt=free_hand_tilt)
    if res.success or planner_params is None:  # the default planner's failure: rollout reports it
        m = rollout("EvaHandrail-v0", seed=1000 + k, scenario=scenario, wrappers=(StartKick,),
                    plan=res.plan if res.success else None,
                    params=expert_params(scenario, paper_controllers=paper is not None, hand_yaw=hand_yaw,
                                         **(expert_overrides or {})),
                    env_kwargs=env_kwargs, paper_controllers=paper or False).metrics
    else:
        m = {"reached": False, "failure_class": "plan_failed", "final_error_m": float("nan")}
    return {"k": k, "plan_ok": bool(res.success), "plan_s": plan_s, "reached": bool(m["reached"]),
            "failure_class": None if m["reached"] else m["failure_class"],
            "final_error_m": float(m["final_error_m"])}


def family_figures(per_level: int, planner_params=None, progress=None, expert_overrides=None,
                   yaw_hold: bool = False, hand_yaw: bool = True, workers: int = 1,
                   free_hand_tilt: str | None = None, paper: str | None = None) -> dict:
    """The planner's and the expert's figures on the first ``per_level`` test tasks of each level
    (the whole suite from 67 on);
    ``planner_params``: a PlannerParameters other than the default (e.g. an optional cost family
    on), with which every task is planned (:func:`baselines.planner.solve.plan_scenario`) and then
    executed by the expert (:func:`baselines.expert.rollout.expert_params` with
    ``expert_overrides``; ``yaw_hold``: the env's tracker holds a single held hand's relative yaw,
    ``JointServoTracker(hold_yaw_weight_m=1.0)``); ``hand_yaw`` (default): the hand-yaw expert, on
    an env with ``hand_yaw=True``, planned with ``planner_parameters(hand_yaw=True)`` unless
    ``planner_params`` is given (:data:`baselines.expert.rollout.HAND_YAW_EXPERT`); False: the
    expert on the 8-entry action (the yaw about a single grip free). ``free_hand_tilt``: the
    hand-yaw env's tracker, ``JointServoTracker(free_hand_tilt=...)`` (None: the env's default,
    "surface"; "torso": the tilt handed on from stance to stance, as before 2026-12-21's change).
    ``paper``: the paper's law on the free hands as the env's tracker ("eq37", "eq41", "eq42":
    :func:`baselines.expert.rollout.paper_tracker`, the expert's settings with
    :data:`~baselines.expert.rollout.PAPER_TRACKER_EXPERT`), as ``rollout``'s default for the
    hand-yaw expert; None: the env's servo.
    ``workers`` > 1: that many
    processes, a task each at a time (each builds its own solvers: the planner's median time per
    task is then not the one-process figure). ``progress(k, n, line)`` after each task.
    ``family_expert_tasks``: per task, its index in the suite, level, whether it was reached, the
    failure class and the final error."""
    from baselines.expert.rollout import FAILURE_CLASSES
    from eva_gym.suites import load_suite

    if yaw_hold and hand_yaw:
        raise ValueError("family_figures: yaw_hold is the 8-entry action's tracker variant; pass hand_yaw=False with it")
    if free_hand_tilt is not None and (yaw_hold or not hand_yaw):
        raise ValueError("family_figures: free_hand_tilt is the hand-yaw env's tracker variant; pass hand_yaw=True with it")
    if paper is not None:
        from baselines.control.controllers import LAWS

        if paper not in LAWS:
            raise ValueError(f"family_figures: paper: expected one of {', '.join(LAWS)} or None, got {paper!r}")
        if yaw_hold or free_hand_tilt is not None:
            raise ValueError("family_figures: paper replaces the servo tracker; yaw_hold and free_hand_tilt are its variants")
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ValueError(f"family_figures: workers: expected an integer >= 1, got {workers!r}")
    tasks = load_suite("test", 3 * per_level)
    args = [(k, task.scenario, planner_params, expert_overrides, yaw_hold, hand_yaw, free_hand_tilt, paper)
            for k, task in enumerate(tasks)]
    rows = []

    def done(row):
        rows.append(row)
        if progress is not None:
            progress(row["k"], len(tasks), f"level {tasks[row['k']].level}: {'reached' if row['reached'] else row['failure_class']}")

    if workers == 1:
        for a in args:
            done(_task_figures(*a))
    else:
        import multiprocessing as mp
        from concurrent.futures import ProcessPoolExecutor, as_completed

        with ProcessPoolExecutor(workers, mp_context=mp.get_context("spawn")) as pool:
            for f in as_completed([pool.submit(_task_figures, *a) for a in args]):
                done(f.result())
    rows.sort(key=lambda r: r["k"])
    plan_ok, exp_ok, fails = {}, {}, {c: 0 for c in FAILURE_CLASSES}
    for r in rows:
        lv = tasks[r["k"]].level
        plan_ok.setdefault(lv, []).append(r["plan_ok"])
        exp_ok.setdefault(lv, []).append(r["reached"])
        if not r["reached"]:
            fails[r["failure_class"]] = fails.get(r["failure_class"], 0) + 1

    def rates(d):
        out = {lv: float(np.mean(v)) for lv, v in sorted(d.items())}
        out["all"] = float(np.mean([x for v in d.values() for x in v]))
        return out

    return {"family_planner_success_rate": rates(plan_ok),
            "family_planner_solve_s": statistics.median([r["plan_s"] for r in rows]),
            "family_expert_success_rate": rates(exp_ok), "family_expert_failures": fails,
            "family_tasks_per_level": {lv: len(v) for lv, v in sorted(exp_ok.items())},
            "family_expert_tasks": [{"k": r["k"], "level": tasks[r["k"]].level, "reached": r["reached"],
                                     "failure_class": r["failure_class"], "final_error_m": r["final_error_m"]}
                                    for r in rows]}


def labelling_figures(episodes: int = 4) -> dict:
    from baselines.expert.labelling import run

    out = {}
    for workers in (1, 2):
        with tempfile.TemporaryDirectory() as d:
            t = time.perf_counter()
            run("EvaCrawl-v1", list(range(episodes)), Path(d) / "stage", workers=workers, quiet=True)
            out[f"{workers}_workers"] = 60.0 * episodes / (time.perf_counter() - t)
    return {"labelled_episodes_per_min": out}


def run(quick: bool = False) -> dict:
    figures = env_figures(quick)
    figures.update(family_figures(1 if quick else 10))
    if not quick:
        figures.update(labelling_figures())
    return figures


PROG = "python -m benchmarks.family"


def _expert_overrides(p, items) -> dict:
    """``NAME=VALUE`` pairs as ExpertParams overrides (YAML values: true, 0.05, yaw); an unknown
    field or a bad value is a usage error naming it."""
    import dataclasses

    from baselines.expert.policy import ExpertParams
    from train.config import ConfigError, parse_override, parse_pairs

    fields = sorted(f.name for f in dataclasses.fields(ExpertParams))
    try:
        pairs = parse_pairs(items, "--expert", "NAME=VALUE", "clock=true", fields,
                            lambda k: f"{k!r}: expected NAME=VALUE with NAME one of ExpertParams' fields ({', '.join(fields)})")
        out = dict(parse_override(f"{k}={v}", "--expert") for k, v in pairs.items())
        ExpertParams(**out).check()
    except (ConfigError, ValueError) as e:
        p.error(str(e) if str(e).startswith("--expert") else f"--expert: {e}")
    return out


def _run(argv=None) -> int:
    """``python -m benchmarks.family [--per-level N] [--costs NAME ...] [--final-hold S] [--expert
    NAME=VALUE ...] [--servo [--yaw-hold] | --free-hand-tilt torso|surface]``: the family figures with a planner variant (the optional cost
    families added to the default list, a final hold) and an expert variant, printed as JSON."""
    import dataclasses
    import json

    from baselines.expert.rollout import planner_parameters
    from baselines.planner.families import COSTS
    from eva_gym.cli import ArgumentParser
    from eva_gym.cli import progress as bar
    from eva_gym.suites import TEST_SIZE
    from eva_gym.trackers import FREE_HAND_TILTS

    p = ArgumentParser(prog=PROG, description=_run.__doc__.splitlines()[0])
    p.add_argument("--per-level", type=int, default=10, help="test tasks per level (default 10; 67: the whole suite)")
    p.add_argument("--workers", type=int, default=1, help="processes, one task each at a time (default 1)")
    p.add_argument("--costs", nargs="*", default=[], choices=sorted(COSTS), metavar="NAME",
                   help=f"cost families to add to the default list (one of {', '.join(sorted(COSTS))})")
    p.add_argument("--final-hold", type=float, default=None, help="PlannerParameters.final_hold_min_s, s")
    p.add_argument("--expert", nargs="*", default=[], metavar="NAME=VALUE",
                   help="ExpertParams fields over DEFAULT_EXPERT (e.g. clock=true replan=false)")
    p.add_argument("--yaw-hold", action="store_true",
                   help="the env's tracker holds a single held hand's relative yaw (JointServoTracker(hold_yaw_weight_m=1.0)); "
                        "with --servo")
    p.add_argument("--servo", action="store_true",
                   help="the expert on the 8-entry action (DEFAULT_EXPERT, the default planner; the yaw about a single "
                        "grip free) instead of the hand-yaw expert")
    p.add_argument("--free-hand-tilt", choices=FREE_HAND_TILTS, default=None,
                   help="the hand-yaw env's tracker: JointServoTracker(free_hand_tilt=...) (default: the env's, "
                        "'surface'; 'torso': as before 2026-12-21)")
    p.add_argument("--paper", action="store_true",
                   help="the paper's controllers as the env's tracker (rollout's default for the hand-yaw expert; "
                        "baselines.expert.rollout.paper_tracker) instead of the env's servo")
    from baselines.control.controllers import LAWS

    p.add_argument("--law", choices=LAWS, default=None, help="with --paper: the law on the free hands "
                   "(default eq37)")
    args = p.parse_args(argv)
    if args.law and not args.paper:
        p.error("--law: the paper's law on the free hands; add --paper")
    if args.paper and (args.yaw_hold or args.free_hand_tilt is not None):
        p.error("--paper: replaces the env's servo tracker; --yaw-hold and --free-hand-tilt are its variants")
    if args.free_hand_tilt is not None and args.servo:
        p.error("--free-hand-tilt: a variant of the hand-yaw env's tracker; leave out --servo")
    if args.yaw_hold and not args.servo:
        p.error("--yaw-hold: a variant of the 8-entry action's expert; add --servo")
    expert_over = _expert_overrides(p, args.expert)
    if args.per_level < 1:
        p.error(f"--per-level: expected an integer >= 1, got {args.per_level}")
    if args.workers < 1:
        p.error(f"--workers: expected an integer >= 1, got {args.workers}")
    prm = planner_parameters(hand_yaw=not args.servo)
    over = {}
    if args.costs:
        over["costs"] = prm.costs + tuple(c for c in args.costs if c not in prm.costs)
    if args.final_hold is not None:
        over["final_hold_min_s"] = args.final_hold
    prm = dataclasses.replace(prm, **over) if over else None  # PlannerParameters checks the values
    b = bar(total=min(3 * args.per_level, TEST_SIZE), desc="family", unit="task")

    def step(k, n, line):
        b.update(1)
        b.set_postfix_str(line, refresh=False)

    out = family_figures(args.per_level, prm, step, expert_over, args.yaw_hold, hand_yaw=not args.servo,
                         workers=args.workers, free_hand_tilt=args.free_hand_tilt,
                         paper=(args.law or "eq37") if args.paper else None)
    b.close()
    out["planner_overrides"] = {k: list(v) if isinstance(v, tuple) else v for k, v in over.items()}
    out["expert_overrides"] = expert_over
    out["yaw_hold"] = args.yaw_hold
    out["hand_yaw"] = not args.servo
    out["free_hand_tilt"] = args.free_hand_tilt or ("surface" if not args.servo else "torso")
    out["tracker"] = f"paper {args.law or 'eq37'}" if args.paper else "servo"
    print(json.dumps(out, indent=1))
    return 0


main = command(PROG, user_errors=(PlannerParameterError,))(_run)
"""The command line (a user error: one line, exit status 2)."""


if __name__ == "__main__":
    raise SystemExit(main())
