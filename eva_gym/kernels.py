"""Compiled per-step arithmetic of the env: the default tracker's IK step, the observation, the
weld wrench readout and the nearest-graspable query (numba, ``cache=True``).

Why: an env step runs 20 physics steps in one ``mj_step`` call (~250-400 us here) and then
Python. Written in numpy, that Python cost about 200 us a step: dozens of small-array calls at
~1 us each, slower still right after ``mj_step`` has evicted the caches. These kernels do the same
arithmetic in one compiled call each, equal to the numpy code they replace up to round-off: the
IK's 6x6 solve is a Cholesky factorization instead of LAPACK's LU, the arms' Jacobians come from
the hinge axes and anchors instead of ``mj_jacSite``, the rotation error is MuJoCo's quaternion
functions written out (``tests/test_kernels.py`` checks them against numpy references and
MuJoCo's own functions; a 1500-step replay of each env id agreed to 1e-12 with every grasp,
slip and termination the same).

They read MuJoCo's arrays (``data.xpos``, ``data.site_xpos``, ``data.xaxis``...) passed in as
numpy views (the env and the tracker make them once per MjData) and write into preallocated
outputs; the MuJoCo calls themselves stay in Python. The first call compiles them (about 7 s here on a clean cache, once per install: numba
caches the machine code next to this file, or in ``NUMBA_CACHE_DIR``), later processes load the
cache (under a second).

The graspables come as :func:`eva_gym.latch.graspable_arrays` builds them: ``rails`` (n_rails, 8)
= start point ``a`` (3), axis ``b - a`` (3), ``1 / |b - a|^2``, ``|b - a|``; ``surf`` (9,) = the
surface's unit normal (3), a point of its grasp plane (3), and its height and slopes
(h, slope_x, slope_y); ``surf_on`` whether the surface is graspable.
"""
from __future__ import annotations

import math

import mujoco
import numba
import numpy as np

_jit = numba.njit(cache=True, nogil=True)


def as_slice(idx, view_of: str | None = None):
    """``idx`` (ints) as a slice when it is an ascending, evenly spaced run: indexing a MuJoCo
    array with it gives a view (no gather, and it stays live across steps), not a copy.

    Otherwise ``idx`` itself as an array, or, when ``view_of`` names what needs the view, a
    ValueError saying so.
    """
    idx = np.asarray(idx, dtype=np.int64).ravel()
    if idx.size == 1:
        return slice(int(idx[0]), int(idx[0]) + 1)
    if idx.size:
        step = int(idx[1] - idx[0])
        if step > 0 and np.all(np.diff(idx) == step):
            return slice(int(idx[0]), int(idx[-1]) + 1, step)
    if view_of is not None:
        raise ValueError(f"{view_of}: ids {idx.tolist()} must be ascending and evenly spaced (a view of MuJoCo's arrays)")
    return idx



class DataViews:
    """Views into one MjData's arrays for the kernels, made by ``build(data)`` the first time
    :meth:`of` sees that MjData and kept (slicing costs ~1 us a call).

    Keyed on ``id(data)``. Copies and pickles start empty: a deep copy's arrays would be copies,
    not views into any MjData, so they are rebuilt on first use.
    """

    _id: int | None = None
    _views: tuple = ()

    def of(self, data, build) -> tuple:
        """The views of ``data``: ``build(data)`` once per MjData."""
        if self._id != id(data):
            self._views = build(data)
            self._id = id(data)
        return self._views

    def __getstate__(self):
        return {}


