"""The robot as MuJoCo compiles it from ``assets/eva_humanoid/robot.xml``: names and constants.

Nothing here restates a mass, a length or a limit: every number is read from the compiled model
(bodies, joints, actuators, the ``nominal`` keyframe and the ``<custom>`` numerics).
"""
from __future__ import annotations

import math

from dataclasses import dataclass
from functools import lru_cache
from importlib import resources
from pathlib import Path

import mujoco
import numpy as np

from eva_gym.scenario import HANDS, Pose, Surface


def robot_xml_path() -> Path:
    """Absolute path of the one robot description (shipped inside the package as data)."""
    p = resources.files("eva_gym") / "assets" / "eva_humanoid" / "robot.xml"
    path = Path(str(p))
    if not path.exists():  # editable checkout: assets/ beside the package
        path = Path(__file__).resolve().parent.parent / "assets" / "eva_humanoid" / "robot.xml"
    return path


TORSO_BODY = "torso"
ROOT_JOINT = "root"


def hand_body(hand: str) -> str:
    return f"{hand}_link7"


def grasp_site(hand: str) -> str:
    return f"{hand}_grasp_site"


def _numeric(m: mujoco.MjModel, name: str) -> np.ndarray:
    i = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_NUMERIC, name)
    if i < 0:
        raise KeyError(f"robot.xml has no <numeric name={name!r}>")
    adr, size = m.numeric_adr[i], m.numeric_size[i]
    return np.array(m.numeric_data[adr : adr + size], dtype=float)


@dataclass(frozen=True)
class RobotInfo:
    """Constants of the robot, read once from a compiled model that includes robot.xml."""

    total_mass_kg: float
    joint_names: dict[str, tuple[str, ...]]
    """Per hand, its 7 arm joints from shoulder to wrist."""
    qpos_adr: dict[str, np.ndarray]
    dof_adr: dict[str, np.ndarray]
    actuator_ids: dict[str, np.ndarray]
    torque_limit_Nm: dict[str, np.ndarray]
    joint_range_rad: dict[str, np.ndarray]
    nominal_q: dict[str, np.ndarray]
    """Per hand, joint angles of keyframe ``nominal``, rad."""
    p_bar_B: dict[str, np.ndarray]
    """Eq. 13 box centre: grasp site in the torso frame at the nominal configuration, m."""
    workspace_half_extent_m: np.ndarray
    """Eq. 13 epsilon per torso axis, m."""
    com_offset_B: np.ndarray
    """System CoM minus torso origin at the nominal configuration, torso frame, m."""
    inertia_nominal_B: np.ndarray
    """Eq. 6's M_I: whole-robot rotational inertia about the system CoM, nominal pose, torso axes."""
    safety_distance_m: float
    capture_distance_m: float
    capture_speed_mps: float
    grip_force_limit_N: float
    grip_torque_limit_Nm: float
    grip_slip_time_s: float
    collision_impulse_limit_Ns: float
    """Non-grasp contact impulse within ``collision_window_s`` that is a collision failure, N s."""
    collision_window_s: float
    torso_half_extent_B: np.ndarray
    """Half sizes of the torso's box (geom ``torso_geom``, centred on the torso origin), torso axes, m:
    its lower face is ``torso_half_extent_B[2]`` below the origin (what must clear a rail under it)."""

    @staticmethod
    def from_model(m: mujoco.MjModel) -> "RobotInfo":
        joint_names, qadr, dadr, act, tq, rng, q0 = {}, {}, {}, {}, {}, {}, {}
        key = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_KEY, "nominal")
        if key < 0:
            raise KeyError("robot.xml has no keyframe 'nominal'")
        key_qpos = m.key_qpos[key]
        for hand in HANDS:
            ids = [j for j in range(m.njnt) if (m.joint(j).name or "").startswith(f"{hand}_")]
            joint_names[hand] = tuple(m.joint(j).name for j in ids)
            qadr[hand] = np.array([m.jnt_qposadr[j] for j in ids])
            dadr[hand] = np.array([m.jnt_dofadr[j] for j in ids])
            act[hand] = np.array([mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, n) for n in joint_names[hand]])
            if np.any(act[hand] < 0):
                raise KeyError(f"every {hand} joint needs an actuator named as the joint")
            tq[hand] = m.actuator_forcerange[act[hand], 1].copy()
            rng[hand] = m.jnt_range[ids].copy()
            q0[hand] = key_qpos[qadr[hand]].copy()

        # Nominal pose with the torso at the origin, identity orientation: read p_bar and M_I.
        d = mujoco.MjData(m)
        d.qpos[:] = m.qpos0
        torso_q = m.jnt_qposadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, ROOT_JOINT)]
        d.qpos[torso_q : torso_q + 7] = [0, 0, 0, 1, 0, 0, 0]
        for hand in HANDS:
            d.qpos[qadr[hand]] = q0[hand]
        mujoco.mj_forward(m, d)
        torso = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, TORSO_BODY)
        p_bar = {h: d.site_xpos[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, grasp_site(h))].copy() for h in HANDS}
        mass = float(m.body_subtreemass[torso])
        com = d.subtree_com[torso].copy()
        inertia = np.zeros((3, 3))
        for b in range(m.nbody):
            if b != torso and m.body_rootid[b] != torso:
                continue
            R = d.ximat[b].reshape(3, 3)
            Ib = R @ np.diag(m.body_inertia[b]) @ R.T
            r = d.xipos[b] - com
            inertia += Ib + m.body_mass[b] * (r @ r * np.eye(3) - np.outer(r, r))
        return RobotInfo(
            total_mass_kg=mass,
            joint_names=joint_names,
            qpos_adr=qadr,
            dof_adr=dadr,
            actuator_ids=act,
            torque_limit_Nm=tq,
            joint_range_rad=rng,
            nominal_q=q0,
            p_bar_B=p_bar,
            workspace_half_extent_m=_numeric(m, "workspace_half_extent"),
            com_offset_B=com,
            inertia_nominal_B=inertia,
            safety_distance_m=float(_numeric(m, "safety_distance")[0]),
            capture_distance_m=float(_numeric(m, "grasp_capture_distance")[0]),
            capture_speed_mps=float(_numeric(m, "grasp_capture_speed")[0]),
            grip_force_limit_N=float(_numeric(m, "grip_force_limit")[0]),
            grip_torque_limit_Nm=float(_numeric(m, "grip_torque_limit")[0]),
            grip_slip_time_s=float(_numeric(m, "grip_slip_time")[0]),
            collision_impulse_limit_Ns=float(_numeric(m, "collision_impulse_limit")[0]),
            collision_window_s=float(_numeric(m, "collision_window")[0]),
            torso_half_extent_B=m.geom_size[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "torso_geom")].copy(),
        )

    # ------------------------------------------------------------------ derived geometry
    @property
    def nominal_hand_drop_m(self) -> float:
        """How far the grasp sites sit below the torso origin at the nominal pose, m."""
        return float(-np.mean([self.p_bar_B[h][2] for h in HANDS]))

    def nominal_torso_z(self, surface: Surface, x: float, y: float) -> float:
        """Torso height that puts the nominal grasp sites at Eq. 15's grasp height, m."""
        return float(surface.height_at(x, y) + surface.standoff + self.nominal_hand_drop_m)

    def torso_position_W(self, pose: Pose, surface: Surface) -> np.ndarray:
        """A scenario pose's torso position in the world frame, z filled in when omitted, m."""
        x, y = pose.xy
        z = pose.z if pose.z is not None else self.nominal_torso_z(surface, x, y)
        return np.array([x, y, z])

    def com_position_W(self, pose: Pose, surface: Surface) -> np.ndarray:
        """The system CoM (Eq. 6's r) at a scenario pose with the arms nominal: torso origin plus
        R(rpy) times :attr:`com_offset_B`, world, m."""
        return self.torso_position_W(pose, surface) + rpy_to_matrix(pose.rpy) @ self.com_offset_B


