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

Success at equal wall time needs a trained agent that crawls the family (issue 22's open part);
it is not measured here.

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
            "policy_episode_compute_s": episode}


if __name__ == "__main__":
    import json

    print(json.dumps(run(quick=False), indent=1))
