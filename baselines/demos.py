"""Expert demonstrations as Minari datasets.

    python -m baselines.demos --env EvaHandrail-v0 --episodes 20 --out eva/handrail-expert-v0

rolls the env's expert out (:class:`baselines.expert.PlanExpert` on the crawls,
:class:`baselines.reach.ReachExpert` on ``EvaReach-v0``) with randomized starts (:class:`baselines.perturb.StartKick`,
a random torso twist per seed, recorded in the env spec so ``dataset.recover_environment()``
recreates the same env) and saves observations, actions, rewards, terminations, truncations and
a fixed-shape subset of the infos (``INFO_KEYS``). Datasets go to ``MINARI_DATASETS_PATH`` (or
``--root``). ``load_demos(dataset_id)`` loads one; ``train.demos.load_transitions`` reads them too.

``--action-noise SIGMA`` executes the expert's action plus N(0, SIGMA^2) on its continuous entries
(:class:`baselines.perturb.ActionNoise`, also in the env spec) and records the clean one: DART
data, the expert correcting drift it did not cause, for behaviour cloning. Cloned on clean demos
only, a policy leaves the demonstrated states within a few grasps and never sees how to recover
(results/rl/table.md has the numbers).

    python -m baselines.demos --env EvaHandrail-v0 --episodes 250 --action-noise 0.03 --out eva/handrail-dart-v0
"""
from __future__ import annotations

import argparse
import os
import sys

import gymnasium as gym
import numpy as np

import eva_gym  # noqa: F401
from eva_gym.scenario import HANDS

from .perturb import START_KICK, ActionNoise, StartKick, _check
from .rollout import ENV_SCENARIO, expert_params, load_plan
from .expert import PlanExpert
from .reach import ReachExpert

DEFAULT_IDS = {"EvaHandrail-v0": "eva/handrail-expert-v0", "EvaMultiHandrail-v0": "eva/multihandrail-expert-v0",
               "EvaReach-v0": "eva/reach-expert-v0"}
"""The envs with an expert, and their default dataset ids."""


def _flat_info(info: dict) -> dict:
    """The recorded infos: fixed shapes and dtypes every step (Minari stacks them)."""
    return {"is_success": np.bool_(info["is_success"]),
            "failed": np.bool_(info["failure"] is not None),
            "torso_position_W": np.asarray(info["torso_position_W"], np.float64),
            "torso_rpy": np.asarray(info["torso_rpy"], np.float64),
            "goal_distance": np.float64(info["goal_distance"]),
            "latched": np.array([info["latched"][h]["held"] for h in HANDS]),
            "wrench_W": np.stack([info["wrench_W"][h] for h in HANDS]).astype(np.float64),
            "n_slips": np.int64(sum(e["kind"] == "slip" for e in info["grasp_events"])),
            "contact_impulse": np.float64(info["contact_impulse"])}


INFO_KEYS = ("is_success", "failed", "torso_position_W", "torso_rpy", "goal_distance", "latched", "wrench_W", "n_slips",
             "contact_impulse")


def _make_callback():
    from minari import StepDataCallback

    class EvaStepData(StepDataCallback):
        def __call__(self, env, obs, info, action=None, rew=None, terminated=None, truncated=None):
            return super().__call__(env, obs, _flat_info(info), action, rew, terminated, truncated)

    return EvaStepData


def make_env(env_id: str, kick_v_mps: float = START_KICK[0], kick_w_radps: float = START_KICK[1], action_noise: float = 0.0,
             **kw) -> gym.Env:
    """The demo env: gym.make(env_id) with a StartKick, and an ActionNoise when ``action_noise`` > 0
    (both in env.spec, so Minari can recreate them)."""
    if env_id not in DEFAULT_IDS:
        raise ValueError(f"env: expected one of {sorted(DEFAULT_IDS)}, got {env_id!r}")
    _check("action_noise", action_noise)
    env = StartKick(gym.make(env_id, **kw), v_mps=kick_v_mps, w_radps=kick_w_radps)
    return ActionNoise(env, sigma=action_noise) if action_noise > 0 else env