@_jit
def nearest_points(p_W, rails, surf, surf_on, out_q, out_d, out_i, out_s):
    """Nearest graspable point ``out_q[i]`` (3,), its distance ``out_d[i]``, graspable id
    ``out_i[i]`` (rail index, or -1 for the surface) and arc length ``out_s[i]`` along the rail
    (0 on the surface) for each row of ``p_W``.

    The geometry of :func:`eva_gym.latch.nearest_graspable`: the closest point of each rail's axis
    segment (the first rail wins a tie), then the surface's grasp plane if graspable and closer.
    With no graspable at all the distance is inf, the id -2 and the point 0.
    """
    for i in range(p_W.shape[0]):
        px, py, pz = p_W[i, 0], p_W[i, 1], p_W[i, 2]
        best_d2 = math.inf
        qbx, qby, qbz = 0.0, 0.0, 0.0
        best_i, best_s = -2, 0.0
        for r in range(rails.shape[0]):
            ax, ay, az = rails[r, 0], rails[r, 1], rails[r, 2]
            bx, by, bz = rails[r, 3], rails[r, 4], rails[r, 5]
            t = ((px - ax) * bx + (py - ay) * by + (pz - az) * bz) * rails[r, 6]
            t = 0.0 if t < 0.0 else (1.0 if t > 1.0 else t)
            qx, qy, qz = ax + t * bx, ay + t * by, az + t * bz
            d2 = (px - qx) ** 2 + (py - qy) ** 2 + (pz - qz) ** 2
            if d2 < best_d2:
                best_d2 = d2
                qbx, qby, qbz = qx, qy, qz
                best_i, best_s = r, t * rails[r, 7]
        dist = math.sqrt(best_d2)
        if surf_on:
            nx, ny, nz = surf[0], surf[1], surf[2]
            h = (px - surf[3]) * nx + (py - surf[4]) * ny + (pz - surf[5]) * nz
            if abs(h) < dist:
                dist = abs(h)
                qbx, qby, qbz = px - h * nx, py - h * ny, pz - h * nz
                best_i, best_s = -1, 0.0
        out_q[i, 0], out_q[i, 1], out_q[i, 2] = qbx, qby, qbz
        out_d[i] = dist
        out_i[i] = best_i
        out_s[i] = best_s


@_jit
def nearest_point(p, rails, surf, surf_on, out_q):
    """:func:`nearest_points` for one point ``p`` (3,): the point into ``out_q`` (3,), and
    (graspable id, distance, arc length) returned as Python numbers."""
    q, dist, ids, arcs = np.empty((1, 3)), np.empty(1), np.empty(1, np.int64), np.empty(1)
    nearest_points(p.reshape(1, 3), rails, surf, surf_on, q, dist, ids, arcs)
    out_q[0], out_q[1], out_q[2] = q[0, 0], q[0, 1], q[0, 2]
    return ids[0], dist[0], arcs[0]


@_jit
def _to_body(v0, v1, v2, R, a):
    """Row ``a`` of R^T v: the component of a world vector along body axis ``a``."""
    return v0 * R[0, a] + v1 * R[1, a] + v2 * R[2, a]


@_jit
def _hinge_lever(xaxis, xanchor, jj, site):
    """``a x (site - x)`` for hinge joint ``jj`` (world axis ``a``, anchor ``x``): the site's
    velocity per unit joint rate, world (its column of ``mj_jacSite``'s position Jacobian)."""
    a0, a1, a2 = xaxis[jj, 0], xaxis[jj, 1], xaxis[jj, 2]
    d0, d1, d2 = site[0] - xanchor[jj, 0], site[1] - xanchor[jj, 1], site[2] - xanchor[jj, 2]
    return a1 * d2 - a2 * d1, a2 * d0 - a0 * d2, a0 * d1 - a1 * d0


@_jit
def rotation_error(out, goal_quat, quat):
    """The rotation vector of ``R_goal^T R`` (3,) from unit quaternions (w, x, y, z): MuJoCo's
    ``mju_negQuat``, ``mju_mulQuat`` and ``mju_quat2Vel(.., dt=1)`` written out (angle in
    [-pi, pi])."""
    aw, ax, ay, az = goal_quat[0], -goal_quat[1], -goal_quat[2], -goal_quat[3]
    bw, bx, by, bz = quat[0], quat[1], quat[2], quat[3]
    w = aw * bw - ax * bx - ay * by - az * bz
    x = aw * bx + ax * bw + ay * bz - az * by
    y = aw * by - ax * bz + ay * bw + az * bx
    z = aw * bz + ax * by - ay * bx + az * bw
    n = math.sqrt(x * x + y * y + z * z)
    if n < 1e-15:  # mjMINVAL: no rotation (the axis is arbitrary, the angle 0)
        out[0], out[1], out[2] = 0.0, 0.0, 0.0
        return
    angle = 2.0 * math.atan2(n, w)
    if angle > math.pi:
        angle -= 2.0 * math.pi
    k = angle / n
    out[0], out[1], out[2] = x * k, y * k, z * k


