"""Compiled arithmetic of the tracking controllers (numba, ``cache=True``): Eq. 23-24 and 28 from
Pinocchio's CRBA / RNEA / Jacobians, and the laws Eq. 37, 41, 42 with their task inputs.

Why: issue 23 asks a two-arm controller step to fit in <= 50 us, 1/20 of the 1 ms physics step.
Written in numpy, the step was ~25 small-matrix calls after Pinocchio's own (~1-2 us each, and
the arrays are 6x14 at most), 110-190 us in all (``python -m benchmarks --only control``). Here
the same formulas are loops over those small arrays in one compiled call each; the Pinocchio
calls stay in Python (:meth:`baselines.control.dynamics.FreeFloatingDynamics.arm_terms`).
``tests/test_control_kernels.py`` checks each kernel against its numpy form, and the controllers'
torques against the previous numpy implementation (stored reference values).

Conventions: the 14 arm columns are left (0:7) then right (7:14); a task's rows come three per
hand. Damped pseudo-inverse, X^+ = X^T (X X^T + lam^2 I)^-1 (Cholesky); at lam = 0 and an exact
singularity the Cholesky fails and the SVD pseudo-inverse is used instead (``np.linalg.pinv``).
The first call compiles (a few seconds, once per install: the machine code is cached next to
this file, or in ``NUMBA_CACHE_DIR``).
"""
from __future__ import annotations

import numba
import numpy as np

_jit = numba.njit(cache=True, nogil=True)

LAW_IDS = {"eq37": 0, "eq41": 1, "eq42": 2}
"""The laws' numbers in these kernels (``controllers.LAWS`` order)."""


@_jit
def cholesky(A, L):
    """L (n x n, lower) with L L^T = A; False when A is not positive definite."""
    n = A.shape[0]
    for j in range(n):
        s = A[j, j]
        for k in range(j):
            s -= L[j, k] * L[j, k]
        if not s > 0.0:
            return False
        d = np.sqrt(s)
        L[j, j] = d
        for i in range(j + 1, n):
            t = A[i, j]
            for k in range(j):
                t -= L[i, k] * L[j, k]
            L[i, j] = t / d
        for i in range(j):
            L[i, j] = 0.0
    return True


@_jit
def cho_solve(L, B):
    """B <- A^-1 B in place (B n x k), A = L L^T."""
    n, m = B.shape
    for c in range(m):
        for i in range(n):
            s = B[i, c]
            for k in range(i):
                s -= L[i, k] * B[k, c]
            B[i, c] = s / L[i, i]
        for i in range(n - 1, -1, -1):
            s = B[i, c]
            for k in range(i + 1, n):
                s -= L[k, i] * B[k, c]
            B[i, c] = s / L[i, i]


@_jit
def mj_to_pin(qpos, qvel, q, v):
    """MuJoCo's (qpos, qvel) -> Pinocchio's (q, v) in place (eva_gym.pin_model's table): the
    quaternion (w,x,y,z) -> (x,y,z,w), normalized; the base's linear velocity from world to torso
    axes, R^T v = v - w t + u x t with t = 2 u x v for the unit quaternion (w, u).
    False when an entry of qpos or qvel is not finite (or the quaternion is zero)."""
    s = 0.0
    for i in range(qpos.shape[0]):
        s += qpos[i] * 0.0
    for i in range(qvel.shape[0]):
        s += qvel[i] * 0.0
    if s != 0.0:  # x * 0 is 0 for every finite x, NaN for NaN and inf
        return False
    w, x, y, z = qpos[3], qpos[4], qpos[5], qpos[6]
    n2 = w * w + x * x + y * y + z * z
    if not n2 > 0.0:
        return False
    k = 1.0 / np.sqrt(n2)
    w, x, y, z = w * k, x * k, y * k, z * k
    q[0], q[1], q[2] = qpos[0], qpos[1], qpos[2]
    q[3], q[4], q[5], q[6] = x, y, z, w
    for i in range(7, qpos.shape[0]):
        q[i] = qpos[i]
    vx, vy, vz = qvel[0], qvel[1], qvel[2]
    tx, ty, tz = 2.0 * (y * vz - z * vy), 2.0 * (z * vx - x * vz), 2.0 * (x * vy - y * vx)
    v[0] = vx - w * tx + (y * tz - z * ty)
    v[1] = vy - w * ty + (z * tx - x * tz)
    v[2] = vz - w * tz + (x * ty - y * tx)
    for i in range(3, qvel.shape[0]):
        v[i] = qvel[i]
    return True


