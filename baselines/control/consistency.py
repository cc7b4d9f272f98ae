"""Dynamic consistency of the planner's model (paper Sec. V.A.1, Fig. 4 a).

    python -m baselines.control.consistency [--out results/controllers/consistency] [--plan FILE.npz]

The planner (Eq. 6) treats the robot as one rigid body of mass m and constant inertia M_I about
its CoM r: m r_ddot = sum f_i, and Euler's equation with M_I. Here the same motion is put through
the full free-floating dynamics (Eq. 5) of the two-arm robot, and the torso accelerations of the
two models are compared.

Method (our choices, the paper does not spell them out)
-------------------------------------------------------
1. Sample the plan (the ``consistency`` scenario solved in process, :func:`solve_plan`, or a saved
   one, ``--plan``, :func:`read_plan`) at ``rate_hz``
   (1 kHz): r, v, Euler angles and rates, L, hand points p_i and forces f_i (world).
2. Planned torso pose: the planner's r is the system CoM at the nominal arm pose, a point fixed in
   the torso (``RobotInfo.com_offset_B`` from the torso origin O, as the planner's Eq. 13 box uses
   it), so O = r - R com_offset_B, R = Rz Ry Rx(theta). omega_W from the Euler rates (Eq. 3), and
   v_O = v - omega x R com_offset_B.
3. Inverse kinematics per arm and sample: the grasp site at R^T (p_i - O) in the torso frame and
   the grasp site's orientation in the torso frame held at its nominal-keyframe value (a held
   rail keeps the gripper's attitude; the plan says nothing about it). The 7th degree of freedom
   is fixed by taking, of all exact solutions, the one nearest to the nominal joint angles
   (first-order condition (I - J^+ J)(q - q_nom) = 0, solved to 1e-11): q(t) is then a smooth
   function of the targets, and can be differentiated. Gauss-Newton steps, warm-started from the
   previous sample, starting at keyframe ``nominal``.
4. q_dot, q_ddot by central differences at the sampling step (second-order one-sided at the ends).
5. Full dynamics: the base rows of Eq. 5,
   M_rr a_b + M_ra q_ddot + c_r = sum_i J_b,i^T f_i, solved for a_b = [a_O; omega_dot] at the
   state (O, R, v_O, omega, q, q_dot), f_i applied at the grasp sites (point forces, the
   planner's contact model). The arm rows then give the joint torques that produce q_ddot.
6. Compared: the acceleration of the torso point P = O + R com_offset_B (what the planner calls
   the CoM; exactly sum f / m in the planner) and the torso's angular acceleration (planner:
   omega_dot = R M_I^-1 R^T (L_dot - omega x L), L_dot = sum (p_i - r) x f_i).
   The full model's *system* CoM always accelerates at sum f / m (Newton), which is checked.
   The difference is split into the three terms of a_b: forces through M_rr^-1 at the actual arm
   pose, the arms' reaction -M_rr^-1 M_ra q_ddot, and the velocity terms -M_rr^-1 c_r (with
   omega x (omega x rho) of the point P).
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pinocchio as pin

from baselines.control.dynamics import FreeFloatingDynamics
from baselines.planner.trajectory import Plan
from eva_gym.pin_model import build_pinocchio_model, q_mj_to_pin, v_mj_to_pin
from eva_gym.robot import RobotInfo, grasp_site, matrix_to_rpy, robot_info, rpy_to_matrix, rpy_to_quat_wxyz
from eva_gym.scenario import HANDS

SCENARIO = "consistency"
SOLVED_HERE = f"solved in process (baselines.planner.plan_scenario({SCENARIO!r}))"
"""Where the study's plan comes from by default (results/ is an output, never read back as a plan)."""
AXES = ("x", "y", "z")


def solve_plan() -> Plan:
    """The ``consistency`` scenario's plan, solved now (RuntimeError when the planner fails)."""
    from baselines.planner.solve import plan_scenario

    res = plan_scenario(SCENARIO)
    if not res.success:
        raise RuntimeError(f"planner failed on {SCENARIO}: {res.reason}")
    return res.plan


def read_plan(path: str | Path) -> Plan:
    """A saved ``consistency`` plan (npz + json, :meth:`Plan.save`), with a clear error when it is missing."""
    path = Path(path)
    if not path.with_suffix(".npz").exists() or not path.with_suffix(".json").exists():
        raise FileNotFoundError(f"plan: {path.with_suffix('.npz')} (+ .json) not found; "
                                f"solve it first with `python -m baselines.plan {SCENARIO}`")
    plan = Plan.load(path)
    if plan.scenario.name != SCENARIO:
        raise ValueError(f"plan: expected scenario {SCENARIO!r}, got {plan.scenario.name!r} from {path}")
    return plan


