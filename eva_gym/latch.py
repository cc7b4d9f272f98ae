"""Grasp latch: the one place that decides whether a hand holds a rail, and reads what it carries.

A grasp is a MuJoCo weld between the hand (link 7) and the world. ``grasp(hand)`` succeeds only
when the grasp site is within the robot's capture distance of a graspable (a rail's axis segment,
or the surface plane at its standoff where the scenario makes the surface graspable) and the hand
moves slower than the capture speed. The weld then holds the hand where it is: its relative pose is
written into ``eq_data`` at activation, so there is no snap. ``release(hand)`` frees it.

While held, :meth:`GraspLatch.update` (call it after every ``mj_step``) reads the wrench the rail
exerts on the hand, in the world frame about the grasp site, from the weld's constraint force.
A load above the gripper's rating (force or torque) for longer than the slip time releases the
hand and reports a ``slip`` event: it is never silently held.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import mujoco
import numpy as np

from eva_gym import kernels
from eva_gym.robot import RobotInfo, TORSO_BODY, grasp_site, hand_body
from eva_gym.scenario import HANDS, Scenario

_EQUALITY = int(mujoco.mjtConstraint.mjCNSTR_EQUALITY)
"""As a plain int: comparing an array with the pybind enum costs ~10 us a call."""

SURFACE_ID = -1
"""Graspable id of the surface itself (rails are 0..len(handrails)-1)."""

# eq_data layout of a weld: the weld point in body2's frame (3), the same point in body1's frame
# (3; MJCF's relpose position), relative orientation quat (4), torquescale, flag. The position
# error is (x1 + R1 data[3:6]) - (x2 + R2 data[0:3]), so both must name the same material point.
_ANCHOR, _RELPOS, _RELQUAT = slice(0, 3), slice(3, 6), slice(6, 10)


@dataclass(frozen=True)
class GraspPoint:
    """Nearest point of a graspable to a query point, world frame."""

    graspable: int
    """Rail index, or SURFACE_ID."""
    point_W: np.ndarray
    distance: float
    """m from the query point."""
    s: float
    """Arc length along the rail from its start, m (0 for the surface)."""


def nearest_graspable(scenario: Scenario, p_W) -> GraspPoint | None:
    """The closest rail-axis (or surface) point to ``p_W`` among the scenario's graspables."""
    p = np.asarray(p_W, dtype=float)
    best: GraspPoint | None = None
    for i, rail in enumerate(scenario.handrails):
        q, s = rail.project(scenario.surface, p)
        dist = float(np.linalg.norm(p - q))
        if best is None or dist < best.distance:
            best = GraspPoint(i, q, dist, s)
    surf = scenario.surface
    if surf.graspable:
        n, base = surf.grasp_plane()
        q = p - np.dot(p - base, n) * n
        dist = float(abs(np.dot(p - base, n)))
        if best is None or dist < best.distance:
            best = GraspPoint(SURFACE_ID, q, dist, 0.0)
    return best


def graspable_arrays(scenario: Scenario) -> tuple[np.ndarray, np.ndarray, bool]:
    """The scenario's graspables as the compiled queries take them (:mod:`eva_gym.kernels`):
    ``rails`` (n, 8) = a, b - a, 1 / |b - a|^2, |b - a| per rail axis (world); ``surf`` (9,) = unit
    normal, a point of the grasp plane (at the standoff), h, slope_x, slope_y; whether the surface
    is graspable."""
    rails = []
    for rail in scenario.handrails:
        a, b = rail.endpoints_W(scenario.surface)
        ab = b - a
        rails.append([*a, *ab, 1.0 / float(ab @ ab), float(np.linalg.norm(ab))])
    surf = scenario.surface
    n, plane = surf.grasp_plane()
    return (np.array(rails, dtype=float).reshape(-1, 8),
            np.concatenate((n, plane, [surf.height, surf.slope[0], surf.slope[1]])), bool(surf.graspable))


@dataclass
class Hold:
    """What a latched hand holds."""

    graspable: int
    point_W: np.ndarray
    """Nearest graspable point at the moment of the grasp, m."""
    s: float
    offset_m: float
    """Distance of the grasp site from that point when latched."""
    t_latched: float
    over_limit_s: float = 0.0


@dataclass(frozen=True)
class GraspEvent:
    hand: str
    kind: str
    """'grasp', 'release', 'slip' or 'refused'."""
    time: float
    graspable: int | None = None
    point_W: np.ndarray | None = None
    reason: str = ""


