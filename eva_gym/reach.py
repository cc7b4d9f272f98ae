"""Reachability: Eq. 13's box against the graspables, the start holds and the arm angles that reach them.

One definition for the planner, the scene, the env and the task generator:

- :func:`box_interval` is Eq. 13's box cut with a rail axis: the part of the segment a hand can
  hold from a torso pose; :func:`box_meets` the same for any graspable (the surface's grasp plane
  too); :func:`graspables_in_box` per hand at a pose; :func:`goal_graspables` and
  :func:`goal_unreachable` at the goal pose, where every hand holds its last grasp (a hand with
  none makes the task infeasible for any N and T: a proof, not a heuristic; the planner's test).

A scenario's start lists the hands that hold (``start.grasping``) but not where: the hold is
derived here, so that the scene, the env and the planner start from the same points.

- :func:`start_holds`: per starting hand, the graspable point inside its box (shrunk by
  :data:`BOX_MARGIN_M`) nearest to the hand's nominal grasp site ``o0 + R0 p_bar``. For the
  built-in crawls, whose rails run through the nominal sites, that is the nominal site itself.
- :func:`place_hands`: inverse kinematics (damped least squares, within the joint limits, the
  nominal posture in the null space) that puts each grasp site on its hold with the hand's
  nominal orientation relative to the torso (the gripper axis along the torso's z, as the servo
  tracker keeps it). A hold the arm cannot reach within :data:`IK_TOL_M` is refused with a
  :class:`~eva_gym.scenario.ScenarioError` naming the hand.
"""
from __future__ import annotations

import functools
import itertools

import mujoco
import numpy as np

from eva_gym.latch import SURFACE_ID, GraspPoint
from eva_gym.robot import ROOT_JOINT, TORSO_BODY, RobotInfo, grasp_site, hand_body, rpy_to_matrix, rpy_to_quat_wxyz
from eva_gym.scenario import HANDS, Scenario, ScenarioError

BOX_MARGIN_M = 0.015
"""A start hold lies this far inside the Eq. 13 box on every axis, and the task generator's screen
asks for holds this far inside it (the planner samples the box shrunk by its ``box_margin_m``,
0.01 m, from the first node on: the start must meet it, and a goal hold on the box's edge leaves
the NLP no room)."""

IK_TOL_M = 1e-3
"""A start hold is reached when the grasp site is this close to it (well inside the latch's 3 cm)."""

_IK_ITERATIONS = 60
_IK_DAMPING = 1e-3
_IK_NULL_GAIN = 0.1


def box_intervals(A_W, B_W, o_W, R, p_bar_B, eps) -> tuple[np.ndarray, np.ndarray]:
    """Per segment ``A[i] -> B[i]`` ((n, 3) arrays), the fractions ``[lo, hi]`` of it inside the
    box ``|R^T (p - o) - p_bar| <= eps`` (per torso axis); the segment misses the box where
    ``lo > hi``. Exact: per axis the box is an interval of the segment's parameter."""
    r0 = (np.asarray(A_W, float) - o_W) @ R - p_bar_B  # rows: R^T (a - o) - p_bar
    d = (np.asarray(B_W, float) - np.asarray(A_W, float)) @ R
    # an axis the segment runs parallel to: a tiny slope keeps the arithmetic exact in effect
    # (inside: an interval far wider than [0, 1]; outside: one far from it)
    d = np.where(np.abs(d) < 1e-12, 1e-12, d)
    u, v = (-eps - r0) / d, (eps - r0) / d
    return np.maximum(np.minimum(u, v).max(axis=-1), 0.0), np.minimum(np.maximum(u, v).min(axis=-1), 1.0)


