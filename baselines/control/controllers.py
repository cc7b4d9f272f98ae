"""The paper's hand-tracking controllers (Sec. IV): Eq. 37, and Eq. 41 / 42 from the optimal law Eq. 40.

Every law drives the task acceleration (Eq. 36) of a grasp site,

    b = a_d + K_d (v_d - v) + K_p (p_d - p) - (J_g_dot q_dot + v_ge_dot),     A = J_g    (Eq. 33-34)

on the free-floating reduced arm dynamics M* q_ddot + C* = tau (Eq. 21-24), with a joint-space
PD toward q_s in the task's null space (Eq. 38, v = M* y, y = K_ps (q_s - q) - K_ds q_dot):

- ``eq37``: tau = M* J^+ b + M* (I - J^+ J) y + C*                          (computed torque)
- ``eq41``: tau = J^T L b + (I - J^T L J M*^-1) M* y + C*,  L = (J M*^-1 J^T)^-1   (W = M*^-1)
- ``eq42``: tau = B^+ (b + B C*) + (I - B^+ B) M* y,         B = J M*^-1             (W = I)

(Eq. 42 as printed lacks the ``+`` before its null-space term; Eq. 40 with W = I gives it.)
Pseudo-inverses are damped, X^+ = X^T (X X^T + lambda^2 I)^-1, so singular poses stay finite.

``variant="single"``: each tracked arm on its own 7-joint reduced dynamics (the paper). The
other arm's motion enters only through the state, so two arms moving at once disturb each other
through the torso. ``variant="combined"``: one law over the 14-joint reduced dynamics with the
tracked hands' tasks stacked, so each arm's reaction on the torso is accounted for in the other's.
An arm with no reference (single variant) gets the null-space law alone: tau = M* y + C*.

Hand references and states are in the world (inertial) frame, as in the paper. The controller is
a plain callable, ``controller(qpos, qvel, refs) -> ctrl``: it serves a torque-mode environment
at 1 kHz and, unchanged, any "state + hand reference -> joint torques" tracker protocol.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Mapping

import numpy as np
from scipy.linalg.lapack import dposv as _dposv

from baselines.control.dynamics import FloatingTerms, FreeFloatingDynamics, ReducedTerms
from eva_gym.robot import RobotInfo, robot_info
from eva_gym.scenario import HANDS

LAWS = ("eq37", "eq41", "eq42")
VARIANTS = ("single", "combined")
FRAMES = ("world", "torso")


@dataclass(frozen=True)
class ControllerParams:
    """Gains and options of a tracking controller. Gains are per task axis / per joint, SI units."""

    law: str = "eq37"
    """One of LAWS: 'eq37' computed torque, 'eq41' W = M*^-1, 'eq42' W = I."""
    variant: str = "single"
    """'single': each arm alone (paper); 'combined': 14-joint reduced dynamics."""
    kp: float = 100.0
    """K_p, 1/s^2 (Eq. 36). With kd = 2 sqrt(kp): critically damped, 10 rad/s bandwidth."""
    kd: float = 20.0
    """K_d, 1/s."""
    kps: float = 25.0
    """K_ps of the null-space PD toward q_s, 1/s^2 (Eq. 38)."""
    kds: float = 10.0
    """K_ds, 1/s."""
    damping: float = 1e-3
    """lambda of the damped pseudo-inverses (units of J); larger is safer near singularities but
    biases the task: 1e-2 already left 0.2 mm steady error with eq37 in the study."""
    q_s: Mapping[str, np.ndarray] | None = None
    """Null-space rest posture per hand, rad; None: the robot's nominal joint angles."""
    hold_untracked: bool = True
    """Single variant: an arm without reference holds q_s (True) or gets zero torque (False)."""

    def __post_init__(self) -> None:
        if self.law not in LAWS:
            raise ValueError(f"law: expected one of {LAWS}, got {self.law!r}")
        if self.variant not in VARIANTS:
            raise ValueError(f"variant: expected one of {VARIANTS}, got {self.variant!r}")
        for f in ("kp", "kd", "kps", "kds", "damping"):
            val = getattr(self, f)
            if not np.isfinite(val) or val < 0:
                raise ValueError(f"{f}: expected a finite value >= 0, got {val!r}")


