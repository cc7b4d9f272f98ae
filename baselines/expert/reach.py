"""A scripted expert for ``EvaReach-v0``: each hand goes to its nearest rail point and closes.

    expert = ReachExpert(env)
    action = expert(obs, info)

The observation carries, per hand, the nearest graspable point in the torso frame
(``nearest_rail_point_B``); the action puts each hand's target there (mapped onto the Eq. 13 box
and clipped to it) with the gripper closed. A held hand's nearest point is where it holds, so it
stays put; a free hand moves to the rail and the latch catches it once it is within the capture
distance and slower than the capture speed. It is the demonstrator of ``EvaReach-v0``
(``python -m baselines.expert.demos --env EvaReach-v0``), as :class:`baselines.expert.PlanExpert` is for
the crawls: the reach needs no plan.
"""
from __future__ import annotations

import numpy as np

from eva_gym.scenario import HANDS


class ReachExpert:
    """``action = expert(obs, info)`` for an env in ``hand_target`` mode (any task; built for EvaReach)."""

    def __init__(self, env):
        u = env.unwrapped
        if getattr(u, "control_mode", None) != "hand_target":
            raise ValueError("ReachExpert: env.control_mode must be 'hand_target'")
        self._rail = u.observation_structure["nearest_rail_point_B"]
        self._p_bar = np.stack([u.robot.p_bar_B[h] for h in HANDS])
        self._eps = np.asarray(u.robot.workspace_half_extent_m, float)

    def reset(self) -> None:
        """Nothing to reset (stateless); here for the same interface as PlanExpert."""

    def __call__(self, obs, info=None) -> np.ndarray:
        rail = np.asarray(obs[self._rail], float).reshape(2, 3)
        a = np.ones(8, np.float32)  # grippers closed
        a_t = np.clip((rail - self._p_bar) / self._eps, -1.0, 1.0)
        a[0:3], a[4:7] = a_t[0], a_t[1]
        return a
