"""Low-level hand trackers: what turns a hand target in the torso frame into arm actuator commands.

In ``control_mode="hand_target"`` the agent chooses, per env step, a target for each grasp site in
the torso frame (``p_target_B``, shape (2, 3), rows ``left``, ``right``, m). A *tracker* follows it
at the physics rate. Anything with this shape plugs in (see :class:`HandTracker`)::

    class MyTracker:
        per_physics_step = True          # called before every 1 ms physics step
        def reset(self, model, data, robot): ...
        def __call__(self, model, data, p_target_B, latched):
            return tau_Nm                 # (14,): left arm then right arm, shoulder to wrist

and ``gymnasium.make("EvaHandrail-v0", tracker=MyTracker())``. A tracker that also has
``command_yaw(psi_rad)`` (shape (2,), rad: each hand's relative yaw while it holds alone,
:func:`relative_yaw`) runs in an env made with ``hand_yaw=True``, which calls it every step
before the tracker. ``eva_gym`` never imports the
paper's controllers (``baselines.control``); they implement this protocol.

Two ways to run:

- ``per_physics_step = True``: the env calls the tracker before each physics step and writes the
  returned joint torques (N m, clipped to the actuators' ``ctrlrange``) into ``data.ctrl``; physics
  is then stepped one step at a time from Python (slower, exact for 1 kHz controllers).
- ``per_physics_step = False``: the tracker is called once per env step; what it returns is held
  in ``data.ctrl`` for all ``frame_skip`` physics steps, which MuJoCo runs in one call. A tracker
  may reconfigure the actuators of the env's *private* model copy in :meth:`HandTracker.reset` so
  that MuJoCo closes the loop itself. The default :class:`JointServoTracker` does this.
"""
from __future__ import annotations

from typing import Protocol, runtime_checkable

import math

import mujoco
import numpy as np

from eva_gym import kernels
from eva_gym.robot import TORSO_BODY, RobotInfo, arm_first_joint, grasp_site, hand_body
from eva_gym.scenario import HANDS


def relative_yaw(R_torso: np.ndarray, R_hand: np.ndarray) -> float:
    """A hand's *relative yaw* psi (rad): the twist about z of ``R_torso^T R_hand``, the hand's
    rotation about its gripper axis against the torso (``2 atan2(q_z, q_w)`` of that rotation's
    quaternion). The one definition of the angle that the yaw hold and the ``hand_yaw`` action
    (:class:`eva_gym.env.EvaHandrailEnv`) steer."""
    Rr = np.asarray(R_torso, float).T @ np.asarray(R_hand, float)
    return math.atan2(Rr[1, 0] - Rr[0, 1], Rr[0, 0] + Rr[1, 1])


@runtime_checkable
class HandTracker(Protocol):
    """Maps the robot's state and the two hand targets to the 14 arm actuator commands."""

    per_physics_step: bool
    """True: called before every physics step; False: once per env step (held by MuJoCo)."""

    def reset(self, model: mujoco.MjModel, data: mujoco.MjData, robot: RobotInfo) -> None:
        """Called at every env reset, after the start state and the start grasps are set."""

    def __call__(self, model: mujoco.MjModel, data: mujoco.MjData, p_target_B: np.ndarray,
                 latched: np.ndarray) -> np.ndarray:
        """Arm actuator commands (14,), left then right, for targets ``p_target_B`` (2, 3), m.

        ``latched`` (2,) bool says which hands hold a rail. For a torque tracker the commands are
        joint torques in N m; the env clips them to the actuators' ``ctrlrange``.
        """


FREE_HAND_TILTS = ("torso", "surface")
"""What a free hand's gripper axis is kept parallel to (:class:`JointServoTracker`'s ``free_hand_tilt``)."""


