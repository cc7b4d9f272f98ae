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
- ``family_expert_success_rate``: per level, the expert (:func:`baselines.expert.rollout.rollout` on
  ``EvaHandrail-v0`` with the task as ``scenario=``, StartKick, seed 1000 + k) on the same tasks:
  success = :func:`baselines.expert.rollout.reached` (final torso error <= 3 cm and yaw <= 0.05 rad, no
  slip, no env failure); ``family_expert_failures``: the episodes that did not, per failure class
  (:func:`baselines.expert.rollout.failure_class`; ``missed_grasp`` there: a grasp missed or latched
  more than 2 cm off its planned point, and the goal not reached).
- ``labelled_episodes_per_min`` (full only): ``baselines.expert.labelling.run`` on EvaCrawl-v0 with 1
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
    n_reset, n_step, rep = (20, 200, 3) if quick else (100, 1000, 5)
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


def family_figures(per_level: int) -> dict:
    from baselines.expert.perturb import StartKick
    from baselines.expert.rollout import FAILURE_CLASSES, plan_for, rollout
    from eva_gym.suites import load_suite

    tasks = load_suite("test", 3 * per_level)
    plan_ok, plan_s, exp_ok, fails = {}, [], {}, {c: 0 for c in FAILURE_CLASSES}
    for k, task in enumerate(tasks):
        t = time.perf_counter()
        res = plan_for(task.scenario)
        plan_s.append(time.perf_counter() - t)
        plan_ok.setdefault(task.level, []).append(res.success)
        m = rollout("EvaHandrail-v0", seed=1000 + k, scenario=task.scenario, wrappers=(StartKick,)).metrics
        exp_ok.setdefault(task.level, []).append(m["reached"])
        if not m["reached"]:
            fails[m["failure_class"]] = fails.get(m["failure_class"], 0) + 1

    def rates(d):
        out = {lv: float(np.mean(v)) for lv, v in sorted(d.items())}
        out["all"] = float(np.mean([x for v in d.values() for x in v]))
        return out

    return {"family_planner_success_rate": rates(plan_ok), "family_planner_solve_s": statistics.median(plan_s),
            "family_expert_success_rate": rates(exp_ok), "family_expert_failures": fails,
            "family_tasks_per_level": per_level}


def labelling_figures(episodes: int = 4) -> dict:
    from baselines.expert.labelling import run

    out = {}
    for workers in (1, 2):
        with tempfile.TemporaryDirectory() as d:
            t = time.perf_counter()
            run("EvaCrawl-v0", list(range(episodes)), Path(d) / "stage", workers=workers, quiet=True)
            out[f"{workers}_workers"] = 60.0 * episodes / (time.perf_counter() - t)
    return {"labelled_episodes_per_min": out}


def run(quick: bool = False) -> dict:
    figures = env_figures(quick)
    figures.update(family_figures(1 if quick else 10))
    if not quick:
        figures.update(labelling_figures())
    return figures