def make_expert(env_id: str, env):
    """The expert of ``env_id`` for ``env``: the planner's crawl, or the scripted reach."""
    if env_id in ENV_SCENARIO:
        sc = ENV_SCENARIO[env_id]
        return PlanExpert(load_plan(sc), env, expert_params(sc))
    return ReachExpert(env)


def collect(env_id: str, episodes: int, dataset_id: str | None = None, seed: int = 0, action_noise: float = 0.0,
            **env_kw):
    """Roll the expert out for ``episodes`` seeds (seed, seed+1, ...) and create the Minari dataset.

    ``action_noise`` > 0: the env executes the expert's action plus that much Gaussian noise
    (:func:`make_env`), the dataset records the expert's own. Returns the dataset and, per
    episode, whether the expert succeeded (``info["is_success"]``, or for a crawl a final torso
    error <= 3 cm)."""
    import minari
    from minari import DataCollector

    if not isinstance(episodes, int) or episodes < 1:
        raise ValueError(f"episodes: expected an integer >= 1, got {episodes!r}")
    dataset_id = dataset_id or DEFAULT_IDS.get(env_id)
    env = make_env(env_id, action_noise=action_noise, **env_kw)
    col = DataCollector(env, step_data_callback=_make_callback(), record_infos=True)
    expert = make_expert(env_id, env)
    succ = []
    for k in range(episodes):
        obs, info = col.reset(seed=seed + k)
        expert.reset()
        done = False
        while not done:
            obs, r, term, trunc, info = col.step(expert(obs, info))
            done = term or trunc
        succ.append(bool(info["is_success"]) or (env_id in ENV_SCENARIO and float(env.unwrapped.position_error_m) <= 0.03))
    if dataset_id in minari.list_local_datasets():
        minari.delete_dataset(dataset_id)
    name = type(expert).__name__
    ds = col.create_dataset(dataset_id=dataset_id, algorithm_name=f"{name} ({type(expert).__module__})",
                            author="eva-gym", code_permalink="baselines/demos.py",
                            description=f"{name} on {env_id}: {episodes} episodes, seeds {seed}..{seed + episodes - 1}, "
                                        "StartKick start perturbation"
                                        + (f", ActionNoise sigma {action_noise} on the executed actions (recorded: the "
                                           "expert's clean ones)." if action_noise > 0 else "."))
    col.close()
    return ds, succ


def load_demos(dataset_id: str):
    """The Minari dataset (MINARI_DATASETS_PATH); ``.recover_environment()`` gives the env back."""
    import minari

    return minari.load_dataset(dataset_id)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m baselines.demos", description=__doc__.splitlines()[0])
    ap.add_argument("--env", default="EvaHandrail-v0", choices=sorted(DEFAULT_IDS))
    ap.add_argument("--episodes", type=int, default=10)
    ap.add_argument("--out", default=None, help="Minari dataset id (default per env, e.g. eva/handrail-expert-v0)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--root", default=None, help="datasets folder (sets MINARI_DATASETS_PATH)")
    ap.add_argument("--action-noise", type=float, default=0.0, metavar="SIGMA",
                    help="execute the expert's action + N(0, SIGMA^2) on its continuous entries, record the clean one (DART)")
    a = ap.parse_args(argv)
    if not (np.isfinite(a.action_noise) and a.action_noise >= 0):
        ap.error(f"--action-noise: expected a finite number >= 0, got {a.action_noise}")
    if a.root:
        os.environ["MINARI_DATASETS_PATH"] = a.root
    ds, succ = collect(a.env, a.episodes, a.out, a.seed, action_noise=a.action_noise)
    print(f"{ds.spec.dataset_id}: {ds.total_episodes} episodes, {ds.total_steps} steps, "
          f"expert succeeded in {sum(succ)}/{len(succ)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
