"""Tasks: what an episode asks for (goal distance, success), separate from the env shell.

- :class:`PoseTask` (``EvaHandrail-v0``, ``EvaMultiHandrail-v0``): bring the torso to the
  scenario's goal pose and stop there, holding on.
- :class:`ReachTask` (``EvaReach-v0``): latch a hand that starts free (from free floating, any
  one of them). Its default scenario
  :func:`reach_scenario` is built from ``along_rail``: the left hand holds its rail, the right rail
  is moved 7 cm outwards so the right hand starts beside it, and the episode lasts 3 s.

A task reads the env's per-step state (``env.p_torso_W``, ``env.latched``, ``env.rail_dist_m``
...); it never steps physics.
"""
from __future__ import annotations

import numpy as np

from eva_gym.registration import ENV_SCENARIOS
from eva_gym.robot import robot_info
from eva_gym.scenario import HANDS, Handrail, Pose, Scenario, load_scenario

SUCCESS_POSITION_M = 0.03
"""Pose task success: the torso within this of the goal position, m. The one statement of the
crawls' 3 cm (the expert's, the suites' and the comparison's tolerances import it)."""
SUCCESS_ANGLE_RAD = 0.05
"""Pose task success: the torso's orientation within this of the goal's, rad (the env: the angle
of R_goal^T R; the expert's scoring and the comparison: the final yaw error,
:func:`eva_gym.episodes.yaw_error_rad`)."""
SUCCESS_SPEED_MPS = 0.05
SUCCESS_ANGULAR_SPEED_RADPS = 0.1
"""Pose task success: the torso slower than these, m/s and rad/s."""

ANGLE_TO_DISTANCE_M_PER_RAD = 0.3
"""Pose task: a radian of orientation error counts as this many metres in the goal distance."""

REACH_RAIL_OFFSET_M = 0.07
"""Reach scenario: how far the right rail sits outside the right hand's nominal grasp point, m."""


REACH_OPEN_GRIPPER_M = 0.05
"""Reach task: a free hand at the rail is still this far from done until it latches, m. Without
it, a policy that hovers at the rail with its gripper open loses almost nothing per step."""


REACH_STANDOFF_M = 0.10
"""Reach scenario: rail axes this high above the surface (twice along_rail's), so the torso starts
10 cm above the Eq. 20 safety distance instead of 5 cm: a learner's first clumsy pushes on the held
rail do not end every episode on the surface."""


def reach_scenario() -> Scenario:
    """``along_rail`` with only the left hand holding, the right rail 7 cm outwards, T = 3 s."""
    base = load_scenario("along_rail")
    left, right = base.handrails
    y = right.start[1] - REACH_RAIL_OFFSET_M
    rails = [Handrail(left.start, left.end, REACH_STANDOFF_M),
             Handrail((right.start[0], y), (right.end[0], y), REACH_STANDOFF_M)]
    z = rails[0].endpoints_W(base.surface)[0][2] + robot_info().nominal_hand_drop_m  # nominal hand on the rail
    start = (*base.start.xy.tolist(), z)
    return base.replace(
        name="reach",
        description="EvaReach-v0: the left hand holds its rail; reach and latch the right rail, "
                    f"{REACH_RAIL_OFFSET_M} m outside the right hand's nominal grasp point.",
        duration=3.0,
        grasps_per_hand=1,
        start=Pose(start, base.start.rpy, ("left",)),
        goal=Pose(start, base.start.rpy),
        handrails=[r.to_dict() for r in rails],
    )


class PoseTask:
    """Reach the goal pose: within ``success_position_m`` and ``success_angle_rad``, slow, holding."""

    name = "pose"
    default_scenario = ENV_SCENARIOS["EvaHandrail-v0"]

    def __init__(self, success_position_m: float = SUCCESS_POSITION_M, success_angle_rad: float = SUCCESS_ANGLE_RAD,
                 success_speed_mps: float = SUCCESS_SPEED_MPS,
                 success_angular_speed_radps: float = SUCCESS_ANGULAR_SPEED_RADPS):
        self.success_position_m = success_position_m
        self.success_angle_rad = success_angle_rad
        self.success_speed_mps = success_speed_mps
        self.success_angular_speed_radps = success_angular_speed_radps

    def reset(self, env) -> None:
        pass

    def distance(self, env) -> float:
        """Goal distance: position error (m) + ANGLE_TO_DISTANCE_M_PER_RAD * angle error (rad)."""
        return env.position_error_m + ANGLE_TO_DISTANCE_M_PER_RAD * env.angle_error_rad

    def is_success(self, env) -> bool:
        return bool(env.position_error_m <= self.success_position_m
                    and env.angle_error_rad <= self.success_angle_rad
                    and env.speed_mps <= self.success_speed_mps
                    and env.angular_speed_radps <= self.success_angular_speed_radps
                    and env.latched.any())


class ReachTask:
    """Latch a hand that was free at reset; distance = the nearest such hand's rail distance, m."""

    name = "reach"

    def __init__(self):
        self._free = np.zeros(len(HANDS), dtype=bool)

    @property
    def default_scenario(self) -> Scenario:
        return reach_scenario()

    def reset(self, env) -> None:
        self._free = ~env.latched.copy()

    def distance(self, env) -> float:
        """m: 0 once a hand free at reset is latched, else the smallest of their rail distances
        plus :data:`REACH_OPEN_GRIPPER_M` (so hovering at the rail with the gripper open still costs)."""
        if not self._free.any() or (env.latched & self._free).any():
            return 0.0
        return float(env.rail_dist_m[self._free].min()) + REACH_OPEN_GRIPPER_M

    def is_success(self, env) -> bool:
        return bool((env.latched & self._free).any())


TASK_CLASSES = {"pose": PoseTask, "reach": ReachTask}
"""The env's ``task=`` argument: name -> task class."""
