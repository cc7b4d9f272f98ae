"""Low-level hand trackers: what turns a hand target in the torso frame into arm actuator commands.

In ``control_mode="hand_target"`` the agent chooses, per env step, a target for each grasp site in
the torso frame (``p_target_B``, shape (2, 3), rows ``left``, ``right``, m). A *tracker* follows it
at the physics rate. Anything with this shape plugs in (see :class:`HandTracker`)::

    class MyTracker:
        per_physics_step = True          # called before every 1 ms physics step
        def reset(self, model, data, robot): ...
        def __call__(self, model, data, p_target_B, latched):
            return tau_Nm                 # (14,): left arm then right arm, shoulder to wrist

and ``gymnasium.make("EvaHandrail-v0", tracker=MyTracker())``. ``eva_gym`` never imports the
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

try:  # the gufunc behind np.linalg.solve: the same LAPACK call without ~8 us of Python checks
    from numpy.linalg import _umath_linalg as _ulinalg
    _solve = lambda a, b: _ulinalg.solve(a, b, signature="dd->d")  # noqa: E731
except (ImportError, AttributeError):  # pragma: no cover
    _solve = np.linalg.solve

from eva_gym.robot import TORSO_BODY, RobotInfo, grasp_site, hand_body
from eva_gym.scenario import HANDS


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


class JointServoTracker:
    """Default tracker: one damped-least-squares IK step per env step, joint PD servos in MuJoCo.

    At :meth:`reset` it turns the arm motors of the env's private model into joint servos,
    ``tau = kp (q_ref - q) - kd qdot``, clamped by the motors' own ``forcerange`` (the torque
    limits of robot.xml), so the 1 kHz loop runs inside ``mj_step``. Once per env step
    :meth:`__call__` computes ``q_ref = q + dq`` with

        dq = J^T (J J^T + lambda^2 I)^-1 e  +  null_gain (I - J^+ J) (q_nominal - q),

    where ``J`` stacks the grasp site's position Jacobian and ``tilt_weight_m`` times the hand's
    angular Jacobian (arm joints, torso frame), and ``e`` the position error (clipped to
    ``max_error_m``) and the tilt error: the gripper axis should stay parallel to the torso's z
    (rotation about the gripper axis is left free). Two held points alone leave the torso free to
    pitch about the line between the hands; the tilt task holds it. A latched hand cannot move,
    so its servo pushes the torso instead: that is how the robot crawls.

    Gains are per joint ``kp = torque_limit / saturation_rad`` and ``kd = damping_s * kp``, so
    every joint saturates at the same angle error; with implicitfast the damping is integrated
    implicitly and stays stable at 1 ms.
    """

    per_physics_step = False

    def __init__(self, saturation_rad: float = 0.1, damping_s: float = 0.1, ik_damping_m: float = 0.05,
                 null_gain: float = 0.5, max_error_m: float = 0.25, tilt_weight_m: float = 1.0):
        for name, v in (("saturation_rad", saturation_rad), ("damping_s", damping_s),
                        ("ik_damping_m", ik_damping_m), ("max_error_m", max_error_m),
                        ("tilt_weight_m", tilt_weight_m)):
            if not np.isfinite(v) or v <= 0:
                raise ValueError(f"JointServoTracker.{name}: must be a finite number > 0, got {v!r}")
        if not np.isfinite(null_gain) or null_gain < 0:
            raise ValueError(f"JointServoTracker.null_gain: must be a finite number >= 0, got {null_gain!r}")
        self.saturation_rad = float(saturation_rad)
        self.damping_s = float(damping_s)
        self.ik_damping_m = float(ik_damping_m)
        self.null_gain = float(null_gain)
        self.max_error_m = float(max_error_m)
        self.tilt_weight_m = float(tilt_weight_m)
        self._model_id: int | None = None

    def configure_model(self, model: mujoco.MjModel, robot: RobotInfo) -> None:
        """Turn the arm motors of ``model`` (a private copy) into joint PD servos, once."""
        if self._model_id == id(model):
            return
        for hand in HANDS:
            for k, a in enumerate(robot.actuator_ids[hand]):
                kp = robot.torque_limit_Nm[hand][k] / self.saturation_rad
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
        self._torso = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, TORSO_BODY)
        self._site = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, grasp_site(h)) for h in HANDS]
        self._qadr = np.concatenate([robot.qpos_adr[h] for h in HANDS])
        self._q_nom = np.stack([robot.nominal_q[h] for h in HANDS])
        self._lo = np.concatenate([robot.joint_range_rad[h][:, 0] for h in HANDS])
        self._hi = np.concatenate([robot.joint_range_rad[h][:, 1] for h in HANDS])
        self._hand_body = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, hand_body(h)) for h in HANDS]
        self._jac = np.zeros((2, 2, 3, model.nv))  # hand, (position, rotation), world axis, dof
        dadr = [robot.dof_adr[h] for h in HANDS]
        # arm dofs are contiguous in MuJoCo's tree order: slices, not fancy indexing
        self._cols = [slice(int(a[0]), int(a[-1]) + 1) if np.all(np.diff(a) == 1) else a for a in dadr]
        self._e = np.zeros((2, 6))
        self._lam2 = np.eye(6) * self.ik_damping_m ** 2
        self._jac_views = [(self._jac[i, 0], self._jac[i, 1]) for i in range(2)]
        self._Jraw = np.zeros((2, 2, 3, 7))  # the arm columns of _jac, gathered
        self._qsl = _contiguous(self._qadr)
        self._max_e2 = self.max_error_m ** 2

    def __call__(self, model, data, p_target_B, latched):
        """Joint angle references (14,), rad, for the servos configured in :meth:`reset`."""
        R = data.xmat[self._torso].reshape(3, 3)
        e = self._e
        e[:, :3] = p_target_B - (data.site_xpos[self._site] - data.xpos[self._torso]) @ R  # torso frame
        # the clip in float arithmetic: two 3-vectors, numpy's per-call cost dominates
        (a0, a1, a2, *_), (b0, b1, b2, *_) = e.tolist()
        n2 = (a0 * a0 + a1 * a1 + a2 * a2, b0 * b0 + b1 * b1 + b2 * b2)
        if max(n2) > self._max_e2:
            for i in range(2):
                k = self.max_error_m / math.sqrt(max(n2[i], 1e-24))
                if k < 1.0:
                    e[i, :3] *= k
        # tilt task: the gripper axis (hand z) parallel to the torso's z, rotation about it free;
        # two held points alone leave the torso free to pitch about the line between the hands.
        # axis x (0, 0, 1) written out: np.cross costs ~50 us a call.
        axis_B = data.xmat[self._hand_body][:, 2::3] @ R  # rows: R^T (hand z axis in world)
        e[:, 3] = axis_B[:, 1] * self.tilt_weight_m
        e[:, 4] = -axis_B[:, 0] * self.tilt_weight_m
        jac = self._jac
        (jp0, jr0), (jp1, jr1) = self._jac_views
        mujoco.mj_jacSite(model, data, jp0, jr0, self._site[0])
        mujoco.mj_jacSite(model, data, jp1, jr1, self._site[1])
        Jraw = self._Jraw
        Jraw[0] = jac[0, :, :, self._cols[0]]
        Jraw[1] = jac[1, :, :, self._cols[1]]
        J = (R.T @ Jraw).reshape(2, 6, 7)  # (2, 2, 3, 7): hand, (position, rotation), torso axis, joint
        J[:, 3:] *= self.tilt_weight_m
        Jt = J.transpose(0, 2, 1)
        q = data.qpos[self._qsl].reshape(2, 7)
        z = self.null_gain * (self._q_nom - q)
        # dq = J^T A (e - J z) + z, A = (J J^T + lambda^2 I)^-1: the damped step towards e plus the
        # nominal-posture pull z with its task-space part removed (approximately, A being damped)
        y = e - (J @ z[:, :, None])[:, :, 0]
        dq = (Jt @ _solve(J @ Jt + self._lam2, y[:, :, None]))[:, :, 0] + z
        out = (q + dq).ravel()
        np.clip(out, self._lo, self._hi, out=out)
        return out


def _contiguous(idx):
    """``idx`` as a slice when it is a contiguous ascending run (a view, no gather), else itself."""
    idx = np.asarray(idx)
    if idx.size and np.all(np.diff(idx) == 1):
        return slice(int(idx[0]), int(idx[-1]) + 1)
    return idx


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
