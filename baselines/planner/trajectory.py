"""The Plan: r(t), theta(t), p_i(t), f_i(t) and the grasp schedule, as the polynomials the NLP
optimised, sampled at any rate, checked densely, saved and loaded (npz + json).

Robot constants are not stored: a loaded plan reads them from robot.xml again.
"""
from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from eva_gym.robot import RobotInfo, robot_info
from eva_gym.scenario import Scenario

from . import constraints as C
from .costs import eq9_dense
from .parameters import PlannerParameters
from .variables import (HANDS, Timeline, euler_rates, hermite_int1_weights, hermite_int2_weights, hermite_rate_weights,
                        hermite_weights, momentum_basis, rot_matrix, swing_shape, swing_shape_rate)


def _thdot(th, L_W, Minv, lib=np):
    """Euler angle rates from the angular momentum about the CoM (world frame), rad/s; lib is
    numpy or casadi (symbolic, for the dense check's integrator)."""
    R = rot_matrix(th, lib)
    if lib is np:
        return euler_rates(th, R @ (Minv @ (R.T @ L_W)), np)
    return euler_rates(th, lib.mtimes(R, lib.mtimes(lib.DM(Minv), lib.mtimes(R.T, L_W))), lib)


def _thdot_rows(th, L_W, Minv) -> np.ndarray:
    """:func:`_thdot` for every row of th (n, 3) and L_W (n, 3), batched."""
    R = rot_matrices(th)
    w = np.einsum("nij,jk,nlk,nl->ni", R, Minv, R, L_W)  # R M^-1 R^T L per row
    return euler_rates(np.asarray(th, float).T, w.T, np).T


def _cross(a, b) -> np.ndarray:
    """a x b over the last axis, broadcast (np.cross's axis handling costs ~50x the arithmetic
    on these small arrays, and a Plan is built at every replan)."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return np.stack([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0], axis=-1)


_DRIFT_CHUNK = 512
"""RK4 steps per call of the dense attitude check's integrator (the last chunk is padded)."""
_DRIFT_FUNCTIONS: dict = {}


def _drift_integrator(Minv: np.ndarray):
    """CasADi ``mapaccum`` of :data:`_DRIFT_CHUNK` RK4 steps of theta' = :func:`_thdot`, for one
    M_I^-1, built once per process: (theta_0 (3), L_a, L_mid, L_b (3 x chunk), h (1 x chunk)) ->
    theta after each step (3 x chunk), on :func:`_thdot`'s own expression; a step with h = 0
    leaves theta unchanged (the padding)."""
    import casadi as ca

    Minv = np.asarray(Minv, float)
    key = Minv.tobytes()
    fn = _DRIFT_FUNCTIONS.get(key)
    if fn is None:
        x, la, lm, lb = (ca.SX.sym(n, 3) for n in ("x", "la", "lm", "lb"))
        h = ca.SX.sym("h")

        def f(th, L):
            return _thdot(th, L, Minv, ca)

        k1 = f(x, la)
        k2 = f(x + 0.5 * h * k1, lm)
        k3 = f(x + 0.5 * h * k2, lm)
        k4 = f(x + h * k3, lb)
        step = ca.Function("attitude_rk4", [x, la, lm, lb, h], [x + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)])
        fn = _DRIFT_FUNCTIONS[key] = step.mapaccum("attitude_rk4_chunk", _DRIFT_CHUNK)
    return fn


