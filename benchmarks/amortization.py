"""Amortization (issue 22): a policy's decision against the planner's solve of the same task.

Keys, measured side by side in one run on CPU, one torch thread:

- ``policy_decision_us``: {env/algo: median wall time of one ``model.predict(obs, deterministic=True)``,
  batch 1}, for SB3 PPO and SAC built with the project's hyperparameters
  (train/hyperparams, each env id's own entry; the network, not its weights, sets the cost), on
  EvaHandrail-v0 and EvaCrawl-v0 observations;
- ``planner_solve_wall_s``: {task: wall time of ``plan_scenario`` in a fresh solver cache
  (candidate screening, the NLP's build and IPOPT), and ``.../warm``: the same task again with its
  solver built}, for EvaHandrail-v0's along_rail and the first tasks of the ``test`` suite;
- ``planner_to_policy_time_ratio``: {task: planner wall time / PPO's decision time on that env},
  cold and warm: how many decisions one solve buys;
- ``policy_episode_compute_s``: {env/algo: decision time x decisions per episode (T / dt of the
  task)}: a whole crawl's policy compute, against ``planner_solve_wall_s``.

- ``success_at_equal_wall_time``: the shipped policies (``ppo_bc-EvaHandrail-v0`` on along_rail,
  ``bc-EvaCrawl-v1`` on the first ``test`` tasks) against the planner and its expert, both given
  the policy's compute for one whole episode (its own decision time x T / dt): per task the budget,
  the policy's success (one kicked episode, :class:`~baselines.expert.perturb.StartKick`), the
  planner's cold and warm solve times, and the expert's success with that plan (kicked, seed
  1000 + k, as ``benchmarks.family``). The planner succeeds at the budget when its solve took no
  longer than the budget and the expert then reached the goal: IPOPT is deterministic, so a cap
  at the budget would stop exactly the solves that took longer. ``rate``: the mean of each over
  the tasks, with the planner's success at its own (unbounded) time beside them.

    python -m benchmarks --only amortization [--quick]
"""
from __future__ import annotations

import time

import numpy as np

from benchmarks._timing import median_call_us

ENV_IDS = ("EvaHandrail-v0", "EvaCrawl-v0")


def policy_decision_us(n: int) -> tuple[dict, dict]:
    """({env/algo: us}, {env: decisions per episode})."""
    import gymnasium as gym
    from stable_baselines3 import PPO, SAC

    import eva_gym  # noqa: F401
    from train.config import ALGO_KEYS, policy_kwargs, resolve

    out, per_episode = {}, {}
    for env_id in ENV_IDS:
        env = gym.make(env_id)
        obs, _ = env.reset(seed=0)
        u = env.unwrapped
        per_episode[env_id] = int(np.ceil(u.scenario.duration / u.dt))
        for name, cls in (("ppo", PPO), ("sac", SAC)):
            cfg = resolve(name, env_id)
            kw = {k: v for k, v in cfg.items() if k in ALGO_KEYS[name] and k not in ("n_envs",)}
            model = cls("MlpPolicy", env, seed=0, device="cpu", policy_kwargs=policy_kwargs(cfg.get("policy_kwargs")),
                        **kw)
            out[f"{env_id}/{name}"] = median_call_us(lambda: model.predict(obs, deterministic=True), n, warmup=20)
        env.close()
    return out, per_episode


def planner_solve_wall_s(n_test: int) -> dict:
    """{task: cold wall s, task/warm: wall s with the solver built} (plan_scenario, in process)."""
    from baselines.planner.formulation import clear_solver_cache
    from baselines.planner.solve import plan_scenario
    from eva_gym.registration import ENV_SCENARIOS
    from eva_gym.suites import load_suite

    tasks = [("EvaHandrail-v0:" + ENV_SCENARIOS["EvaHandrail-v0"], ENV_SCENARIOS["EvaHandrail-v0"])]
    tasks += [(f"test[{k}]", t.scenario) for k, t in enumerate(load_suite("test", n=n_test))]
    out = {}
    for name, sc in tasks:
        clear_solver_cache()
        t0 = time.perf_counter()
        res = plan_scenario(sc)
        out[name] = time.perf_counter() - t0
        t0 = time.perf_counter()
        res2 = plan_scenario(sc)
        out[f"{name}/warm"] = time.perf_counter() - t0
        if not (res.success and res2.success):
            out[f"{name}/failed"] = res.reason or res2.reason
    return out


SHIPPED_POLICY = {"EvaHandrail-v0": "ppo_bc-EvaHandrail-v0", "EvaCrawl-v1": "bc-EvaCrawl-v1"}
"""The shipped policy that :func:`success_at_equal_wall_time` runs on each env's tasks."""