def rails_meet_boxes(scenario: Scenario, robot: RobotInfo, O_W, Rs, margin_m: float = 0.0) -> np.ndarray:
    """Per torso pose k (origins ``O_W`` (K, 3), rotations ``Rs`` (K, 3, 3)), whether some rail
    meets either hand's Eq. 13 box (shrunk by ``margin_m``): :func:`graspables_in_box`'s rails for
    K poses in one batch (the surface's grasp plane is not tested), (K,) bool."""
    eps = np.asarray(robot.workspace_half_extent_m, float) - margin_m
    A, B = rail_axes(scenario)
    O_W, Rs = np.asarray(O_W, float), np.asarray(Rs, float)
    out = np.zeros(len(O_W), bool)
    if not len(A):
        return out
    for h in HANDS:  # box_intervals broadcast over the poses: (K, n) fractions
        lo, hi = box_intervals(A, B, O_W[:, None, :], Rs, robot.p_bar_B[h], eps)
        out |= (lo <= hi).any(axis=1)
    return out


def box_interval(a_W, b_W, o_W, R, p_bar_B, eps) -> tuple[float, float] | None:
    """:func:`box_intervals` of one segment: ``(lo, hi)``, or None when it misses the box."""
    lo, hi = box_intervals(np.reshape(a_W, (1, 3)), np.reshape(b_W, (1, 3)), o_W, R, p_bar_B, eps)
    return (float(lo[0]), float(hi[0])) if lo[0] <= hi[0] else None


@functools.lru_cache(maxsize=64)
def rail_axes(scenario: Scenario) -> tuple[np.ndarray, np.ndarray]:
    """The rails' axis endpoints (a, b), (n, 3) each, world, m (cached per scenario)."""
    ab = [r.endpoints_W(scenario.surface) for r in scenario.handrails]
    A = np.array([x[0] for x in ab], float).reshape(-1, 3)
    B = np.array([x[1] for x in ab], float).reshape(-1, 3)
    A.flags.writeable = B.flags.writeable = False
    return A, B


def box_meets(scenario: Scenario, graspable: int, o_W, R, p_bar_B, eps) -> bool:
    """Whether some point of ``graspable`` (a rail index, or SURFACE_ID for the surface's grasp
    plane) lies in the box ``|R^T (p - o) - p_bar| <= eps`` of a torso at (o, R)."""
    surf = scenario.surface
    if graspable != SURFACE_ID:
        a, b = scenario.handrails[graspable].endpoints_W(surf)
        return box_interval(a, b, o_W, R, p_bar_B, eps) is not None
    # the grasp plane crosses the box: its corners lie on both sides (or on it)
    n, base = surf.grasp_plane()
    signs = np.array(list(itertools.product((-1, 1), repeat=3)), float)
    corners = o_W + (p_bar_B + signs * eps) @ R.T
    side = (corners - base) @ n
    return bool(side.min() <= 0.0 <= side.max())


def graspable_ids(scenario: Scenario) -> list[int]:
    """The scenario's graspables: rails 0..r-1, then SURFACE_ID when the surface is graspable."""
    return list(range(len(scenario.handrails))) + ([SURFACE_ID] if scenario.surface.graspable else [])


def graspables_in_box(scenario: Scenario, robot: RobotInfo, o_W, R, margin_m: float = 0.0) -> dict[str, list[int]]:
    """Per hand, the graspables that meet its Eq. 13 box (shrunk by ``margin_m``) at torso pose (o, R)."""
    eps = np.asarray(robot.workspace_half_extent_m, float) - margin_m
    A, B = rail_axes(scenario)
    out = {}
    for h in HANDS:
        lo, hi = box_intervals(A, B, o_W, R, robot.p_bar_B[h], eps)
        ids = np.flatnonzero(lo <= hi).tolist()
        if scenario.surface.graspable and box_meets(scenario, SURFACE_ID, o_W, R, robot.p_bar_B[h], eps):
            ids.append(SURFACE_ID)
        out[h] = ids
    return out


def goal_graspables(scenario: Scenario, robot: RobotInfo, margin_m: float = 0.0) -> dict[str, list[int]]:
    """Per hand, the graspables that meet its Eq. 13 box (shrunk by ``margin_m``) at the goal pose."""
    return graspables_in_box(scenario, robot, robot.torso_position_W(scenario.goal, scenario.surface),
                             rpy_to_matrix(scenario.goal.rpy), margin_m)