class JointServoTracker:
    """Default tracker: one damped-least-squares IK step per env step, joint PD servos in MuJoCo.

    At :meth:`reset` it turns the arm motors of the env's private model into joint servos,
    ``tau = kp (q_ref - q) - kd qdot``, clamped by the motors' own ``forcerange`` (the torque
    limits of robot.xml), so the 1 kHz loop runs inside ``mj_step``. Once per env step
    :meth:`__call__` computes ``q_ref = q + dq`` with

        dq = J^T (J J^T + lambda^2 I)^-1 e  +  null_gain (I - J^+ J) (q_nominal - q),

    where ``J`` stacks the grasp site's position Jacobian and ``tilt_weight_m`` times the hand's
    angular Jacobian (arm joints, torso frame), and ``e`` the position error (clipped to
    ``max_error_m``) and the tilt error: the gripper axis should stay parallel to the torso's z.
    Two held points alone leave the torso free to pitch about the line between the hands; the tilt
    task holds it. A latched hand cannot move, so its servo pushes the torso instead: that is how
    the robot crawls.

    ``free_hand_tilt="surface"`` turns a *free* hand's gripper axis to the surface
    normal (the world z) instead, a held hand's still to the torso's z: a hand latches with the
    tilt it has, and a held hand then sets the torso's tilt, so with the default ("torso") each
    latch hands the torso's tilt on to the next stance and the tilt random-walks over a crawl
    (the planner's expert measured the torso pitched 0.035 -> 0.059 rad over three grasps on
    a test task, its origin 2-3 cm below and beside the plan with its hands on their targets);
    levelling the free hand resets it at every latch. Measured 2026-12-21 with the hand-yaw
    expert on the 200 ``test`` tasks (StartKick, seed 1000 + k): 183 reached with "torso" (its 17
    failures: 7 drift, 5 missed grasps, 3 collisions, a slip, a surface contact; each of the 17
    reaches the goal with "surface"), 199 with "surface" (results/family/README.md). The env's
    default tracker has it with ``hand_yaw=True``.

    Rotation about the gripper axis (the hand's *relative yaw* ``psi``, the twist about z of
    ``R_torso^T R_hand``) is not steered by default: its row of ``e`` is 0 (the step keeps it, the
    servo does not pull it back). One weld pins a point, so in single support pushing the torso
    through a hand beside its CoM yaws it. The optional *yaw hold* (``hold_yaw_weight_m > 0``)
    steers the held hand's ``psi`` back to its value when single support began (the hand latched
    alone, or the other hand let go): ``e_psi = hold_yaw_weight_m * wrap(psi_hold - psi)``, the
    wrap clipped to ``max_yaw_error_rad``, the angular row about z weighted by ``hold_yaw_weight_m``
    (1.0, the tilt's weight, makes the hold as stiff as the servo allows; with weights near
    ``ik_damping_m`` the damping softens it). The value at single-support entry is held, not the
    nominal pose's: double support may have turned the torso against the hands (the crawls'
    planned yaw), and the nominal value would turn it back. In double support the hold is off
    unless ``hold_yaw_double_support``: the two held points fix the yaw already, and a held yaw
    fights a stance controller that turns the torso between two grips (the expert's success fell
    to 0.00 on both crawls with it).

    The hold is bounded by physics: only the wrist-yaw joint (12 N m) carries a moment about the
    gripper axis, and its servo reaches that torque at ``saturation_rad`` of error, hence the
    ``max_yaw_error_rad`` default. A scripted push through one held hand yaws the torso about 4x
    less with the hold (0.036 vs 0.167 rad with the default yaw_damping_s, 0.044 without; tests/test_env.py). It is off by default: the
    planner's crawls assume point contacts (no moment at a hand), so a planned single-support yaw
    change is what the free rotation gives; held, it became a yaw error at the next latch, taken
    out by two welded hands (slips on multi_rail; on along_rail 19 of 20 seeds ended 3.6 to
    3.9 cm from the goal, the last one missed a grasp). Over the expert benchmark's seeds (1000..1019) its success
    went from 0.85 / 1.00 (along_rail / multi_rail; the expert of that time, before its unloading
    and grip governor) to 0.00 / 0.65 with the hold, and to 0.90 /
    0.95 with the expert re-tuned for it on seeds 0..9: no net gain for a change of the default
    env's dynamics.

    *Commanded yaw* (the env's ``hand_yaw=True`` action, :meth:`command_yaw`): a hand that holds
    a rail while the other does not steers its ``psi`` to the commanded value instead (weight
    ``yaw_command_weight_m``), whatever ``hold_yaw_weight_m`` is; in double support and on a free
    hand the command is ignored. This is how a policy, or the planner's expert, turns the torso in
    single support: the torso's yaw against the held hand is ``-psi`` (the gripper axis parallel
    to the torso's z), so the planned yaw is the command ``relative_yaw(R_planned, R_hand)``.

    Both the hold and the command add ``yaw_damping_s`` times psi's rate (from the last call) to
    the angle error: one held hand carries at most the wrist-yaw torque about its axis, and the
    torso's yaw inertia on that saturated servo overshoots a step by 0.1-0.2 rad without it
    (measured on along_rail's last grasp, 2026-12-21).

    Gains are per joint ``kp = torque_limit / saturation_rad`` and ``kd = damping_s * kp``, so
    every joint saturates at the same angle error. robot.xml integrates with RK4 (explicit): a
    servo stays stable while ``kd h / I`` stays inside RK4's region (about 2.8 on the real axis),
    with ``h`` = 1 ms and ``I`` >= the 0.1 kg m^2 armature: for the 87 N m joints ``damping_s``
    up to about ``3.2 * saturation_rad`` (s, with the angle in rad); the defaults sit at a third.
    """

    per_physics_step = False

    def __init__(self, saturation_rad: float = 0.1, damping_s: float = 0.1, ik_damping_m: float = 0.05,
                 null_gain: float = 0.5, max_error_m: float = 0.25, tilt_weight_m: float = 1.0,
                 hold_yaw_weight_m: float = 0.0, max_yaw_error_rad: float = 0.1,
                 hold_yaw_double_support: bool = False, yaw_command_weight_m: float = 1.0,
                 yaw_damping_s: float = 0.1, free_hand_tilt: str = "torso"):
        for name, v in (("saturation_rad", saturation_rad), ("damping_s", damping_s),
                        ("ik_damping_m", ik_damping_m), ("max_error_m", max_error_m),
                        ("tilt_weight_m", tilt_weight_m), ("max_yaw_error_rad", max_yaw_error_rad)):
            if not np.isfinite(v) or v <= 0:
                raise ValueError(f"JointServoTracker.{name}: must be a finite number > 0, got {v!r}")
        for name, v in (("null_gain", null_gain), ("hold_yaw_weight_m", hold_yaw_weight_m),
                        ("yaw_command_weight_m", yaw_command_weight_m), ("yaw_damping_s", yaw_damping_s)):
            if not np.isfinite(v) or v < 0:
                raise ValueError(f"JointServoTracker.{name}: must be a finite number >= 0, got {v!r}")
        self.saturation_rad = float(saturation_rad)
        self.damping_s = float(damping_s)
        self.ik_damping_m = float(ik_damping_m)
        self.null_gain = float(null_gain)
        self.max_error_m = float(max_error_m)
        self.tilt_weight_m = float(tilt_weight_m)
        self.hold_yaw_weight_m = float(hold_yaw_weight_m)
        self.max_yaw_error_rad = float(max_yaw_error_rad)
        self.hold_yaw_double_support = bool(hold_yaw_double_support)
        self.yaw_command_weight_m = float(yaw_command_weight_m)
        self.yaw_damping_s = float(yaw_damping_s)
        self._yaw_cmd = [math.nan, math.nan]
        self._yaw_commanded = False  # whether either entry of _yaw_cmd is a number
        if free_hand_tilt not in FREE_HAND_TILTS:
            raise ValueError(f"JointServoTracker.free_hand_tilt: expected one of {list(FREE_HAND_TILTS)}, "
                             f"got {free_hand_tilt!r}")
        self.free_hand_tilt = free_hand_tilt
        self._model_id: int | None = None

    def servo_gains(self, robot: RobotInfo) -> tuple[np.ndarray, np.ndarray]:
        """Per joint (14,), left arm then right: ``kp`` (N m/rad) and ``kd`` (N m s/rad) of the servos."""
        kp = np.concatenate([robot.torque_limit_Nm[h] for h in HANDS]) / self.saturation_rad
        return kp, self.damping_s * kp

    def configure_model(self, model: mujoco.MjModel, robot: RobotInfo) -> None:
        """Turn the arm motors of ``model`` (a private copy) into joint PD servos, once."""
        if self._model_id == id(model):
            return
        kp_all, _ = self.servo_gains(robot)
        for i, hand in enumerate(HANDS):
            for k, a in enumerate(robot.actuator_ids[hand]):
                kp = kp_all[7 * i + k]
                model.actuator_gaintype[a] = mujoco.mjtGain.mjGAIN_FIXED
                model.actuator_gainprm[a, :] = 0.0
                model.actuator_gainprm[a, 0] = kp
                model.actuator_biastype[a] = mujoco.mjtBias.mjBIAS_AFFINE
                model.actuator_biasprm[a, :] = 0.0
                model.actuator_biasprm[a, 1] = -kp
                model.actuator_biasprm[a, 2] = -self.damping_s * kp
                # ctrl is now a joint angle: its range is the joint's; forcerange keeps the torque limit
                model.actuator_ctrlrange[a] = robot.joint_range_rad[hand][k]
                model.actuator_ctrllimited[a] = 1
                model.actuator_forcelimited[a] = 1
        self._model_id = id(model)

    def reset(self, model: mujoco.MjModel, data: mujoco.MjData, robot: RobotInfo) -> None:
        self.configure_model(model, robot)
        self.prepare(model, data, robot)

    def prepare(self, model: mujoco.MjModel, data: mujoco.MjData, robot: RobotInfo) -> None:
        """The IK's state for ``model`` without touching its actuators: for a torque tracker that
        computes the same servo law itself (``kp (q_ref - q) - kd qdot``, :meth:`servo_gains`)
        from this tracker's joint references."""
        self._torso = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, TORSO_BODY)
        self._site = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, grasp_site(h)) for h in HANDS]
        self._qadr = np.concatenate([robot.qpos_adr[h] for h in HANDS])
        self._q_nom = np.stack([robot.nominal_q[h] for h in HANDS])
        self._lo = np.concatenate([robot.joint_range_rad[h][:, 0] for h in HANDS])
        self._hi = np.concatenate([robot.joint_range_rad[h][:, 1] for h in HANDS])
        self._hand_body = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, hand_body(h)) for h in HANDS]
        self._j0 = [arm_first_joint(model, robot, h) for h in HANDS]
        self._site_idx = kernels.as_slice(self._site, "robot model: grasp sites")
        self._hand_idx = kernels.as_slice(self._hand_body, "robot model: hand bodies")
        self._e = np.zeros((2, 6))
        self._lam2 = np.eye(6) * self.ik_damping_m ** 2
        self._qsl = kernels.as_slice(self._qadr, "robot model: arm qpos addresses")
        # task weights per row: position 1, tilt and rotation about z tilt_weight_m; the z row of
        # a hand holding its yaw is hold_yaw_weight_m (rewritten only when a hold starts or ends)
        self._w = np.ones((2, 6, 1))
        self._w[:, 3:] = self.tilt_weight_m
        self._e[:, 5] = 0.0
        self._yaw_hold = [0.0, 0.0]  # psi held per hand (valid while _yaw_on)
        self._yaw_on = [False, False]  # whether the hand's yaw is held (or commanded)
        self._psi_prev = [math.nan, math.nan]  # psi and time at the last call while on (the damping's rate)
        self._t_prev = [0.0, 0.0]
        self._yaw_cmd = [math.nan, math.nan]
        self._yaw_commanded = False
        self._views = kernels.DataViews()
        self._level = np.zeros(2)

    def _make_views(self, data) -> tuple:
        return (data.xmat[self._torso].reshape(3, 3), data.site_xpos[self._site_idx], data.xpos[self._torso],
                data.xmat[self._hand_idx], data.xaxis, data.xanchor, data.qpos[self._qsl])

    def __call__(self, model, data, p_target_B, latched):
        """Joint angle references (14,), rad, for the servos configured in :meth:`reset`.

        The arithmetic is :func:`eva_gym.kernels.dls_ik` (compiled); the yaw task's row of ``e``
        is set here first when the yaw hold is on.
        """
        R, sites, p, hand_xmat, xaxis, xanchor, q = self._views.of(data, self._make_views)
        if self.hold_yaw_weight_m > 0.0 or self._yaw_commanded or self._yaw_on[0] or self._yaw_on[1]:
            self._yaw_task(data, R, latched)
        out = np.empty(14)
        lv = self._level
        if self.free_hand_tilt == "surface":
            lv[0] = 0.0 if latched[0] else 1.0
            lv[1] = 0.0 if latched[1] else 1.0
        kernels.dls_ik(self._e, R, sites, p, hand_xmat, xaxis, xanchor, self._j0[0], self._j0[1], self._w,
                       self._lam2, p_target_B, q, self._q_nom, self._lo, self._hi, self.max_error_m,
                       self.tilt_weight_m, self.null_gain, lv, out)
        return out

    def command_yaw(self, psi_rad) -> None:
        """The relative yaw (rad, (2,): left, right) each hand should have while it holds a rail
        alone, from the next call on (NaN: no command for that hand; the env's ``hand_yaw`` action
        sets it every step). Kept until changed; :meth:`reset` clears it."""
        a, b = float(psi_rad[0]), float(psi_rad[1])
        self._yaw_cmd = [a, b]
        self._yaw_commanded = math.isfinite(a) or math.isfinite(b)

    def relative_yaw(self, data) -> np.ndarray:
        """Each hand's rotation about its gripper axis relative to the torso (2,), rad (left, right)."""
        return np.array(self._psi(data, data.xmat[self._torso].reshape(3, 3)))

    def _psi(self, data, R) -> list[float]:
        return [relative_yaw(R, data.xmat[b].reshape(3, 3)) for b in self._hand_body]

    def _yaw_task(self, data, R, latched) -> None:
        """Row 5 of ``e`` and of the task weights: hold (or steer to its command) the relative yaw
        of a hand in single support."""
        l0, l1 = bool(latched[0]), bool(latched[1])
        both = self.hold_yaw_double_support
        cmd = self._yaw_cmd
        single = (l0 and not l1, l1 and not l0)
        on = tuple(single[i] and cmd[i] == cmd[i]
                   or self.hold_yaw_weight_m > 0.0 and bool(latched[i]) and (both or single[i]) for i in range(2))
        if not (on[0] or on[1] or self._yaw_on[0] or self._yaw_on[1]):
            return  # the common case off single support: nothing held, nothing to undo
        psi = self._psi(data, R) if (on[0] or on[1]) else (0.0, 0.0)
        lim, e, t = self.max_yaw_error_rad, self._e, float(data.time)
        for i in range(2):
            if on[i]:
                commanded = single[i] and cmd[i] == cmd[i]
                if not self._yaw_on[i]:  # single support begins: hold the yaw it has now
                    self._yaw_hold[i] = psi[i]
                    self._yaw_on[i] = True
                    self._psi_prev[i] = math.nan
                w = self.yaw_command_weight_m if commanded else self.hold_yaw_weight_m
                self._w[i, 5] = w
                target = cmd[i] if commanded else self._yaw_hold[i]
                d = (target - psi[i] + math.pi) % (2.0 * math.pi) - math.pi
                if self.yaw_damping_s > 0.0 and self._psi_prev[i] == self._psi_prev[i] and t > self._t_prev[i]:
                    rate = ((psi[i] - self._psi_prev[i] + math.pi) % (2.0 * math.pi) - math.pi) / (t - self._t_prev[i])
                    d -= self.yaw_damping_s * rate
                self._psi_prev[i], self._t_prev[i] = psi[i], t
                e[i, 5] = w * (lim if d > lim else (-lim if d < -lim else d))
            elif self._yaw_on[i]:
                self._w[i, 5] = self.tilt_weight_m
                self._yaw_on[i] = False
                e[i, 5] = 0.0