OBSERVE_PARTS = ("torso_position_error_W", "torso_rotation_error", "torso_linear_velocity_W",
                 "torso_angular_velocity_B", "joint_positions", "joint_velocities", "hand_positions_B",
                 "hand_velocities_B", "latched", "nearest_rail_point_B", "hand_to_rail_B", "time_left")
"""The observation parts :func:`observe` writes, in the order of its ``at`` argument."""
CRAWL_PARTS = ("goal_position_B", "goal_yaw_B", "rail_map_B", "rail_map_mask")
"""The parts :func:`crawl_extras` writes, in the order of its ``at`` argument."""


def part_offsets(structure: dict, parts) -> np.ndarray:
    """Where each of ``parts`` starts in an observation, from an ``observation_structure`` (name ->
    slice): the ``at`` argument of :func:`observe` and :func:`crawl_extras`, so that the layout is
    stated once (:data:`eva_gym.env.OBSERVATION_STRUCTURE`) and the kernels follow it. Passed as an
    argument, not read as a global: numba freezes globals into its cached machine code, which would
    not see a changed layout."""
    return np.array([structure[k].start for k in parts], dtype=np.int64)


@_jit
def observe(o, at, p, R, quat, goal_pos, goal_quat, qvel, qpos_arm, qvel_arm, sites, xaxis, xanchor, j0, j1, rails,
            surf, surf_on, shoulders, latched0, latched1, t_left, q_W, dist, scal, rpy):
    """Fill the observation ``o``, see :data:`eva_gym.env.OBSERVATION_STRUCTURE`; ``at``: where
    each of :data:`OBSERVE_PARTS` starts (:func:`part_offsets`).

    ``p``, ``R``, ``quat``: torso position, rotation matrix (3, 3) and quaternion; ``goal_pos``,
    ``goal_quat`` the goal's; ``sites`` (2, 3) the grasp sites;
    ``xaxis``, ``xanchor``: MuJoCo's joint axes and anchors (world), the arms' hinges from joint
    ids ``j0`` and ``j1`` (the sites' velocities relative to the torso: ``sum_j (a_j x (site -
    x_j)) qdot_j``); ``qpos_arm``, ``qvel_arm`` (14,); ``latched0``, ``latched1`` (bool) and
    ``t_left`` (fraction of T left) go in as they are. Writes the nearest graspable points ``q_W``
    (2, 3) and distances ``dist`` (2,); ``scal`` = (position error m, rotation error rad, speed m/s,
    angular speed rad/s, torso height above the surface plane m, distance of the nearest shoulder
    (``shoulders`` (2, 3)) to a graspable m); ``rpy`` the torso's roll, pitch, yaw
    (:func:`eva_gym.robot.matrix_to_rpy`). ``surf[6:9]`` = (h, slope_x, slope_y) of the surface.
    """
    i_pos, i_rot, i_lin, i_ang, i_q, i_qd = at[0], at[1], at[2], at[3], at[4], at[5]
    i_hand, i_hvel, i_lat, i_near, i_to, i_t = at[6], at[7], at[8], at[9], at[10], at[11]
    dp0, dp1, dp2 = p[0] - goal_pos[0], p[1] - goal_pos[1], p[2] - goal_pos[2]
    o[i_pos], o[i_pos + 1], o[i_pos + 2] = dp0, dp1, dp2
    rotation_error(o[i_rot:i_rot + 3], goal_quat, quat)
    for k in range(3):
        o[i_lin + k] = qvel[k]
        o[i_ang + k] = qvel[3 + k]
    for k in range(14):
        o[i_q + k] = qpos_arm[k]
        o[i_qd + k] = qvel_arm[k]
    o[i_lat] = 1.0 if latched0 else 0.0
    o[i_lat + 1] = 1.0 if latched1 else 0.0
    o[i_t] = t_left
    ids, arcs = np.empty(2, np.int64), np.empty(2)
    nearest_points(sites, rails, surf, surf_on, q_W, dist, ids, arcs)
    for i in range(2):
        jb = j0 if i == 0 else j1
        s0, s1, s2 = sites[i, 0] - p[0], sites[i, 1] - p[1], sites[i, 2] - p[2]
        r0, r1, r2 = q_W[i, 0] - p[0], q_W[i, 1] - p[1], q_W[i, 2] - p[2]
        # the site's velocity from the arm joints alone (relative to the torso), world then body
        v0, v1, v2 = 0.0, 0.0, 0.0
        for j in range(7):
            qd = qvel_arm[7 * i + j]
            c0, c1, c2 = _hinge_lever(xaxis, xanchor, jb + j, sites[i])
            v0 += c0 * qd
            v1 += c1 * qd
            v2 += c2 * qd
        for a in range(3):
            pb = _to_body(s0, s1, s2, R, a)
            qb = _to_body(r0, r1, r2, R, a)
            o[i_hand + 3 * i + a] = pb
            o[i_hvel + 3 * i + a] = _to_body(v0, v1, v2, R, a)
            o[i_near + 3 * i + a] = qb
            o[i_to + 3 * i + a] = qb - pb
    scal[0] = math.sqrt(dp0 * dp0 + dp1 * dp1 + dp2 * dp2)
    r0, r1, r2 = o[i_rot], o[i_rot + 1], o[i_rot + 2]
    scal[1] = math.sqrt(r0 * r0 + r1 * r1 + r2 * r2)
    scal[2] = math.sqrt(qvel[0] * qvel[0] + qvel[1] * qvel[1] + qvel[2] * qvel[2])
    scal[3] = math.sqrt(qvel[3] * qvel[3] + qvel[4] * qvel[4] + qvel[5] * qvel[5])
    scal[4] = p[2] - (surf[6] + surf[7] * p[0] + surf[8] * p[1])
    q_sh, d_sh = np.empty((2, 3)), np.empty(2)
    nearest_points(shoulders, rails, surf, surf_on, q_sh, d_sh, ids, arcs)
    scal[5] = min(d_sh[0], d_sh[1])
    sp = -R[2, 0]
    rpy[0] = math.atan2(R[2, 1], R[2, 2])
    rpy[1] = math.asin(1.0 if sp > 1.0 else (-1.0 if sp < -1.0 else sp))
    rpy[2] = math.atan2(R[1, 0], R[0, 0])


