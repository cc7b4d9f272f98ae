"""Deterministic evaluation of a policy on separate seeds: success, return, final errors, grasps.

Used by the periodic evaluation during training (the learning curve) and by ``python -m
train.evaluate``. Each episode is an :class:`eva_gym.episodes.Episode` (its final errors, grasps
and events as eva_gym defines them).
"""
from __future__ import annotations

from pathlib import Path
from typing import Callable, Sequence

import gymnasium as gym
import numpy as np

import eva_gym  # noqa: F401  (registers the ids)
from eva_gym.episodes import Episode, EpisodeLog

EVAL_SEED_BASE = 1_000_000
"""Evaluation seeds start here, far from the training seeds (seed + rank)."""


def run_episodes(policy: Callable[[np.ndarray], np.ndarray], env_id: str, seeds: Sequence[int],
                 env_kwargs: dict | None = None, video_path: Path | None = None,
                 start_kick: tuple[float, float] | None = None) -> list[Episode]:
    """Roll ``policy(obs) -> action`` once per seed (its own env), deterministically; per episode.

    ``start_kick`` (v m/s, w rad/s): start every episode with a random torso twist of at most
    that much (:class:`baselines.expert.perturb.StartKick`, drawn from the reset seed). The crawl tasks
    start the same way on every seed unless asked otherwise, so without it a deterministic
    policy's episodes on EvaHandrail-v0 are one episode repeated."""
    render = video_path is not None
    env = gym.make(env_id, **(env_kwargs or {}), **({"render_mode": "rgb_array"} if render else {}))
    if start_kick is not None:
        from baselines.expert.perturb import StartKick

        env = StartKick(env, v_mps=start_kick[0], w_radps=start_kick[1])
    frames = []
    out = []
    try:
        for seed in seeds:
            obs, info = env.reset(seed=int(seed))
            log = EpisodeLog(info, int(seed))
            while True:
                obs, r, term, trunc, info = env.step(policy(obs))
                log.add(r, info)
                if render:
                    frames.append(env.render())
                if term or trunc:
                    break
            out.append(log.finish(env))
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
        "per_episode": [e.to_dict() for e in episodes],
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