def goal_unreachable(scenario: Scenario, robot: RobotInfo | None = None, goal_ok: dict | None = None) -> str:
    """Why the goal cannot be held (a hand whose box at the goal pose meets no graspable), or ''
    (``goal_ok``: :func:`goal_graspables`, if at hand)."""
    from eva_gym.robot import robot_info

    robot = robot or robot_info()
    bad = [h for h, gids in (goal_ok or goal_graspables(scenario, robot)).items() if not gids]
    if not bad:
        return ""
    return (f"at the goal pose no graspable meets the Eq. 13 box of the {' and '.join(bad)} hand "
            f"(half extent {np.round(robot.workspace_half_extent_m, 3).tolist()} m), which holds its last grasp at T")


def start_torso(scenario: Scenario, robot: RobotInfo) -> tuple[np.ndarray, np.ndarray]:
    """The torso origin (m) and rotation matrix at the start."""
    return robot.torso_position_W(scenario.start, scenario.surface), rpy_to_matrix(scenario.start.rpy)


def start_holds(scenario: Scenario, robot: RobotInfo) -> dict[str, GraspPoint]:
    """Per hand in ``start.grasping``, the point it starts on (see the module docstring).

    Raises :class:`ScenarioError` naming ``start.grasping`` when a starting hand's box meets no
    graspable."""
    o, R = start_torso(scenario, robot)
    eps = np.asarray(robot.workspace_half_extent_m, float) - BOX_MARGIN_M
    surf = scenario.surface
    out: dict[str, GraspPoint] = {}
    for hand in scenario.start.grasping:
        p_bar = robot.p_bar_B[hand]
        nominal = o + R @ p_bar
        best: GraspPoint | None = None
        A, B = rail_axes(scenario)
        if len(A):
            lo, hi = box_intervals(A, B, o, R, p_bar, eps)
            AB = B - A
            t = np.clip(np.einsum("ij,ij->i", nominal - A, AB) / np.einsum("ij,ij->i", AB, AB), lo, hi)
            Q = A + t[:, None] * AB
            dist = np.where(lo <= hi, np.linalg.norm(Q - nominal, axis=1), np.inf)
            i = int(np.argmin(dist))
            if np.isfinite(dist[i]):
                best = GraspPoint(i, Q[i].copy(), float(dist[i]), float(t[i] * np.linalg.norm(AB[i])))
        if surf.graspable:
            n, base = surf.grasp_plane()
            q = nominal - np.dot(nominal - base, n) * n
            inside = np.all(np.abs(R.T @ (q - o) - p_bar) <= eps)
            dist = float(np.linalg.norm(q - nominal))
            if inside and (best is None or dist < best.distance):
                best = GraspPoint(SURFACE_ID, q, dist, 0.0)
        if best is None:
            raise ScenarioError(
                f"{scenario.name}: start.grasping lists {hand!r} but no graspable crosses its Eq. 13 box at the "
                f"start pose (centre {np.round(nominal, 3).tolist()} m, half extent "
                f"{np.round(eps + BOX_MARGIN_M, 3).tolist()} m less {BOX_MARGIN_M} m)")
        out[hand] = best
    return out


def set_start_torso(model: mujoco.MjModel, qpos: np.ndarray, scenario: Scenario, robot: RobotInfo) -> None:
    """Write the start torso pose and the nominal arms into ``qpos`` (in place)."""
    adr = model.jnt_qposadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, ROOT_JOINT)]
    o, _ = start_torso(scenario, robot)
    qpos[adr:adr + 3] = o
    qpos[adr + 3:adr + 7] = rpy_to_quat_wxyz(scenario.start.rpy)
    for hand in HANDS:
        qpos[robot.qpos_adr[hand]] = robot.nominal_q[hand]


