"""Free-floating dynamics of the two-arm robot at one state (paper Sec. II Eq. 5, Sec. IV Eq. 23-29).

Numeric Pinocchio on the model of robot.xml (:func:`eva_gym.pin_model.build_pinocchio_model`);
MuJoCo states enter through :mod:`eva_gym.pin_model`'s converters only.

Coordinates of the blocks of Eq. 5 (``M_rr``, ``M_ra``, ``M_aa``, ``c_r``, ``c_a``)
----------------------------------------------------------------------------------
The paper writes the base twist in the inertial frame. We use
``v_b = [v_O_W; omega_W]``: the velocity of the torso origin O (the free joint's frame) and the
torso's angular velocity, both in world axes (Pinocchio's LOCAL_WORLD_ALIGNED twist of the torso).
Arm coordinates are the 14 joint rates, left arm (7) then right arm (7), shoulder to wrist.
In these coordinates, with G = blockdiag(I_3, R_WB, I_14) mapping MuJoCo's qvel onto
[v_b; q_dot], MuJoCo's mass matrix is G^T M G and its qfrc_bias is G^T c (G_dot qvel = 0).

What does not depend on that choice: the reduced arm dynamics M*, C* (Eq. 23-24), the
generalized Jacobian J_g (Eq. 28) and the hand's drift acceleration (Eq. 29) are physical
(no external wrench on the robot), so any base parameterisation gives the same numbers.

Eq. 29's drift is computed exactly as the grasp site's classical acceleration with every arm
joint acceleration zero and the base acceleration the free-floating dynamics then give
(M_rr a_b + c_r = 0, no external wrench). :meth:`FreeFloatingDynamics.terms` also splits it into
J_g_dot q_dot (Pinocchio's Jacobian time variation, M_dot = C + C^T) and v_ge_dot.

``c_a`` also holds the arms' joint damping (robot.xml's ``damping``, read by Pinocchio):
the controllers must cancel it like any other velocity-dependent force, and MuJoCo applies it.
MuJoCo's qfrc_bias does not include it; :attr:`FloatingTerms.c_a_bias` is the part that does.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from baselines.control import kernels as _k

from eva_gym.pin_model import build_pinocchio_model, q_mj_to_pin, v_mj_to_pin, v_pin_to_mj
from eva_gym.robot import RobotInfo, grasp_site, robot_info
from eva_gym.scenario import HANDS

N_BASE = 6
_LWA = pin.LOCAL_WORLD_ALIGNED
_ROWS = (slice(0, 3), slice(3, 6))  # a hand's rows in ArmTerms' stacked arrays, HANDS order


@dataclass
class FloatingTerms:
    """Eq. 5 blocks, Eq. 23-24 reduced dynamics, Eq. 28 Jacobians and Eq. 29 drift at one state.

    Arm index order everywhere: left arm joints 0..6, right arm joints 7..13 (``arm_slice(hand)``).
    Units: kg, kg m, kg m^2 in M; N, N m in c; m/s per rad/s in J; m/s^2 in accelerations.
    """

    M_rr: np.ndarray
    """6x6 base inertia, v_b = [v_O_W; omega_W]."""
    M_ra: np.ndarray
    """6x14 base-arm coupling [M_r1 M_r2]."""
    M_aa: np.ndarray
    """14x14 arm inertia blockdiag(M_11, M_22) (the arms' cross block is zero: a tree)."""
    c_r: np.ndarray
    """6 base bias (Coriolis/centrifugal), generalized force conjugate to v_b."""
    c_a: np.ndarray
    """14 arm bias including joint damping, N m."""
    c_a_bias: np.ndarray
    """14 arm bias without damping (what MuJoCo calls qfrc_bias), N m."""
    M_star: np.ndarray
    """14x14 reduced arm inertia M_aa - M_ra^T M_rr^-1 M_ra (Eq. 23; diagonal blocks are M*_ii)."""
    C_star: np.ndarray
    """14 reduced arm bias c_a - M_ra^T M_rr^-1 c_r (Eq. 24), N m."""
    J_hand: dict[str, np.ndarray]
    """Per hand, 6x14 arm Jacobian J_i of the grasp site [linear; angular], world axes (Eq. 26)."""
    J_base: dict[str, np.ndarray]
    """Per hand, 6x6 base Jacobian J_b of the grasp site, for v_b = [v_O_W; omega_W] (Eq. 26)."""
    J_g: dict[str, np.ndarray]
    """Per hand, 6x14 generalized Jacobian J_i - J_b M_rr^-1 M_ra (Eq. 28) over both arms."""
    a_drift_W: dict[str, np.ndarray]
    """Per hand, J_g_dot q_dot + v_ge_dot (Eq. 29): grasp-site linear acceleration, m/s^2, when
    every arm joint acceleration is zero and no external wrench acts (momentum conserved)."""
    p_hand_W: dict[str, np.ndarray]
    """Per hand, grasp-site position, m."""
    v_hand_W: dict[str, np.ndarray]
    """Per hand, grasp-site linear velocity, m/s."""
    v_ge_W: dict[str, np.ndarray]
    """Per hand, J_b M_rr^-1 h (Eq. 27): hand velocity due to the system's momentum, m/s."""
    Jg_dot_qdot_W: dict[str, np.ndarray]
    """Per hand, J_g_dot q_dot (Eq. 29), linear rows, m/s^2 (J_g_dot from Pinocchio's Jacobian time
    variation and M_dot = C + C^T, Coriolis matrix)."""
    v_ge_dot_W: dict[str, np.ndarray]
    """Per hand, v_ge_dot = a_drift_W - Jg_dot_qdot_W (Eq. 29); zero when the momentum is zero."""
    q_arm: np.ndarray
    """14 arm joint angles, rad."""
    dq_arm: np.ndarray
    """14 arm joint rates, rad/s."""
    v_b: np.ndarray
    """6 base twist [v_O_W; omega_W]."""

    @staticmethod
    def arm_slice(hand: str) -> slice:
        """Columns of one arm in the 14 arm coordinates."""
        i = HANDS.index(hand)
        return slice(7 * i, 7 * i + 7)

    def single_arm(self, hand: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(M*_ii 7x7, C*_i 7, J_gi 6x7) of Eq. 21-24 and 28 for one arm treated alone."""
        s = self.arm_slice(hand)
        return self.M_star[s, s], self.C_star[s], self.J_g[hand][:, s]

    @property
    def momentum(self) -> np.ndarray:
        """h = M_rr v_b + M_ra q_dot (Eq. 25): spatial momentum about O, world axes [N s; N m s]."""
        return self.M_rr @ self.v_b + self.M_ra @ self.dq_arm


@dataclass
class ReducedTerms:
    """What a tracking controller needs: Eq. 23-24, 28 (position rows) and 29 for some arm columns."""

    M_star: np.ndarray
    """n x n reduced inertia over the selected arm columns (Eq. 23)."""
    C_star: np.ndarray
    """n reduced bias with joint damping (Eq. 24), N m."""
    J_g: dict[str, np.ndarray]
    """Per hand, 3 x n position rows of the generalized Jacobian (Eq. 28), m/rad."""
    a_drift_W: dict[str, np.ndarray]
    """Per hand, J_g_dot q_dot + v_ge_dot (Eq. 29), m/s^2."""
    p_hand_W: dict[str, np.ndarray]
    v_hand_W: dict[str, np.ndarray]
    q_arm: np.ndarray
    dq_arm: np.ndarray
    J_B: dict[str, np.ndarray] | None = None
    """(None unless ``torso_hands`` were asked for.) Per torso-frame hand, 3 x n Jacobian of the grasp site's position in the torso frame.
    It depends on the arm joints only (the torso's own motion cancels), m/rad."""
    a_drift_B: dict[str, np.ndarray] | None = None
    """Per torso-frame hand, d^2/dt^2 of that position at zero arm accelerations, m/s^2."""
    p_hand_B: dict[str, np.ndarray] | None = None
    """Per torso-frame hand, grasp site minus torso origin, torso axes, m."""
    v_hand_B: dict[str, np.ndarray] | None = None
    """Per torso-frame hand, its time derivative in the torso frame, m/s."""


@dataclass
class ArmTerms:
    """:meth:`FreeFloatingDynamics.arm_terms`: both arms (14 columns, left then right), both hands
    (rows 0:3 left, 3:6 right). World rows as :class:`ReducedTerms`' ``J_g`` ..., torso rows as
    its ``J_B`` ...; the left site's torso-frame rows are zero on the right arm's columns."""

    M_star: np.ndarray
    C_star: np.ndarray
    q_arm: np.ndarray
    dq_arm: np.ndarray
    J_W: np.ndarray
    a_W: np.ndarray
    p_W: np.ndarray
    v_W: np.ndarray
    J_B: np.ndarray
    a_B: np.ndarray
    p_B: np.ndarray
    v_B: np.ndarray

    @staticmethod
    def empty() -> "ArmTerms":
        z = np.zeros
        return ArmTerms(z((14, 14)), z(14), z(14), z(14), z((6, 14)), z(6), z(6), z(6),
                        z((6, 14)), z(6), z(6), z(6))


class FreeFloatingDynamics:
    """Evaluates :class:`FloatingTerms` at MuJoCo states; one instance per thread (owns pin.Data)."""

    def __init__(self, robot: RobotInfo | None = None, model: pin.Model | None = None) -> None:
        self.robot = robot_info() if robot is None else robot
        self.model = build_pinocchio_model() if model is None else model
        self.data = self.model.createData()
        m = self.model
        if m.nv != N_BASE + 14:
            raise ValueError(f"expected a floating base with 14 arm joints, got nv={m.nv}")
        idx = []
        for hand in HANDS:
            for name in self.robot.joint_names[hand]:
                idx.append(m.joints[m.getJointId(name)].idx_v)
        self.arm_v = np.array(idx)
        mj_adr = np.concatenate([self.robot.dof_adr[h] for h in HANDS])
        if not np.array_equal(self.arm_v, mj_adr):
            raise ValueError("Pinocchio and MuJoCo order the arm joints differently")
        self.frame = {h: m.getFrameId(grasp_site(h)) for h in HANDS}
        self.damping = np.asarray(m.damping)[self.arm_v].copy()
        self.arm_q = np.concatenate([self.robot.qpos_adr[h] for h in HANDS])
        if (not np.array_equal(self.arm_v, np.arange(N_BASE, N_BASE + 14)) or m.nq != 7 + 14
                or not np.array_equal(self.arm_q, np.arange(7, 21))):
            raise ValueError("expected the free joint first, then the 14 arm joints (left, right)")
        # arm_terms' buffers, and the fixed-base copy (torso at the origin) for torso-frame tasks
        self._a = np.zeros(m.nv)
        self._a14 = np.zeros(14)
        self._q = np.zeros(m.nq)
        self._v = np.zeros(m.nv)
        self._X = np.empty((N_BASE, 15))
        self._J6x20 = np.zeros((6, m.nv))
        self._damping_arm = np.asarray(m.damping, dtype=float)[N_BASE:].copy()
        self._frames = tuple(self.frame[h] for h in HANDS)
        self._fixed = pin.buildReducedModel(m, [1], pin.neutral(m))
        self._fixed_data = self._fixed.createData()
        self._fixed_frames = tuple(self._fixed.getFrameId(grasp_site(h)) for h in HANDS)
        if self._fixed.nv != 14:
            raise ValueError(f"fixed-base model: expected 14 arm joints, got {self._fixed.nv}")
        self._out = ArmTerms.empty()
        self._spans: dict[tuple[str, ...], slice] = {}

    def terms(self, qpos_mj, qvel_mj) -> FloatingTerms:
        """All terms at a MuJoCo state (qpos 21, qvel 20)."""
        m, d = self.model, self.data
        q = q_mj_to_pin(qpos_mj)
        v = v_mj_to_pin(qpos_mj, qvel_mj)
        M = pin.crba(m, d, q)
        M = np.triu(M) + np.triu(M, 1).T
        c = pin.nonLinearEffects(m, d, q, v)  # gravity is zero: Coriolis/centrifugal only
        av = self.arm_v
        Mrr, Mra, Maa = M[:6, :6], M[:6, av], M[np.ix_(av, av)]
        dq = v[av]
        c_a_bias = c[av]
        c_a = c_a_bias + self.damping * dq
        c_r = c[:6]

        # Reduced dynamics in Pinocchio's own base coordinates: Eq. 23-24 and 28 are invariant.
        X = np.linalg.solve(Mrr, np.column_stack([Mra, c_r]))
        Minv_Mra, Minv_cr = X[:, :14], X[:, 14]
        M_star = Maa - Mra.T @ Minv_Mra
        M_star = 0.5 * (M_star + M_star.T)
        C_star = c_a - Mra.T @ Minv_cr

        # Zero arm accelerations and zero external wrench: M_rr a_b + c_r = 0 fixes the base.
        a = self._a
        a[:] = 0.0
        a[:6] = -Minv_cr
        pin.forwardKinematics(m, d, q, v, a)
        pin.computeJointJacobians(m, d, q)
        R = d.oMi[1].rotation  # torso joint, world from torso
        Rb = np.zeros((6, 6))
        Rb[:3, :3] = R
        Rb[3:, 3:] = R
        J_hand, J_base, J_g, a_drift, p_hand, v_hand, v_ge = {}, {}, {}, {}, {}, {}, {}
        h_pin = Mrr @ v[:6] + Mra @ dq
        for hand in HANDS:
            f = self.frame[hand]
            pin.updateFramePlacement(m, d, f)
            J = pin.getFrameJacobian(m, d, f, pin.LOCAL_WORLD_ALIGNED)
            Jb_pin, Ja = J[:, :6], J[:, av]
            J_hand[hand] = Ja
            J_base[hand] = Jb_pin @ Rb.T
            J_g[hand] = Ja - Jb_pin @ Minv_Mra
            a_drift[hand] = pin.getFrameClassicalAcceleration(m, d, f, pin.LOCAL_WORLD_ALIGNED).linear.copy()
            p_hand[hand] = d.oMf[f].translation.copy()
            v_hand[hand] = pin.getFrameVelocity(m, d, f, pin.LOCAL_WORLD_ALIGNED).linear.copy()
            v_ge[hand] = (Jb_pin @ np.linalg.solve(Mrr, h_pin))[:3]

        # Eq. 29's split: d/dt (J_i - J_b X) with X = M_rr^-1 M_ra, M_dot = C + C^T (Pinocchio's
        # base coordinates throughout; J_g and its derivative do not depend on them).
        Cm = pin.computeCoriolisMatrix(m, d, q, v)
        Mdot = Cm + Cm.T
        Xdot = np.linalg.solve(Mrr, Mdot[:6, av] - Mdot[:6, :6] @ Minv_Mra)
        pin.computeJointJacobiansTimeVariation(m, d, q, v)
        Jg_dot_qdot, v_ge_dot = {}, {}
        for hand in HANDS:
            f = self.frame[hand]
            pin.updateFramePlacement(m, d, f)
            J = pin.getFrameJacobian(m, d, f, pin.LOCAL_WORLD_ALIGNED)
            Jd = pin.getFrameJacobianTimeVariation(m, d, f, pin.LOCAL_WORLD_ALIGNED)
            Jg_dot = Jd[:, av] - Jd[:, :6] @ Minv_Mra - J[:, :6] @ Xdot
            Jg_dot_qdot[hand] = (Jg_dot @ dq)[:3]
            v_ge_dot[hand] = a_drift[hand] - Jg_dot_qdot[hand]

        # Eq. 5 base blocks in v_b = [v_O_W; omega_W]: v_pin = blockdiag(R^T, R^T) v_b on the base.
        # The bias picks up M_pin T_dot v_b, non-zero on the linear block only (-omega_B x v_B).
        sdot = -np.cross(v[3:6], v[0:3])
        c_shift = M[:, :3] @ sdot
        v_b = Rb @ v[:6]
        return FloatingTerms(
            M_rr=Rb @ Mrr @ Rb.T,
            M_ra=Rb @ Mra,
            M_aa=Maa,
            c_r=Rb @ (c_r + c_shift[:6]),
            c_a=c_a + c_shift[av],
            c_a_bias=c_a_bias + c_shift[av],
            M_star=M_star,
            C_star=C_star,
            J_hand=J_hand,
            J_base=J_base,
            J_g=J_g,
            a_drift_W=a_drift,
            p_hand_W=p_hand,
            v_hand_W=v_hand,
            v_ge_W=v_ge,
            Jg_dot_qdot_W=Jg_dot_qdot,
            v_ge_dot_W=v_ge_dot,
            q_arm=np.asarray(qpos_mj, float)[self.arm_q],
            dq_arm=dq,
            v_b=v_b,
        )

    def arm_terms(self, qpos_mj, qvel_mj, world: bool = True, torso: bool = False) -> "ArmTerms":
        """Both arms' reduced dynamics and both hands' task terms at one state: the 1 kHz path.

        ``world``: the inertial-frame task terms (Eq. 28 position rows, Eq. 29 drift, the site's
        position and velocity); ``torso``: the torso-frame ones (``J_B`` ...). The site's position
        in the torso frame is a function of the arm joints alone, so those come from a fixed-base
        copy of the model (the torso at the origin): its world quantities are the torso-frame
        ones, its drift the fixed-base one.

        One CRBA and one RNEA on the free-floating model, one forward pass per frame asked for;
        the state conversion (eva_gym.pin_model's table) and Eq. 23-24 and 28 in compiled kernels
        (:mod:`baselines.control.kernels`). Issue 23 asks a two-arm controller step to take
        <= 50 us; ``python -m benchmarks --only control`` measures it. The returned object and its
        arrays are this instance's buffers, overwritten by the next call; its values equal
        :meth:`terms`' (tested).
        """
        m, d = self.model, self.data
        qpos = np.asarray(qpos_mj, dtype=float)
        qvel = np.asarray(qvel_mj, dtype=float)
        q, v, out = self._q, self._v, self._out
        if qpos.shape != (m.nq,) or qvel.shape != (m.nv,):
            raise ValueError(f"qpos, qvel: expected shapes ({m.nq},), ({m.nv},), got {qpos.shape}, {qvel.shape}")
        if not _k.mj_to_pin(qpos, qvel, q, v):
            raise ValueError("qpos, qvel: non-finite state (or a zero quaternion)")
        M = pin.crba(m, d, q)  # Pinocchio >= 3 returns it symmetric (checked in the tests)
        c = pin.nonLinearEffects(m, d, q, v)
        X = self._X
        dq = qvel[6:]
        if not _k.reduced_dynamics(M, c, self._damping_arm, dq, out.M_star, out.C_star, X):
            raise np.linalg.LinAlgError("base inertia M_rr not positive definite")
        out.q_arm = qpos[7:]
        out.dq_arm = dq
        if world:
            a = self._a
            a[:6] = -X[:, 14]
            pin.forwardKinematics(m, d, q, v, a)
            pin.computeJointJacobians(m, d)
            Jf = self._J6x20
            for r, f in zip(_ROWS, self._frames):
                oMf = pin.updateFramePlacement(m, d, f)
                Jf[r] = pin.getFrameJacobian(m, d, f, _LWA)[:3]
                out.a_W[r] = pin.getFrameClassicalAcceleration(m, d, f, _LWA).linear
                out.p_W[r] = oMf.translation
            _k.generalized_jacobian(Jf, X, v, out.J_W, out.v_W)  # Eq. 28
        if torso:
            mb, db = self._fixed, self._fixed_data
            pin.forwardKinematics(mb, db, out.q_arm, dq, self._a14)
            pin.computeJointJacobians(mb, db)
            for r, f in zip(_ROWS, self._fixed_frames):
                oMf = pin.updateFramePlacement(mb, db, f)
                out.J_B[r] = pin.getFrameJacobian(mb, db, f, _LWA)[:3]
                out.a_B[r] = pin.getFrameClassicalAcceleration(mb, db, f, _LWA).linear
                out.p_B[r] = oMf.translation
            np.matmul(out.J_B, dq, out=out.v_B)
        return out

    def reduced(self, qpos_mj, qvel_mj, arms: tuple[str, ...], hands: tuple[str, ...],
                torso_hands: tuple[str, ...] = ()) -> ReducedTerms:
        """The controllers' subset of :meth:`terms`, for the joints of ``arms`` and the sites of ``hands``.

        ``arms=("right",)`` gives the right arm alone (Eq. 21-24, the paper's controllers: the
        diagonal block of the 14-joint terms); ``arms=("left", "right")`` the combined 14-joint
        reduced dynamics. ``torso_hands`` also get the torso-frame task terms (``J_B`` ...).
        A dict-keyed view of :meth:`arm_terms` (copies, safe to keep).
        """
        s = self._span(arms)
        c = slice(s.start - N_BASE, s.stop - N_BASE)
        t = self.arm_terms(qpos_mj, qvel_mj, world=bool(hands), torso=bool(torso_hands))
        rows = dict(zip(HANDS, _ROWS))
        out = ReducedTerms(t.M_star[c, c].copy(), t.C_star[c].copy(),
                           {h: t.J_W[rows[h], c].copy() for h in hands},
                           {h: t.a_W[rows[h]].copy() for h in hands},
                           {h: t.p_W[rows[h]].copy() for h in hands},
                           {h: t.v_W[rows[h]].copy() for h in hands},
                           t.q_arm[c].copy(), t.dq_arm[c].copy())
        if torso_hands:
            out.J_B = {h: t.J_B[rows[h], c].copy() for h in torso_hands}
            out.a_drift_B = {h: t.a_B[rows[h]].copy() for h in torso_hands}
            out.p_hand_B = {h: t.p_B[rows[h]].copy() for h in torso_hands}
            out.v_hand_B = {h: t.v_B[rows[h]].copy() for h in torso_hands}
        return out

    def _span(self, arms: tuple[str, ...]) -> slice:
        """Contiguous Pinocchio velocity indices of these arms (one arm, or both in HANDS order)."""
        key = tuple(arms)
        s = self._spans.get(key)
        if s is None:
            if key not in ((h,) for h in HANDS) and key != tuple(HANDS):
                raise ValueError(f"arms: expected one of {[(h,) for h in HANDS] + [tuple(HANDS)]}, got {arms!r}")
            idx = np.concatenate([self.arm_v[FloatingTerms.arm_slice(h)] for h in key])
            s = slice(int(idx[0]), int(idx[-1]) + 1)
            assert s.stop - s.start == idx.size
            self._spans[key] = s
        return s

    def zero_momentum_qvel(self, qpos_mj, dq_arm) -> np.ndarray:
        """MuJoCo qvel (20) with these 14 arm rates and the base twist that makes h = 0."""
        m, d = self.model, self.data
        q = q_mj_to_pin(qpos_mj)
        M = pin.crba(m, d, q)
        M = np.triu(M) + np.triu(M, 1).T
        v = np.zeros(m.nv)
        v[self.arm_v] = dq_arm
        v[:6] = -np.linalg.solve(M[:6, :6], M[:6, self.arm_v] @ np.asarray(dq_arm, float))
        return v_pin_to_mj(q, v)
