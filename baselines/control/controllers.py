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

Speed: a step computes both arms at once (one CRBA and RNEA, the kinematics of both sites; the
single variant keeps the arm-diagonal blocks, which is the two arms' separate laws exactly) and
does its small-matrix arithmetic in compiled kernels (:mod:`baselines.control.kernels`). A
two-arm step takes 40-47 us here (``python -m benchmarks --only control``: ``controller_both_arms_us_per_step``,
``tracker_both_arms_us_per_step``), of which Pinocchio's own calls are ~9 us and the rest is
~15 Python-to-C calls at 1-2 us each; the numpy version it replaced took 110-190 us on the same
machine. :meth:`TrackingController.torques` is the unchecked array entry the env's tracker uses.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Mapping

import numpy as np

from baselines.control import kernels as _k
from baselines.control.dynamics import FloatingTerms, FreeFloatingDynamics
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


class ControlInfo:
    """What the last call computed (read it for logging; replaced each call).

    Built lazily from the call's arrays, so that the 1 kHz loop pays for none of it unless read.
    """

    __slots__ = ("tau_cmd", "_ctrl", "_hands", "_p_d", "_p", "_v")

    def __init__(self, tau_cmd, ctrl, hands, p_d, p, v) -> None:
        self.tau_cmd = tau_cmd
        """Per actuator, the law's torque before the limit, N m."""
        self._ctrl, self._hands, self._p_d, self._p, self._v = ctrl, hands, np.array(p_d), p, v

    @property
    def saturated(self) -> np.ndarray:
        """Per actuator, True where |tau_cmd| exceeded its ctrlrange and was clipped."""
        return self._ctrl != self.tau_cmd

    def _per_hand(self, x) -> dict[str, np.ndarray]:
        return {h: x[3 * i: 3 * i + 3].copy() for i, h in enumerate(self._hands)}

    @property
    def e_W(self) -> dict[str, np.ndarray]:
        """Per tracked hand, p_d - p, m (in the reference's frame)."""
        return self._per_hand(self._p_d - self._p)

    @property
    def p_hand_W(self) -> dict[str, np.ndarray]:
        """Per tracked hand, the grasp site's position, m (in the reference's frame)."""
        return self._per_hand(self._p)

    @property
    def v_hand_W(self) -> dict[str, np.ndarray]:
        """Per tracked hand, its velocity, m/s (in the reference's frame)."""
        return self._per_hand(self._v)


def control_law(law: str, M_star, C_star, J, b, y, lam: float) -> np.ndarray:
    """Joint torques (N m) of one law for reduced dynamics (M*, C*), task J q_ddot = b, null PD y.

    The forms it computes (:mod:`baselines.control.kernels`, compiled), each equal to the paper's:

    - eq37: M* [J^+ b + (I - J^+ J) y] + C*  =  M* [y + J^+ (b - J y)] + C*
    - eq41: J^T L b + (I - J^T L J M*^-1) v + C*  =  v + J^T L (b - J y) + C*,  v = M* y
    - eq42: B^+ (b + B C*) + (I - B^+ B) v  =  v + B^+ (b + B (C* - v)),  B = J M*^-1
    """
    if law not in _k.LAW_IDS:
        raise ValueError(f"law: expected one of {LAWS}, got {law!r}")
    f = np.ascontiguousarray
    return _k.law_torques(_k.LAW_IDS[law], f(M_star, float), f(C_star, float), f(J, float).reshape(-1, np.shape(M_star)[0]),
                          f(b, float), f(y, float), float(lam))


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
        self._q_rest = np.concatenate([self.q_s[h] for h in HANDS])
        self._ids = np.concatenate([self.robot.actuator_ids[h] for h in HANDS])
        self._u = np.zeros(self.nu)
        self._law_id = _k.LAW_IDS[self.params.law]
        self._none = np.zeros(0)
        self._nq, self._nv = int(self.dyn.model.nq), int(self.dyn.model.nv)
        self._selection: dict = {}
        self.last: ControlInfo | None = None

    def __call__(self, qpos, qvel, refs: Mapping[str, "HandReference | tuple"],
                 q_s: Mapping[str, np.ndarray] | None = None) -> np.ndarray:
        """Actuator torques, N m, for hand references (world or torso frame: HandReference.frame).

        ``q_s`` (per hand, 7 joint angles, rad) replaces the null-space rest posture of those
        arms for this call (default: ``params.q_s``, or the nominal pose)."""
        refs = self._check(qpos, qvel, refs)
        tracked = tuple(h for h in HANDS if h in refs)
        frames = tuple(refs[h].frame for h in tracked)
        if not tracked:
            p_d = v_d = a_d = self._none
        elif len(tracked) == 1:
            r = refs[tracked[0]]
            p_d, v_d, a_d = r.p_W, r.v_W, r.a_W
        else:
            p_d = np.concatenate([refs[h].p_W for h in tracked])
            v_d = np.concatenate([refs[h].v_W for h in tracked])
            a_d = np.concatenate([refs[h].a_W for h in tracked])
        q_rest = self._q_rest
        if q_s is not None and any(h in q_s for h in HANDS):
            q_rest = np.concatenate([np.asarray(q_s[h], float) if h in q_s else self.q_s[h] for h in HANDS])
        return self.torques(qpos, qvel, tracked, frames, p_d, v_d, a_d, q_rest)

    def torques(self, qpos, qvel, tracked: tuple[str, ...], frames: tuple[str, ...], p_d, v_d, a_d,
                q_rest, record: bool = True) -> np.ndarray:
        """:meth:`__call__` on arrays, unchecked (the 1 kHz path of a caller that validated once).

        ``tracked``: hands in HANDS order; ``frames``: each one's ``HandReference.frame``;
        ``p_d, v_d, a_d``: their references stacked (3 per hand); ``q_rest``: the 14 joint rest
        angles (left, right) of Eq. 38. ``record=False`` leaves :attr:`last` as it was (a caller that
        does not read it saves its copies).

        Both arms at once on the 14-joint terms: the combined variant uses them as they are; the
        single variant (each arm alone, Eq. 21-22) keeps their arm-diagonal blocks (M*_ii, and each
        hand's Jacobian on its own arm's columns), so that one solve of the stacked law is the
        two arms' separate laws exactly (every matrix in it is block diagonal).
        """
        p = self.params
        key = (tracked, frames)
        sel = self._selection.get(key)
        if sel is None:
            sel = self._selection[key] = self._select(tracked, frames)
        world, torso, rows_of, own, idle = sel
        t = self.dyn.arm_terms(qpos, qvel, world, torso)
        J, pos, vel, a0 = rows_of(t)
        tau_cmd, ctrl = self._u, np.zeros(self.nu)
        if not _k.track(self._law_id, p.variant == "single", p.hold_untracked, t.M_star, t.C_star, J, pos, vel,
                        a0, p_d, v_d, a_d, q_rest, t.q_arm, t.dq_arm, p.kp, p.kd, p.kps, p.kds, p.damping, own, idle,
                        self._ids, self.limit, tau_cmd, ctrl):
            raise FloatingPointError(f"non-finite torque {tau_cmd} at qpos={np.asarray(qpos).tolist()}")
        if record:
            self.last = ControlInfo(tau_cmd.copy(), ctrl, tracked, p_d, pos.copy(), vel.copy())
        return ctrl

    def _select(self, tracked, frames):
        """For one (tracked hands, frames): which ArmTerms to compute (world, torso), a function
        ArmTerms -> (J, p, v, a0) of the tracked rows (stacking only when their frames differ), each
        row's own-arm columns (1) and the arms without a row (1)."""
        world, torso = "world" in frames, "torso" in frames
        own = np.zeros((3 * len(tracked), 14))
        idle = np.ones(14, dtype=np.bool_)
        for k, h in enumerate(tracked):
            own[3 * k: 3 * k + 3, FloatingTerms.arm_slice(h)] = 1.0
            idle[FloatingTerms.arm_slice(h)] = False
        names = {"world": ("J_W", "p_W", "v_W", "a_W"), "torso": ("J_B", "p_B", "v_B", "a_B")}
        rows = [(3 * HANDS.index(h), f) for h, f in zip(tracked, frames)]
        if not tracked:
            empty = (np.zeros((0, 14)), np.zeros(0), np.zeros(0), np.zeros(0))
            return world, torso, lambda t: empty, own, idle
        if len(set(frames)) == 1:  # one hand, or both (rows 0:6): a view of the stacked rows
            Jn, pn, vn, an = names[frames[0]]
            r = slice(rows[0][0], rows[-1][0] + 3)

            def rows_of(t):
                return getattr(t, Jn)[r], getattr(t, pn)[r], getattr(t, vn)[r], getattr(t, an)[r]
            return world, torso, rows_of, own, idle

        def stacked(t):
            parts = [[getattr(t, n)[i: i + 3] for n in names[f]] for i, f in rows]
            return tuple(np.ascontiguousarray(np.concatenate([pt[j] for pt in parts])) for j in range(4))
        return world, torso, stacked, own, idle

    def _check(self, qpos, qvel, refs) -> Mapping[str, HandReference]:
        nq, nv = self._nq, self._nv
        qpos, qvel = np.asarray(qpos), np.asarray(qvel)
        if qpos.shape != (nq,) or qvel.shape != (nv,):
            raise ValueError(f"qpos, qvel: expected shapes ({nq},), ({nv},), got {qpos.shape}, {qvel.shape}")
        # (a non-finite state is refused where it is converted: FreeFloatingDynamics.arm_terms)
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
    keeps the gripper axis parallel to the torso z, or, with ``free_hand_tilt="surface"``, a free
    gripper's axis along the surface normal (:class:`eva_gym.trackers.JointServoTracker`'s
    option of that name: a hand then latches level, and the torso's tilt is not handed on from
    stance to stance).

    :meth:`command_yaw` takes the env's ``hand_yaw`` action (with ``latched_law="servo"``): a hand
    holding alone is the stance servo's, whose IK steers its relative yaw.
    """

    per_physics_step = True

    def __init__(self, params: ControllerParams | None = None, latched_law: str = "eq37",
                 velocity_feedforward: bool = False, ik_posture: bool = False, free_hand_tilt: str = "torso") -> None:
        self.params = ControllerParams() if params is None else params
        if latched_law not in LAWS + ("servo",):
            raise ValueError(f"latched_law: expected one of {LAWS + ('servo',)}, got {latched_law!r}")
        self.latched_law = latched_law
        self.velocity_feedforward = bool(velocity_feedforward)
        if ik_posture and latched_law != "servo":
            raise ValueError("ik_posture: needs latched_law='servo' (the servo's IK gives the posture)")
        self.ik_posture = bool(ik_posture)
        from eva_gym.trackers import FREE_HAND_TILTS

        if free_hand_tilt not in FREE_HAND_TILTS:
            raise ValueError(f"free_hand_tilt: expected one of {list(FREE_HAND_TILTS)}, got {free_hand_tilt!r}")
        if free_hand_tilt != "torso" and not self.ik_posture:
            raise ValueError("free_hand_tilt: needs latched_law='servo' and ik_posture=True (the servo's IK posture "
                             "carries the tilt to the free arms)")
        self.free_hand_tilt = free_hand_tilt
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
            self._stance_servo().prepare(model, data, robot)
            self._kp, self._kd = self._servo.servo_gains(robot)
            self._qadr = np.concatenate([robot.qpos_adr[h] for h in HANDS])
            self._dadr = np.concatenate([robot.dof_adr[h] for h in HANDS])
        self._v0 = np.zeros((len(HANDS), 3))
        self._a0 = np.zeros(3 * len(HANDS))
        # a subset of hands (HANDS order) -> its rows in the stacked (6,) targets
        self._rows = {**{(h,): slice(3 * i, 3 * i + 3) for i, h in enumerate(HANDS)}, tuple(HANDS): slice(0, 3 * len(HANDS))}
        self._p_key = None  # the last target (its bytes: the cheapest equality test), when it came, its velocity
        self._p_last = None
        self._t_last = 0.0
        self._v_ff = np.zeros((len(HANDS), 3))
        self._q_ref = None

    def command_yaw(self, psi_rad) -> None:
        """The env's ``hand_yaw`` command (:meth:`eva_gym.trackers.JointServoTracker.command_yaw`):
        a hand holding alone is the servo's (``latched_law="servo"``), so its relative yaw is
        steered by the servo's IK; refused with another ``latched_law``."""
        if self.latched_law != "servo":
            raise ValueError(f"PaperHandTracker.command_yaw: needs latched_law='servo' (a held hand's yaw is the "
                             f"servo's task), got latched_law={self.latched_law!r}")
        self._stance_servo().command_yaw(psi_rad)
        self._q_ref = None  # the servo's IK step again with the command (once per env step, as the env's servo)

    def _stance_servo(self):
        """The joint servo of held hands (``latched_law="servo"``), made once."""
        if self._servo is None:
            from eva_gym.trackers import JointServoTracker

            self._servo = JointServoTracker(free_hand_tilt=self.free_hand_tilt)
        return self._servo

    def relative_yaw(self, data) -> np.ndarray:
        """Each hand's relative yaw (2,), rad (:meth:`eva_gym.trackers.JointServoTracker.relative_yaw`)."""
        if self._servo is None:
            raise RuntimeError("PaperHandTracker.relative_yaw: needs latched_law='servo' and a reset")
        return self._servo.relative_yaw(data)

    def _torso(self, ctrl: TrackingController, data, hands: tuple[str, ...], P, V, q_rest) -> np.ndarray:
        """``ctrl``'s torques (all actuators) for these hands' torso-frame targets, their rows of
        the stacked targets P and velocities V."""
        r = self._rows[hands]
        return ctrl.torques(data.qpos, data.qvel, hands, ("torso",) * len(hands), P[r], V[r], self._a0[r], q_rest,
                            record=False)

    def __call__(self, model, data, p_target_B, latched) -> np.ndarray:
        """14 arm torques, N m, for torso-frame targets (2, 3) and latched flags (2,)."""
        if self._free is None:
            raise RuntimeError("PaperHandTracker: call reset(model, data, robot) first")
        p_target_B = np.asarray(p_target_B, dtype=float)
        if p_target_B.shape != (len(HANDS), 3):
            raise ValueError(f"p_target_B: expected shape ({len(HANDS)}, 3), got {p_target_B.shape}")
        latched = np.asarray(latched, dtype=bool)
        t = float(data.time)
        key = p_target_B.tobytes()
        if key != self._p_key:
            self._p_key = key
            if self.velocity_feedforward and self._p_last is not None and t > self._t_last:
                self._v_ff = (p_target_B - self._p_last) / (t - self._t_last)
            self._p_last, self._t_last = p_target_B.copy(), t
            self._q_ref = None
        v = self._v_ff if self.velocity_feedforward else self._v0
        P, V = p_target_B.ravel(), v.ravel()
        free_ctrl = self._free
        if not latched.any() or self.latched_law == self.params.law:
            return self._torso(free_ctrl, data, HANDS, P, V, free_ctrl._q_rest)[self._ids]
        free = tuple(h for i, h in enumerate(HANDS) if not latched[i])
        if self.latched_law == "servo" or self.params.variant == "single":
            # each arm its own law: the free ones the paper's, the held ones latched_law
            q_rest = free_ctrl._q_rest
            if self.latched_law == "servo":
                if self._q_ref is None:  # the IK step once per new target, as the env's servo tracker
                    self._q_ref = self._servo(model, data, p_target_B, latched)
                if self.ik_posture:
                    q_rest = q_rest.copy()
                    for i, h in enumerate(HANDS):
                        if not latched[i]:
                            q_rest[7 * i: 7 * i + 7] = self._q_ref[7 * i: 7 * i + 7]
                u_h = np.zeros(free_ctrl.nu)
                u_h[self._ids] = self._kp * (self._q_ref - data.qpos[self._qadr]) - self._kd * data.qvel[self._dadr]
            else:
                held = tuple(h for i, h in enumerate(HANDS) if latched[i])
                u_h = self._torso(self._held, data, held, P, V, self._held._q_rest)
            u = self._torso(free_ctrl, data, free, P, V, q_rest) if free else np.zeros(free_ctrl.nu)
            for i, h in enumerate(HANDS):
                if latched[i]:
                    ids = free_ctrl.robot.actuator_ids[h]
                    u[ids] = u_h[ids]
        # combined variant with a law of its own for held hands: the held law on both
        else:
            u = self._torso(self._held, data, HANDS, P, V, self._held._q_rest)
        return u[self._ids]