@_jit
def weld_wrenches(w, loads, held0, held1, eq, eq_active, nefc, efc_id, efc_type, efc_J, efc_force, equality, R, o,
                  sites, qfrc):
    """Each held hand's weld wrench ``w[i]`` = [f_W; tau_W about ``sites[i]``] (6,) and its load
    ``loads[i]`` = (|f|, |tau|), for a model whose equalities are all welds and whose constraint
    Jacobian ``efc_J`` (flat, ``nefc * nv``) is dense.

    The hand's weld (id ``eq[i]``) owns the 6 rows after those of the active welds with lower ids
    (MuJoCo puts equality rows first, in id order); ``qfrc = J_rows^T f_rows`` over just them is the
    weld's generalized force (the other rows' forces do not act through it), then
    :func:`wrench_from_qfrc`. Returns a bitmask of the held hands (bit ``i``) whose rows were not
    where expected: the caller reads those with ``mj_mulJacTVec`` over every row instead.
    """
    nv = qfrc.shape[0]
    miss = 0
    for i in range(2):
        if not (held0 if i == 0 else held1):
            continue
        r0 = 0
        for e in range(eq_active.shape[0]):
            if e < eq[i] and eq_active[e]:
                r0 += 6
        if not (r0 + 6 <= nefc and efc_id[r0] == eq[i] and efc_id[r0 + 5] == eq[i] and efc_type[r0] == equality):
            miss |= 1 << i
            continue
        for j in range(nv):
            qfrc[j] = 0.0
        for r in range(r0, r0 + 6):
            fr = efc_force[r]
            if fr != 0.0:
                for j in range(nv):
                    qfrc[j] += efc_J[r * nv + j] * fr
        wrench_from_qfrc(w[i], qfrc, R, o, sites[i])
        loads[i, 0] = math.sqrt(w[i, 0] * w[i, 0] + w[i, 1] * w[i, 1] + w[i, 2] * w[i, 2])
        loads[i, 1] = math.sqrt(w[i, 3] * w[i, 3] + w[i, 4] * w[i, 4] + w[i, 5] * w[i, 5])
    return miss