def euler_rate_matrix(rpy: np.ndarray) -> np.ndarray:
    """E with omega_W = E(rpy) rpy_dot for R = Rz Ry Rx (Eq. 3), rad/s per rad/s."""
    _, p, y = rpy
    cp, sp, cy, sy = np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    return np.array([[cy * cp, -sy, 0.0], [sy * cp, cy, 0.0], [-sp, 0.0, 1.0]])


# ----------------------------------------------------------------------------- inverse kinematics
@dataclass
class IKParams:
    """Gauss-Newton IK tolerances: position m, orientation rad, null-space optimality rad."""

    tol_pos_m: float = 1e-12
    tol_rot_rad: float = 1e-12
    tol_null_rad: float = 1e-11
    max_iter: int = 100


class TorsoFrameIK:
    """Per-arm IK of the grasp site in the torso frame (torso at the identity; arm joints only)."""

    def __init__(self, robot: RobotInfo | None = None, params: IKParams | None = None) -> None:
        self.robot = robot_info() if robot is None else robot
        self.params = params or IKParams()
        self.model = build_pinocchio_model()
        self.data = self.model.createData()
        m = self.model
        self.frame = {h: m.getFrameId(grasp_site(h)) for h in HANDS}
        self.idx_q = {h: np.array([m.joints[m.getJointId(n)].idx_q for n in self.robot.joint_names[h]]) for h in HANDS}
        self.idx_v = {h: np.array([m.joints[m.getJointId(n)].idx_v for n in self.robot.joint_names[h]]) for h in HANDS}
        self.q = pin.neutral(m)
        for h in HANDS:
            self.q[self.idx_q[h]] = self.robot.nominal_q[h]
        self.R_nominal_B = {}
        pin.framesForwardKinematics(m, self.data, self.q)
        for h in HANDS:
            self.R_nominal_B[h] = self.data.oMf[self.frame[h]].rotation.copy()

    def site_pose_B(self, hand: str, q_arm: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(position m, rotation) of the grasp site in the torso frame for these 7 joint angles."""
        self.q[self.idx_q[hand]] = q_arm
        pin.framesForwardKinematics(self.model, self.data, self.q)
        M = self.data.oMf[self.frame[hand]]
        return M.translation.copy(), M.rotation.copy()

    def solve(self, hand: str, p_B: np.ndarray, q_start: np.ndarray,
              R_B: np.ndarray | None = None) -> tuple[np.ndarray, float, float, int]:
        """Joint angles (rad) putting the site at p_B (m) with rotation R_B (default nominal), nearest
        to the nominal angles; returns (q, position residual m, rotation residual rad, iterations)."""
        m, d, prm = self.model, self.data, self.params
        R_B = self.R_nominal_B[hand] if R_B is None else R_B
        q_nom = self.robot.nominal_q[hand]
        iq, iv, f = self.idx_q[hand], self.idx_v[hand], self.frame[hand]
        q = np.array(q_start, dtype=float)
        for it in range(1, prm.max_iter + 1):
            self.q[iq] = q
            pin.computeJointJacobians(m, d, self.q)
            pin.updateFramePlacements(m, d)
            M = d.oMf[f]
            e = np.concatenate([p_B - M.translation, pin.log3(R_B @ M.rotation.T)])
            J = pin.getFrameJacobian(m, d, f, pin.LOCAL_WORLD_ALIGNED)[:, iv]
            Jp = np.linalg.pinv(J, rcond=1e-10)
            null = (np.eye(7) - Jp @ J) @ (q_nom - q)
            ep, er, en = np.linalg.norm(e[:3]), np.linalg.norm(e[3:]), np.linalg.norm(null)
            if ep < prm.tol_pos_m and er < prm.tol_rot_rad and en < prm.tol_null_rad:
                return q, float(ep), float(er), it
            q = q + Jp @ e + null
        raise RuntimeError(f"IK for the {hand} hand did not converge in {prm.max_iter} iterations: "
                           f"position residual {ep:.3g} m, rotation {er:.3g} rad, null-space {en:.3g} rad "
                           f"(target {p_B} m in the torso frame)")


# ----------------------------------------------------------------------------- the study
@dataclass
class ConsistencyResult:
    """Planner (Eq. 6) vs full dynamics (Eq. 5) along the plan. Arrays (n, ...) at the samples t_s."""

    t_s: np.ndarray
    contact: dict
    """Per hand (n,) bool: the planned grasp is held."""
    a_plan_W: np.ndarray
    """Planner's CoM acceleration sum f / m, m/s^2."""
    a_full_W: np.ndarray
    """Full dynamics: acceleration of the torso point P the planner calls the CoM, m/s^2."""
    a_com_full_W: np.ndarray
    """Full dynamics: acceleration of the actual system CoM (Newton: equals sum f / m), m/s^2."""
    alpha_plan_W: np.ndarray
    """Planner's torso angular acceleration (Euler's equation, constant M_I), rad/s^2."""
    alpha_full_W: np.ndarray
    """Full dynamics: torso angular acceleration, rad/s^2."""
    parts_W: dict
    """Linear a_full split: 'forces', 'arm_reaction', 'velocity' (sum = a_full_W), m/s^2."""
    q_arm: np.ndarray
    dq_arm: np.ndarray
    ddq_arm: np.ndarray
    tau_arm_Nm: np.ndarray
    """Joint torques that produce ddq_arm with the planned forces on the hands (Eq. 5 arm rows), N m."""
    ik_residual_m: np.ndarray
    """(n, 2) per hand grasp-site position residual of the IK, m."""
    ik_rotation_residual_rad: np.ndarray
    com_shift_B: np.ndarray
    """(n, 3) actual system CoM minus P, torso frame, m (the planner takes it as zero)."""
    omega_mismatch_radps: float
    """max |omega from the Euler-angle rates - omega from L and M_I| (the plan's own consistency)."""
    info: dict = field(default_factory=dict)

    def rms(self) -> dict:
        """RMS per axis of planner, full and their difference (linear m/s^2, angular rad/s^2)."""
        def r(x):
            return np.sqrt(np.mean(np.asarray(x) ** 2, axis=0))
        out = {}
        for key, plan, full in (("linear", self.a_plan_W, self.a_full_W), ("angular", self.alpha_plan_W, self.alpha_full_W)):
            dp, df, dd = r(plan), r(full), r(full - plan)
            out[key] = {
                "rms_planner": dict(zip(AXES, dp.tolist())),
                "rms_full": dict(zip(AXES, df.tolist())),
                "rms_difference": dict(zip(AXES, dd.tolist())),
                "relative_difference": {a: (float(x / y) if y > 0 else float("nan")) for a, x, y in zip(AXES, dd, dp)},
                "rms_difference_norm": float(np.sqrt(np.mean(np.sum((full - plan) ** 2, axis=1)))),
                "rms_planner_norm": float(np.sqrt(np.mean(np.sum(plan ** 2, axis=1)))),
                "max_difference_norm": float(np.max(np.linalg.norm(full - plan, axis=1))),
            }
        diff = self.a_full_W - self.a_plan_W
        swing = ~(self.contact["left"] & self.contact["right"])
        out["linear_by_phase"] = {
            name: {"fraction_of_time": float(sel.mean()),
                   "rms_difference_norm": float(np.sqrt(np.mean(np.sum(diff[sel] ** 2, axis=1)))) if sel.any() else 0.0,
                   "rms_planner_norm": float(np.sqrt(np.mean(np.sum(self.a_plan_W[sel] ** 2, axis=1)))) if sel.any() else 0.0}
            for name, sel in (("double_support", ~swing), ("one_hand_swinging", swing))}
        # Steps between neighbouring samples: the plan's hand paths are C1 at lift-off/touch-down.
        out["largest_sample_to_sample_step_mps2"] = float(np.max(np.linalg.norm(np.diff(diff, axis=0), axis=1)))
        dforce = self.parts_W["forces"] - self.a_plan_W
        out["linear_difference_parts"] = {
            "forces_at_actual_inertia": dict(zip(AXES, r(dforce).tolist())),
            "arm_reaction": dict(zip(AXES, r(self.parts_W["arm_reaction"]).tolist())),
            "velocity_terms": dict(zip(AXES, r(self.parts_W["velocity"]).tolist())),
            "total": dict(zip(AXES, r(diff).tolist())),
        }
        return out


def _central(x: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """First and second derivative along axis 0 by central differences (one-sided 2nd order at ends)."""
    d1 = np.empty_like(x)
    d2 = np.empty_like(x)
    d1[1:-1] = (x[2:] - x[:-2]) / (2 * dt)
    d1[0] = (-3 * x[0] + 4 * x[1] - x[2]) / (2 * dt)
    d1[-1] = (3 * x[-1] - 4 * x[-2] + x[-3]) / (2 * dt)
    d2[1:-1] = (x[2:] - 2 * x[1:-1] + x[:-2]) / dt ** 2
    d2[0] = (2 * x[0] - 5 * x[1] + 4 * x[2] - x[3]) / dt ** 2
    d2[-1] = (2 * x[-1] - 5 * x[-2] + 4 * x[-3] - x[-4]) / dt ** 2
    return d1, d2


def planned_torso(S: dict, robot: RobotInfo) -> dict:
    """Torso pose and twist the plan implies: R, O = r - R c, v_O, omega_W (Euler rates), and the
    planner's own omega (from L and M_I) and angular acceleration (Euler's equation)."""
    n = len(S["t"])
    Minv = np.linalg.inv(robot.inertia_nominal_B)
    c_B = robot.com_offset_B
    R = np.stack([rpy_to_matrix(x) for x in S["rpy"]])
    rho = R @ c_B
    omega = np.stack([euler_rate_matrix(S["rpy"][i]) @ S["rpy_rate"][i] for i in range(n)])
    L = S["L"]
    omega_L = np.einsum("nij,jk,nlk,nl->ni", R, Minv, R, L)
    L_dot = sum(np.cross(S[f"p_{h}"] - S["r"], S[f"f_{h}"]) for h in HANDS)
    alpha = np.einsum("nij,jk,nlk,nl->ni", R, Minv, R, L_dot - np.cross(omega_L, L))
    return {"R": R, "o_W": S["r"] - rho, "v_O_W": S["v"] - np.cross(omega, rho), "omega_W": omega,
            "omega_L_W": omega_L, "alpha_plan_W": alpha, "rho_W": rho}


def arm_trajectory(S: dict, torso: dict, ik: TorsoFrameIK, q_start: np.ndarray | None = None,
                   progress: bool = False) -> dict:
    """IK along the plan: (n, 14) joint angles (left then right), residuals, iteration counts;
    warm start q_start (14, rad) for the first sample, default the nominal keyframe."""
    n = len(S["t"])
    q = np.zeros((n, 14))
    res = np.zeros((n, 2))
    res_rot = np.zeros((n, 2))
    iters = np.zeros((n, 2), int)
    for k, h in enumerate(HANDS):
        p_B = np.einsum("nji,nj->ni", torso["R"], S[f"p_{h}"] - torso["o_W"])
        q_prev = ik.robot.nominal_q[h].copy() if q_start is None else np.asarray(q_start)[7 * k: 7 * k + 7]
        for i in range(n):
            qi, ep, er, it = ik.solve(h, p_B[i], q_prev)
            q[i, 7 * k: 7 * k + 7] = qi
            res[i, k], res_rot[i, k], iters[i, k] = ep, er, it
            q_prev = qi
            if progress and i % 1000 == 0:
                print(f"  IK {h} {i}/{n}", file=sys.stderr)
    return {"q": q, "residual_m": res, "rotation_residual_rad": res_rot, "iterations": iters}


def _state_mj(robot: RobotInfo, o_W, R, v_O_W, omega_W, q_arm, dq_arm) -> tuple[np.ndarray, np.ndarray]:
    """MuJoCo (qpos 21, qvel 20) of the torso pose/twist and arm state (free joint: v world, omega body)."""
    qpos = np.zeros(21)
    qvel = np.zeros(20)
    qpos[0:3] = o_W
    qpos[3:7] = rpy_to_quat_wxyz(np.asarray(matrix_to_rpy(R)))
    qvel[0:3] = v_O_W
    qvel[3:6] = R.T @ omega_W
    for k, h in enumerate(HANDS):
        qpos[robot.qpos_adr[h]] = q_arm[7 * k: 7 * k + 7]
        qvel[robot.dof_adr[h]] = dq_arm[7 * k: 7 * k + 7]
    return qpos, qvel


def full_dynamics_step(dyn: FreeFloatingDynamics, qpos, qvel, ddq_arm, f_hand_W: dict, c_B) -> dict:
    """Eq. 5 at one state: base acceleration a_b = [a_O; omega_dot] (world) for these arm joint
    accelerations (rad/s^2) and point forces on the grasp sites (N, world), the torques that give
    them, and the acceleration of the torso point P = O + R c_B (m/s^2) split into its terms."""
    t = dyn.terms(qpos, qvel)
    tau_b = sum(t.J_base[h][:3].T @ f_hand_W[h] for h in HANDS)
    tau_a_ext = sum(t.J_hand[h][:3].T @ f_hand_W[h] for h in HANDS)
    rhs = np.column_stack([tau_b, -t.M_ra @ ddq_arm, -t.c_r])
    X = np.linalg.solve(t.M_rr, rhs)
    a_b = X.sum(axis=1)
    tau_arm = t.M_ra.T @ a_b + t.M_aa @ ddq_arm + t.c_a - tau_a_ext
    w_, x_, y_, z_ = np.asarray(qpos, float)[3:7]  # MuJoCo order; Eigen's 4-scalar constructor is (w, x, y, z)
    R = pin.Quaternion(w_, x_, y_, z_).normalized().matrix()
    rho = R @ c_B
    w = t.v_b[3:]
    lin = {}
    for key, col in zip(("forces", "arm_reaction", "velocity"), X.T):
        lin[key] = col[:3] + np.cross(col[3:], rho)
    lin["velocity"] = lin["velocity"] + np.cross(w, np.cross(w, rho))
    return {"a_b": a_b, "tau_arm": tau_arm, "a_P_W": sum(lin.values()), "parts": lin, "terms": t}


def com_acceleration(model: pin.Model, data: pin.Data, qpos, qvel, a_b, ddq_arm, arm_v) -> tuple[np.ndarray, np.ndarray]:
    """(system CoM acceleration m/s^2, system CoM position m), world, from Pinocchio at this motion."""
    q = q_mj_to_pin(qpos)
    v = v_mj_to_pin(qpos, qvel)
    R = pin.Quaternion(q[3:7]).normalized().matrix()
    v_O_W = np.asarray(qvel)[0:3]
    omega_W = R @ v[3:6]
    a = np.zeros(model.nv)
    a[0:3] = R.T @ (a_b[:3] - np.cross(omega_W, v_O_W))
    a[3:6] = R.T @ a_b[3:]
    a[arm_v] = ddq_arm
    pin.centerOfMass(model, data, q, v, a)
    return data.acom[0].copy(), data.com[0].copy()


def run_study(plan: Plan, rate_hz: float = 1000.0, t_range_s: tuple[float, float] | None = None,
              robot: RobotInfo | None = None, progress: bool = False) -> ConsistencyResult:
    """The whole comparison on the plan sampled at rate_hz (Hz), optionally on a time slice (s)."""
    if rate_hz <= 0:
        raise ValueError(f"rate_hz: must be > 0 Hz, got {rate_hz}")
    robot = robot_info() if robot is None else robot
    t0 = time.perf_counter()
    dt = 1.0 / rate_hz
    if t_range_s is None:
        t = np.arange(int(np.floor(plan.duration_s * rate_hz + 1e-9)) + 1) * dt
    else:
        a, b = t_range_s
        if not (0.0 <= a < b <= plan.duration_s + 1e-12) or (b - a) * rate_hz < 4:
            raise ValueError(f"t_range_s: need 0 <= start < end <= {plan.duration_s} s and >= 4 samples, got {t_range_s}")
        t = a + np.arange(int(np.floor((b - a) * rate_hz + 1e-9)) + 1) * dt
    S = plan.sample(t)
    torso = planned_torso(S, robot)
    ik = TorsoFrameIK(robot)
    if t[0] > 0.0:
        # Warm start on the slice: walk the IK from the plan's start to the slice's first sample.
        lead = plan.sample(np.linspace(0.0, t[0], max(2, int(np.ceil(t[0] * rate_hz)) + 1)))
        lead_arm = arm_trajectory(lead, planned_torso(lead, robot), ik)
        ik_start = lead_arm["q"][-1]
    else:
        ik_start = None
    t_ik = time.perf_counter()
    arm = arm_trajectory(S, torso, ik, ik_start, progress)
    t_ik = time.perf_counter() - t_ik
    q = arm["q"]
    dq, ddq = _central(q, dt)

    dyn = FreeFloatingDynamics(robot)
    pm = build_pinocchio_model()
    pd = pm.createData()
    n = len(t)
    a_full, a_com, alpha_full, tau = np.zeros((n, 3)), np.zeros((n, 3)), np.zeros((n, 3)), np.zeros((n, 14))
    parts = {k: np.zeros((n, 3)) for k in ("forces", "arm_reaction", "velocity")}
    com_shift = np.zeros((n, 3))
    t_dyn = time.perf_counter()
    for i in range(n):
        qpos, qvel = _state_mj(robot, torso["o_W"][i], torso["R"][i], torso["v_O_W"][i], torso["omega_W"][i], q[i], dq[i])
        out = full_dynamics_step(dyn, qpos, qvel, ddq[i], {h: S[f"f_{h}"][i] for h in HANDS}, robot.com_offset_B)
        a_full[i], alpha_full[i], tau[i] = out["a_P_W"], out["a_b"][3:], out["tau_arm"]
        for k in parts:
            parts[k][i] = out["parts"][k]
        a_com[i], com_W = com_acceleration(pm, pd, qpos, qvel, out["a_b"], ddq[i], dyn.arm_v)
        com_shift[i] = torso["R"][i].T @ (com_W - S["r"][i])
    t_dyn = time.perf_counter() - t_dyn
    lo, hi = np.array([robot.joint_range_rad[h] for h in HANDS]).reshape(14, 2).T
    limit = np.concatenate([robot.torque_limit_Nm[h] for h in HANDS])
    info = {
        "rate_hz": rate_hz, "n_samples": n, "t_start_s": float(t[0]), "t_end_s": float(t[-1]),
        "ik_max_residual_m": float(arm["residual_m"].max()),
        "ik_max_rotation_residual_rad": float(arm["rotation_residual_rad"].max()),
        "ik_mean_iterations": float(arm["iterations"].mean()),
        "joint_limit_margin_rad": float(np.min(np.minimum(q - lo, hi - q))),
        "max_abs_ddq_radps2": float(np.abs(ddq).max()),
        "max_abs_tau_Nm": float(np.abs(tau).max()),
        "max_tau_over_limit": float(np.max(np.abs(tau) / limit)),
        "samples_over_torque_limit_pct": float(100 * np.mean(np.any(np.abs(tau) > limit, axis=1))),
        "newton_check_max_error_mps2": float(np.abs(a_com - S["a"]).max()),
        "max_com_shift_m": float(np.linalg.norm(com_shift, axis=1).max()),
        "time_ik_s": t_ik, "time_dynamics_s": t_dyn, "time_total_s": time.perf_counter() - t0,
    }
    return ConsistencyResult(
        t_s=t, contact={h: np.asarray(S[f"contact_{h}"], bool) for h in HANDS},
        a_plan_W=S["a"], a_full_W=a_full, a_com_full_W=a_com,
        alpha_plan_W=torso["alpha_plan_W"], alpha_full_W=alpha_full, parts_W=parts,
        q_arm=q, dq_arm=dq, ddq_arm=ddq, tau_arm_Nm=tau,
        ik_residual_m=arm["residual_m"], ik_rotation_residual_rad=arm["rotation_residual_rad"],
        com_shift_B=com_shift,
        omega_mismatch_radps=float(np.abs(torso["omega_W"] - torso["omega_L_W"]).max()),
        info=info,
    )


# ----------------------------------------------------------------------------- outputs
def _bands(ax, t, contact: dict) -> None:
    colors = {"left": "tab:blue", "right": "tab:red"}
    for h in HANDS:
        c = contact[h].astype(int)
        edges = np.flatnonzero(np.diff(np.concatenate([[0], c, [0]])))
        for a, b in zip(edges[::2], edges[1::2]):
            ax.axvspan(t[a], t[min(b, len(t) - 1)], color=colors[h], alpha=0.08, lw=0)


def plot(result: ConsistencyResult, out: Path) -> list[str]:
    """Fig. 4 a style figures (linear, angular, difference terms); returns the file names."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = result.t_s
    files = []
    rms = result.rms()
    for name, plan, full, unit, key, title in (
            ("fig4a_torso_acceleration.png", result.a_plan_W, result.a_full_W, "m/s$^2$", "linear",
             "Torso (CoM point) acceleration: planner (Eq. 6) vs full dynamics (Eq. 5)"),
            ("fig_torso_angular_acceleration.png", result.alpha_plan_W, result.alpha_full_W, "rad/s$^2$", "angular",
             "Torso angular acceleration: planner (Euler, constant $M_I$) vs full dynamics (Eq. 5)")):
        fig, axs = plt.subplots(3, 1, figsize=(9, 7), sharex=True)
        for k, ax in enumerate(axs):
            _bands(ax, t, result.contact)
            ax.plot(t, plan[:, k], "k-", lw=1.4, label="planner (Eq. 6)")
            ax.plot(t, full[:, k], "tab:orange", lw=1.0, ls="--", label="full dynamics (Eq. 5)")
            d = rms[key]["rms_difference"][AXES[k]]
            ax.set_ylabel(f"{AXES[k]} [{unit}]")
            ax.text(0.01, 0.88, f"RMS diff {d:.3g}", transform=ax.transAxes, fontsize=8)
            ax.grid(alpha=0.3)
        axs[0].legend(loc="upper right", fontsize=8)
        axs[0].set_title(title + "\nshaded: left (blue) / right (red) hand grasping", fontsize=9)
        axs[-1].set_xlabel("t [s]")
        fig.tight_layout()
        fig.savefig(out / name, dpi=120)
        plt.close(fig)
        files.append(name)

    fig, axs = plt.subplots(3, 1, figsize=(9, 7), sharex=True)
    dforce = result.parts_W["forces"] - result.a_plan_W
    for k, ax in enumerate(axs):
        _bands(ax, t, result.contact)
        ax.plot(t, result.a_full_W[:, k] - result.a_plan_W[:, k], "k-", lw=1.4, label="full - planner")
        ax.plot(t, result.parts_W["arm_reaction"][:, k], lw=1.0, label="arm reaction $-M_{rr}^{-1}M_{ra}\\ddot q$")
        ax.plot(t, dforce[:, k], lw=1.0, label="forces at actual arm pose - $\\Sigma f/m$")
        ax.plot(t, result.parts_W["velocity"][:, k], lw=1.0, label="velocity terms")
        ax.set_ylabel(f"{AXES[k]} [m/s$^2$]")
        ax.grid(alpha=0.3)
    axs[0].legend(loc="upper right", fontsize=7)
    axs[0].set_title("Where the linear difference comes from", fontsize=9)
    axs[-1].set_xlabel("t [s]")
    fig.tight_layout()
    fig.savefig(out / "fig_difference_terms.png", dpi=120)
    plt.close(fig)
    files.append("fig_difference_terms.png")
    return files


def write_outputs(result: ConsistencyResult, out: Path, plan_path: "Path | str", command: str) -> dict:
    """summary.json, README.md and the figures under out (``plan_path``: the plan's file, or how it
    was made); returns the summary."""
    out.mkdir(parents=True, exist_ok=True)
    files = plot(result, out)
    rms = result.rms()
    summary = {"scenario": SCENARIO, "plan": str(plan_path), "command": command, **rms,
               "omega_euler_vs_momentum_max_radps": result.omega_mismatch_radps, **result.info, "figures": files}
    (out / "summary.json").write_text(json.dumps(summary, indent=1))

    lin, ang, parts = rms["linear"], rms["angular"], rms["linear_difference_parts"]

    def row(label, d, fmt="{:.3g}"):
        return f"| {label} | " + " | ".join(fmt.format(d[a]) for a in AXES) + " |"

    dominant = max(("arm_reaction", "forces_at_actual_inertia", "velocity_terms"),
                   key=lambda k: np.linalg.norm([parts[k][a] for a in AXES]))
    info = result.info
    norms = {k: np.linalg.norm([parts[k][a] for a in AXES]) for k in ("arm_reaction", "forces_at_actual_inertia", "velocity_terms")}
    ratio = norms[dominant] / max(v for k, v in norms.items() if k != dominant)
    plan_step = float(np.max(np.linalg.norm(np.diff(result.a_plan_W, axis=0), axis=1)))
    rel_axis = max(AXES, key=lambda a: lin["relative_difference"][a])
    rel_axis_w = max(AXES, key=lambda a: ang["relative_difference"][a])
    def rms_table(title, d):
        return [f"| {title} | x | y | z |", "|---|---|---|---|",
                row("planner (Eq. 6)", d["rms_planner"]), row("full (Eq. 5)", d["rms_full"]),
                row("difference", d["rms_difference"]),
                row("difference / planner", d["relative_difference"], "{:.1%}"), ""]

    lines = [
        "# Dynamic consistency of the planner (paper Sec. V.A.1, Fig. 4 a)",
        "",
        "Made by one command (every file here is its output):",
        "",
        f"    {command}",
        "",
        f"Plan: `{plan_path}` (scenario `{SCENARIO}`), sampled at {info['rate_hz']:.0f} Hz "
        f"({info['n_samples']} samples, {info['t_start_s']:.3f} to {info['t_end_s']:.3f} s). "
        "Method in the docstring of `baselines/control/consistency.py`: planned torso pose "
        "(O = r - R c, c = system CoM offset at the nominal pose), IK of both arms to the planned hand "
        "points with the gripper's nominal orientation in the torso frame (nearest-to-nominal "
        "solution), q_dot and q_ddot by central differences, the base rows of Eq. 5 with the planned "
        "forces at the grasp sites solved for the torso's acceleration. Compared: the torso point P "
        "the planner calls the CoM (planner: sum f / m) and the torso's angular acceleration "
        "(planner: Euler's equation with constant M_I).",
        "",
        "## RMS over the plan",
        "",
        *rms_table("linear, m/s^2", lin),
        *rms_table("angular, rad/s^2", ang),
        "Linear difference by term (RMS, m/s^2):",
        "",
        "| term | x | y | z |",
        "|---|---|---|---|",
        row("arm reaction -M_rr^-1 M_ra q_ddot", parts["arm_reaction"]),
        row("forces at the actual arm pose minus sum f / m", parts["forces_at_actual_inertia"]),
        row("velocity terms -M_rr^-1 c_r, omega x (omega x rho)", parts["velocity_terms"]),
        row("total (full - planner)", parts["total"]),
        "",
        f"RMS of |difference|: {lin['rms_difference_norm']:.3g} m/s^2 "
        f"against {lin['rms_planner_norm']:.3g} m/s^2 of the planner "
        f"({lin['rms_difference_norm'] / lin['rms_planner_norm']:.1%}); max |difference| "
        f"{lin['max_difference_norm']:.3g} m/s^2.",
        "",
        "## What it shows",
        "",
        f"- Newton holds in both models for the *system* CoM (checked to {info['newton_check_max_error_mps2']:.1g} m/s^2). "
        "The planner's approximation is to tie that CoM to a fixed torso point P: when the arms move relative "
        f"to the torso, the system CoM leaves P (up to {1000 * info['max_com_shift_m']:.3g} mm here) and the torso "
        f"accelerates against the arms. Largest term: `{dominant}`, {ratio:.1f}x the next one in RMS norm.",
        f"- By phase: double support ({100 * rms['linear_by_phase']['double_support']['fraction_of_time']:.0f}% of the time) "
        f"RMS |difference| {rms['linear_by_phase']['double_support']['rms_difference_norm']:.3g} m/s^2, "
        f"one hand swinging {rms['linear_by_phase']['one_hand_swinging']['rms_difference_norm']:.3g} m/s^2. "
        "In double support the hands are fixed in the world, so the arms move relative to the torso "
        "exactly as the torso moves; in a swing the swinging hand's own path relative to the torso adds to it.",
        f"- Steps in the difference (largest {rms['largest_sample_to_sample_step_mps2']:.3g} m/s^2 between neighbouring "
        f"samples; the planner's own acceleration steps by at most {plan_step:.2g} m/s^2) come from the hand paths: "
        "the planner's swing path (chord weight 3s^2 - 2s^3, lift 16 s^2 (1-s)^2) has a non-zero second "
        "derivative at lift-off and touch-down, so the hand's acceleration relative to the torso jumps "
        "there, and with it the arm reaction.",
        f"- Largest relative linear difference on {rel_axis} ({lin['relative_difference'][rel_axis]:.0%}; planner RMS there "
        f"{lin['rms_planner'][rel_axis]:.3g} m/s^2); largest relative angular difference about {rel_axis_w} "
        f"({ang['relative_difference'][rel_axis_w]:.0%}).",
        "",
        "## Checks",
        "",
        f"- IK: max grasp-site residual {info['ik_max_residual_m']:.2g} m, orientation "
        f"{info['ik_max_rotation_residual_rad']:.2g} rad, joint-limit margin {info['joint_limit_margin_rad']:.3g} rad.",
        f"- Newton: the full model's system CoM accelerates at sum f / m to {info['newton_check_max_error_mps2']:.2g} m/s^2; "
        f"so the difference above is the torso moving against the arms: the system CoM leaves the torso point P "
        f"by up to {1000 * info['max_com_shift_m']:.3g} mm.",
        f"- Plan's own attitude: omega from the Euler-angle rates vs from L and M_I differ by at most "
        f"{result.omega_mismatch_radps:.2g} rad/s.",
        f"- Joint accelerations up to {info['max_abs_ddq_radps2']:.3g} rad/s^2, torques that produce them "
        f"up to {info['max_abs_tau_Nm']:.3g} N m ({info['max_tau_over_limit']:.2f} of robot.xml's limit at worst; "
        f"{info['samples_over_torque_limit_pct']:.1f}% of the samples exceed a limit: the planner does not model the arms).",
        "- `tests/test_consistency.py`: the Eq. 5 base acceleration equals MuJoCo's (mj_forward with the same "
        "state, the arm torques of Eq. 5's arm rows and the hand forces as xfrc_applied).",
        "",
        f"Runtime: {info['time_total_s']:.1f} s (IK {info['time_ik_s']:.1f} s, dynamics {info['time_dynamics_s']:.1f} s).",
        "",
        "Figures: " + ", ".join(f"`{f}`" for f in files),
        "",
    ]
    (out / "README.md").write_text("\n".join(lines))
    return summary


def main(argv=None) -> None:
    """CLI: run the study on the solved plan and write results."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", default="results/controllers/consistency", type=Path)
    ap.add_argument("--plan", default=None, type=Path,
                    help="a saved consistency plan (.npz + .json); default: solve it in process")
    ap.add_argument("--rate", default=1000.0, type=float, help="sampling rate, Hz")
    args = ap.parse_args(argv)
    plan = solve_plan() if args.plan is None else read_plan(args.plan)
    res = run_study(plan, rate_hz=args.rate, progress=True)
    cmd = ("python -m baselines.control.consistency" + ("" if args.out == Path("results/controllers/consistency") else f" --out {args.out}")
           + ("" if args.plan is None else f" --plan {args.plan}"))
    s = write_outputs(res, args.out, SOLVED_HERE if args.plan is None else args.plan, cmd)
    for key in ("linear", "angular"):
        d = s[key]
        print(f"{key}: RMS difference " + ", ".join(f"{a} {d['rms_difference'][a]:.4g}" for a in AXES)
              + "; relative " + ", ".join(f"{a} {d['relative_difference'][a]:.1%}" for a in AXES))
    print(f"written to {args.out} in {res.info['time_total_s']:.1f} s")


if __name__ == "__main__":
    main()
