"""Training throughput on EvaHandrail-v0: env steps per second of SB3 PPO and SAC on 2 cores.

Key ``train_steps_per_s``: {variant: env steps/s}, each the median of repeats, learning included:
``ppo_dummy_1`` / ``ppo_dummy_2`` / ``ppo_subproc_2`` (one rollout+update cycle of n_steps per env),
``sac_dummy_1`` (after learning_starts, with the YAML's train_freq / gradient_steps).
Hyperparameters are the project's (train/hyperparams), one torch thread.

Key ``sac_gradient_step_ms``: {implementation: median wall time of one gradient step at the YAML's
batch size and network}, side by side: SB3's SAC on torch, and when ``sbx-rl`` is installed (it is
optional: ``pip install sbx-rl``, JAX on CPU) SBX's SAC and CrossQ on the same replay data (the
buffer filled with the same random transitions). SBX's JIT compiles are excluded (four warm-up calls).
"""
from __future__ import annotations

import statistics
import time

import torch

from train.config import ALGO_KEYS, policy_kwargs, resolve
from train.run import make_vec_env

ENV_ID = "EvaHandrail-v0"


def _ppo_rate(n_envs: int, vec_env: str, n_steps: int, repeats: int) -> float:
    from stable_baselines3 import PPO

    cfg = resolve("ppo", ENV_ID, {"n_steps": n_steps, "batch_size": min(256, n_steps * n_envs)})
    venv = make_vec_env(ENV_ID, n_envs, 0, {}, None, vec_env)
    kw = {k: v for k, v in cfg.items() if k in ALGO_KEYS["ppo"]}
    model = PPO("MlpPolicy", venv, seed=0, device="cpu", policy_kwargs=policy_kwargs(cfg["policy_kwargs"]), **kw)
    rates = []
    for _ in range(repeats):
        t = time.perf_counter()
        model.learn(n_steps * n_envs, reset_num_timesteps=False)
        rates.append(n_steps * n_envs / (time.perf_counter() - t))
    venv.close()
    return statistics.median(rates)


def _sac_rate(steps: int, repeats: int) -> float:
    from stable_baselines3 import SAC

    cfg = resolve("sac", ENV_ID, {"learning_starts": 100})
    venv = make_vec_env(ENV_ID, 1, 0, {}, None, "dummy")
    kw = {k: v for k, v in cfg.items() if k in ALGO_KEYS["sac"]}
    model = SAC("MlpPolicy", venv, seed=0, device="cpu", policy_kwargs=policy_kwargs(cfg["policy_kwargs"]), **kw)
    model.learn(200)  # past learning_starts: every later step trains
    rates = []
    for _ in range(repeats):
        t = time.perf_counter()
        model.learn(steps, reset_num_timesteps=False)
        rates.append(steps / (time.perf_counter() - t))
    venv.close()
    return statistics.median(rates)


def _gradient_step_ms(cls, steps: int, repeats: int, **extra) -> float:
    """Median ms per gradient step of ``cls`` (an SB3-API off-policy algorithm) on a buffer of
    2000 random EvaHandrail-v0 transitions, the YAML's batch size and network."""
    cfg = resolve("sac", ENV_ID)
    venv = make_vec_env(ENV_ID, 1, 0, {}, None, "dummy")
    net = policy_kwargs(cfg["policy_kwargs"])
    model = cls("MlpPolicy", venv, seed=0, device="cpu", batch_size=cfg["batch_size"], learning_starts=2000,
                policy_kwargs=net, **extra)
    model.learn(2000)  # random actions into the buffer (learning_starts): no gradient step yet
    # warm up, and SBX's JIT compiles: one per gradient_steps value (the same value as timed) and,
    # for CrossQ, per phase of its policy delay: its first three calls took 190-225 ms a step, the
    # fourth on 12 ms (measured)
    for _ in range(4):
        model.train(gradient_steps=steps, batch_size=cfg["batch_size"])
    rates = []
    for _ in range(repeats):
        t = time.perf_counter()
        model.train(gradient_steps=steps, batch_size=cfg["batch_size"])
        rates.append(1e3 * (time.perf_counter() - t) / steps)
    venv.close()
    return statistics.median(rates)


def sac_gradient_step_ms(quick: bool) -> dict:
    from stable_baselines3 import SAC

    steps, repeats = (20, 2) if quick else (200, 3)
    out = {"sb3_torch_sac": _gradient_step_ms(SAC, steps, repeats)}
    try:
        import sbx
    except ImportError:
        out["sbx"] = "not installed (pip install sbx-rl)"
        return out
    out["sbx_sac"] = _gradient_step_ms(sbx.SAC, steps, repeats)
    out["sbx_crossq"] = _gradient_step_ms(sbx.CrossQ, steps, repeats)
    return out


def run(quick: bool = False) -> dict:
    torch.set_num_threads(1)
    n_steps, repeats, sac_steps = (256, 2, 200) if quick else (1024, 3, 1000)
    return {"train_steps_per_s": {
        "ppo_dummy_1": _ppo_rate(1, "dummy", n_steps, repeats),
        "ppo_dummy_2": _ppo_rate(2, "dummy", n_steps, repeats),
        "ppo_subproc_2": _ppo_rate(2, "subproc", n_steps, repeats),
        "sac_dummy_1": _sac_rate(sac_steps, repeats),
    }, "sac_gradient_step_ms": sac_gradient_step_ms(quick)}