@_jit
def wrench_from_qfrc(w, qfrc, R, o, p):
    """[f_W; tau_W about ``p``] (6,) of a wrench on the hand from its generalized force ``qfrc``.

    Restricted to the torso's free joint a wrench acting at ``p`` gives ``[f_W; R^T (tau + (p - o)
    x f)]`` (``o``, ``R``: the torso's origin and rotation matrix); this inverts that relation.
    """
    f0, f1, f2 = qfrc[0], qfrc[1], qfrc[2]
    d0, d1, d2 = p[0] - o[0], p[1] - o[1], p[2] - o[2]
    w[0], w[1], w[2] = f0, f1, f2
    c0, c1, c2 = d1 * f2 - d2 * f1, d2 * f0 - d0 * f2, d0 * f1 - d1 * f0
    w[3] = (R[0, 0] * qfrc[3] + R[0, 1] * qfrc[4] + R[0, 2] * qfrc[5]) - c0
    w[4] = (R[1, 0] * qfrc[3] + R[1, 1] * qfrc[4] + R[1, 2] * qfrc[5]) - c1
    w[5] = (R[2, 0] * qfrc[3] + R[2, 1] * qfrc[4] + R[2, 2] * qfrc[5]) - c2


@_jit
def clip_action(a, out, p_bar, eps, p_target):
    """``out = clip(a, -1, 1)``; returns the index of the first non-finite entry of ``a``, or -1.

    With ``p_target`` of shape (2, 3) (``control_mode="hand_target"``) also the hands' targets
    ``p_target[i] = p_bar[i] + eps * out[4 i: 4 i + 3]`` (Eq. 13's box); pass a (0, 3) array
    otherwise.
    """
    for i in range(a.shape[0]):
        x = float(a[i])
        if not math.isfinite(x):
            return i
        out[i] = -1.0 if x < -1.0 else (1.0 if x > 1.0 else x)
    for i in range(p_target.shape[0]):
        for k in range(3):
            p_target[i, k] = p_bar[i, k] + eps[k] * out[4 * i + k]
    return -1


_BADQPOS, _BADQVEL, _BADQACC = (int(mujoco.mjtWarning.mjWARN_BADQPOS), int(mujoco.mjtWarning.mjWARN_BADQVEL),
                                int(mujoco.mjtWarning.mjWARN_BADQACC))


@_jit
def bad_state_warnings(warning_number):
    """How often MuJoCo flagged a bad qpos, qvel or qacc (``data.warning.number``)."""
    return int(warning_number[_BADQPOS]) + int(warning_number[_BADQVEL]) + int(warning_number[_BADQACC])


@_jit
def diverged(qvel, qpos_root, warning_number, warnings0, bound):
    """A blow-up: MuJoCo's bad-state check fired since ``warnings0`` (it resets mjData then), or
    :func:`state_bound` is not below ``bound``."""
    if bad_state_warnings(warning_number) != warnings0:
        return True
    return not state_bound(qvel, qpos_root) < bound


@_jit
def state_bound(qvel, qpos_root):
    """max |qvel| + max |qpos_root|, or inf when any entry is NaN or inf (the divergence test)."""
    m1 = 0.0
    for x in qvel:
        if not math.isfinite(x):
            return math.inf
        m1 = max(m1, abs(x))
    m2 = 0.0
    for x in qpos_root:
        if not math.isfinite(x):
            return math.inf
        m2 = max(m2, abs(x))
    return m1 + m2