@dataclass
class GraspLatch:
    """Grasp and release for both hands of one (model, data) pair."""

    model: mujoco.MjModel
    data: mujoco.MjData
    scenario: Scenario
    robot: RobotInfo
    holds: dict[str, Hold | None] = field(default_factory=lambda: {h: None for h in HANDS})
    wrench_W: dict[str, np.ndarray] = field(default_factory=lambda: {h: np.zeros(6) for h in HANDS})

    def __post_init__(self) -> None:
        m = self.model
        self._eq = {h: mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_EQUALITY, f"{h}_grasp_weld") for h in HANDS}
        self._body = {h: mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, hand_body(h)) for h in HANDS}
        self._site = {h: mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, grasp_site(h)) for h in HANDS}
        self._torso = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, TORSO_BODY)
        if min(self._eq.values()) < 0:
            raise ValueError("model has no grasp welds: build it with eva_gym.scene.build_scene")
        self._qfrc = np.zeros(m.nv)
        # efc rows come equality first, in eq-id order; a weld has 6 rows
        self._eq_ids = np.array([self._eq[h] for h in HANDS], dtype=np.int64)
        self._site_idx = kernels.as_slice([self._site[h] for h in HANDS], "robot model: grasp sites")
        self._dense = not mujoco.mj_isSparse(m)
        self._only_welds = m.neq == len(HANDS) and all(m.eq_type[self._eq[h]] == mujoco.mjtEq.mjEQ_WELD for h in HANDS)
        self.use(self.scenario)
        self._vel = np.zeros(6)

    def use(self, scenario: Scenario) -> None:
        """Grasp ``scenario``'s graspables from now on (a task placed on the same model); releases both hands."""
        self.scenario = scenario
        self.rails, self.surf, self.surf_graspable = graspable_arrays(scenario)
        self.reset()

    # ------------------------------------------------------------------ queries
    def is_latched(self, hand: str) -> bool:
        return self.holds[hand] is not None

    def site_W(self, hand: str) -> np.ndarray:
        return self.data.site_xpos[self._site[hand]]

    def hand_speed(self, hand: str) -> float:
        """Linear speed of the grasp site in the world frame, m/s."""
        mujoco.mj_objectVelocity(self.model, self.data, mujoco.mjtObj.mjOBJ_SITE, self._site[hand], self._vel, 0)
        return float(np.linalg.norm(self._vel[3:]))

    # ------------------------------------------------------------------ commands
    def grasp(self, hand: str) -> GraspEvent:
        """Try to latch ``hand``; returns a 'grasp' event or a 'refused' one with the reason."""
        t = float(self.data.time)
        if hand not in HANDS:
            raise ValueError(f"hand: expected one of {HANDS}, got {hand!r}")
        if self.holds[hand] is not None:
            h = self.holds[hand]
            return GraspEvent(hand, "refused", t, h.graspable, h.point_W, "already latched")
        p = self.data.site_xpos[self._site[hand]]  # a view: nothing below moves the site
        hit = self._nearest(p)
        if hit is None:
            return GraspEvent(hand, "refused", t, reason="nothing graspable in this scenario")
        if hit.distance > self.robot.capture_distance_m:
            return GraspEvent(hand, "refused", t, hit.graspable, hit.point_W,
                              f"{hit.distance:.3f} m from the nearest graspable (capture {self.robot.capture_distance_m} m)")
        speed = self.hand_speed(hand)
        if speed > self.robot.capture_speed_mps:
            return GraspEvent(hand, "refused", t, hit.graspable, hit.point_W,
                              f"hand moving {speed:.3f} m/s (capture speed {self.robot.capture_speed_mps} m/s)")
        self._activate(hand, p)
        self.holds[hand] = Hold(hit.graspable, hit.point_W, hit.s, hit.distance, t)
        return GraspEvent(hand, "grasp", t, hit.graspable, hit.point_W)

    def _nearest(self, p_W: np.ndarray) -> GraspPoint | None:
        """:func:`nearest_graspable` on the cached graspables, compiled (called per step)."""
        q = np.empty(3)
        i, dist, s = kernels.nearest_point(p_W, self.rails, self.surf, self.surf_graspable, q)
        return None if i == -2 else GraspPoint(i, q, dist, s)

    def release(self, hand: str, kind: str = "release", reason: str = "") -> GraspEvent | None:
        """Free ``hand``; None if it was not latched."""
        h = self.holds[hand]
        if h is None:
            return None
        self.data.eq_active[self._eq[hand]] = 0
        self.holds[hand] = None
        self.wrench_W[hand] = np.zeros(6)
        return GraspEvent(hand, kind, float(self.data.time), h.graspable, h.point_W, reason)

    def reset(self) -> None:
        for hand in HANDS:
            self.data.eq_active[self._eq[hand]] = 0
            self.holds[hand] = None
            self.wrench_W[hand] = np.zeros(6)

    def _activate(self, hand: str, p_site_W: np.ndarray) -> None:
        """Weld the hand to the world at its current pose, about the grasp site (zero residual)."""
        m, d, eq, b = self.model, self.data, self._eq[hand], self._body[hand]
        R1 = d.xmat[b].reshape(3, 3)
        q1 = d.xquat[b]
        eqd = m.eq_data[eq]
        eqd[_ANCHOR] = p_site_W  # the weld point, in body2's (world) frame
        eqd[_RELPOS] = R1.T @ (p_site_W - d.xpos[b])  # the same point, in the hand's frame
        conj = np.zeros(4)
        mujoco.mju_negQuat(conj, q1)
        eqd[_RELQUAT] = conj
        d.eq_active[eq] = 1

    # ------------------------------------------------------------------ per-step readout
    def update(self, dt: float | None = None) -> list[GraspEvent]:
        """After ``mj_step``: read each held hand's wrench, release it if it slips; events."""
        held = (self.holds["left"] is not None, self.holds["right"] is not None)
        if not (held[0] or held[1]):
            return []
        dt = self.model.opt.timestep if dt is None else dt
        w, loads = self._read_wrenches(held)
        events: list[GraspEvent] = []
        r = self.robot
        for i, hand in enumerate(HANDS):
            if not held[i]:
                continue
            h = self.holds[hand]
            self.wrench_W[hand] = w[i]
            f, tau = loads[i]
            if f > r.grip_force_limit_N or tau > r.grip_torque_limit_Nm:
                h.over_limit_s += dt
                if h.over_limit_s > r.grip_slip_time_s + 1e-12:
                    events.append(self.release(hand, "slip", f"load {f:.1f} N, {tau:.2f} N m over the grip rating "
                                                             f"({r.grip_force_limit_N} N, {r.grip_torque_limit_Nm} N m)"))
            else:
                h.over_limit_s = 0.0
        return events

    def _read_wrenches(self, held) -> tuple[np.ndarray, list[tuple[float, float]]]:
        """Wrenches (2, 6) [f; tau] on the hands whose ``held`` flag is set (zeros for the others),
        world frame, torque about the grasp site, and their loads (|f|, |tau|) per hand.

        Valid right after mj_step: efc_* and the kinematics (xpos, xmat, site_xpos) then all
        describe the state at the start of the step. The weld's generalized force on the torso's
        free joint is J^T f restricted to the base: [f_W; R^T (tau_O + (p - o) x f)] for a wrench
        acting at p, with o the torso origin. Solving that 6x6 relation gives the wrench exactly.
        The common case is :func:`eva_gym.kernels.weld_wrenches` (the weld's own 6 rows); any other
        model or row layout takes ``mj_mulJacTVec`` over every row.
        """
        m, d = self.model, self.data
        w, loads = np.zeros((2, 6)), np.zeros((2, 2))
        nefc = d.nefc
        if nefc == 0:
            return w, loads.tolist()
        miss = 3
        if self._dense and self._only_welds:
            miss = kernels.weld_wrenches(w, loads, held[0], held[1], self._eq_ids, d.eq_active, nefc, d.efc_id,
                                         d.efc_type, d.efc_J, d.efc_force, _EQUALITY, d.xmat[self._torso].reshape(3, 3),
                                         d.xpos[self._torso], d.site_xpos[self._site_idx], self._qfrc)
        for i, hand in enumerate(HANDS):
            if held[i] and miss & (1 << i):
                rows = (d.efc_type[:nefc] == _EQUALITY) & (d.efc_id[:nefc] == self._eq[hand])
                if rows.any():
                    mujoco.mj_mulJacTVec(m, d, self._qfrc, np.where(rows, d.efc_force[:nefc], 0.0))
                    w[i] = self._wrench_from_qfrc(hand)
                    loads[i] = np.linalg.norm(w[i, :3]), np.linalg.norm(w[i, 3:])
        return w, loads.tolist()

    def _wrench_from_qfrc(self, hand: str) -> np.ndarray:
        """[f_W; tau_W about the grasp site] from the weld's generalized force on the free joint."""
        d = self.data
        w = np.empty(6)
        kernels.wrench_from_qfrc(w, self._qfrc, d.xmat[self._torso].reshape(3, 3), d.xpos[self._torso],
                                 d.site_xpos[self._site[hand]])
        return w
