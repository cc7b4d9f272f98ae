"""The EVA handrail environments (``EvaHandrail-v0``, ``EvaMultiHandrail-v0``, ``EvaReach-v0``)."""
from __future__ import annotations

import math
from typing import Any

import gymnasium as gym
import mujoco
import numpy as np
from gymnasium import spaces

from eva_gym import kernels
from eva_gym.latch import SURFACE_ID, GraspEvent, GraspLatch
from eva_gym.rewards import REWARD_TERMS, RewardWeights, reward_terms
from eva_gym.reach import goal_graspables, goal_unreachable
from eva_gym.robot import TORSO_BODY, Drives, robot_info, arm_first_joint, grasp_site, hand_body, rpy_to_quat_wxyz
from eva_gym.scenario import HANDS, Pose, Scenario, ScenarioError, load_scenario
from eva_gym.scene import build_scene, new_model
from eva_gym.tasks import TASK_CLASSES
from eva_gym.trackers import HandTracker, JointServoTracker

CONTROL_MODES = ("hand_target", "joint_torque")
RENDER_MODES = ("human", "rgb_array", "depth_array")
FAILURES = ("floated_away", "surface_too_close", "collision", "diverged")
_REWARD_KEYS = tuple(f"reward_{k}" for k in REWARD_TERMS)
_GRASP_BALANCE = {"grasp": 1, "release": -1, "slip": -1}
NOT_HELD = -2
"""``info["latched"][hand]["graspable"]`` of a free hand (rails are 0.., the surface -1)."""

DEFAULT_CAMERA_CONFIG = {"trackbodyid": 1, "distance": 3.2, "elevation": -25.0, "azimuth": 135.0,
                         "lookat": np.array([0.3, 0.0, 0.2])}

# observation_structure: name -> size, in order (see the class docstring for frames and units)
OBSERVATION_STRUCTURE = {
    "torso_position_error_W": 3,
    "torso_rotation_error": 3,
    "torso_linear_velocity_W": 3,
    "torso_angular_velocity_B": 3,
    "joint_positions": 14,
    "joint_velocities": 14,
    "hand_positions_B": 6,
    "hand_velocities_B": 6,
    "latched": 2,
    "nearest_rail_point_B": 6,
    "hand_to_rail_B": 6,
    "time_left": 1,
}
OBS_DIM = sum(OBSERVATION_STRUCTURE.values())
GRASP_ACTION_INDICES = {"hand_target": (3, 7), "joint_torque": (14, 15)}
"""Per control mode, the (left, right) grasp commands' indices in the action: > 0 close / hold, <= 0 open."""


def observation_slices(structure: dict) -> dict:
    """An observation structure (name -> size, in order) as ``observation_structure`` gives it:
    name -> slice of the observation vector."""
    out, i = {}, 0
    for k, n in structure.items():
        out[k] = slice(i, i + n)
        i += n
    return out


_DIVERGED_STATE = 1e6
"""A |qvel| (m/s or rad/s) or |qpos| (m) beyond this is physics gone wrong, not a motion."""
_MAX_IMAGE_PX = {"width": 1280, "height": 960}
"""The scene's offscreen buffer (eva_gym.scene.build_spec), px."""
HAND_YAW_RANGE_RAD = math.pi / 2
"""Action entries 8 and 9 (``hand_yaw=True``) scale to a relative yaw of +/- this, rad."""
_NO_TARGET = np.zeros((0, 3))  # kernels.clip_action without hand targets (joint_torque mode)


def _event_dict(e: GraspEvent) -> dict:
    """A grasp event as plain data (dicts and arrays compare and pickle in vector envs)."""
    return {"hand": e.hand, "kind": e.kind, "time": e.time, "graspable": e.graspable,
            "point_W": None if e.point_W is None else np.array(e.point_W), "reason": e.reason}