@_jit
def _arm_jacobian_B(J, R, site, xaxis, xanchor, j0, w):
    """The grasp site's Jacobian over one arm's 7 hinge joints (ids ``j0 .. j0 + 6``), rows in
    the torso frame and weighted: ``J[0:3, j] = w[0:3] R^T (a_j x (site - x_j))`` (position),
    ``J[3:6, j] = w[3:6] R^T a_j`` (rotation), from the joints' world axes ``a_j`` (``data.xaxis``)
    and anchors ``x_j`` (``data.xanchor``): what ``mj_jacSite`` gives for these columns."""
    for j in range(7):
        jj = j0 + j
        a0, a1, a2 = xaxis[jj, 0], xaxis[jj, 1], xaxis[jj, 2]
        c0, c1, c2 = _hinge_lever(xaxis, xanchor, jj, site)
        for a in range(3):
            J[a, j] = _to_body(c0, c1, c2, R, a) * w[a, 0]
            J[3 + a, j] = _to_body(a0, a1, a2, R, a) * w[3 + a, 0]


@_jit
def _spd_solve(A, y, u):
    """``u = A^-1 y`` for a symmetric positive definite ``A`` (n, n), by Cholesky (``A`` is
    overwritten by its factor)."""
    n = A.shape[0]
    for k in range(n):
        s = A[k, k]
        for m in range(k):
            s -= A[k, m] * A[k, m]
        A[k, k] = math.sqrt(s)
        for i in range(k + 1, n):
            s = A[i, k]
            for m in range(k):
                s -= A[i, m] * A[k, m]
            A[i, k] = s / A[k, k]
    for i in range(n):  # L v = y
        s = y[i]
        for m in range(i):
            s -= A[i, m] * u[m]
        u[i] = s / A[i, i]
    for i in range(n - 1, -1, -1):  # L^T u = v
        s = u[i]
        for m in range(i + 1, n):
            s -= A[m, i] * u[m]
        u[i] = s / A[i, i]


@_jit
def dls_ik(e, R, sites, p, hand_xmat, xaxis, xanchor, j0, j1, w, lam2, p_target, q, q_nom, lo, hi, max_e,
           tilt_w, null_gain, level, out):
    """One damped-least-squares IK step per arm: joint references ``out`` (14,), see
    :class:`eva_gym.trackers.JointServoTracker` for the law.

    ``e`` (2, 6): rows 0-4 are written here (position error in the torso frame, clipped to
    ``max_e``, and the tilt error); row 5 (the yaw task) is the caller's. The arms' Jacobians come
    from :func:`_arm_jacobian_B` (``xaxis``, ``xanchor``: MuJoCo's, the arms' first joint ids
    ``j0``, ``j1``); ``w`` (2, 6, 1) the task weights; ``hand_xmat`` (2, 9) the hands' rotation
    matrices; ``lam2`` (6, 6) the damping ``lambda^2 I``; ``level`` (2,): per arm, > 0 turns the
    tilt task's target from the torso's z to the world z. No allocation but three small buffers.
    """
    J = np.empty((6, 7))
    A = np.empty((6, 6))
    y = np.empty(6)
    u = np.empty(6)
    z = np.empty(7)
    for i in range(2):
        s0, s1, s2 = sites[i, 0] - p[0], sites[i, 1] - p[1], sites[i, 2] - p[2]
        for a in range(3):
            e[i, a] = p_target[i, a] - _to_body(s0, s1, s2, R, a)
        n2 = e[i, 0] * e[i, 0] + e[i, 1] * e[i, 1] + e[i, 2] * e[i, 2]
        if n2 > max_e * max_e:
            k = max_e / math.sqrt(max(n2, 1e-24))
            for a in range(3):
                e[i, a] *= k
        # tilt task: the hand's z axis in the torso frame, (ax, ay, .) = R^T z_hand
        ax = _to_body(hand_xmat[i, 2], hand_xmat[i, 5], hand_xmat[i, 8], R, 0)
        ay = _to_body(hand_xmat[i, 2], hand_xmat[i, 5], hand_xmat[i, 8], R, 1)
        if level[i] > 0.0:
            # toward the surface normal (world z), (bx, by, bz) = R^T z_W: the error a x b
            az = _to_body(hand_xmat[i, 2], hand_xmat[i, 5], hand_xmat[i, 8], R, 2)
            bx, by, bz = R[2, 0], R[2, 1], R[2, 2]
            e[i, 3] = (ay * bz - az * by) * tilt_w
            e[i, 4] = (az * bx - ax * bz) * tilt_w
        else:
            e[i, 3] = ay * tilt_w
            e[i, 4] = -ax * tilt_w
        _arm_jacobian_B(J, R, sites[i], xaxis, xanchor, j0 if i == 0 else j1, w[i])
        for j in range(7):
            z[j] = null_gain * (q_nom[i, j] - q[7 * i + j])
        # dq = J^T (J J^T + lambda^2 I)^-1 (e - J z) + z
        for r in range(6):
            acc = e[i, r]
            for j in range(7):
                acc -= J[r, j] * z[j]
            y[r] = acc
            for c in range(r + 1):
                acc = lam2[r, c]
                for j in range(7):
                    acc += J[r, j] * J[c, j]
                A[r, c] = acc
                A[c, r] = acc
        _spd_solve(A, y, u)
        for j in range(7):
            acc = z[j]
            for r in range(6):
                acc += J[r, j] * u[r]
            v = q[7 * i + j] + acc
            out[7 * i + j] = lo[7 * i + j] if v < lo[7 * i + j] else (hi[7 * i + j] if v > hi[7 * i + j] else v)


