"""Env throughput: EvaHandrail-v0 steps/s against the raw physics ceiling of the same scene.

Keys (``python -m benchmarks``):

- ``env_steps_per_s``: ``gymnasium.make("EvaHandrail-v0")`` (default wrappers), per policy:
  ``hold`` (zero targets, both hands held: the welded physics every step) and ``random``
  (uniformly random actions, episodes reset when they end).
- ``env_to_raw_ratio``: env steps/s divided by (raw ``mj_step``/s / physics steps per env step),
  raw measured in the same run on the same model: ``hold`` against the model with both welds
  active and the servos holding, ``random`` against the scene's free-floating start state (the
  cheaper, faster ceiling, so the ratio is conservative). Target >= 0.75.
- ``humanoid_v5_steps_per_s``: Gymnasium's ``Humanoid-v5``, random actions, for reference, and
  ``humanoid_v5_sim_seconds_per_wall_second`` (its dt is 15 ms: 3 physics steps of 5 ms).
- ``reference_env_to_raw_ratio``: the same ratio for Gymnasium's ``Ant-v5`` and
  ``HalfCheetah-v5`` (random actions; raw = their model stepped from its reset state with the
  same actions held over each frame_skip), what a Gymnasium MuJoCo env with a few microseconds
  of Python per step reaches here. ``Humanoid-v5`` is left out: raw stepping without its
  healthy-termination resets falls into contact-rich states the env never simulates, so its
  raw rate is not the env's ceiling.
- ``sim_seconds_per_wall_second``: simulated seconds per wall second of the env, per policy
  (target >= 25 on one core of these 2-core machines; robot.xml's RK4 costs about 3.5x the
  implicitfast it replaced, ``integrator_cost_ratio`` in ``benchmarks.physics``).
- ``vector_sim_seconds_per_wall_second``: {n: the same for ``gymnasium.vector.AsyncVectorEnv``
  of n EvaHandrail-v0 copies, one process each, random actions, autoreset}, n = 1 and 2: what a
  trainer with n environment processes gets on the machine's cores (``2 / 1`` is the scaling;
  issue 19's ">= 25 on 2 cores" read as the machine rather than one core).

Each figure is the median of interleaved repeats (the machines are shared and noisy), each
ratio taken from an env run and the raw run right after it.
"""
from __future__ import annotations

import time

import gymnasium as gym
import mujoco
import numpy as np

import eva_gym  # noqa: F401


def _rate(fn, n: int) -> float:
    t = time.perf_counter()
    fn(n)
    return n / (time.perf_counter() - t)


def _env_runner(env, policy: str):
    env.reset(seed=0)
    env.action_space.seed(0)
    hold = np.zeros(env.action_space.shape, np.float32)
    hold[[3, 7]] = 1.0
    actions = [env.action_space.sample() for _ in range(256)]

    def run(k):
        for i in range(k):
            a = hold if policy == "hold" else actions[i & 255]
            _, _, term, trunc, _ = env.step(a)
            if term or trunc:
                env.reset()
    run(50)
    return run


def _vector_rate(n_envs: int, steps: int, rep: int) -> float:
    """Median env steps/s (all copies together) of an AsyncVectorEnv of ``n_envs`` EvaHandrail-v0."""
    venv = gym.vector.AsyncVectorEnv([lambda: gym.make("EvaHandrail-v0")] * n_envs)
    try:
        venv.reset(seed=0)
        venv.action_space.seed(0)
        actions = [venv.action_space.sample() for _ in range(64)]
        for i in range(20):
            venv.step(actions[i & 63])
        rates = []
        for _ in range(rep):
            t = time.perf_counter()
            for i in range(steps):
                venv.step(actions[i & 63])
            rates.append(steps * n_envs / (time.perf_counter() - t))
        return float(np.median(rates))
    finally:
        venv.close()


def _raw_runner(m, d):
    def run(k):
        for _ in range(k):
            mujoco.mj_step(m, d)
    run(100)
    return run