def _equal_time_row(k: int, env_id: str, task, model, vecnorm) -> dict:
    """One task of :func:`success_at_equal_wall_time`: the policy's episode and budget, the planner's
    solves, the expert's episode."""
    import math

    import gymnasium as gym

    from baselines.expert.perturb import StartKick
    from baselines.expert.rollout import planner_parameters, rollout
    from baselines.planner.formulation import clear_solver_cache
    from baselines.planner.solve import plan_scenario
    from eva_gym.registration import CRAWL_IDS
    from eva_gym.suites import evaluate
    from train.policy_eval import sb3_policy

    hand_yaw = env_id != "EvaHandrail-v0"  # the family's tasks: the hand-yaw expert, as benchmarks.family
    crawl = env_id in CRAWL_IDS  # one env for every task, the task given at reset (as eva_gym.suites.evaluate)
    env = gym.make(env_id, **({} if crawl else {"scenario": task.scenario}))
    obs, _ = env.reset(seed=k, options={"scenario": task.scenario} if crawl else None)
    x = vecnorm.normalize_obs(obs) if vecnorm is not None else obs
    decision_s = 1e-6 * median_call_us(lambda: model.predict(x, deterministic=True), 300, warmup=20)
    budget = decision_s * math.ceil(task.scenario.duration / env.unwrapped.dt - 1e-9)
    env.close()
    ep = evaluate(sb3_policy(model, vecnorm), [task], env_id=env_id, wrappers=(StartKick,))["episodes"][0]
    prm = planner_parameters(hand_yaw)
    clear_solver_cache()
    t0 = time.perf_counter()
    cold = plan_scenario(task.scenario, prm)
    cold_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    warm = plan_scenario(task.scenario, prm)
    warm_s = time.perf_counter() - t0
    reached = False
    if warm.success:
        reached = bool(rollout("EvaHandrail-v0", seed=1000 + k, scenario=task.scenario, wrappers=(StartKick,),
                               plan=warm.plan, env_kwargs={"hand_yaw": hand_yaw},
                               paper_controllers=False).metrics["reached"])
    return {"task": task.scenario.name, "env_id": env_id, "budget_s": budget, "policy_success": bool(ep["success"]),
            "policy_final_error_m": float(ep["final_position_error_m"]), "planner_cold_s": cold_s,
            "planner_warm_s": warm_s, "plan_ok": bool(cold.success and warm.success), "expert_reached": reached,
            "planner_success_at_budget": {"cold": bool(cold.success and reached and cold_s <= budget),
                                          "warm": bool(warm.success and reached and warm_s <= budget)}}


def success_at_equal_wall_time(n_test: int) -> dict:
    """{"tasks": [row per task], "rate": {...}}: see the module docstring."""
    from eva_gym.registration import ENV_SCENARIOS
    from eva_gym.scenario import load_scenario
    from eva_gym.suites import SuiteTask, load_suite
    from train.policies import load

    jobs = [("EvaHandrail-v0", SuiteTask(load_scenario(ENV_SCENARIOS["EvaHandrail-v0"]), "file"))]
    jobs += [("EvaCrawl-v1", t) for t in load_suite("test", n=n_test)]
    rows, models = [], {}
    for k, (env_id, task) in enumerate(jobs):
        if env_id not in models:
            model, vecnorm, _ = load(SHIPPED_POLICY[env_id])
            models[env_id] = (model, vecnorm)
        rows.append(_equal_time_row(k, env_id, task, *models[env_id]))
    mean = lambda xs: float(np.mean(xs))  # noqa: E731
    return {"tasks": rows, "rate": {
        "policy": mean([r["policy_success"] for r in rows]),
        "planner_at_policy_budget_cold": mean([r["planner_success_at_budget"]["cold"] for r in rows]),
        "planner_at_policy_budget_warm": mean([r["planner_success_at_budget"]["warm"] for r in rows]),
        "planner_unbounded": mean([r["expert_reached"] for r in rows]),
        "budget_s_median": float(np.median([r["budget_s"] for r in rows])),
        "planner_warm_s_median": float(np.median([r["planner_warm_s"] for r in rows]))}}


def run(quick: bool = True) -> dict:
    import torch

    torch.set_num_threads(1)
    decide, per_episode = policy_decision_us(500 if quick else 3000)
    solve = planner_solve_wall_s(1 if quick else 3)
    ratio = {}
    for task, s in solve.items():
        if not isinstance(s, float):
            continue
        env_id = "EvaHandrail-v0" if task.startswith("EvaHandrail") else "EvaCrawl-v0"
        ratio[task] = s / (1e-6 * decide[f"{env_id}/ppo"])
    episode = {k: 1e-6 * us * per_episode[k.split("/")[0]] for k, us in decide.items()}
    return {"policy_decision_us": decide, "planner_solve_wall_s": solve, "planner_to_policy_time_ratio": ratio,
            "policy_episode_compute_s": episode, "success_at_equal_wall_time": success_at_equal_wall_time(1 if quick else 10)}


if __name__ == "__main__":
    import json

    print(json.dumps(run(quick=False), indent=1))