@_jit
def crawl_extras(o, at, p, R, goal_pos, goal_quat, yaw_now, rails, k_max):
    """EvaCrawl-v0's observation past the env's, written where ``at`` says each of
    :data:`CRAWL_PARTS` starts (:func:`part_offsets` of
    :data:`eva_gym.crawl.CRAWL_OBSERVATION_STRUCTURE`): the goal in the torso frame (3), cos and
    sin of the goal's yaw relative to the torso's (2), the ``k_max`` rail axes (``rails`` (n, 8),
    :func:`eva_gym.latch.graspable_arrays`) nearest to the torso origin ``p`` by segment distance,
    each as its endpoints in the torso frame (the one with the smaller torso-frame x first; 6 each,
    zeros past the last rail), then their mask (k_max)."""
    i_goal, i_yaw, base, mbase = at[0], at[1], at[2], at[3]
    g0, g1, g2 = goal_pos[0] - p[0], goal_pos[1] - p[1], goal_pos[2] - p[2]
    for a in range(3):
        o[i_goal + a] = _to_body(g0, g1, g2, R, a)
    w, x, y, z = goal_quat[0], goal_quat[1], goal_quat[2], goal_quat[3]
    rel = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z)) - yaw_now
    o[i_yaw] = math.cos(rel)
    o[i_yaw + 1] = math.sin(rel)
    for k in range(6 * k_max):
        o[base + k] = 0.0
    for k in range(k_max):
        o[mbase + k] = 0.0
    n = rails.shape[0]
    dist = np.empty(n)
    for j in range(n):
        t = ((p[0] - rails[j, 0]) * rails[j, 3] + (p[1] - rails[j, 1]) * rails[j, 4]
             + (p[2] - rails[j, 2]) * rails[j, 5]) * rails[j, 6]
        t = 0.0 if t < 0.0 else (1.0 if t > 1.0 else t)
        d0 = rails[j, 0] + t * rails[j, 3] - p[0]
        d1 = rails[j, 1] + t * rails[j, 4] - p[1]
        d2 = rails[j, 2] + t * rails[j, 5] - p[2]
        dist[j] = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
    order = np.argsort(dist, kind="mergesort")  # stable: ties keep the scenario's order
    for k in range(min(n, k_max)):
        j = order[k]
        ea = np.empty(3)
        eb = np.empty(3)
        a0, a1, a2 = rails[j, 0] - p[0], rails[j, 1] - p[1], rails[j, 2] - p[2]
        b0, b1, b2 = a0 + rails[j, 3], a1 + rails[j, 4], a2 + rails[j, 5]
        for a in range(3):
            ea[a] = _to_body(a0, a1, a2, R, a)
            eb[a] = _to_body(b0, b1, b2, R, a)
        first, second = (eb, ea) if eb[0] < ea[0] else (ea, eb)
        for a in range(3):
            o[base + 6 * k + a] = first[a]
            o[base + 6 * k + 3 + a] = second[a]
        o[mbase + k] = 1.0