@_jit
def reduced_dynamics(M, c, damping, dq, M_star, C_star, X):
    """Eq. 23-24 from Pinocchio's 20 x 20 M and 20 bias c (base first, then the 14 arm joints).

    X (6 x 15) <- M_rr^-1 [M_ra, c_r]; M_star <- M_aa - M_ra^T X[:, :14];
    C_star <- c_a + damping * dq - M_ra^T X[:, 14] (damping: the arms' joint damping, N m s).
    False when M_rr is not positive definite."""
    L = np.empty((6, 6))
    if not cholesky(M[:6, :6], L):
        return False
    for i in range(6):
        for j in range(14):
            X[i, j] = M[i, 6 + j]
        X[i, 14] = c[i]
    cho_solve(L, X)
    for i in range(14):
        for j in range(i, 14):
            s = M[6 + i, 6 + j]
            for k in range(6):
                s -= M[k, 6 + i] * X[k, j]
            M_star[i, j] = s
        s = c[6 + i] + damping[i] * dq[i]
        for k in range(6):
            s -= M[k, 6 + i] * X[k, 14]
        C_star[i] = s
    for i in range(14):  # symmetric by construction: the lower triangle mirrors the upper
        for j in range(i):
            M_star[i, j] = M_star[j, i]
    return True


@_jit
def generalized_jacobian(Jf, X, v, J_g, v_W):
    """Eq. 28's position rows, J_g = J_arm - J_base M_rr^-1 M_ra, for the stacked site Jacobians
    Jf (rows x 20, Pinocchio's LOCAL_WORLD_ALIGNED); and the sites' velocities v_W = Jf v."""
    r = Jf.shape[0]
    for i in range(r):
        for j in range(14):
            s = Jf[i, 6 + j]
            for k in range(6):
                s -= Jf[i, k] * X[k, j]
            J_g[i, j] = s
        s = 0.0
        for k in range(Jf.shape[1]):
            s += Jf[i, k] * v[k]
        v_W[i] = s


@_jit
def _mv(A, x):
    """A x."""
    out = np.zeros(A.shape[0])
    for i in range(A.shape[0]):
        s = 0.0
        for k in range(A.shape[1]):
            s += A[i, k] * x[k]
        out[i] = s
    return out


@_jit
def _mtv(A, x):
    """A^T x."""
    out = np.zeros(A.shape[1])
    for k in range(A.shape[0]):
        xk = x[k]
        for j in range(A.shape[1]):
            out[j] += A[k, j] * xk
    return out


@_jit
def _aat(A, lam):
    """A A^T + lam^2 I."""
    m, n = A.shape
    G = np.empty((m, m))
    for i in range(m):
        for j in range(i + 1):
            s = 0.0
            for k in range(n):
                s += A[i, k] * A[j, k]
            G[i, j] = s
            G[j, i] = s
        G[i, i] += lam * lam
    return G


@_jit
def _damped_pinv_times(X, r, lam):
    """X^+ r for a wide X (m x n), X^+ = X^T (X X^T + lam^2 I)^-1."""
    m = X.shape[0]
    G = _aat(X, lam)
    L = np.empty((m, m))
    w = r.copy().reshape(m, 1)
    if cholesky(G, L):
        cho_solve(L, w)
        return _mtv(X, w[:, 0])
    return np.linalg.pinv(X) @ r


@_jit
def _spd_solve_T(A, J):
    """A^-1 J^T (A n x n positive definite, J m x n), n x m; least squares when A is not."""
    n, m = A.shape[0], J.shape[0]
    out = np.empty((n, m))
    for i in range(n):
        for j in range(m):
            out[i, j] = J[j, i]
    L = np.empty((n, n))
    if cholesky(A, L):
        cho_solve(L, out)
        return out
    return np.linalg.lstsq(A, out)[0]