def robot_model() -> mujoco.MjModel:
    """A new MjModel of robot.xml alone, as shipped (its integrator, timestep and drives)."""
    return mujoco.MjModel.from_xml_path(str(robot_xml_path()))


@lru_cache(maxsize=1)
def robot_info() -> RobotInfo:
    """RobotInfo of robot.xml alone (cached; the scene's RobotInfo is identical)."""
    return RobotInfo.from_model(robot_model())


@dataclass(frozen=True)
class Drives:
    """robot.xml's arm drives (in the order of ``ids``): their torque-speed envelope and the torque interface.

    robot.xml models each drive as a current-limited DC drive commanded in stall torque:
    ``force = ctrl - kv qdot`` clamped to the torque limit ``forcerange``, ``ctrl`` within
    ``ctrlrange`` (the stall torque, above the limit), so the model alone keeps every joint under
    its no-load speed ``stall / kv``. A controller that commands joint torques (the env's
    ``joint_torque`` mode, a per-physics-step tracker, the paper's controllers) runs the drives
    with a current loop instead: :meth:`torque_loop` turns the drives of a (private) model into
    torque sources and :meth:`envelope` gives, at each physics step, the torque the drive can
    deliver at the joint's speed: ``tau`` clipped to the limit and to ``stall - kv |qdot|`` in the
    direction of motion (the envelope of the model's own drives, without the lag a back-EMF
    compensation in ``ctrl`` would have). Read the drives (:meth:`of`) before :meth:`torque_loop`
    changes a model: afterwards its actuators carry no back-EMF to read.
    """

    ids: np.ndarray
    """Actuator ids."""
    dof: np.ndarray
    """Velocity address of each actuator's joint."""
    back_emf_Nms: np.ndarray
    """kv, N m s/rad."""
    limit_Nm: np.ndarray
    """Torque limit (``forcerange``), N m."""
    stall_Nm: np.ndarray
    """Stall torque of the voltage limit (``ctrlrange``), N m."""

    @staticmethod
    def of(m: mujoco.MjModel, ids=None) -> "Drives":
        ids = np.arange(m.nu) if ids is None else np.asarray(ids, dtype=int)
        if np.any(m.actuator_trntype[ids] != mujoco.mjtTrn.mjTRN_JOINT):
            raise ValueError("Drives: every actuator must drive a joint")
        affine = m.actuator_biastype[ids] == mujoco.mjtBias.mjBIAS_AFFINE
        return Drives(ids.copy(), m.jnt_dofadr[m.actuator_trnid[ids, 0]].copy(),
                      np.where(affine, -m.actuator_biasprm[ids, 2], 0.0), m.actuator_forcerange[ids, 1].copy(),
                      m.actuator_ctrlrange[ids, 1].copy())

    @property
    def noload_speed_radps(self) -> np.ndarray:
        return self.stall_Nm / np.maximum(self.back_emf_Nms, 1e-300)

    def torque_loop(self, m: mujoco.MjModel) -> None:
        """Make these drives of ``m`` torque sources: ``data.ctrl`` is then the joint torque, N m."""
        m.actuator_biastype[self.ids] = mujoco.mjtBias.mjBIAS_NONE
        m.actuator_biasprm[self.ids] = 0.0
        m.actuator_ctrlrange[self.ids, 0] = -self.limit_Nm
        m.actuator_ctrlrange[self.ids, 1] = self.limit_Nm

    def envelope(self, tau_Nm: np.ndarray, qvel: np.ndarray) -> np.ndarray:
        """The joint torques (N m) the drives deliver for ``tau_Nm`` at the model's velocities ``qvel`` (nv,)."""
        w = self.back_emf_Nms * qvel[self.dof]
        return np.minimum(np.maximum(tau_Nm, np.maximum(-self.limit_Nm, -self.stall_Nm - w)),
                          np.minimum(self.limit_Nm, self.stall_Nm - w))


