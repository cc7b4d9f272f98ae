"""Deterministic evaluation of a policy on separate seeds: success, return, final errors, grasps.

Used by the periodic evaluation during training (the learning curve) and by ``train.evaluate``.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Callable, Sequence

import gymnasium as gym
import numpy as np

import eva_gym  # noqa: F401  (registers the ids)

EVAL_SEED_BASE = 1_000_000
"""Evaluation seeds start here, far from the training seeds (seed + rank)."""


@dataclass
class Episode:
    seed: int
    success: bool
    failure: str | None
    episode_return: float
    steps: int
    final_position_error_m: float
    final_angle_error_rad: float
    final_yaw_error_rad: float
    grasps: dict
    """Per hand, the number of latched grasps during the episode."""
    grasp_events: list


def run_episodes(policy: Callable[[np.ndarray], np.ndarray], env_id: str, seeds: Sequence[int],
                 env_kwargs: dict | None = None, video_path: Path | None = None,
                 start_kick: tuple[float, float] | None = None) -> list[Episode]:
    """Roll ``policy(obs) -> action`` once per seed (its own env), deterministically; per episode.

    ``start_kick`` (v m/s, w rad/s): start every episode with a random torso twist of at most
    that much (:class:`baselines.perturb.StartKick`, drawn from the reset seed). The crawl tasks
    start the same way on every seed unless asked otherwise, so without it a deterministic
    policy's episodes on EvaHandrail-v0 are one episode repeated."""
    render = video_path is not None
    env = gym.make(env_id, **(env_kwargs or {}), **({"render_mode": "rgb_array"} if render else {}))
    if start_kick is not None:
        from baselines.perturb import StartKick

        env = StartKick(env, v_mps=start_kick[0], w_radps=start_kick[1])
    s = env.unwrapped.observation_structure
    frames = []
    out = []
    try:
        for seed in seeds:
            obs, info = env.reset(seed=int(seed))
            ret, steps, events = 0.0, 0, []
            grasps = {"left": 0, "right": 0}
            while True:
                obs, r, term, trunc, info = env.step(policy(obs))
                ret += float(r)
                steps += 1
                for e in info.get("grasp_events", []):
                    events.append({"t": float(e["time"]), "hand": e["hand"], "kind": e["kind"],
                                   "graspable": None if e["graspable"] is None else int(e["graspable"])})
                    if e["kind"] == "grasp":
                        grasps[e["hand"]] += 1
                if render:
                    frames.append(env.render())
                if term or trunc:
                    break
            rot = obs[s["torso_rotation_error"]]
            out.append(Episode(int(seed), bool(info.get("is_success", False)), info.get("failure"), ret, steps,
                               float(np.linalg.norm(obs[s["torso_position_error_W"]])), float(np.linalg.norm(rot)),
                               float(abs(rot[2])), grasps, events))
    finally:
        env.close()
    if render and frames:
        write_video(video_path, frames, fps=env.metadata.get("render_fps", 50))
    return out


def summarize(episodes: Sequence[Episode]) -> dict:
    """Means (and success rate) over episodes, plus the per-episode records."""
    if not episodes:
        raise ValueError("no episodes")
    arr = lambda k: np.array([getattr(e, k) for e in episodes], dtype=float)  # noqa: E731
    failures: dict = {}
    for e in episodes:
        if e.failure:
            failures[e.failure] = failures.get(e.failure, 0) + 1
    return {
        "episodes": len(episodes),
        "success_rate": float(arr("success").mean()),
        "return_mean": float(arr("episode_return").mean()),
        "return_std": float(arr("episode_return").std()),
        "final_position_error_m": float(arr("final_position_error_m").mean()),
        "final_yaw_error_rad": float(arr("final_yaw_error_rad").mean()),
        "grasps_left": float(np.mean([e.grasps["left"] for e in episodes])),
        "grasps_right": float(np.mean([e.grasps["right"] for e in episodes])),
        "failures": failures,
        "per_episode": [asdict(e) for e in episodes],
    }


def sb3_policy(model, vecnormalize=None, deterministic: bool = True) -> Callable[[np.ndarray], np.ndarray]:
    """obs -> action of an SB3 model, normalizing observations with saved VecNormalize stats."""
    def act(obs):
        o = vecnormalize.normalize_obs(obs) if vecnormalize is not None else obs
        action, _ = model.predict(o, deterministic=deterministic)
        return action
    return act


def write_video(path: Path, frames, fps: int = 50) -> Path:
    """MP4 when an ffmpeg backend is installed, else an animated GIF beside it."""
    import imageio.v3 as iio

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    try:
        iio.imwrite(path, np.stack(frames), fps=fps, codec="libx264")
        return path
    except Exception:  # no ffmpeg/pyav plugin: GIF needs none
        gif = path.with_suffix(".gif")
        iio.imwrite(gif, np.stack(frames[::2]), duration=2000 / fps, loop=0)
        return gif