@dataclass(frozen=True)
class HandReference:
    """Desired grasp-site position, velocity and acceleration (m, m/s, m/s^2).

    ``frame="world"`` (the paper): inertial frame. ``frame="torso"``: the site relative to the
    torso origin, in torso axes, and its derivatives as seen from the torso (what the env's
    ``hand_target`` actions are); the free-floating dynamics M*, C* stay the same, the task is
    then the torso-relative position (field names keep ``_W`` for one type of reference).
    """

    p_W: np.ndarray
    v_W: np.ndarray = field(default_factory=lambda: np.zeros(3))
    a_W: np.ndarray = field(default_factory=lambda: np.zeros(3))
    frame: str = "world"

    def __post_init__(self) -> None:
        if self.frame not in FRAMES:
            raise ValueError(f"HandReference.frame: expected one of {FRAMES}, got {self.frame!r}")
        # Validated once here, so the 1 kHz controller call need not check it again.
        for name in ("p_W", "v_W", "a_W"):
            x = np.asarray(getattr(self, name), dtype=float)
            if x.shape != (3,) or not math.isfinite(x @ x):
                raise ValueError(f"HandReference.{name}: expected 3 finite numbers, got {getattr(self, name)!r}")
            object.__setattr__(self, name, x)


@dataclass
class ControlInfo:
    """What the last call computed (read it for logging; overwritten each call)."""

    tau_cmd: np.ndarray
    """Per actuator, the law's torque before the limit, N m."""
    saturated: np.ndarray
    """Per actuator, True where |tau_cmd| exceeded its ctrlrange and was clipped."""
    e_W: dict[str, np.ndarray]
    """Per tracked hand, p_d - p, m (in the reference's frame)."""
    p_hand_W: dict[str, np.ndarray]
    v_hand_W: dict[str, np.ndarray]


def _damped_pinv_times(X: np.ndarray, r: np.ndarray, lam: float) -> np.ndarray:
    """X^+ r with X^+ = X^T (X X^T + lam^2 I)^-1 for a wide X; finite at rank loss when lam > 0."""
    G = X @ X.T
    G.flat[:: G.shape[0] + 1] += lam * lam
    _, w, info = _dposv(G, r)
    if info != 0:  # lam == 0 at an exact singularity: fall back to the SVD pseudo-inverse
        return np.linalg.pinv(X) @ r
    return X.T @ w