def _gym_reference(name: str, n_env: int, rep: int) -> float:
    """env steps/s over raw steps/s (per frame_skip) of a Gymnasium MuJoCo env, median of rep."""
    env = gym.make(name)
    u = env.unwrapped
    env.reset(seed=0)
    env.action_space.seed(0)
    acts = [env.action_space.sample() for _ in range(256)]
    m = u.model
    d = mujoco.MjData(m)
    mujoco.mj_copyData(d, m, u.data)
    fs = u.frame_skip

    def env_run(k):
        for i in range(k):
            _, _, term, trunc, _ = env.step(acts[i & 255])
            if term or trunc:
                env.reset()

    def raw_run(k):
        for i in range(k):
            d.ctrl[:] = acts[(i // fs) & 255]
            mujoco.mj_step(m, d)

    env_run(50)
    raw_run(100)
    ratios = []
    for _ in range(rep):
        e = _rate(env_run, n_env)
        r = _rate(raw_run, n_env * fs)
        ratios.append(e / (r / fs))
    env.close()
    return float(np.median(ratios))


def run(quick: bool = True) -> dict:
    n_env, n_raw, rep = (1000, 20000, 5) if quick else (5000, 100000, 9)
    env = gym.make("EvaHandrail-v0")
    u = env.unwrapped
    fs = u.frame_skip

    # raw ceilings on copies of the same model (servo actuators included)
    env.reset(seed=0)
    m_hold = u.model.__copy__()
    d_hold = mujoco.MjData(m_hold)
    mujoco.mj_copyData(d_hold, u.model, u.data)  # both welds active, servos holding
    m_free = u.model.__copy__()
    d_free = mujoco.MjData(m_free)
    mujoco.mj_resetDataKeyframe(m_free, d_free, u.scene.start_key)  # welds off: free floating
    d_free.ctrl[u._arm_act] = d_free.qpos[u._arm_q]
    raw = {"hold": _raw_runner(m_hold, d_hold), "random": _raw_runner(m_free, d_free)}
    envs = {}
    for p in ("hold", "random"):
        e = gym.make("EvaHandrail-v0")
        envs[p] = (e, _env_runner(e, p))

    hum = gym.make("Humanoid-v5")
    hum.reset(seed=0)
    hum.action_space.seed(0)
    hacts = [hum.action_space.sample() for _ in range(256)]

    def hrun(k):
        for i in range(k):
            _, _, term, trunc, _ = hum.step(hacts[i & 255])
            if term or trunc:
                hum.reset()
    hrun(50)

    # interleaved repeats: each ratio pairs an env run with a raw run taken right after it
    env_r = {p: [] for p in envs}
    raw_r = {p: [] for p in envs}
    ratio = {p: [] for p in envs}
    hum_r = []
    for _ in range(rep):
        for p, (_, runner) in envs.items():
            env_r[p].append(_rate(runner, n_env))
            raw_r[p].append(_rate(raw[p], n_raw))
            ratio[p].append(env_r[p][-1] / (raw_r[p][-1] / fs))
        hum_r.append(_rate(hrun, n_env))
    for e, _ in envs.values():
        e.close()
    env.close()
    hum.close()
    med = lambda xs: float(np.median(xs))  # noqa: E731
    return {
        "env_steps_per_s": {p: med(v) for p, v in env_r.items()},
        "env_to_raw_ratio": {p: med(v) for p, v in ratio.items()},
        "raw_mj_steps_per_s": {"welded": med(raw_r["hold"]), "free": med(raw_r["random"])},
        "humanoid_v5_steps_per_s": med(hum_r),
        "humanoid_v5_sim_seconds_per_wall_second": med(hum_r) * hum.unwrapped.dt,
        "reference_env_to_raw_ratio": {name: _gym_reference(name, n_env, rep) for name in ("Ant-v5", "HalfCheetah-v5")},
        "sim_seconds_per_wall_second": {p: med(v) * u.dt for p, v in env_r.items()},
        "vector_sim_seconds_per_wall_second": {str(n): _vector_rate(n, n_env // 2, rep) * u.dt for n in (1, 2)},
    }


if __name__ == "__main__":
    import json

    print(json.dumps(run(quick=True), indent=2))