def _attitude_drift(t: np.ndarray, rpy: np.ndarray, L: np.ndarray, L_half: np.ndarray, Minv: np.ndarray) -> float:
    """Largest |theta_RK4(t_i) - rpy_i| when theta' = :func:`_thdot` is integrated by RK4 from
    rpy[0] over the grid t, with L at the grid points and L_half at the interval midpoints.

    One global, sequential integration, run by a CasADi RK4 chunk (:func:`_drift_integrator`):
    5000 steps (a replan's 5 s at 1 ms) take ~10 ms, against ~25 ms on Python floats.
    """
    t, rpy = np.asarray(t, float), np.asarray(rpy, float)
    n = len(t) - 1
    if n < 1:
        return 0.0
    fn = _drift_integrator(Minv)
    K = _DRIFT_CHUNK
    pad = (-n) % K
    h = np.concatenate([np.diff(t), np.zeros(pad)])[None, :]
    L = np.asarray(L, float)
    la = np.concatenate([L[:-1], np.zeros((pad, 3))]).T
    lm = np.concatenate([np.asarray(L_half, float), np.zeros((pad, 3))]).T
    lb = np.concatenate([L[1:], np.zeros((pad, 3))]).T
    x = rpy[0]
    err = 0.0
    for c in range(0, n + pad, K):
        X = np.asarray(fn(x, la[:, c:c + K], lm[:, c:c + K], lb[:, c:c + K], h[:, c:c + K]))
        m = min(K, n - c)
        err = max(err, float(np.max(np.abs(X[:, :m].T - rpy[c + 1:c + 1 + m]))))
        x = X[:, -1]
    return err


def rot_matrices(rpy: np.ndarray) -> np.ndarray:
    """(n, 3, 3) R = Rz Ry Rx for (n, 3) Euler angles (:func:`rot_matrix`, batched)."""
    rpy = np.asarray(rpy, float)
    (cr, cp, cy), (sr, sp, sy) = np.cos(rpy).T, np.sin(rpy).T
    return np.stack([cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr,
                     sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr,
                     -sp, cp * sr, cp * cr], axis=-1).reshape(-1, 3, 3)