def rpy_to_matrix(rpy) -> np.ndarray:
    """R = Rz(yaw) Ry(pitch) Rx(roll) (paper Eq. 3), rpy in rad."""
    r, p, y = rpy
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    Rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    Ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    Rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    return Rz @ Ry @ Rx


def rpy_to_quat_wxyz(rpy) -> np.ndarray:
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, rpy_to_matrix(rpy).ravel())
    return q


def quat_wxyz_to_rpy(q) -> np.ndarray:
    """Roll, pitch, yaw (rad, :func:`matrix_to_rpy`) of a quaternion (w, x, y, z)."""
    R = np.zeros(9)
    mujoco.mju_quat2Mat(R, np.asarray(q, dtype=float))
    return matrix_to_rpy(R)


def wrap_angle(a: float) -> float:
    """An angle in [-pi, pi), rad."""
    return float((a + math.pi) % (2 * math.pi) - math.pi)


def min_jerk(t, T):
    """Min-jerk blend s^3 (10 - 15 s + 6 s^2), s = t / T clipped to [0, 1], and its first two
    time derivatives (1/s, 1/s^2): the planner's seed from start to goal, the expert's replan
    blend. t in s (float or array), T in s."""
    s = np.clip(t / T, 0.0, 1.0)
    return (10 * s ** 3 - 15 * s ** 4 + 6 * s ** 5,
            (30 * s ** 2 - 60 * s ** 3 + 30 * s ** 4) / T,
            (60 * s - 180 * s ** 2 + 120 * s ** 3) / T ** 2)


def matrix_to_rpy(R) -> np.ndarray:
    """Inverse of :func:`rpy_to_matrix` (pitch in [-pi/2, pi/2]), rad."""
    R = np.asarray(R).reshape(3, 3)
    pitch = np.arcsin(np.clip(-R[2, 0], -1.0, 1.0))
    roll = np.arctan2(R[2, 1], R[2, 2])
    yaw = np.arctan2(R[1, 0], R[0, 0])
    return np.array([roll, pitch, yaw])


def arm_first_joint(model: mujoco.MjModel, robot: RobotInfo, hand: str) -> int:
    """Joint id of ``hand``'s shoulder joint, after checking what the compiled kernels assume:
    the arm is 7 hinge joints with contiguous ids and contiguous dofs (MuJoCo's tree order)."""
    dofs = np.asarray(robot.dof_adr[hand])
    joints = model.dof_jntid[dofs]
    if not (np.array_equal(dofs, np.arange(dofs[0], dofs[0] + 7)) and np.array_equal(joints, np.arange(joints[0], joints[0] + 7))
            and np.all(model.jnt_type[joints] == mujoco.mjtJoint.mjJNT_HINGE)):
        raise ValueError(f"robot model: the {hand} arm must be 7 hinge joints with contiguous ids and dofs, "
                         f"got dofs {dofs.tolist()}, joints {joints.tolist()}, types {model.jnt_type[joints].tolist()}")
    return int(joints[0])