class HandPlacer:
    """Inverse kinematics for the start holds on one model (buffers and ids kept between calls)."""

    def __init__(self, model: mujoco.MjModel, robot: RobotInfo):
        self.model, self.robot = model, robot
        self.data = mujoco.MjData(model)
        self._site = {h: model.site(grasp_site(h)).id for h in HANDS}
        self._body = {h: model.body(hand_body(h)).id for h in HANDS}
        self._torso = model.body(TORSO_BODY).id
        self._jacp, self._jacr = np.zeros((3, model.nv)), np.zeros((3, model.nv))
        self._damp = _IK_DAMPING * np.eye(6)
        # the hand's orientation relative to the torso at the nominal arms (R_torso^T R_hand)
        d = self.data
        d.qpos[:] = model.qpos0
        for hand in HANDS:
            d.qpos[robot.qpos_adr[hand]] = robot.nominal_q[hand]
        mujoco.mj_kinematics(model, d)
        R_torso = d.xmat[self._torso].reshape(3, 3)
        self._R_rel = {h: R_torso.T @ d.xmat[self._body[h]].reshape(3, 3) for h in HANDS}

    def place(self, qpos: np.ndarray, targets: dict[str, np.ndarray], where: str = "start") -> dict[str, float]:
        """Move the arms in ``qpos`` (in place; torso untouched) so each hand's grasp site reaches
        ``targets[hand]`` (world, m); returns the residual per hand, m. Raises ScenarioError when
        a residual stays above :data:`IK_TOL_M`."""
        m, d, rb = self.model, self.data, self.robot
        d.qpos[:] = qpos
        out = {}
        for hand, p in targets.items():
            qa, da = rb.qpos_adr[hand], rb.dof_adr[hand]
            lo, hi = rb.joint_range_rad[hand][:, 0], rb.joint_range_rad[hand][:, 1]
            q_nom = rb.nominal_q[hand]
            err = np.inf
            for _ in range(_IK_ITERATIONS):
                mujoco.mj_kinematics(m, d)
                mujoco.mj_comPos(m, d)
                e_p = p - d.site_xpos[self._site[hand]]
                R_hand = d.xmat[self._body[hand]].reshape(3, 3)
                R_des = d.xmat[self._torso].reshape(3, 3) @ self._R_rel[hand]
                M = R_des @ R_hand.T  # e_r = 0.5 sum_k hand_k x des_k = 0.5 vee(M - M^T)
                e_r = 0.5 * np.array([M[2, 1] - M[1, 2], M[0, 2] - M[2, 0], M[1, 0] - M[0, 1]])
                err = float(np.linalg.norm(e_p))
                if err < 0.1 * IK_TOL_M:
                    break
                mujoco.mj_jacSite(m, d, self._jacp, None, self._site[hand])
                mujoco.mj_jacBody(m, d, None, self._jacr, self._body[hand])
                J = np.vstack((self._jacp[:, da], 0.3 * self._jacr[:, da]))
                e = np.concatenate((e_p, 0.3 * e_r))
                z = _IK_NULL_GAIN * (q_nom - d.qpos[qa])
                dq = J.T @ np.linalg.solve(J @ J.T + self._damp, e - J @ z) + z
                d.qpos[qa] = np.clip(d.qpos[qa] + dq, lo, hi)
            mujoco.mj_kinematics(m, d)
            err = float(np.linalg.norm(p - d.site_xpos[self._site[hand]]))
            if err > IK_TOL_M:
                raise ScenarioError(
                    f"{where}.grasping: the {hand} hand cannot reach its start hold {np.round(p, 3).tolist()} m "
                    f"within the joint limits (inverse kinematics left {err * 1000:.1f} mm)")
            out[hand] = err
        qpos[:] = d.qpos
        return out


def start_qpos(model: mujoco.MjModel, robot: RobotInfo, scenario: Scenario,
               placer: HandPlacer | None = None) -> tuple[np.ndarray, dict[str, GraspPoint]]:
    """The start state's qpos (torso at the start pose, each starting hand on its hold, the other
    arm nominal) and the holds."""
    qpos = model.qpos0.copy()
    set_start_torso(model, qpos, scenario, robot)
    holds = start_holds(scenario, robot)
    if holds:
        (placer or HandPlacer(model, robot)).place(qpos, {h: g.point_W for h, g in holds.items()})
    return qpos, holds