@_jit
def _law(law_id, M, C, J, b, y, lam):
    if J.shape[0] == 0:
        return _mv(M, y) + C
    r = b - _mv(J, y)
    if law_id == 0:
        # M [J^+ b + (I - J^+ J) y] + C  =  M [y + J^+ (b - J y)] + C
        return _mv(M, y + _damped_pinv_times(J, r, lam)) + C
    Minv_JT = _spd_solve_T(M, J)  # M^-1 J^T, n x m
    v = _mv(M, y)  # Eq. 38
    m = J.shape[0]
    if law_id == 1:
        # J^T L b + (I - J^T L J M^-1) v + C  =  v + J^T L (b - J y) + C,  L = (J M^-1 J^T)^-1
        Lm = np.empty((m, m))
        for i in range(m):
            for j in range(m):
                s = 0.0
                for k in range(J.shape[1]):
                    s += J[i, k] * Minv_JT[k, j]
                Lm[i, j] = s
            Lm[i, i] += lam * lam
        L = np.empty((m, m))
        w = r.copy().reshape(m, 1)
        if cholesky(Lm, L):
            cho_solve(L, w)
        else:
            w = np.linalg.lstsq(Lm, w)[0]
        return v + _mtv(J, w[:, 0]) + C
    # B^+ (b + B C) + (I - B^+ B) v  =  v + B^+ (b + B (C - v)),  B = J M^-1
    B = np.ascontiguousarray(Minv_JT.T)
    return v + _damped_pinv_times(B, b + _mv(B, C - v), lam)


@_jit
def law_torques(law_id, M, C, J, b, y, lam):
    """Joint torques (N m) of Eq. 37 (0), 41 (1) or 42 (2) for reduced dynamics (M, C), the task
    J q_ddot = b and the null-space PD y (Eq. 38); lam damps the pseudo-inverses."""
    return _law(law_id, M, C, J, b, y, lam)


@_jit
def track(law_id, single, hold_idle, M_star, C_star, J, pos, vel, a0, p_d, v_d, a_d, q_rest, q, dq,
          kp, kd, kps, kds, lam, own, idle, ids, limit, tau_cmd, ctrl):
    """The controllers' step on arrays: task inputs (Eq. 36, 38), then the law.

    b = a_d + kd (v_d - vel) + kp (p_d - pos) - a0 (rows of the tracked hands), y = kps (q_rest - q)
    - kds dq (14). ``single``: each arm alone (Eq. 21-22): M's off-arm blocks and each task row's
    other-arm columns (``own`` = 0) are dropped, so one solve is the arms' separate laws (every
    matrix in it is then block diagonal); an arm without task rows (``idle`` = 1) gets the
    null-space law alone, M_ii y_i + C_i, or no torque (``hold_idle`` False).

    Writes the 14 torques into ``tau_cmd[ids]`` and their values clipped to +/- ``limit`` into
    ``ctrl``; False when a torque is not finite."""
    n = 14
    y = np.empty(n)
    for i in range(n):
        y[i] = kps * (q_rest[i] - q[i]) - kds * dq[i]
    m = J.shape[0]
    b = np.empty(m)
    for i in range(m):
        b[i] = a_d[i] + kd * (v_d[i] - vel[i]) + kp * (p_d[i] - pos[i]) - a0[i]
    if single:
        M = np.zeros((n, n))
        for i in range(n):
            for j in range(n):
                if (i < 7) == (j < 7):
                    M[i, j] = M_star[i, j]
        Jm = J * own
    else:
        M = M_star
        Jm = np.ascontiguousarray(J)
    tau = _law(law_id, M, C_star, Jm, b, y, lam)
    if single:
        for i in range(n):
            if idle[i]:
                if hold_idle:
                    s = C_star[i]
                    for j in range(n):
                        s += M[i, j] * y[j]
                    tau[i] = s
                else:
                    tau[i] = 0.0
    finite = True
    for i in range(n):
        t = tau[i]
        k = ids[i]
        tau_cmd[k] = t
        if not np.isfinite(t):
            finite = False
        ctrl[k] = min(max(t, -limit[k]), limit[k])
    return finite