class CartesianImpedanceTracker:
    """A torque tracker run at every physics step: ``tau = J^T (K e - D v)`` per arm, in Python.

    ``e`` is the grasp site's position error and ``v`` its velocity relative to the torso, both
    in the torso frame; a joint damping term keeps the null space quiet. It is the simplest
    example of the :class:`HandTracker` protocol's per-physics-step path (the paper's controllers
    take the same path).
    """

    per_physics_step = True

    def __init__(self, stiffness_N_per_m: float = 1500.0, damping_Ns_per_m: float = 150.0,
                 joint_damping_Nms: float = 2.0):
        self.stiffness_N_per_m = float(stiffness_N_per_m)
        self.damping_Ns_per_m = float(damping_Ns_per_m)
        self.joint_damping_Nms = float(joint_damping_Nms)

    def reset(self, model, data, robot) -> None:
        self._torso = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, TORSO_BODY)
        self._site = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, grasp_site(h)) for h in HANDS]
        self._dadr = [robot.dof_adr[h] for h in HANDS]
        self._jac = np.zeros((3, model.nv))
        self._out = np.zeros(14)

    def __call__(self, model, data, p_target_B, latched):
        """Joint torques (14,), N m."""
        R = data.xmat[self._torso].reshape(3, 3)
        o = data.xpos[self._torso]
        for i in range(2):
            mujoco.mj_jacSite(model, data, self._jac, None, self._site[i])
            J = R.T @ self._jac[:, self._dadr[i]]
            qd = data.qvel[self._dadr[i]]
            e = p_target_B[i] - R.T @ (data.site_xpos[self._site[i]] - o)
            f = self.stiffness_N_per_m * e - self.damping_Ns_per_m * (J @ qd)
            self._out[7 * i : 7 * i + 7] = J.T @ f - self.joint_damping_Nms * qd
        return self._out
