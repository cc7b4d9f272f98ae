"""Perturbations of the crawl tasks as Gymnasium wrappers (the env itself is not changed).

- :class:`TorsoPush`: an external force on the torso (``data.xfrc_applied``, world frame, applied at
  the torso's CoM) of ``force_N`` for ``duration_s`` starting at ``t_start_s``; the direction is
  given, or drawn per episode in the horizontal plane from the env's seeded ``np_random``.
- :class:`StartKick`: at reset, a random torso twist (uniform per axis within +/- ``v_mps``,
  +/- ``w_radps``) from the env's seeded ``np_random``: a start-state perturbation that keeps the
  planned start grasps valid.
- :class:`ActionNoise`: Gaussian noise of ``sigma`` (in the normalized action units) added to every
  continuous action entry before the env sees it (hand targets, or joint torques); the grasp
  commands pass unchanged. Recording the *clean* action while the noisy one is executed is DART
  (Laskey et al. 2017): demonstrations of the expert correcting its own drift, the states a cloned
  policy reaches once it errs.

All are deterministic given the reset seed, so replaying actions reproduces the episode.
"""
from __future__ import annotations

import gymnasium as gym
import mujoco
import numpy as np


START_KICK = (0.01, 0.01)
"""The default :class:`StartKick` bound (m/s, rad/s): the demonstrations', the expert
benchmark's and the kicked evaluations'."""


def check_number(name, v, lo=0.0):
    """A ValueError naming ``name`` unless ``v`` is a finite number >= ``lo``."""
    if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)) or not np.isfinite(v) or v < lo:
        raise ValueError(f"{name}: expected a finite number >= {lo}, got {v!r}")


class TorsoPush(gym.Wrapper, gym.utils.RecordConstructorArgs):
    """Push the torso with ``force_N`` (N) for ``duration_s`` (s) from ``t_start_s`` (s, sim time)."""

    def __init__(self, env, force_N: float = 20.0, duration_s: float = 0.2, t_start_s: float = 3.0,
                 direction_W=None):
        gym.utils.RecordConstructorArgs.__init__(self, force_N=force_N, duration_s=duration_s, t_start_s=t_start_s,
                                                 direction_W=None if direction_W is None else list(map(float, direction_W)))
        gym.Wrapper.__init__(self, env)
        check_number("force_N", force_N)
        check_number("duration_s", duration_s)
        check_number("t_start_s", t_start_s)
        if direction_W is not None:
            d = np.asarray(direction_W, float)
            if d.shape != (3,) or not np.isfinite(d).all() or np.linalg.norm(d) == 0:
                raise ValueError(f"direction_W: expected a non-zero finite 3-vector, got {direction_W!r}")
            direction_W = d / np.linalg.norm(d)
        self.force_N, self.duration_s, self.t_start_s = float(force_N), float(duration_s), float(t_start_s)
        self.direction_W = direction_W
        u = env.unwrapped
        self._torso = mujoco.mj_name2id(u.model, mujoco.mjtObj.mjOBJ_BODY, "torso")
        self._dir = np.array([1.0, 0.0, 0.0])

    def reset(self, **kw):
        obs, info = self.env.reset(**kw)
        u = self.env.unwrapped
        if self.direction_W is None:
            a = u.np_random.uniform(0.0, 2 * np.pi)
            self._dir = np.array([np.cos(a), np.sin(a), 0.0])
        else:
            self._dir = self.direction_W
        u.data.xfrc_applied[self._torso] = 0.0
        return obs, info

    def step(self, action):
        u = self.env.unwrapped
        t = float(u.data.time)
        on = self.t_start_s - 1e-9 <= t < self.t_start_s + self.duration_s - 1e-9
        u.data.xfrc_applied[self._torso, :3] = self.force_N * self._dir if on else 0.0
        out = self.env.step(action)
        u.data.xfrc_applied[self._torso] = 0.0
        return out


class StartKick(gym.Wrapper, gym.utils.RecordConstructorArgs):
    """At reset, add a random torso twist: linear within +/- v_mps (m/s), angular +/- w_radps (rad/s)."""

    def __init__(self, env, v_mps: float = START_KICK[0], w_radps: float = START_KICK[1]):
        gym.utils.RecordConstructorArgs.__init__(self, v_mps=v_mps, w_radps=w_radps)
        gym.Wrapper.__init__(self, env)
        check_number("v_mps", v_mps)
        check_number("w_radps", w_radps)
        self.v_mps, self.w_radps = float(v_mps), float(w_radps)

    def reset(self, **kw):
        obs, info = self.env.reset(**kw)
        u = self.env.unwrapped
        rng = u.np_random
        qvel = u.data.qvel.copy()
        qvel[0:3] += rng.uniform(-self.v_mps, self.v_mps, 3)
        qvel[3:6] += rng.uniform(-self.w_radps, self.w_radps, 3)
        return u.set_state(u.data.qpos, qvel), info


class ActionNoise(gym.Wrapper, gym.utils.RecordConstructorArgs):
    """Add N(0, sigma^2) to the continuous action entries (normalized units), clip to [-1, 1].

    The noise is drawn from a generator seeded at every reset from the env's seeded
    ``np_random``, so a reset seed fixes the episode. The grasp commands (the env's
    ``grasp_action_indices``: 3 and 7 in ``hand_target`` mode, 14 and 15 in ``joint_torque``) are
    never perturbed.
    """

    def __init__(self, env, sigma: float = 0.03):
        gym.utils.RecordConstructorArgs.__init__(self, sigma=sigma)
        gym.Wrapper.__init__(self, env)
        check_number("sigma", sigma)
        self.sigma = float(sigma)
        u = env.unwrapped
        n = env.action_space.shape[0]
        self._mask = np.ones(n, bool)
        self._mask[list(u.grasp_action_indices)] = False
        self._rng = np.random.default_rng(0)

    def reset(self, **kw):
        obs, info = self.env.reset(**kw)
        self._rng = np.random.default_rng(int(self.env.unwrapped.np_random.integers(2 ** 63)))
        return obs, info

    def step(self, action):
        a = np.array(action, dtype=np.float64)  # a copy: the caller's (recorded) action stays clean
        if self.sigma > 0.0 and a.shape == self._mask.shape:
            a[self._mask] += self._rng.normal(0.0, self.sigma, int(self._mask.sum()))
            np.clip(a, -1.0, 1.0, out=a)
        return self.env.step(a.astype(np.float32))