def _spd_solve(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    _, X, info = _dposv(A, B)
    if info != 0:
        return np.linalg.lstsq(A, B, rcond=None)[0]
    return X


def control_law(law: str, M_star, C_star, J, b, y, lam: float) -> np.ndarray:
    """Joint torques (N m) of one law for reduced dynamics (M*, C*), task J q_ddot = b, null PD y.

    Written in the fewest small-matrix operations; each line notes the paper's form it equals.
    """
    if J.shape[0] == 0:
        return M_star @ y + C_star
    if law == "eq37":
        # M* [J^+ b + (I - J^+ J) y] + C*  =  M* [y + J^+ (b - J y)] + C*
        return M_star @ (y + _damped_pinv_times(J, b - J @ y, lam)) + C_star
    Minv_JT = _spd_solve(M_star, J.T)  # M*^-1 J^T
    v = M_star @ y  # Eq. 38
    if law == "eq41":
        # J^T L b + (I - J^T L J M*^-1) v + C*  =  v + J^T L (b - J y) + C*
        L = J @ Minv_JT
        L.flat[:: L.shape[0] + 1] += lam * lam
        return v + J.T @ _spd_solve(L, b - J @ y) + C_star
    if law == "eq42":
        # B^+ (b + B C*) + (I - B^+ B) v  =  v + B^+ (b + B (C* - v)),  B = J M*^-1
        B = Minv_JT.T
        return v + _damped_pinv_times(B, b + B @ (C_star - v), lam)
    raise ValueError(f"law: expected one of {LAWS}, got {law!r}")


def _block(t: ReducedTerms, hand: str) -> ReducedTerms:
    """One arm's single-arm terms from the 14-joint ones (Eq. 23-24, 28 are their diagonal blocks)."""
    s = FloatingTerms.arm_slice(hand)
    J = {hand: t.J_g[hand][:, s]} if hand in t.J_g else {}
    JB = {hand: t.J_B[hand][:, s]} if t.J_B is not None and hand in t.J_B else None
    return ReducedTerms(t.M_star[s, s], t.C_star[s], J, t.a_drift_W, t.p_hand_W, t.v_hand_W, t.q_arm[s],
                        t.dq_arm[s], JB, t.a_drift_B, t.p_hand_B, t.v_hand_B)


class TrackingController:
    """Callable hand tracker: ``ctrl = controller(qpos, qvel, {hand: HandReference})``.

    ``ctrl`` has one torque per actuator of the model (actuator order of robot.xml), N m, clipped
    to the actuators' ctrlrange; :attr:`last` says what was clipped. qpos / qvel are MuJoCo's.
    """

    def __init__(self, params: ControllerParams | None = None, robot: RobotInfo | None = None,
                 dynamics: FreeFloatingDynamics | None = None) -> None:
        self.params = ControllerParams() if params is None else params
        self.robot = robot_info() if robot is None else robot
        self.dyn = FreeFloatingDynamics(self.robot) if dynamics is None else dynamics
        q_s = self.params.q_s if self.params.q_s is not None else self.robot.nominal_q
        for hand in HANDS:
            if hand not in q_s or np.shape(q_s[hand]) != (7,):
                raise ValueError(f"q_s: expected 7 joint angles per hand {HANDS}, got {q_s!r}")
        self.q_s = {h: np.asarray(q_s[h], dtype=float).copy() for h in HANDS}
        self.nu = 1 + int(max(self.robot.actuator_ids[h].max() for h in HANDS))
        self.limit = np.zeros(self.nu)
        for h in HANDS:
            self.limit[self.robot.actuator_ids[h]] = self.robot.torque_limit_Nm[h]
        self._lo = -self.limit
        self._both = tuple(HANDS)
        self._per_arms = {
            arms: (np.concatenate([self.q_s[h] for h in arms]),
                   np.concatenate([self.robot.actuator_ids[h] for h in arms]))
            for arms in [(h,) for h in HANDS] + [self._both]
        }
        self.last: ControlInfo | None = None

    def __call__(self, qpos, qvel, refs: Mapping[str, "HandReference | tuple"],
                 q_s: Mapping[str, np.ndarray] | None = None) -> np.ndarray:
        """Actuator torques, N m, for hand references (world or torso frame: HandReference.frame).

        ``q_s`` (per hand, 7 joint angles, rad) replaces the null-space rest posture of those
        arms for this call (default: ``params.q_s``, or the nominal pose)."""
        refs = self._check(qpos, qvel, refs)
        p = self.params
        tau = np.zeros(self.nu)
        e_W, p_W, v_W = {}, {}, {}
        tracked = tuple(h for h in HANDS if h in refs)
        if p.variant == "combined":
            groups = [(self._both, tracked)]
        elif p.hold_untracked:
            groups = [((h,), (h,) if h in refs else ()) for h in HANDS]
        else:
            groups = [((h,), (h,)) for h in tracked]
        torso = tuple(h for h in tracked if refs[h].frame == "torso")
        world = tuple(h for h in tracked if h not in torso) if torso else tracked
        shared = None
        if len(groups) == 2:
            # Both arms alone (Eq. 21 and 22): each is a diagonal block of the 14-joint terms.
            shared = self.dyn.reduced(qpos, qvel, self._both, world, torso)
        for arms, hands in groups:
            if shared is not None:
                t = _block(shared, arms[0])
            elif torso:
                t = self.dyn.reduced(qpos, qvel, arms, tuple(h for h in hands if h in world),
                                     tuple(h for h in hands if h in torso))
            else:
                t = self.dyn.reduced(qpos, qvel, arms, hands)
            q_rest, ids = self._per_arms[arms]
            if q_s is not None and any(h in q_s for h in arms):
                q_rest = np.concatenate([np.asarray(q_s[h], float) if h in q_s else self.q_s[h] for h in arms])
            y = p.kps * (q_rest - t.q_arm) - p.kds * t.dq_arm
            rows_J, rows_b = [], []
            for h in hands:
                r = refs[h]
                if r.frame == "world":
                    J_h, p_h, v_h, a0_h = t.J_g[h], t.p_hand_W[h], t.v_hand_W[h], t.a_drift_W[h]
                else:
                    J_h, p_h, v_h, a0_h = t.J_B[h], t.p_hand_B[h], t.v_hand_B[h], t.a_drift_B[h]
                e = r.p_W - p_h
                rows_J.append(J_h)
                rows_b.append(r.a_W + p.kd * (r.v_W - v_h) + p.kp * e - a0_h)
                e_W[h], p_W[h], v_W[h] = e, p_h, v_h
            if len(rows_J) == 1:
                J, b = rows_J[0], rows_b[0]
            elif rows_J:
                J, b = np.vstack(rows_J), np.concatenate(rows_b)
            else:
                J, b = np.zeros((0, y.size)), np.zeros(0)
            tau[ids] = control_law(p.law, t.M_star, t.C_star, J, b, y, p.damping)
        if not math.isfinite(tau @ tau):
            raise FloatingPointError(f"non-finite torque {tau} at qpos={np.asarray(qpos).tolist()}")
        ctrl = tau.clip(self._lo, self.limit)
        self.last = ControlInfo(tau, ctrl != tau, e_W, p_W, v_W)
        return ctrl

    def _check(self, qpos, qvel, refs) -> Mapping[str, HandReference]:
        nq, nv = self.dyn.model.nq, self.dyn.model.nv
        qpos, qvel = np.asarray(qpos), np.asarray(qvel)
        if qpos.shape != (nq,) or qvel.shape != (nv,):
            raise ValueError(f"qpos, qvel: expected shapes ({nq},), ({nv},), got {qpos.shape}, {qvel.shape}")
        if not math.isfinite(qpos @ qpos + qvel @ qvel):  # a NaN or inf anywhere makes this non-finite
            raise ValueError("qpos, qvel: non-finite state")
        out = refs
        for hand, r in refs.items():
            if hand not in HANDS:
                raise ValueError(f"refs: hand must be one of {HANDS}, got {hand!r}")
            if not isinstance(r, HandReference):  # (p, v, a) tuples: validated on conversion
                if out is refs:
                    out = dict(refs)
                out[hand] = HandReference(*r)
        return out


class PaperHandTracker:
    """The env's ``hand_target`` tracker protocol (eva_gym.trackers.HandTracker) on these laws.

    Called before every physics step (``per_physics_step = True``) with the two grasp-site
    targets in the torso frame, ``p_target_B`` (2, 3) rows left, right, m; returns the 14 arm
    torques (left then right, N m). Free hands follow their target with ``params.law`` through
    the free-floating model (Sec. IV), as the paper uses its controllers: on the free-hand phases.
    A latched hand is outside that model (the rail's wrench is not in Eq. 21); it is driven with
    ``latched_law``:

    - one of LAWS, on the same torso-frame task, which then pulls the torso. With both hands
      latched and the targets moved 5 cm, ``eq37`` reached them within 1 mm in 2 s, ``eq41`` /
      ``eq42`` stayed 20 / 49 mm away (along_rail, measured), hence the default;
    - ``"servo"``: the env's default stance, the joint servo of
      :class:`eva_gym.trackers.JointServoTracker` (its IK step once per new target, its gains),
      its torque ``kp (q_ref - q) - kd qdot`` computed here at every physics step.

    ``velocity_feedforward``: the targets change once per env step; the laws' reference velocity
    is then their last change over the time it took (the targets of a moving reference, as the
    expert's are), else zero (a set point).

    ``ik_posture`` (with ``"servo"``): the free arms' null-space rest posture q_s (Eq. 38) is the
    servo's joint reference for their target instead of the nominal pose. The paper's task is the
    hand position alone, so the gripper's tilt is left to the null space; a hand that latches
    tilted (10-11 deg against the servo's 0.1-0.4 deg, measured on along_rail) is then welded
    tilted, and the stance servo's tilt task turns the torso against it. The servo's reference
    keeps the gripper axis parallel to the torso z.
    """

    per_physics_step = True

    def __init__(self, params: ControllerParams | None = None, latched_law: str = "eq37",
                 velocity_feedforward: bool = False, ik_posture: bool = False) -> None:
        self.params = ControllerParams() if params is None else params
        if latched_law not in LAWS + ("servo",):
            raise ValueError(f"latched_law: expected one of {LAWS + ('servo',)}, got {latched_law!r}")
        self.latched_law = latched_law
        self.velocity_feedforward = bool(velocity_feedforward)
        if ik_posture and latched_law != "servo":
            raise ValueError("ik_posture: needs latched_law='servo' (the servo's IK gives the posture)")
        self.ik_posture = bool(ik_posture)
        self._free: TrackingController | None = None
        self._held: TrackingController | None = None
        self._servo = None

    def reset(self, model, data, robot: RobotInfo) -> None:
        """Build the controllers for this robot (cheap after the first reset)."""
        if self._free is None or self._free.robot is not robot:
            self._free = TrackingController(self.params, robot)
            if self.latched_law != "servo":
                held = replace(self.params, law=self.latched_law)
                self._held = TrackingController(held, robot, self._free.dyn)
            self._ids = np.concatenate([robot.actuator_ids[h] for h in HANDS])
        if self.latched_law == "servo":
            from eva_gym.trackers import JointServoTracker

            self._servo = self._servo or JointServoTracker()
            self._servo.prepare(model, data, robot)
            self._kp, self._kd = self._servo.servo_gains(robot)
            self._qadr = np.concatenate([robot.qpos_adr[h] for h in HANDS])
            self._dadr = np.concatenate([robot.dof_adr[h] for h in HANDS])
        self._p_last = None  # the last target, when it came (physics time) and its velocity
        self._t_last = 0.0
        self._v_ff = np.zeros((len(HANDS), 3))
        self._q_ref = None

    def __call__(self, model, data, p_target_B, latched) -> np.ndarray:
        """14 arm torques, N m, for torso-frame targets (2, 3) and latched flags (2,)."""
        if self._free is None:
            raise RuntimeError("PaperHandTracker: call reset(model, data, robot) first")
        p_target_B = np.asarray(p_target_B, dtype=float)
        if p_target_B.shape != (len(HANDS), 3):
            raise ValueError(f"p_target_B: expected shape ({len(HANDS)}, 3), got {p_target_B.shape}")
        latched = np.asarray(latched, dtype=bool)
        t = float(data.time)
        new = self._p_last is None or not np.array_equal(p_target_B, self._p_last)
        if new:
            if self.velocity_feedforward and self._p_last is not None and t > self._t_last:
                self._v_ff = (p_target_B - self._p_last) / (t - self._t_last)
            self._p_last, self._t_last = p_target_B.copy(), t
            self._q_ref = None
        v = self._v_ff if self.velocity_feedforward else np.zeros_like(p_target_B)
        refs = {h: HandReference(p_target_B[i], v[i], frame="torso") for i, h in enumerate(HANDS)}
        if not latched.any() or self.latched_law == self.params.law:
            u = self._free(data.qpos, data.qvel, refs)
        else:
            free = {h: refs[h] for i, h in enumerate(HANDS) if not latched[i]}
            held = {h: refs[h] for i, h in enumerate(HANDS) if latched[i]}
            if self.latched_law == "servo" or self.params.variant == "single":
                # each arm its own law: the free ones the paper's, the held ones latched_law
                q_s = None
                if self.latched_law == "servo":
                    if self._q_ref is None:  # the IK step once per new target, as the env's servo tracker
                        self._q_ref = self._servo(model, data, p_target_B, latched)
                    if self.ik_posture:
                        q_s = {h: self._q_ref[7 * i: 7 * i + 7] for i, h in enumerate(HANDS) if not latched[i]}
                    u_h = np.zeros(self._free.nu)
                    u_h[self._ids] = self._kp * (self._q_ref - data.qpos[self._qadr]) - self._kd * data.qvel[self._dadr]
                else:
                    u_h = self._held(data.qpos, data.qvel, held)
                u = self._free(data.qpos, data.qvel, free, q_s) if free else np.zeros(self._free.nu)
                for i, h in enumerate(HANDS):
                    if latched[i]:
                        ids = self._free.robot.actuator_ids[h]
                        u[ids] = u_h[ids]
            # combined variant with a law of its own for held hands: the held law on both
            else:
                u = self._held(data.qpos, data.qvel, refs)
        return u[self._ids]