class EvaHandrailEnv(gym.Env):
    r"""A free-floating two-arm humanoid (93 kg torso) that moves only by grasping handrails.

    ## Description

    The robot of Ramon et al. floats without gravity or thrusters above a station surface. Its
    grippers latch onto handrails (a weld made by :class:`eva_gym.latch.GraspLatch` when the grasp
    site is within 3 cm of a rail axis and slower than 0.1 m/s) and release them; pulling on a
    held rail moves the torso. The task comes from a :class:`eva_gym.scenario.Scenario`:
    ``EvaHandrail-v0`` runs ``along_rail`` (0.6 m along x and -0.25 rad of yaw over two parallel
    rails, T = 10 s), ``EvaMultiHandrail-v0`` runs ``multi_rail`` (1 m over five staggered rails,
    T = 16 s), ``EvaReach-v0`` runs :func:`eva_gym.tasks.reach_scenario` (the left hand holds, the
    right hand starts 7 cm beside a rail and must latch it; T = 3 s).

    Physics runs at 1 kHz with RK4 (robot.xml): with no hand on a rail or the surface, no arm
    motion moves the CoM (<= 1 mm in 10 s, tests/test_physics_laws.py); the agent acts every
    ``frame_skip`` physics steps (default 20: 50 Hz).

    ## Action space

    ``control_mode="hand_target"`` (default): ``Box(-1, 1, (8,), float32)``.

    | idx | action                                   | maps to                                        |
    |-----|------------------------------------------|------------------------------------------------|
    | 0-2 | left grasp-site target, torso frame x y z | ``p_bar_left + epsilon * a`` (Eq. 13 box), m   |
    | 3   | left grasp command                       | > 0: close / hold; <= 0: open                  |
    | 4-6 | right grasp-site target, torso frame     | ``p_bar_right + epsilon * a``, m               |
    | 7   | right grasp command                      | > 0: close / hold; <= 0: open                  |
    | 8   | left relative yaw (``hand_yaw=True`` only) | ``psi = HAND_YAW_RANGE_RAD * a``, rad          |
    | 9   | right relative yaw (``hand_yaw=True`` only) | the same                                     |

    With ``hand_yaw=True`` (``Box(-1, 1, (10,))``) entries 8 and 9 command each hand's *relative
    yaw* psi, its rotation about the gripper axis against the torso
    (:func:`eva_gym.trackers.relative_yaw`), within ``HAND_YAW_RANGE_RAD`` (pi/2). The tracker
    steers it while that hand holds a rail and the other does not (single support), and ignores
    it otherwise: with one hand held, a position target fixes where the torso is against the hand
    but not its yaw about it, and this is what turns it (the torso's yaw against the hand is
    ``-psi``). Without it (the default, 8 entries) the yaw about a single grip is left free. The
    tracker must take the command (``command_yaw(psi)``, as :class:`JointServoTracker` does).
    With ``hand_yaw=True`` the default tracker also levels a free hand's gripper to the surface
    normal (``free_hand_tilt="surface"``), so the torso's roll and pitch, which the held hands
    set, are reset at each latch instead of handed on from stance to stance: the yaw is
    commanded, the tilt does not random-walk over a crawl.
    Measured 2026-12-21 (StartKick, seed 1000 + k): the planner's expert reaches the goal on
    12 of the first 30 ``test`` tasks of the family without either; on the 200 ``test`` tasks,
    on 183 with the yaw command alone (0.83 on level 2) and on 199 with both (with its own
    planner and clock settings, :data:`baselines.expert.rollout.HAND_YAW_EXPERT`;
    results/family/README.md).

    ``p_bar`` and ``epsilon`` are ``RobotInfo.p_bar_B`` and ``workspace_half_extent_m``
    (robot.xml). A tracker follows the targets at the physics rate (default
    :class:`eva_gym.trackers.JointServoTracker`: an IK step per env step, joint PD servos inside
    MuJoCo; any :class:`eva_gym.trackers.HandTracker` may be passed as ``tracker=``).

    ``control_mode="joint_torque"``: ``Box(-1, 1, (16,), float32)``: indices 0-6 the left arm's
    torques and 7-13 the right arm's (shoulder pitch, shoulder roll, upper-arm yaw, elbow,
    forearm yaw, wrist pitch, wrist yaw), each scaled by its drive's torque limit (87 or
    12 N m, ``RobotInfo.torque_limit_Nm``); 14 and 15 the left and right grasp commands. Use ``frame_skip=1`` for 1 kHz control.
    The drives run as torque sources (:meth:`eva_gym.robot.Drives.torque_loop`), and at every
    physics step a joint gets the torque asked for inside its drive's torque-speed envelope
    (:meth:`eva_gym.robot.Drives.envelope`): the full torque up to half the no-load speed, then
    in the direction of motion a linear fall to nothing at the no-load speed (2.175 rad/s for
    joints 1-4, 2.61 for 5-7; robot README "Drives"). Torque trackers (``per_physics_step``) go through the same envelope.

    A grasp command > 0 on a free hand tries to latch it at every env step (it latches as soon as
    the hand is within the capture distance and slow enough); <= 0 releases a held hand. Values
    outside [-1, 1] are clipped; NaN or inf raises ``ValueError`` naming the index; a wrong shape
    raises ``ValueError``.

    ## Observation space

    ``Box(-inf, inf, (67,), float64)``; ``env.unwrapped.observation_structure`` maps each part to
    its slice:

    | slice | part                       | frame / unit                                            |
    |-------|----------------------------|---------------------------------------------------------|
    | 0-2   | torso_position_error_W     | torso CoM minus goal position, world, m                 |
    | 3-5   | torso_rotation_error       | rotation vector of R_goal^T R, goal frame, rad          |
    | 6-8   | torso_linear_velocity_W    | world, m/s                                              |
    | 9-11  | torso_angular_velocity_B   | torso frame, rad/s                                      |
    | 12-25 | joint_positions            | left 7 then right 7, rad                                |
    | 26-39 | joint_velocities           | rad/s                                                   |
    | 40-45 | hand_positions_B           | grasp sites (left, right), torso frame, m               |
    | 46-51 | hand_velocities_B          | grasp-site velocity relative to the torso, torso frame  |
    | 52-53 | latched                    | 1 if the hand holds a rail, else 0                      |
    | 54-59 | nearest_rail_point_B       | nearest graspable point to each hand, torso frame, m    |
    | 60-65 | hand_to_rail_B             | that point minus the grasp site, torso frame, m         |
    | 66    | time_left                  | (T - t) / T                                             |

    ## Rewards

    A sum of the named terms of :mod:`eva_gym.rewards` (each in ``info["reward_<term>"]``):
    ``progress`` (goal distance gained, ``progress_weight`` per m), ``distance`` (``-distance_weight``
    times the goal distance, per step), ``contact_force`` and ``torso_velocity`` (Eq. 9 with the
    scenario's sigma weights, per second), ``grasp`` (``grasp_weight`` per latch, minus as much per
    release or slip; default 0, 2 for EvaReach), ``collision`` (``-collision_weight`` per N s of
    contact impulse that is not a grasp, ``info["contact_impulse"]``), ``success``
    (``success_weight`` once) and ``failure`` (``-failure_weight`` once). Defaults: progress 10,
    distance 0 (0.2 for EvaReach), contact_force 1, torso_velocity 1, collision 5, success 10,
    failure 10. At 5 per N s, moving the robot by striking the station costs more than the
    progress it buys in any task shorter than 57 s (:class:`eva_gym.rewards.RewardWeights`). The goal distance is the task's:
    for the handrail tasks the torso's position error plus 0.3 m per rad of orientation error; for
    EvaReach the free hand's distance to its nearest rail (the nearer one when both start free)
    plus 5 cm until it latches (``eva_gym.tasks.REACH_OPEN_GRIPPER_M``).

    ## Episode end

    - Terminated, success (``info["is_success"]``): handrail tasks: torso within 3 cm and
      0.05 rad of the goal, slower than 0.05 m/s and 0.1 rad/s, at least one hand latched.
      EvaReach: a hand that started free is latched.
    - Terminated, failure (``info["failure"]``): ``"floated_away"``: no hand latched and no
      graspable within an arm's reach of either shoulder; ``"surface_too_close"``: torso CoM
      height above the surface below ``RobotInfo.safety_distance_m`` (Eq. 20); ``"collision"``:
      more than ``RobotInfo.collision_impulse_limit_Ns`` (11.1 N s: NASA's 125 lbf crew kick
      load over 20 ms, robot README) of non-grasp contact impulse within
      ``RobotInfo.collision_window_s`` (20 ms); ``"diverged"``:
      MuJoCo flagged a bad state or the state is non-finite or huge (the observation stays
      finite; no exception).
    - Truncated when the simulated time reaches the scenario's T (the env truncates itself, so a
      ``scenario=`` with another T or another ``frame_skip`` is honoured; ``max_episode_steps`` is
      ``ceil(T / dt)``).

    The grasp latch's ``update`` (wrench readout and slip) runs once per env step: a slip is
    decided at the control rate, over-limit time accumulating ``dt`` per step, so a grip over its
    rating slips on the first step whose accumulated time exceeds ``RobotInfo.grip_slip_time_s``
    (with 20 ms and the default 50 Hz: the second over-limit step; the slip time must stay at
    least one env step for this to mean what robot.xml says).

    ## Info

    ``is_success``, ``failure`` (None or one of the failures), ``grasp_events`` (this step's
    :class:`eva_gym.latch.GraspEvent` s as dicts with keys hand, kind, time, graspable, point_W,
    reason; a refused grasp is reported on the step its command turns > 0), ``latched`` (per
    hand ``{"held", "graspable", "point_W", "s"}``: rail index, -1 for the surface or
    ``NOT_HELD`` = -2; the rail point at the grasp, m; arc length along the rail, m; the same keys
    and types when free, so vector envs can stack them),
    ``wrench_W`` (per hand [f; tau] from the rail on the hand, world frame, N and N m),
    ``torso_position_W``, ``torso_rpy``, ``goal_distance``, ``contact_impulse`` (this step's
    impulse of contact that is not a grasp: any robot geom on a rail, a stanchion or the surface,
    except the grippers of a hand that holds the surface; force norm times the timestep, summed
    over the step's physics steps and contacts, N s), and ``reward_<term>`` per term.

    ## Arguments

    | argument | default | meaning |
    |---|---|---|
    | ``scenario`` | per id | built-in name, YAML path or :class:`Scenario` |
    | ``task`` | ``"pose"`` | ``"pose"`` or ``"reach"`` |
    | ``control_mode`` | ``"hand_target"`` | or ``"joint_torque"`` |
    | ``frame_skip`` | 20 | physics steps (1 ms) per env step |
    | ``tracker`` | ``JointServoTracker()`` (with ``hand_yaw``: ``JointServoTracker(free_hand_tilt="surface")``) | a :class:`HandTracker` (hand_target mode only) |
    | ``hand_yaw`` | False | two more action entries, the hands' relative yaw (hand_target mode, a tracker with ``command_yaw``) |
    | ``progress_weight`` ... ``failure_weight`` | see :class:`RewardWeights` | reward weights (``collision_weight`` per N s) |
    | ``reset_noise_scale`` | 0 (0.15 for reach) | uniform +/- noise on the free arms' joints, rad (0 to 0.5); redrawn until free hands start > 2 capture distances from a rail |
    | ``goal_noise_m`` | 0 | uniform +/- noise on the goal's x and y, m (range 0 to 0.3) |
    | ``goal_yaw_noise_rad`` | 0 | uniform +/- noise on the goal's yaw, rad (range 0 to 0.5) |
    | ``render_mode`` | None | ``"human"``, ``"rgb_array"`` (camera ``track``), ``"depth_array"`` (``head_depth``, depth in m) |
    | ``width``, ``height`` | 480, 360 | image size, px |
    | ``camera_name`` | ``"track"`` | rgb camera; ``None`` uses ``default_camera_config`` |
    | ``default_camera_config`` | :data:`DEFAULT_CAMERA_CONFIG` | free camera settings |

    ## Version history

    - v0: first release. 2026-12-18 (issue 19): RK4 physics, drives with back-EMF, armature 0.1,
      the ``collision`` reward term, failure and ``contact_impulse``; trajectories differ from
      the first release's (which let arm motion alone move the CoM by metres). 2026-12-18
      (issue 21): a hand in ``start.grasping`` starts on its nearest rail point inside its Eq. 13
      box, placed by IK (:mod:`eva_gym.reach`; the built-ins' start states are unchanged: their
      rails run through the nominal grasp sites); a scenario whose goal no hand's box reaches is
      refused (``ScenarioError`` naming ``goal``); bool actions are numbers; ``width``,
      ``height`` and ``camera_name`` are checked at construction; rails and the surface are mocap
      bodies of the scene (the same physics). The task family is ``EvaCrawl-v0``
      (:class:`eva_gym.crawl.EvaCrawlEnv`: a task per reset, the goal and a rail map observed).
      2026-12-21: the optional ``hand_yaw=True`` (off by default: the ids' spaces are unchanged)
      adds the hands' relative-yaw commands as action entries 8 and 9.
    """

    metadata = {"render_modes": list(RENDER_MODES), "render_fps": 50}

    def __init__(
        self,
        scenario: "str | Scenario | None" = None,
        *,
        task: str = "pose",
        control_mode: str = "hand_target",
        frame_skip: int = 20,
        tracker: HandTracker | None = None,
        hand_yaw: bool = False,
        progress_weight: float | None = None,
        distance_weight: float | None = None,
        contact_force_weight: float | None = None,
        torso_velocity_weight: float | None = None,
        grasp_weight: float | None = None,
        collision_weight: float | None = None,
        success_weight: float | None = None,
        failure_weight: float | None = None,
        reset_noise_scale: float | None = None,
        goal_noise_m: float = 0.0,
        goal_yaw_noise_rad: float = 0.0,
        render_mode: str | None = None,
        width: int = 480,
        height: int = 360,
        camera_name: str | None = "track",
        default_camera_config: dict | None = None,
        **unknown: Any,
    ):
        if unknown:
            allowed = sorted(k for k in EvaHandrailEnv.__init__.__code__.co_varnames[1:
                             EvaHandrailEnv.__init__.__code__.co_argcount + EvaHandrailEnv.__init__.__code__.co_kwonlyargcount])
            raise TypeError(f"EvaHandrailEnv: unknown argument(s) {sorted(unknown)}; allowed: {', '.join(allowed)}")
        if task not in TASK_CLASSES:
            raise ValueError(f"task: expected one of {list(TASK_CLASSES)}, got {task!r}")
        if control_mode not in CONTROL_MODES:
            raise ValueError(f"control_mode: expected one of {list(CONTROL_MODES)}, got {control_mode!r}")
        if render_mode is not None and render_mode not in RENDER_MODES:
            raise ValueError(f"render_mode: expected None or one of {list(RENDER_MODES)}, got {render_mode!r}")
        for name, v in (("width", width), ("height", height)):
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or not 1 <= v <= _MAX_IMAGE_PX[name]:
                raise ValueError(f"{name}: expected an integer in [1, {_MAX_IMAGE_PX[name]}] (the offscreen buffer), got {v!r}")
        if camera_name is not None and not isinstance(camera_name, str):
            raise ValueError(f"camera_name: expected a camera name or None, got {camera_name!r}")
        if isinstance(frame_skip, bool) or not isinstance(frame_skip, (int, np.integer)) or frame_skip < 1:
            raise ValueError(f"frame_skip: expected an integer >= 1, got {frame_skip!r}")
        for name, v, hi in (("goal_noise_m", goal_noise_m, 0.3), ("goal_yaw_noise_rad", goal_yaw_noise_rad, 0.5),
                            ("reset_noise_scale", 0.0 if reset_noise_scale is None else reset_noise_scale, 0.5)):
            if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)) or not 0 <= v <= hi:
                raise ValueError(f"{name}: expected a number in [0, {hi}], got {v!r}")
        if not isinstance(hand_yaw, (bool, np.bool_)):
            raise ValueError(f"hand_yaw: expected true or false, got {hand_yaw!r}")
        if hand_yaw and control_mode != "hand_target":
            raise ValueError("hand_yaw: only with control_mode='hand_target' (joint torques command the wrist yaw directly)")
        if hand_yaw and tracker is not None and not callable(getattr(tracker, "command_yaw", None)):
            raise ValueError(f"hand_yaw: the tracker ({type(tracker).__name__}) has no command_yaw(psi_rad); "
                             "use JointServoTracker or add the method")
        if tracker is not None:
            if control_mode != "hand_target":
                raise ValueError("tracker: only used with control_mode='hand_target'")
            if not isinstance(tracker, HandTracker):
                raise TypeError("tracker: expected an object with per_physics_step, reset(model, data, robot) and "
                                "__call__(model, data, p_target_B, latched) (eva_gym.trackers.HandTracker)")

        self.task = TASK_CLASSES[task]()
        self.scenario: Scenario = self._check_task(load_scenario(self.task.default_scenario if scenario is None else scenario))
        self.scene = build_scene(self._scene_scenario(self.scenario))
        cams = [self.scene.model.camera(i).name for i in range(self.scene.model.ncam)]
        if camera_name is not None and camera_name not in cams:
            raise ValueError(f"camera_name: expected None or one of {cams}, got {camera_name!r}")
        self.robot = self.scene.robot
        self.model = new_model(self.scene)  # private: the latch writes eq_data, the tracker gains
        self.data = mujoco.MjData(self.model)
        self.control_mode = control_mode
        self.grasp_action_indices = GRASP_ACTION_INDICES[control_mode]
        """The (left, right) grasp commands' indices in the action (the action table above)."""
        self.frame_skip = int(frame_skip)
        self.dt = self.frame_skip * float(self.model.opt.timestep)
        self.metadata = {**self.metadata, "render_fps": int(round(1.0 / self.dt))}

        # reach: a whole episode of distance cost (<= ~0.03 per step) stays below the failure
        # penalty, or ending the episode on the surface pays better than trying
        defaults = {"distance": 0.2, "grasp": 2.0} if task == "reach" else {}
        given = {"progress": progress_weight, "distance": distance_weight, "contact_force": contact_force_weight,
                 "torso_velocity": torso_velocity_weight, "grasp": grasp_weight, "collision": collision_weight,
                 "success": success_weight,
                 "failure": failure_weight}
        self.reward_weights = RewardWeights(**{**defaults, **{k: v for k, v in given.items() if v is not None}})
        self.reset_noise_scale = float((0.15 if task == "reach" else 0.0) if reset_noise_scale is None else reset_noise_scale)
        self.goal_noise_m = float(goal_noise_m)
        self.goal_yaw_noise_rad = float(goal_yaw_noise_rad)

        m, r = self.model, self.robot
        self._torso = m.body(TORSO_BODY).id
        self._site = [m.site(grasp_site(h)).id for h in HANDS]
        self._arm_act = np.concatenate([r.actuator_ids[h] for h in HANDS])
        self._arm_q = np.concatenate([r.qpos_adr[h] for h in HANDS])
        self._arm_v = np.concatenate([r.dof_adr[h] for h in HANDS])
        self._torque_scale = np.concatenate([r.torque_limit_Nm[h] for h in HANDS])
        self._drives = Drives.of(m, self._arm_act)
        # non-grasp contact: a geom of the robot (every robot geom is in the torso's tree) against
        # the world; a hand's gripper on the surface is a grasp while that hand holds the surface
        self._robot_geom = m.body_rootid[m.geom_bodyid] == m.body(TORSO_BODY).id
        self._hand_geom = [m.geom_bodyid == m.body(hand_body(h)).id for h in HANDS]
        self._surface_geom = m.geom("surface").id
        self._contact_f = np.zeros(6)
        self._strikes: list[tuple[float, float]] = []  # (time, impulse) of physics steps with contact
        self._p_bar = np.stack([r.p_bar_B[h] for h in HANDS])
        self._eps = np.asarray(r.workspace_half_extent_m, dtype=float)
        # contiguous index sets as slices: fancy indexing costs microseconds per call
        self._arm_act_idx = kernels.as_slice(self._arm_act)
        self._arm_q_idx = kernels.as_slice(self._arm_q, "robot model: arm qpos addresses")
        self._arm_v_idx = kernels.as_slice(self._arm_v, "robot model: arm dof addresses")
        self._arm_j0 = [arm_first_joint(m, r, h) for h in HANDS]  # 7 hinges each (the kernels' layout)
        self._site_idx = kernels.as_slice(self._site, "robot model: grasp sites")
        self._scal = np.zeros(6)
        self._views = kernels.DataViews()  # views into self.data (_make_views)
        self._rpy_now = np.zeros(3)
        self._shoulder_body = [m.body(f"{h}_link1").id for h in HANDS]
        self._shoulder_idx = kernels.as_slice(self._shoulder_body, "robot model: shoulder bodies")
        self._reach_m = self._arm_reach_m()

        self.tracker: HandTracker | None = None
        self.hand_yaw = bool(hand_yaw)
        """Whether actions 8 and 9 command the hands' relative yaw (``hand_yaw=True``)."""
        self._psi_cmd = np.zeros(2)
        if control_mode == "hand_target":
            self.tracker = (JointServoTracker(free_hand_tilt="surface" if hand_yaw else "torso")
                            if tracker is None else tracker)
            if not self.tracker.per_physics_step and hasattr(self.tracker, "configure_model"):
                self.tracker.configure_model(m, r)
            self.action_space = spaces.Box(-1.0, 1.0, (10,) if hand_yaw else (8,), np.float32)
        else:
            self.action_space = spaces.Box(-1.0, 1.0, (16,), np.float32)
        if self.tracker is None or self.tracker.per_physics_step:
            self._drives.torque_loop(m)  # torques in data.ctrl, the envelope applied per physics step
        self.observation_space = spaces.Box(-np.inf, np.inf, (OBS_DIM,), np.float64)
        self._action = np.zeros(self.action_space.shape[0])
        self.observation_structure = observation_slices(OBSERVATION_STRUCTURE)
        self._obs_at = kernels.part_offsets(self.observation_structure, kernels.OBSERVE_PARTS)

        self.latch = GraspLatch(m, self.data, self.scenario, r)
        self._load_task(self.scenario)
        self._obs = np.zeros(OBS_DIM)
        self._p_target = self._p_bar.copy()
        self._prev_cmd = np.zeros(2, dtype=bool)
        self.latched = np.zeros(2, dtype=bool)

        self.render_mode = render_mode
        self.width, self.height = int(width), int(height)
        self.camera_name = camera_name
        self.default_camera_config = dict(DEFAULT_CAMERA_CONFIG if default_camera_config is None else default_camera_config)
        self._renderers: dict[str, Any] = {}

    # ------------------------------------------------------------------ read-only accessors
    @property
    def torso_body_id(self) -> int:
        """MuJoCo body id of the torso (its origin is the torso CoM the goal refers to)."""
        return self._torso

    @property
    def grasp_site_ids(self) -> tuple[int, int]:
        """MuJoCo site ids of the (left, right) grasp sites."""
        return tuple(self._site)

    @property
    def arm_actuator_ids(self) -> np.ndarray:
        """Actuator ids of the 14 arm joints, left then right, shoulder to wrist."""
        return self._arm_act.copy()

    @property
    def goal_position_W(self) -> np.ndarray:
        """This episode's goal torso position, world frame, m (after any goal noise)."""
        return self._goal_pos.copy()

    @property
    def goal_quat_wxyz(self) -> np.ndarray:
        """This episode's goal torso orientation as a quaternion (w, x, y, z)."""
        return self._goal_quat.copy()

    # ------------------------------------------------------------------ the task
    def _check_task(self, scenario: Scenario) -> Scenario:
        """A scenario this env can run (raises ScenarioError naming the field otherwise)."""
        if self.task.name == "pose":
            if not scenario.n_graspables:
                raise ScenarioError(f"{scenario.name}: nothing graspable (no handrails, surface not graspable)")
            ok = goal_graspables(scenario, robot_info())
            if not any(ok.values()):  # success needs a hand holding at the goal
                raise ScenarioError(f"{scenario.name}.goal: unreachable: " + goal_unreachable(scenario, robot_info(), ok))
        return scenario

    def _scene_scenario(self, scenario: Scenario) -> Scenario:
        """The scenario whose scene (model) this env compiles: the task's own here; a pool of rails
        placed per reset in :class:`eva_gym.crawl.EvaCrawlEnv`."""
        return scenario

    def _load_task(self, scenario: Scenario) -> None:
        """Everything of the env that follows from the task: T, the reward's sigmas, the
        graspables the latch and the observation query, the goal."""
        self.scenario = scenario
        self._duration = float(scenario.duration)
        self.max_episode_steps = int(math.ceil(scenario.duration / self.dt - 1e-9))
        # as float tuples: the reward's sums run in float arithmetic
        self._sigma_force_t = tuple(float(x) for x in scenario.weights.force)
        self._sigma_velocity_t = tuple(float(x) for x in scenario.weights.torso_velocity)
        self.latch.use(scenario)
        self._setup_graspables()
        self._goal_pos0 = self.robot.torso_position_W(scenario.goal, scenario.surface)
        self._goal_rpy0 = np.asarray(scenario.goal.rpy, dtype=float)
        self._goal_pos = self._goal_pos0.copy()
        self._goal_quat = rpy_to_quat_wxyz(self._goal_rpy0)

    def _start_state(self, options: dict | None) -> None:
        """Put ``self.data`` at the task's start (the scene's ``start`` keyframe here)."""
        if options:
            raise ValueError(f"reset: options {sorted(options)} are not used by this env (EvaCrawl-v0 takes 'scenario')")
        mujoco.mj_resetDataKeyframe(self.model, self.data, self.scene.start_key)

    # ------------------------------------------------------------------ geometry set-up
    def _arm_reach_m(self) -> float:
        """Shoulder-to-grasp-site distance with the arm straight (all joints 0), m: the arm's reach."""
        d = mujoco.MjData(self.model)
        mujoco.mj_kinematics(self.model, d)
        return float(np.linalg.norm(d.site_xpos[self._site[0]] - d.xpos[self._shoulder_body[0]]))

    def _setup_graspables(self) -> None:
        # the latch owns the grasp geometry: the env's per-step queries use its arrays
        self._rails, self._surf, self._surf_graspable = self.latch.rails, self.latch.surf, self.latch.surf_graspable
        self._near_q = np.zeros((2, 3))
        self.rail_dist_m = np.zeros(2)  # each hand's distance to its nearest graspable, m (updated in place)

    def nearest_points_W(self, p_W: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Nearest graspable point (n, 3) and distance (n,) for each row of ``p_W``, world, m.

        The same geometry as :func:`eva_gym.latch.nearest_graspable` (a test checks they agree),
        compiled (:func:`eva_gym.kernels.nearest_points`): the per-step budget is microseconds.
        """
        p = np.ascontiguousarray(p_W, dtype=float).reshape(-1, 3)
        q, dist, ids, arcs = np.empty_like(p), np.empty(len(p)), np.empty(len(p), np.int64), np.empty(len(p))
        kernels.nearest_points(p, self._rails, self._surf, self._surf_graspable, q, dist, ids, arcs)
        return q, dist

    # ------------------------------------------------------------------ gym API
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        m, d, r, rng = self.model, self.data, self.robot, self.np_random
        self.latch.reset()
        self._start_state(options)
        free = [i for i, h in enumerate(HANDS) if h not in self.scenario.start.grasping]
        if self.reset_noise_scale > 0 and free:
            q0 = d.qpos.copy()
            for _ in range(100):
                d.qpos[:] = q0
                for i in free:
                    hand = HANDS[i]
                    adr = r.qpos_adr[hand]
                    d.qpos[adr] += rng.uniform(-self.reset_noise_scale, self.reset_noise_scale, adr.size)
                    d.qpos[adr] = np.clip(d.qpos[adr], r.joint_range_rad[hand][:, 0], r.joint_range_rad[hand][:, 1])
                mujoco.mj_kinematics(m, d)
                # a free hand starts at least two capture distances from any graspable: no free latch
                _, dist = self.nearest_points_W(d.site_xpos[[self._site[i] for i in free]])
                if dist.min() > 2.0 * r.capture_distance_m:
                    break
        self._goal_pos = self._goal_pos0.copy()
        rpy = self._goal_rpy0.copy()
        if self.goal_noise_m > 0:
            self._goal_pos[:2] += rng.uniform(-self.goal_noise_m, self.goal_noise_m, 2)
            self._goal_pos[2] = r.torso_position_W(Pose(tuple(self._goal_pos[:2])), self.scenario.surface)[2]
        if self.goal_yaw_noise_rad > 0:
            rpy[2] += rng.uniform(-self.goal_yaw_noise_rad, self.goal_yaw_noise_rad)
        self._goal_quat = rpy_to_quat_wxyz(rpy)
        mujoco.mj_forward(m, d)
        for hand in self.scenario.start.grasping:
            ev = self.latch.grasp(hand)
            if ev.kind != "grasp":  # build_scene checked the start; this would be a latch bug
                raise RuntimeError(f"start grasp of {hand} refused: {ev.reason}")
        if self.tracker is not None:
            self.tracker.reset(m, d, r)
        d.ctrl[self._arm_act] = d.qpos[self._arm_q] if self._servo else 0.0
        self._p_target = self._p_bar.copy()
        self._prev_cmd = np.array([h in self.scenario.start.grasping for h in HANDS])
        self._warn0 = self._bad_state_warnings()
        self._diverged = False
        self._strikes = []
        self.contact_impulse_Ns = 0.0
        self.window_impulse_Ns = 0.0
        self._observe()
        self.task.reset(self)
        self._goal_distance = self.task.distance(self)
        if self.render_mode == "human":
            self.render()
        return self._obs.copy(), self._info([], None, False, None)

    def set_state(self, qpos, qvel) -> np.ndarray:
        """Set the MuJoCo state (as Gymnasium's MujocoEnv.set_state) and return the observation of it.

        For perturbations and tests between steps: ``qpos`` (model.nq,) and ``qvel`` (model.nv,)
        must be finite; held grasps stay held (their welds act from the next step on).
        """
        m, d = self.model, self.data
        qpos, qvel = np.asarray(qpos, float), np.asarray(qvel, float)
        for name, v, n in (("qpos", qpos, m.nq), ("qvel", qvel, m.nv)):
            if v.shape != (n,):
                raise ValueError(f"set_state: {name} must have shape ({n},), got {v.shape}")
            if not np.isfinite(v).all():
                raise ValueError(f"set_state: {name} has a non-finite value at index {np.flatnonzero(~np.isfinite(v)).tolist()}")
        d.qpos[:] = qpos
        d.qvel[:] = qvel
        mujoco.mj_forward(m, d)
        self._observe()
        self._goal_distance = self.task.distance(self)
        return self._obs.copy()

    @property
    def _servo(self) -> bool:
        return self.tracker is not None and not self.tracker.per_physics_step

    def _check_action(self, action) -> list[float]:
        """The action clipped to [-1, 1] (documented), as floats; a wrong shape or a NaN / inf raises.

        In ``hand_target`` mode this also writes the hands' targets into ``self._p_target``."""
        a = action if isinstance(action, np.ndarray) else np.asarray(action, dtype=np.float64)
        n = self.action_space.shape[0]
        if a.shape != (n,):
            raise ValueError(f"action: expected shape ({n},) for control_mode={self.control_mode!r}, got {a.shape}")
        if a.dtype.kind == "b":  # booleans are numbers: True = 1 (close / hold), False = 0
            a = a.astype(np.float64)
        elif a.dtype.kind not in "fiu":
            raise ValueError(f"action: expected a numeric array, got dtype {a.dtype}")
        out = self._action
        bad = kernels.clip_action(a, out, self._p_bar, self._eps, self._p_target if self.tracker is not None else _NO_TARGET)
        if bad >= 0:
            bad = np.flatnonzero(~np.isfinite(np.asarray(a, dtype=np.float64))).tolist()
            raise ValueError(f"action: non-finite value at index {bad} ({a[bad].tolist()}); every entry must be finite")
        return out.tolist()

    def step(self, action):
        a = self._check_action(action)
        m, d = self.model, self.data
        gl, gr = self.grasp_action_indices
        cmd = (a[gl] > 0.0, a[gr] > 0.0)
        events = self._apply_grasp_commands(cmd)

        self.contact_impulse_Ns = 0.0
        self.window_impulse_Ns = 0.0
        if self.hand_yaw:
            self._psi_cmd[0], self._psi_cmd[1] = HAND_YAW_RANGE_RAD * a[8], HAND_YAW_RANGE_RAD * a[9]
            self.tracker.command_yaw(self._psi_cmd)
        if self.control_mode == "joint_torque":
            tau = np.array(a[:14]) * self._torque_scale
            for _ in range(self.frame_skip):
                d.ctrl[self._arm_act_idx] = self._drives.envelope(tau, d.qvel)
                self._advance(1)
        elif not self.tracker.per_physics_step:
            d.ctrl[self._arm_act_idx] = self.tracker(m, d, self._p_target, self.latched)
            self._advance(self.frame_skip)
        else:
            for _ in range(self.frame_skip):
                tau = self.tracker(m, d, self._p_target, self.latched)
                d.ctrl[self._arm_act_idx] = self._drives.envelope(tau, d.qvel)
                self._advance(1)

        self._diverged = self._check_diverged()
        if not self._diverged:
            events += self.latch.update(self.dt)
        self._observe()

        dist_prev = self._goal_distance
        self._goal_distance = self.task.distance(self)
        failure = self._failure()
        success = failure is None and self.task.is_success(self)
        wrench = self.latch.wrench_W
        terms = reward_terms(self.reward_weights, distance_prev=dist_prev, distance=self._goal_distance,
                             f_contact_W=(wrench["left"][:3], wrench["right"][:3]), sigma_force=self._sigma_force_t,
                             f_grip_N=self.robot.grip_force_limit_N,
                             v_torso_W=d.qvel[0:3], sigma_velocity=self._sigma_velocity_t, dt_s=self.dt,
                             grasp_balance=sum(_GRASP_BALANCE.get(e.kind, 0) for e in events) if events else 0,
                             contact_impulse_Ns=self.contact_impulse_Ns,
                             success=success, failed=failure is not None)
        if self._diverged:  # the step's distance change is meaningless after a blow-up
            terms["progress"] = 0.0
        reward = float(sum(terms.values()))
        terminated = success or failure is not None
        truncated = (not terminated) and d.time >= self._duration - 1e-9
        if self.render_mode == "human":
            self.render()
        return self._obs.copy(), reward, terminated, truncated, self._info(events, failure, success, terms)

    # ------------------------------------------------------------------ pieces of a step
    def _apply_grasp_commands(self, cmd) -> list[GraspEvent]:
        events: list[GraspEvent] = []
        latch = self.latch
        cap = self.robot.capture_distance_m
        for i, hand in enumerate(HANDS):
            if cmd[i]:
                if latch.holds[hand] is None:
                    rising = not self._prev_cmd[i]
                    # Out of capture range the latch would refuse: skip its Python work except on
                    # the rising edge, where the refusal (and its reason) is reported.
                    if rising or self.rail_dist_m[i] <= cap + 0.01:
                        ev = latch.grasp(hand)
                        if ev.kind == "grasp" or rising:
                            events.append(ev)
            elif latch.holds[hand] is not None:
                events.append(latch.release(hand))
            self._prev_cmd[i] = cmd[i]
        self.latched[0] = latch.holds["left"] is not None
        self.latched[1] = latch.holds["right"] is not None
        return events

    def _advance(self, n: int) -> None:
        """``n`` physics steps, adding up each step's non-grasp contact impulse."""
        m, d = self.model, self.data
        for _ in range(n):
            mujoco.mj_step(m, d)
            if d.ncon:
                self._count_contacts()

    def _count_contacts(self) -> None:
        """This physics step's non-grasp contact impulse (N s) into the step's and the window's sums.

        Each contact's force (normal and friction, MuJoCo's ``mj_contactForce``) times the timestep;
        a contact of a hand's gripper with the surface while that hand holds the surface is its grasp.
        """
        m, d, f = self.model, self.data, self._contact_f
        holds = self.latch.holds
        on_surface = [holds[h] is not None and holds[h].graspable == SURFACE_ID for h in HANDS]
        impulse = 0.0
        for i in range(d.ncon):
            g1, g2 = int(d.contact.geom1[i]), int(d.contact.geom2[i])
            if not (self._robot_geom[g1] or self._robot_geom[g2]):
                continue
            if self._surface_geom in (g1, g2):
                g = g2 if g1 == self._surface_geom else g1
                if any(on_surface[k] and self._hand_geom[k][g] for k in range(2)):
                    continue
            mujoco.mj_contactForce(m, d, i, f)
            impulse += math.sqrt(f[0] * f[0] + f[1] * f[1] + f[2] * f[2]) * m.opt.timestep
        if impulse > 0.0:
            self.contact_impulse_Ns += impulse
            # the largest impulse over any window of collision_window_s that ends in this step
            t0 = d.time - self.robot.collision_window_s + 1e-9
            self._strikes = [s for s in self._strikes if s[0] > t0]
            self._strikes.append((d.time, impulse))
            self.window_impulse_Ns = max(self.window_impulse_Ns, sum(s[1] for s in self._strikes))

    def _bad_state_warnings(self) -> int:
        """How often MuJoCo flagged a bad qpos, qvel or qacc (and reset the data) so far."""
        return kernels.bad_state_warnings(self.data.warning.number)

    def _check_diverged(self) -> bool:
        """A blow-up: MuJoCo's own check fired (it resets mjData) or the state is huge / NaN."""
        qvel, qpos_root, warnings = self._views.of(self.data, self._make_views)[1]
        return kernels.diverged(qvel, qpos_root, warnings, self._warn0, _DIVERGED_STATE)

    def _observe(self) -> None:
        m, d, o = self.model, self.data, self._obs
        if self._diverged:
            np.nan_to_num(d.qpos, copy=False, nan=0.0, posinf=0.0, neginf=0.0)
            np.nan_to_num(d.qvel, copy=False, nan=0.0, posinf=0.0, neginf=0.0)
            np.clip(d.qvel, -_DIVERGED_STATE, _DIVERGED_STATE, out=d.qvel)
            np.clip(d.qpos[0:3], -_DIVERGED_STATE, _DIVERGED_STATE, out=d.qpos[0:3])
            mujoco.mj_forward(m, d)
        R, p, xquat, qvel, qpos_arm, qvel_arm, sites, xaxis, xanchor, shoulders = self._views.of(d, self._make_views)[0]
        self.p_torso_W = p  # torso position, world, m (a live view)
        holds = self.latch.holds
        l0, l1 = holds["left"] is not None, holds["right"] is not None
        self.latched[0], self.latched[1] = l0, l1
        t_left = 1.0 - d.time / self._duration
        scal = self._scal
        kernels.observe(o, self._obs_at, p, R, xquat, self._goal_pos, self._goal_quat, qvel, qpos_arm, qvel_arm, sites, xaxis,
                        xanchor, self._arm_j0[0], self._arm_j0[1], self._rails, self._surf, self._surf_graspable,
                        shoulders, l0, l1, t_left if t_left >= 1e-9 else 0.0,  # float time: T reached
                        self._near_q, self.rail_dist_m, scal, self._rpy_now)
        (self.position_error_m, self.angle_error_rad, self.speed_mps, self.angular_speed_radps,
         self._height_m, self._shoulder_dist_m) = scal.tolist()

    def _make_views(self, d) -> tuple:
        """The views :meth:`_observe` and :meth:`_check_diverged` read (``self._views``)."""
        return ((d.xmat[self._torso].reshape(3, 3), d.xpos[self._torso], d.xquat[self._torso], d.qvel,
                 d.qpos[self._arm_q_idx], d.qvel[self._arm_v_idx], d.site_xpos[self._site_idx], d.xaxis, d.xanchor,
                 d.xpos[self._shoulder_idx]),
                (d.qvel, d.qpos[0:3], d.warning.number))

    def _failure(self) -> str | None:
        """From the last :meth:`_observe`: the failure this step ends in, or None."""
        if self._diverged:
            return "diverged"
        if self._height_m < self.robot.safety_distance_m:
            return "surface_too_close"
        if self.window_impulse_Ns > self.robot.collision_impulse_limit_Ns:
            return "collision"
        if not (self.latched[0] or self.latched[1]) and self._shoulder_dist_m > self._reach_m:
            return "floated_away"
        return None

    def _info(self, events, failure, success, terms) -> dict:
        holds = self.latch.holds
        info = {
            "is_success": bool(success),
            "failure": failure,
            "grasp_events": [_event_dict(e) for e in events],
            "latched": {h: ({"held": False, "graspable": NOT_HELD, "point_W": np.zeros(3), "s": 0.0}
                            if holds[h] is None else
                            {"held": True, "graspable": holds[h].graspable, "point_W": holds[h].point_W.copy(),
                             "s": holds[h].s})
                        for h in HANDS},
            "wrench_W": {h: self.latch.wrench_W[h].copy() for h in HANDS},
            "torso_position_W": self.p_torso_W.copy(),
            "torso_rpy": self._rpy_now.copy(),
            "goal_distance": self._goal_distance,
            "contact_impulse": self.contact_impulse_Ns,
        }
        if terms is None:
            info.update(dict.fromkeys(_REWARD_KEYS, 0.0))
        else:
            info.update(zip(_REWARD_KEYS, [terms[k] for k in REWARD_TERMS]))
        return info

    # ------------------------------------------------------------------ rendering
    def render(self):
        if self.render_mode is None:
            gym.logger.warn("render() called without render_mode; pass render_mode= to make()")
            return None
        from gymnasium.envs.mujoco.mujoco_rendering import MujocoRenderer

        mode = self.render_mode
        if mode == "depth_array":
            # mujoco.Renderer gives metric depth (m along the optical axis) of the head range camera
            r = self._renderers.get(mode)
            if r is None:
                r = self._renderers[mode] = mujoco.Renderer(self.model, self.height, self.width)
                r.enable_depth_rendering()
            r.update_scene(self.data, camera="head_depth")
            return r.render().copy()
        if mode not in self._renderers:
            self._renderers[mode] = MujocoRenderer(self.model, self.data, self.default_camera_config, self.width,
                                                   self.height, camera_name=self.camera_name)
        return self._renderers[mode].render(mode)

    def close(self):
        for r in self._renderers.values():
            r.close()
        self._renderers = {}