@dataclass
class Plan:
    """A planned motion. Times in s, positions in m (world), forces in N (on the robot, world)."""

    scenario: Scenario
    params: PlannerParameters
    timeline: Timeline
    durations_s: np.ndarray
    """Event interval durations (merged timeline), s."""
    X: np.ndarray
    """(n_nodes, 9): CoM position (m), CoM velocity (m/s), angular momentum about the CoM (N m s), world."""
    TH: np.ndarray
    """(n_segments * substeps + 1, 3): Euler angles (roll, pitch, yaw) at every sample boundary, rad."""
    substeps: int
    F: dict
    """Per hand (n_nodes, 3) force node values, N."""
    D: dict
    """Per hand (n_nodes, 3) force node rates, N/s."""
    grasp_points_W: dict
    """Per hand (N, 3) grasp points."""
    grasp_ids: dict
    """Per hand (N,) graspable ids: rail index in scenario.handrails, or -1 for the surface."""
    lifts_W: np.ndarray
    """(n_intervals, 3) swing lift vectors (zero outside swings), m."""
    status: dict = field(default_factory=dict)
    """Solver facts: success, status, reason, iterations, solve_time_s, n_variables, ..."""

    def __post_init__(self):
        self.robot: RobotInfo = robot_info()
        self._Minv = np.linalg.inv(self.robot.inertia_nominal_B)
        tl = self.timeline
        segs = list(tl.segments())
        self.seg_k = np.array([k for _, k, _ in segs])
        self.seg_sub = np.array([mm for _, _, mm in segs])
        self.seg_n = np.array([tl.intervals[k].n_sub for k in self.seg_k])
        self.seg_h = self.durations_s[self.seg_k] / self.seg_n
        self.t_nodes = np.concatenate([[0.0], np.cumsum(self.seg_h)])
        self._contact = {h: np.array([tl.in_contact(k, h) for k in self.seg_k]) for h in HANDS}
        n_seg = len(self.seg_h)
        m = self.robot.total_mass_kg
        # Per segment Hermite coefficient vectors e[h] (n_seg, 4, 3) = (f0, h d0, f1, h d1), masked.
        hh = self.seg_h[:, None]
        self._E = {}
        for h in HANDS:
            F, D, c = self.F[h], self.D[h], self._contact[h][:, None]
            self._E[h] = np.stack([F[:-1] * c, hh * D[:-1] * c, F[1:] * c, hh * D[1:] * c], axis=1)
        self._Csum = self._E["left"] + self._E["right"]
        # Grasp point held by each hand in each segment (swinging hand: the one it leaves).
        self._gidx = {h: np.array([tl.intervals[k].grasp_index[h] for k in self.seg_k]) for h in HANDS}
        r0, v0 = self.X[:-1, 0:3], self.X[:-1, 3:6]
        self._A = np.zeros((n_seg, 4, 3))
        for h in HANDS:
            lever = self.grasp_points_W[h][self._gidx[h]] - r0
            self._A += _cross(lever[:, None, :], self._E[h])
        self._B = -_cross((hh * v0)[:, None, :], self._Csum)
        self._Cab = {(a_, b_): -(self.seg_h[:, None] ** 2 / m) * _cross(self._Csum[:, b_], self._Csum[:, a_])
                     for a_ in range(4) for b_ in range(a_ + 1, 4)}
        # Attitude rates at every sample boundary, from the momentum there.
        ns = self.substeps
        cols = np.arange(len(self.TH))
        js = np.minimum(cols // ns, n_seg - 1)
        ss = (cols - js * ns) / ns
        L = self._momentum(js, ss)
        self._thd_cols = _thdot_rows(self.TH, L, self._Minv)

    # ------------------------------------------------------------------ vectorised evaluation
    @property
    def duration_s(self) -> float:
        return float(self.t_nodes[-1])

    def _locate(self, t):
        t = np.clip(np.asarray(t, float), 0.0, self.duration_s)
        j = np.clip(np.searchsorted(self.t_nodes, t, side="right") - 1, 0, len(self.seg_h) - 1)
        s = np.clip((t - self.t_nodes[j]) / self.seg_h[j], 0.0, 1.0)
        return t, j, s

    def _forces(self, j, s):
        W = hermite_weights(s).T
        Wd = hermite_rate_weights(s).T
        f = {h: np.einsum("na,nak->nk", W, self._E[h][j]) for h in HANDS}
        fd = {h: np.einsum("na,nak->nk", Wd, self._E[h][j]) / self.seg_h[j][:, None] for h in HANDS}
        return f, fd

    def _linear(self, j, s):
        m = self.robot.total_mass_kg
        h = self.seg_h[j][:, None]
        I1 = hermite_int1_weights(s).T
        I2 = hermite_int2_weights(s).T
        C = self._Csum[j]
        r = self.X[j, 0:3] + h * s[:, None] * self.X[j, 3:6] + h * h * np.einsum("na,nak->nk", I2, C) / m
        v = self.X[j, 3:6] + h * np.einsum("na,nak->nk", I1, C) / m
        return r, v

    def _momentum(self, j, s):
        """Angular momentum about the CoM at (segment j, s): the exact torque integral, N m s."""
        j, s = np.atleast_1d(j), np.atleast_1d(np.asarray(s, float))
        al, be, ga = momentum_basis(s)
        acc = np.einsum("an,nak->nk", al, self._A[j]) + np.einsum("an,nak->nk", be, self._B[j])
        for key, g in ga.items():
            acc += g[:, None] * self._Cab[key][j]
        return self.X[j, 6:9] + self.seg_h[j][:, None] * acc

    def _hands(self, j, s):
        p, pd = {}, {}
        edges = np.concatenate([[0.0], np.cumsum(self.durations_s)])
        t = self.t_nodes[j] + s * self.seg_h[j]
        for h in HANDS:
            gi = self._gidx[h][j]
            pa = self.grasp_points_W[h][gi]
            pb = self.grasp_points_W[h][np.minimum(gi + 1, len(self.grasp_points_W[h]) - 1)]
            c = self._contact[h][j]
            span = np.array([self.timeline.swing_of(k, h) or (k, k) for k in range(self.timeline.n_intervals)])
            k0, k1 = span[self.seg_k[j], 0], span[self.seg_k[j], 1]
            ta, tb = edges[k0], edges[k1 + 1]
            sw = np.clip((t - ta) / (tb - ta), 0.0, 1.0)
            wa, wl = swing_shape(sw)
            da, dl = swing_shape_rate(sw)
            lift = self.lifts_W[k0]
            cc = c[:, None]
            p[h] = np.where(cc, pa, pa + (pb - pa) * wa[:, None] + wl[:, None] * lift)
            pd[h] = np.where(cc, 0.0, ((pb - pa) * da[:, None] + dl[:, None] * lift) / (tb - ta)[:, None])
        return p, pd

    def _attitude(self, j, s):
        """Cubic Hermite between sample boundaries, with the rates the momentum gives there."""
        ns = self.substeps
        i = np.minimum(np.floor(s * ns).astype(int), ns - 1)
        sig = s * ns - i
        hs = (self.seg_h[j] / ns)[:, None]
        ca_, cb_ = j * ns + i, j * ns + i + 1
        ya, yb = self.TH[ca_], self.TH[cb_]
        va, vb = self._thd_cols[ca_] * hs, self._thd_cols[cb_] * hs
        W = hermite_weights(sig).T
        Wd = hermite_rate_weights(sig).T
        th = W[:, :1] * ya + W[:, 1:2] * va + W[:, 2:3] * yb + W[:, 3:4] * vb
        thd = (Wd[:, :1] * ya + Wd[:, 1:2] * va + Wd[:, 2:3] * yb + Wd[:, 3:4] * vb) / hs
        return th, thd

    # ------------------------------------------------------------------ public sampling
    def sample(self, t_s) -> dict:
        """Everything at times t_s (array, s): r, v, a (CoM), rpy, rpy_rate, L (angular momentum),
        and per hand p_, pd_ (position, velocity), f_ (force on the robot), contact_."""
        t, j, s = self._locate(np.atleast_1d(t_s))
        out = {"t": t}
        out["r"], out["v"] = self._linear(j, s)
        f, _ = self._forces(j, s)
        out["a"] = (f["left"] + f["right"]) / self.robot.total_mass_kg
        out["rpy"], out["rpy_rate"] = self._attitude(j, s)
        out["L"] = self._momentum(j, s)
        p, pd = self._hands(j, s)
        for h in HANDS:
            out[f"p_{h}"], out[f"pd_{h}"], out[f"f_{h}"] = p[h], pd[h], f[h]
            out[f"contact_{h}"] = self._contact[h][j]
            out[f"grasp_index_{h}"] = self._gidx[h][j]
        return out

    def sample_rate(self, rate_hz: float, t_from_s: float = 0.0) -> dict:
        """:meth:`sample` on a uniform grid at rate_hz (Hz), 0..T inclusive; with t_from_s > 0
        only its points at or after t_from_s."""
        n = int(np.floor(self.duration_s * rate_hz + 1e-9)) + 1
        t = np.arange(n) / rate_hz
        if t_from_s > 0.0:
            t = t[t >= t_from_s - 1e-12]
        return self.sample(t)

    def grasp_schedule(self) -> dict:
        """Per hand: list of {index, t_start_s, t_end_s, graspable_id, kind, point_W}."""
        out = {}
        edges = np.concatenate([[0.0], np.cumsum(self.durations_s)])
        for h in HANDS:
            rows = []
            for j in range(self.timeline.grasps_per_hand):
                ks = [k for k, iv in enumerate(self.timeline.intervals)
                      if self.timeline.in_contact(k, h) and iv.grasp_index[h] == j]
                gid = int(self.grasp_ids[h][j])
                rows.append({"index": j, "t_start_s": float(edges[ks[0]]), "t_end_s": float(edges[ks[-1] + 1]),
                             "graspable_id": gid, "kind": "surface" if gid == C.SURFACE_ID else "rail",
                             "point_W": [float(x) for x in self.grasp_points_W[h][j]]})
            out[h] = rows
        return out

    def held_grasps(self, t_s: float, schedule: dict | None = None) -> dict:
        """{hand: schedule row} of the grasps begun before t_s and not yet ended (a grasp that
        starts at t_s itself is not begun); ``schedule`` is :meth:`grasp_schedule`, if at hand."""
        sched = self.grasp_schedule() if schedule is None else schedule
        out = {}
        for h, rows in sched.items():
            for row in rows:
                if row["t_start_s"] < t_s - 1e-9 and t_s < row["t_end_s"] - 1e-9:
                    out[h] = row
        return out

    # ------------------------------------------------------------------ dense verification
    def violations(self, dt_s: float | None = None, t_from_s: float = 0.0, terminal: dict | None = None) -> dict:
        """Every Table 1 constraint checked at dt_s (default params.check_dt_s = 1 ms), on
        [t_from_s, T] (a replanned plan is checked from the node it was replanned at).

        ``terminal``: a replan's terminal set ({"goal_position_m", "goal_attitude_rad",
        "final_velocity_mps", "final_angular_momentum_Nms"}: tolerances,
        :func:`baselines.planner.solve.terminal_tolerances`); the goal-at-rest entries then count
        only what lies beyond it (the final angular velocity beyond what the momentum tolerance
        allows with the nominal inertia).

        Units: m for positions and box, N for forces, rad for attitude, m/s and rad/s for
        velocities, s for durations. Each entry is the worst violation (0 when satisfied).
        """
        dt = dt_s or self.params.check_dt_s
        S = self.sample_rate(1.0 / dt, t_from_s)
        sc, rb, prm = self.scenario, self.robot, self.params
        eps = rb.workspace_half_extent_m
        out = {}
        box = 0.0
        R = rot_matrices(S["rpy"])
        for h in HANDS:
            res = np.einsum("nji,nj->ni", R, S[f"p_{h}"] - S["r"]) + rb.com_offset_B - rb.p_bar_B[h]
            box = max(box, float(np.max(np.abs(res) - eps)))
        out["kinematic_box_m"] = max(0.0, box)
        clear = C.clearance(sc, S["r"].T)
        out["safety_distance_m"] = max(0.0, float(np.max(rb.safety_distance_m - clear)))
        sites = {g.gid: g for g in C.graspables(sc)}
        flim, fswing, slip, onrail, hclear = 0.0, 0.0, 0.0, 0.0, 0.0
        # a hand never goes below the lowest height at which the task grasps: its rails' standoffs,
        # and the surface's own when the surface is graspable (not the surface's standoff for rails)
        standoffs = [r.standoff for r in sc.handrails] + ([sc.surface.standoff] if sc.surface.graspable else [])
        grasp_standoff = min(standoffs, default=sc.surface.standoff)
        for h in HANDS:
            c = S[f"contact_{h}"]
            f = S[f"f_{h}"]
            fswing = max(fswing, float(np.max(np.linalg.norm(f[~c], axis=1), initial=0.0)))
            slip = max(slip, float(np.max(np.linalg.norm(S[f"pd_{h}"][c], axis=1), initial=0.0)))
            for j, gid in enumerate(self.grasp_ids[h]):
                g, p = sites[int(gid)], self.grasp_points_W[h][j]
                if g.is_rail:
                    s_m, dist = g.project(p)
                    onrail = max(onrail, dist)
                else:
                    onrail = max(onrail, abs(p[2] - C.surface_point(sc, p[:2])[2]))
            # Force limits per grasp (the frame depends on the graspable).
            gidx = S[f"grasp_index_{h}"]
            for j, gid in enumerate(self.grasp_ids[h]):
                sel = c & (gidx == j)
                if sel.any() and prm.contact_model != "none":
                    v = C.force_limit_violation(prm.contact_model, prm.mu, rb.grip_force_limit_N,
                                                C.contact_frame(sc, sites[int(gid)]), f[sel])
                    flim = max(flim, float(v.max()))
            p = S[f"p_{h}"]
            above = (p[:, 2] - sc.surface.height_at(p[:, 0], p[:, 1])) - grasp_standoff
            hclear = max(hclear, float(np.max(-above, initial=0.0)))
        out["force_limit_N"] = flim
        out["swing_force_N"] = fswing
        out["grasp_slip_mps"] = slip
        out["grasp_on_graspable_m"] = onrail
        out["hand_below_grasp_height_m"] = max(0.0, hclear)
        out["duration_s"] = abs(float(np.sum(self.durations_s)) - sc.duration)
        from .formulation import Boundary
        bnd = Boundary.of(sc, rb)
        out["goal_position_m"] = float(np.linalg.norm(S["r"][-1] - bnd.rg_W))
        out["goal_attitude_rad"] = float(np.max(np.abs(S["rpy"][-1] - bnd.thg)))
        out["start_position_m"] = float(np.linalg.norm(S["r"][0] - bnd.r0_W)) if t_from_s <= 0.0 else 0.0
        out["final_velocity_mps"] = float(np.linalg.norm(S["v"][-1]))
        out.update(self._dynamics_defects(S, t_from_s))
        if terminal:
            for k in ("goal_position_m", "goal_attitude_rad", "final_velocity_mps"):
                out[k] = max(0.0, out[k] - float(terminal[k]))
            tol_L = float(terminal["final_angular_momentum_Nms"])
            out["final_angular_momentum_Nms"] = max(0.0, float(np.linalg.norm(S["L"][-1])) - tol_L)
            w_tol = tol_L * float(np.max(np.linalg.eigvalsh(self._Minv)))
            out["final_angular_velocity_radps"] = max(0.0, out["final_angular_velocity_radps"] - w_tol)
        return out

    def _dynamics_defects(self, S, t_from_s: float = 0.0) -> dict:
        """Eq. 6 checked on the returned polynomials.

        Linear and angular momentum: each segment's closed-form integral must land on the next
        node (defects in m, m/s, N m s). Attitude: re-integrate theta' = E^-1 R M_I^-1 R^T L(t)
        with RK4 at the dense step from theta(0), L(t) exact from the plan's forces, CoM and grasp
        points, and compare with the plan's theta(t) (rad).
        """
        n_seg = len(self.seg_h)
        j0 = int(np.searchsorted(self.t_nodes, t_from_s - 1e-9)) if t_from_s > 0.0 else 0
        js = np.arange(min(j0, n_seg - 1), n_seg)
        ones = np.ones(len(js))
        r1, v1 = self._linear(js, ones)
        L1 = self._momentum(js, ones)
        dr = float(np.max(np.linalg.norm(r1 - self.X[js + 1, 0:3], axis=1)))
        dv = float(np.max(np.linalg.norm(v1 - self.X[js + 1, 3:6], axis=1)))
        dL = float(np.max(np.linalg.norm(L1 - self.X[js + 1, 6:9], axis=1)))
        t = S["t"]
        half = self.sample(np.concatenate([t[:-1] + 0.5 * np.diff(t)]))["L"]
        err = _attitude_drift(t, S["rpy"], S["L"], half, self._Minv)
        R = rot_matrix(S["rpy"][-1], np)
        w_end = R @ (self._Minv @ (R.T @ S["L"][-1]))
        return {"dynamics_linear_defect_m": dr, "dynamics_linear_defect_mps": dv,
                "dynamics_angular_momentum_defect_Nms": dL, "dynamics_attitude_drift_rad": err,
                "final_angular_velocity_radps": float(np.linalg.norm(w_end))}

    def final_errors(self, robot: RobotInfo | None = None) -> dict:
        """How far the returned polynomials end from the scenario's goal, at t = T.

        The plan's torso origin at T is o = r(T) - R(rpy(T)) c (c = ``robot.com_offset_B``, r and
        rpy from :meth:`sample`); against the goal torso position
        (``robot.torso_position_W(goal, surface)``) and goal yaw. Returns
        {"final_position_error_m": |o - goal| (m), "final_yaw_error_rad":
        :func:`eva_gym.episodes.yaw_error_rad` of the plan's yaw at T against the goal yaw (rad)}.
        ``robot``: default this plan's own :class:`RobotInfo`.
        """
        from eva_gym.episodes import yaw_error_rad

        rb = robot or self.robot
        sc = self.scenario
        S = self.sample(np.array([self.duration_s]))
        rpy = S["rpy"][0]
        o = S["r"][0] - rot_matrix(rpy, np) @ rb.com_offset_B
        goal = rb.torso_position_W(sc.goal, sc.surface)
        return {"final_position_error_m": float(np.linalg.norm(o - goal)),
                "final_yaw_error_rad": yaw_error_rad(float(rpy[2]), float(sc.goal.yaw))}

    def max_constraint_violation(self, dt_s: float | None = None) -> float:
        """The largest entry of :meth:`violations` (mixed units; each is compared with violation_tol)."""
        return float(max(self.violations(dt_s).values()))

    def eq9_cost(self, dt_s: float = 0.001) -> float:
        """Eq. 9 evaluated densely on the plan (trapezoid rule)."""
        S = self.sample_rate(1.0 / dt_s)
        return eq9_dense(S["t"], {h: S[f"f_{h}"] for h in HANDS}, S["v"],
                         self.scenario.weights.force, self.scenario.weights.torso_velocity)

    # ------------------------------------------------------------------ persistence
    def save(self, path: str | Path) -> tuple[Path, Path]:
        """Write path.npz (arrays) and path.json (scenario, parameters, timeline, schedule, status)."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        arrays = {"durations_s": self.durations_s, "X": self.X, "TH": self.TH, "lifts_W": self.lifts_W,
                  "substeps": np.array(self.substeps)}
        for h in HANDS:
            arrays[f"F_{h}"], arrays[f"D_{h}"] = self.F[h], self.D[h]
            arrays[f"grasp_points_W_{h}"], arrays[f"grasp_ids_{h}"] = self.grasp_points_W[h], self.grasp_ids[h]
        npz = path.with_suffix(".npz")
        np.savez(npz, **arrays)
        meta = {"scenario": self.scenario.to_dict(), "params": self.params.to_dict(),
                "timeline": self.timeline.to_dict(), "grasp_schedule": self.grasp_schedule(),
                "status": self.status}
        js = path.with_suffix(".json")
        js.write_text(json.dumps(meta, indent=1, default=float))
        return npz, js

    @staticmethod
    def load(path: str | Path) -> "Plan":
        """Inverse of :meth:`save` (path with or without suffix)."""
        path = Path(path)
        meta = json.loads(path.with_suffix(".json").read_text())
        a = np.load(path.with_suffix(".npz"))
        return Plan(
            scenario=Scenario.from_dict(meta["scenario"]),
            params=PlannerParameters.from_dict(meta["params"]),
            timeline=Timeline.from_dict(meta["timeline"]),
            durations_s=a["durations_s"], X=a["X"], TH=a["TH"], substeps=int(a["substeps"]),
            F={h: a[f"F_{h}"] for h in HANDS}, D={h: a[f"D_{h}"] for h in HANDS},
            grasp_points_W={h: a[f"grasp_points_W_{h}"] for h in HANDS},
            grasp_ids={h: a[f"grasp_ids_{h}"] for h in HANDS},
            lifts_W=a["lifts_W"], status=meta["status"],
        )
