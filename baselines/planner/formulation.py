"""One NLP for one discrete choice (first swinging hand, graspable per grasp): variables,
constraints and costs composed as in TOWR, solved by IPOPT with MUMPS.

Choice of formulation (see DESIGN.md, "What is already known about the planner"): a merged event
timeline of both hands (double support, swing of one hand, double support, ...), each interval a
duration variable cut into a fixed number of polynomial segments, so every time in the NLP is a
linear function of the durations and nothing branches on time. See
:mod:`baselines.planner.variables` for the polynomials. Eq. 6 is exact for the CoM and the
angular momentum (closed-form integrals of the force polynomials); the attitude is collocated
(Hermite-Simpson) at ceil(h / sample_dt_s) points per segment, where Eq. 13 (box) and Eq. 20
(safety distance) are imposed too. Forces are limited on their Bezier control points, so the
friction pyramid holds for every t. The NLP is written in CasADi MX with one mapped SX segment
function and expanded to SX for IPOPT with the exact Hessian.

Speed (see results/planner/README.md for the numbers):
- lifting: the angular momentum at every half sample and the attitude at every sample midpoint
  are variables tied to their expressions by equalities, so the attitude collocation and the
  box see plain variables; the exact Hessian became ~4x cheaper per segment (more variables,
  much sparser second derivatives);
- Eq. 13 is imposed at the sample boundaries and midpoints (every ~0.05 s, the paper's density);
- scenario numbers that do not change the NLP's structure (start holds, rail geometry, contact
  frames) are NLP parameters and T, start, goal and rail lengths are bounds, so one built solver
  (cached per structure key, :meth:`Formulation.structure_key`) serves every variant of a task;
- IPOPT's adaptive barrier (LOQO oracle) and MUMPS with AMD ordering: see PlannerParameters.

Limits of this formulation (by design, documented):
- swings never overlap (no flight phase) and alternate between hands; the event order is the
  discrete choice, not an NLP variable. A task that needs a flight (e.g. surface with N = 2:
  one step per hand over 0.6 m) is out of reach;
- the last phase of each hand is a grasp (Eq. 7 ends with a swing; we end holding, so the robot
  is held at rest at the goal); each hand holds N grasps, the first one where it starts, and
  both hands must start holding;
- the swinging arm's own reaction on the torso is ignored and M_I and the CoM offset are those of
  the nominal arm pose (Eq. 6, as the paper);
- Eq. 9 gets three small regularisers (force rate, all force axes, angular momentum) and a swing
  lift cost: see PlannerParameters for each weight and why.
"""
from __future__ import annotations

import time
from collections import OrderedDict
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from eva_gym.robot import RobotInfo, rpy_to_matrix
from eva_gym.scenario import Scenario
from eva_gym.reach import start_holds
from eva_gym.scene import torso_floor_z

from . import constraints as C
from .costs import GAUSS_S, GAUSS_W, SWING_LIFT_WEIGHT, eq9_integrand
from .parameters import HSL_SOLVERS, PlannerParameters
from .variables import HANDS, Timeline, euler_rates, rot_matrix, swing_shape, torso_linear_at


@dataclass
class Candidate:
    """A discrete choice the NLP does not make: swing order and graspable id per grasp."""

    first_hand: str
    rails: dict
    """Per hand, a tuple of N graspable ids (grasp 0 is where the hand starts)."""
    seed_points: dict
    """Per hand, N seed grasp points in the world frame, m."""
    score: float = 0.0
    event_order: str = "alternate"

    def describe(self) -> str:
        return f"{self.event_order} first={self.first_hand} " + " ".join(f"{h}={list(self.rails[h])}" for h in HANDS)


def min_jerk(t, T):
    """Min-jerk blend and its first two time derivatives on [0, T]."""
    s = np.clip(t / T, 0.0, 1.0)
    return (10 * s ** 3 - 15 * s ** 4 + 6 * s ** 5,
            (30 * s ** 2 - 60 * s ** 3 + 30 * s ** 4) / T,
            (60 * s - 180 * s ** 2 + 120 * s ** 3) / T ** 2)


@dataclass
class Boundary:
    """Start and goal CoM positions and attitudes, and where each hand starts."""

    r0_W: np.ndarray
    rg_W: np.ndarray
    th0: np.ndarray
    thg: np.ndarray
    p_start_W: dict

    @staticmethod
    def of(scenario: Scenario, robot: RobotInfo) -> "Boundary":
        """Scenario poses are the torso origin; Eq. 6's r is the system CoM: r = o + R c. A hand
        starts on its hold (:func:`eva_gym.reach.start_holds`, what the env's start state holds);
        a hand that starts free, at its nominal site o0 + R0 p_bar."""
        o0 = robot.torso_position_W(scenario.start, scenario.surface)
        og = robot.torso_position_W(scenario.goal, scenario.surface)
        R0, Rg = rpy_to_matrix(scenario.start.rpy), rpy_to_matrix(scenario.goal.rpy)
        holds = start_holds(scenario, robot)
        th0, thg = np.array(scenario.start.rpy, float), np.array(scenario.goal.rpy, float)
        # the goal's yaw as the nearest turn from the start's (a file may say 3.0 -> -3.1 rad: 0.18
        # rad, not 6.1 the other way round)
        thg[2] = th0[2] + float(np.angle(np.exp(1j * (thg[2] - th0[2]))))
        return Boundary(o0 + R0 @ robot.com_offset_B, og + Rg @ robot.com_offset_B, th0, thg,
                        {h: holds[h].point_W.copy() if h in holds else o0 + R0 @ robot.p_bar_B[h] for h in HANDS})


def seed_durations(tl: Timeline, T: float, prm: PlannerParameters) -> np.ndarray:
    """Initial interval durations: equal shares, swings clipped to their bounds."""
    kinds = np.array([iv.kind for iv in tl.intervals])
    n_sw, n_ds = int((kinds == "swing").sum()), int((kinds == "double").sum())
    if n_sw == 0:
        return np.array([T])
    sw = float(np.clip(T / len(kinds), prm.swing_min_s, prm.swing_max_s))
    if T - n_sw * sw < n_ds * prm.double_support_min_s * 1.5:
        sw = max(prm.swing_min_s, (T - n_ds * prm.double_support_min_s * 1.5) / n_sw)
    ds = (T - n_sw * sw) / n_ds
    return np.where(kinds == "swing", sw, ds).astype(float)


_NO_ITERATION_STATUSES = ("Invalid_Option", "Invalid_Problem_Definition", "Not_Enough_Degrees_Of_Freedom")


def linear_solver_problem(prm: PlannerParameters) -> str:
    """Why IPOPT could not load ``prm.linear_solver``, or '': an HSL solver needs its library on
    the loader path (or at ``prm.hsllib``). Checked before the seconds-long solver build."""
    if prm.linear_solver not in HSL_SOLVERS:
        return ""
    import ctypes

    lib = prm.hsllib or "libhsl.so"
    try:
        ctypes.CDLL(lib)
    except OSError as e:
        return (f"PlannerParameters.linear_solver = {prm.linear_solver!r} needs the HSL library, and {lib!r} "
                f"could not be loaded ({e}); set PlannerParameters.hsllib to its path, or use 'mumps' or "
                f"'spral', which ship with CasADi")
    return ""


SOLVER_CACHE_SIZE = 16
"""Built IPOPT solvers kept per process (least recently used dropped first)."""
_SOLVER_CACHE: "OrderedDict[tuple, tuple]" = OrderedDict()


class _Nlp:
    """Flat variable and constraint bookkeeping with names (for diagnosing a failed solve)."""

    def __init__(self):
        self.x, self.lbx, self.ubx, self.x0 = [], [], [], []
        self.g, self.lbg, self.ubg, self.gname = [], [], [], []
        self.slices = {}
        self._n = 0
        self._index = {}
        self.grows = {}
        self.p, self.p_val = [], []
        self.pslices = {}
        self._np = 0

    def par(self, name, value):
        """A numeric datum of the scenario (start hold, rail geometry, contact frame) as an NLP
        parameter: scenarios of the same structure then share one built solver."""
        value = np.asarray(value, float)
        v = ca.MX.sym(name, *value.shape) if value.ndim == 2 else ca.MX.sym(name, value.size)
        self.p.append(ca.vec(v))
        self.p_val.append(value.ravel(order="F"))
        self.pslices[name] = slice(self._np, self._np + value.size)
        self._np += value.size
        return v

    def var(self, name, n, lb, ub, x0):
        v = ca.MX.sym(name, n)
        self.x.append(v)
        self.lbx.append(np.broadcast_to(np.asarray(lb, float), (n,)).copy())
        self.ubx.append(np.broadcast_to(np.asarray(ub, float), (n,)).copy())
        self.x0.append(np.broadcast_to(np.asarray(x0, float), (n,)).copy())
        self.slices[name] = slice(self._n, self._n + n)
        self._index[name] = len(self.x) - 1
        self._n += n
        return v

    def set_x0(self, name, values):
        """Replace the initial guess of variable ``name`` (flat, in its layout)."""
        i = self._index[name]
        self.x0[i] = np.asarray(values, float).ravel().copy()
        assert self.x0[i].shape == self.lbx[i].shape, name

    def con(self, name, expr, lb, ub):
        expr = ca.vec(ca.MX(expr)) if not isinstance(expr, ca.MX) else ca.vec(expr)
        n = expr.shape[0]
        if n == 0:
            return
        self.g.append(expr)
        self.lbg.append(np.broadcast_to(np.asarray(lb, float), (n,)).copy())
        self.ubg.append(np.broadcast_to(np.asarray(ub, float), (n,)).copy())
        self.grows[name] = slice(len(self.gname), len(self.gname) + n)
        self.gname += [name] * n


@dataclass
class Solution:
    """Numbers out of one NLP solve (see Plan.from_solution for the object users get)."""

    success: bool
    status: str
    iterations: int
    solve_time_s: float
    build_time_s: float
    cost: float
    n_variables: int
    n_constraints: int
    values: dict = field(default_factory=dict)
    worst_constraint: str = ""
    solve_cpu_s: float = float("nan")
    """CPU seconds of the IPOPT call (process time: robust against other load on the machine)."""
    x: np.ndarray | None = None
    """The flat primal solution and IPOPT's multipliers (for a warm-started replan)."""
    lam_x: np.ndarray | None = None
    lam_g: np.ndarray | None = None


def _sparse(a) -> ca.DM:
    """A numeric matrix with its structural zeros dropped: a dense DM would make CasADi believe
    every output depends on every input, and IPOPT's KKT matrix fill in."""
    return ca.sparsify(ca.DM(np.asarray(a, float)))


def _segment_function(mass: float, M: np.ndarray, wf, wv, substeps: int, f_reg: float, l_reg: float) -> ca.Function:
    """Eq. 6 over one sub-segment and its Eq. 9 cost.

    Linear part: closed form (exact). Rotational part as angular momentum about the CoM,
    L' = sum (p_i - r) x f_i, integrated exactly by 5-point Gauss quadrature (the integrand is a
    degree-8 polynomial); the attitude then follows theta' = E(theta)^-1 R M_I^-1 R^T L with one
    Hermite-Simpson step per sample interval, each between its own theta variables (no nested
    stages, so the exact Hessian stays cheap). Contact flags c (2) switch each hand's force on or off.
    """
    from .variables import hermite_weights, momentum_basis

    x0, x1 = ca.SX.sym("x0", 9), ca.SX.sym("x1", 9)      # (r, v, L) at the segment's ends
    fl, fr = ca.SX.sym("fl", 12), ca.SX.sym("fr", 12)   # (F0, D0, F1, D1) per hand
    pl, pr = ca.SX.sym("pl", 3), ca.SX.sym("pr", 3)
    h, c = ca.SX.sym("h"), ca.SX.sym("c", 2)
    TH = ca.SX.sym("th", 3, substeps + 1)               # attitude at the sample boundaries
    LS = ca.SX.sym("Ls", 3, 2 * substeps - 1)           # momentum at the interior half-substep points
    TM = ca.SX.sym("tm", 3, substeps)                   # attitude at the sample midpoints
    Minv = ca.DM(np.linalg.inv(M))
    hands = [(fl, pl, c[0]), (fr, pr, c[1])]

    def force(fv, s):
        w = hermite_weights(s)
        return w[0] * fv[0:3] + w[1] * h * fv[3:6] + w[2] * fv[6:9] + w[3] * h * fv[9:12]

    def linear(s):
        fs = [ci * fv for fv, _, ci in hands]
        tot = fs[0] + fs[1]
        return torso_linear_at(x0[0:3], x0[3:6], tot[0:3], tot[3:6], tot[6:9], tot[9:12], h, s, mass)

    # Exact torque integral (see variables.momentum_basis): 18 cross products per segment.
    e = {id(fv): [fv[0:3], h * fv[3:6], fv[6:9], h * fv[9:12]] for fv, _, _ in hands}
    csum = [sum(ci * e[id(fv)][a] for fv, _, ci in hands) for a in range(4)]
    A = [sum(ci * ca.cross(p - x0[0:3], e[id(fv)][a]) for fv, p, ci in hands) for a in range(4)]
    B = [-ca.cross(h * x0[3:6], csum[a]) for a in range(4)]
    Cab = {(a, b): -(h * h / mass) * ca.cross(csum[b], csum[a]) for a in range(4) for b in range(a + 1, 4)}

    def momentum(s):
        if s == 0.0:
            return x0[6:9]
        al, be, ga = momentum_basis(s)
        acc = sum(float(al[a]) * A[a] + float(be[a]) * B[a] for a in range(4))
        acc = acc + sum(float(ga[k]) * Cab[k] for k in Cab)
        return x0[6:9] + h * acc

    def thdot(th, L):
        R = rot_matrix(th, ca)
        return euler_rates(th, ca.mtimes(R, ca.mtimes(Minv, ca.mtimes(R.T, L))), ca)

    r1, v1 = linear(1.0)
    defects = [x1[0:3] - r1, x1[3:6] - v1, x1[6:9] - momentum(1.0)]
    # Lifted momentum: L at every interior half-substep point is a variable tied to the exact
    # torque integral by a (bilinear-ish) equality; the attitude collocation then depends on
    # (theta, L) only. Without the lift the collocation composes the rotation with the whole
    # torque integral and its exact Hessian is dense over the segment's ~60 variables (about
    # 200k SX instructions per segment, 80 % of IPOPT's time on along_rail).
    n_half = 2 * substeps
    Lpt = [x0[6:9]] + [LS[:, k] for k in range(n_half - 1)] + [x1[6:9]]
    for k in range(n_half - 1):
        defects.append(LS[:, k] - momentum((k + 1) / n_half))
    r_sub, mid = [], []
    hs = h / substeps
    # Hermite-Simpson collocation of the attitude between consecutive sample boundaries
    # (4th order like RK4, but no nested stages: a much smaller exact Hessian).
    g_col = [thdot(TH[:, i], Lpt[2 * i]) for i in range(substeps + 1)]
    for i in range(substeps):
        s1 = (i + 1) / substeps
        # The midpoint attitude is lifted too (TM): the box at the midpoint then sees a plain
        # variable, not the collocation's nested rotation.
        th_m = 0.5 * (TH[:, i] + TH[:, i + 1]) + hs / 8 * (g_col[i] - g_col[i + 1])
        defects.append(TM[:, i] - th_m)
        g_m = thdot(TM[:, i], Lpt[2 * i + 1])
        defects.append(TH[:, i + 1] - TH[:, i] - hs / 6 * (g_col[i] + 4 * g_m + g_col[i + 1]))
        mid.append(linear((i + 0.5) / substeps)[0])
        if i < substeps - 1:
            r_sub.append(linear(s1)[0])
    J = 0
    for s, wq in zip(GAUSS_S, GAUSS_W):
        _, vs = linear(s)
        fs = [ci * force(fv, s) for fv, _, ci in hands]
        J = J + h * wq * (eq9_integrand(fs, vs, wf, wv) + f_reg * sum(ca.sumsqr(f) for f in fs))
    # |L|^2 regulariser by Simpson's rule on the lifted points (a regulariser: exactness is moot).
    for i in range(substeps):
        J = J + l_reg * hs / 6 * (ca.sumsqr(Lpt[2 * i]) + 4 * ca.sumsqr(Lpt[2 * i + 1]) + ca.sumsqr(Lpt[2 * i + 2]))
    r_sub = ca.horzcat(*r_sub) if r_sub else ca.SX(3, 0)
    return ca.Function("segment", [x0, x1, fl, fr, pl, pr, h, c, TH, LS, TM],
                       [ca.vertcat(*defects), J, r_sub, ca.horzcat(*mid)])


def _box_function(com_offset_B, p_bar_B) -> ca.Function:
    th, r, p = ca.SX.sym("th", 3), ca.SX.sym("r", 3), ca.SX.sym("p", 3)
    return ca.Function("box", [th, r, p], [C.box_residual(th, r, p, com_offset_B, p_bar_B)])


class Formulation:
    """Builds the NLP of one candidate; :meth:`solve` runs IPOPT and returns a Solution."""

    def __init__(self, scenario: Scenario, robot: RobotInfo, prm: PlannerParameters,
                 cand: Candidate, grasp_sites: dict):
        t_build = time.perf_counter()
        self.sc, self.robot, self.prm, self.cand = scenario, robot, prm, cand
        self.sites = grasp_sites
        T, N = scenario.duration, scenario.grasps_per_hand
        self.tl = tl = Timeline.build(N, cand.first_hand, prm.segments_per_interval, cand.event_order)
        self.bnd = bnd = Boundary.of(scenario, robot)
        m = robot.total_mass_kg
        eps = robot.workspace_half_extent_m
        nlp = self.nlp = _Nlp()
        n_seg, n_nodes = tl.n_segments, tl.n_segments + 1
        segs = list(tl.segments())
        seg_k = np.array([k for _, k, _ in segs])
        seg_m = np.array([mm for _, _, mm in segs])
        seg_n = np.array([tl.intervals[k].n_sub for k in seg_k])

        # ---------------------------------------------------------------- seeds
        dT0 = seed_durations(tl, T, prm)
        t_nodes0 = np.concatenate([[0.0], np.cumsum(dT0[seg_k] / seg_n)])
        b, bd, bdd = min_jerk(t_nodes0, T)
        dr, dth = bnd.rg_W - bnd.r0_W, bnd.thg - bnd.th0
        r_seed = bnd.r0_W[None] + b[:, None] * dr[None]
        a_seed = bdd[:, None] * dr[None]
        X0 = np.hstack([r_seed, bd[:, None] * dr[None], np.zeros((n_nodes, 3))])

        # ---------------------------------------------------------------- variables
        kinds = [iv.kind for iv in tl.intervals]
        n_sub = np.array([iv.n_sub for iv in tl.intervals])
        single = {k0 for _, _, k0, k1 in tl.swings() if k0 == k1}
        lb_dT = np.array([prm.swing_min_s if k in single else prm.double_support_min_s for k in range(len(kinds))])
        h0 = dT0 / n_sub
        substeps = max(2, int(np.ceil(h0.max() / prm.sample_dt_s - 1e-9)))
        self.substeps = substeps
        ub_dT = np.minimum(np.array([prm.swing_max_s if kd == "swing" else T for kd in kinds]),
                           n_sub * substeps * 2.0 * prm.sample_dt_s)
        dT = nlp.var("dT", tl.n_intervals, lb_dT, np.maximum(ub_dT, lb_dT), dT0)
        lbX = np.full((n_nodes, 9), -np.inf)
        ubX = np.full((n_nodes, 9), np.inf)
        for node, r in ((0, bnd.r0_W), (n_nodes - 1, bnd.rg_W)):
            fixed = np.concatenate([r, np.zeros(6)])
            lbX[node], ubX[node], X0[node] = fixed, fixed, fixed  # at rest at both ends (bounds: IPOPT drops them)
        X = ca.reshape(nlp.var("X", 9 * n_nodes, lbX.ravel(), ubX.ravel(), X0.ravel()), 9, n_nodes)
        n_th = n_seg * substeps + 1
        t_th0 = np.interp(np.arange(n_th) / substeps, np.arange(n_nodes), t_nodes0)
        b_th = min_jerk(t_th0, T)[0]
        TH0 = bnd.th0[None] + b_th[:, None] * dth[None]
        lbT, ubT = np.full((n_th, 3), -np.inf), np.full((n_th, 3), np.inf)
        lbT[0], ubT[0], lbT[-1], ubT[-1] = bnd.th0, bnd.th0, bnd.thg, bnd.thg
        TH = ca.reshape(nlp.var("TH", 3 * n_th, lbT.ravel(), ubT.ravel(), TH0.ravel()), 3, n_th)
        self.TH = TH

        self.F, self.D, self.free = {}, {}, {}
        contact = {h: np.array([tl.in_contact(k, h) for k in seg_k], dtype=float) for h in HANDS}
        n_contact = np.concatenate([contact["left"] + contact["right"], [2.0]])
        for h in HANDS:
            free = tl.node_force_free(h, prm.force_zero_at_transitions)
            f_seed = (m * a_seed / np.maximum(n_contact, 1)[:, None]) * free[:, None]
            bound = (np.where(free[:, None], np.inf, 0.0) * np.ones((1, 3))).ravel()
            self.F[h] = ca.reshape(nlp.var(f"F_{h}", 3 * n_nodes, -bound, bound, f_seed.ravel()), 3, n_nodes)
            self.D[h] = ca.reshape(nlp.var(f"D_{h}", 3 * n_nodes, -bound, bound, 0.0), 3, n_nodes)
            self.free[h] = free

        # Grasp points: grasp 0 is fixed where the hand starts; the others slide on their graspable.
        self.P = {h: [] for h in HANDS}
        for h in HANDS:
            for j, gid in enumerate(cand.rails[h]):
                g = grasp_sites[gid]
                if j == 0:
                    self.P[h].append(nlp.par(f"p_start_{h}", bnd.p_start_W[h]))
                    continue
                seed = cand.seed_points[h][j]
                if g.is_rail:
                    s0, _ = g.project(seed, prm.rail_end_margin_m)
                    lo, hi = prm.rail_end_margin_m, max(prm.rail_end_margin_m, g.length_m - prm.rail_end_margin_m)
                    sv = nlp.var(f"s_{h}_{j}", 1, lo, hi, s0)
                    a_p = nlp.par(f"rail_a_{h}_{j}", g.a_W)
                    ax_p = nlp.par(f"rail_axis_{h}_{j}", g.axis_W)
                    self.P[h].append(a_p + sv * ax_p)
                else:
                    sv = nlp.var(f"xy_{h}_{j}", 2, -np.inf, np.inf, seed[:2])
                    self.P[h].append(C.surface_point(scenario, sv))
        Pmat = {h: ca.horzcat(*self.P[h]) for h in HANDS}

        n_W = scenario.surface.normal_at()
        swings = tl.swings()
        self.lift = {}
        lift_col = {}
        for q, (hand, gfrom, k0, k1) in enumerate(swings):
            lv = nlp.var(f"lift_{k0}", 3, -prm.swing_lift_max_m, prm.swing_lift_max_m,
                         n_W * 0.5 * (prm.swing_lift_min_m + prm.swing_lift_max_m))
            self.lift[k0] = lv
            lift_col[k0] = q
            dur = ca.sum1(dT[k0:k1 + 1])
            step = self.P[hand][gfrom + 1] - self.P[hand][gfrom]
            nlp.con("swing_speed", ca.sumsqr(step) - (prm.swing_speed_max_mps * dur / 1.5) ** 2, -np.inf, 0.0)
            if k1 > k0:
                nlp.con("swing_duration", dur, prm.swing_min_s, prm.swing_max_s)
        Lmat = ca.horzcat(*[self.lift[k0] for _, _, k0, _ in swings]) if swings else ca.MX.zeros(3, 1)
        if swings:
            nlp.con("swing_lift", ca.mtimes(ca.DM(n_W).T, Lmat), prm.swing_lift_min_m, prm.swing_lift_max_m)

        # ---------------------------------------------------------------- hand positions
        def hand_pos(h, ks, s_int):
            """Hand positions at samples (interval k, fraction s of it): a linear map of the grasp
            points and lifts where the swing is one interval; a smooth function of the durations
            where a swing spans several (the 'overlap' order's flights)."""
            n = len(ks)
            Wg, Wl = np.zeros((N, n)), np.zeros((max(1, len(swings)), n))
            extra_cols, extra = [], []
            for i, (k, s) in enumerate(zip(ks, s_int)):
                gi = tl.intervals[k].grasp_index[h]
                if tl.in_contact(k, h):
                    Wg[gi, i] = 1.0
                    continue
                k0, k1 = tl.swing_of(k, h)
                if k0 == k1:
                    wa, wl = swing_shape(s)
                    Wg[gi, i], Wg[gi + 1, i] = 1.0 - wa, wa
                    Wl[lift_col[k0], i] = wl
                    continue
                sv = (ca.sum1(dT[k0:k]) + s * dT[k]) / ca.sum1(dT[k0:k1 + 1]) if k > k0 else s * dT[k] / ca.sum1(dT[k0:k1 + 1])
                wa, wl = 3 * sv ** 2 - 2 * sv ** 3, 16 * sv ** 2 * (1 - sv) ** 2
                pa, pb = self.P[h][gi], self.P[h][gi + 1]
                extra.append(pa + (pb - pa) * wa + wl * self.lift[k0])
                extra_cols.append(i)
            out = ca.mtimes(Pmat[h], _sparse(Wg)) + ca.mtimes(Lmat, _sparse(Wl))
            if extra:
                E = np.zeros((len(extra), n))
                E[np.arange(len(extra)), extra_cols] = 1.0
                out = out + ca.mtimes(ca.horzcat(*extra), _sparse(E))
            return out

        # ---------------------------------------------------------------- timing
        nlp.con("duration", ca.sum1(dT), T, T)
        Ssel = np.zeros((n_seg, tl.n_intervals))
        Ssel[np.arange(n_seg), seg_k] = 1.0 / seg_n
        hseg = ca.mtimes(_sparse(Ssel), dT).T          # 1 x n_seg
        self.seg_h = hseg

        # ---------------------------------------------------------------- dynamics (Eq. 6) + cost (Eq. 9)
        seg_fun = _segment_function(m, robot.inertia_nominal_B, scenario.weights.force, scenario.weights.torso_velocity,
                                    substeps, prm.force_regularization_weight,
                                    prm.angular_momentum_weight)
        fpack = {h: ca.vertcat(self.F[h][:, :-1], self.D[h][:, :-1], self.F[h][:, 1:], self.D[h][:, 1:]) for h in HANDS}
        pseg = {h: hand_pos(h, seg_k, (seg_m + 0.5) / seg_n) for h in HANDS}   # contact hands: their grasp point
        cflags = ca.DM(np.vstack([contact["left"], contact["right"]]))
        fmap = seg_fun.map(n_seg)
        TH_seg = ca.horzcat(*[TH[:, j * substeps:(j + 1) * substeps + 1] for j in range(n_seg)])
        n_ls = 2 * substeps - 1
        LS = nlp.var("LS", 3 * n_ls * n_seg, -np.inf, np.inf, 0.0)
        TM0 = 0.5 * (TH0[:-1] + TH0[1:])
        TM = ca.reshape(nlp.var("TM", 3 * n_seg * substeps, -np.inf, np.inf, TM0.ravel()), 3, n_seg * substeps)
        defect, Jseg, r_sub, mid = fmap(X[:, :-1], X[:, 1:], fpack["left"], fpack["right"],
                                   pseg["left"], pseg["right"], hseg, cflags, TH_seg, ca.reshape(LS, 3, n_ls * n_seg), TM)
        nlp.con("dyn", defect, 0.0, 0.0)

        # ---------------------------------------------------------------- kinematics (Eq. 13, 20)
        # Attitude samples: every node and every interior RK4 boundary (TH's columns, in order).
        th_seg = np.concatenate([np.repeat(np.arange(n_seg), substeps), [n_seg - 1]])
        th_s = np.concatenate([np.tile(np.arange(substeps) / substeps, n_seg), [1.0]])
        is_node = np.concatenate([np.tile(np.arange(substeps) == 0, n_seg), [True]])
        node_cols = np.nonzero(is_node)[0].tolist()
        sub_cols = np.nonzero(~is_node)[0].tolist()
        # r at the attitude samples: nodes from X, interior points from the segment function.
        order = np.argsort(np.concatenate([node_cols, sub_cols]), kind="stable")
        r_cat = ca.horzcat(X[0:3, :], r_sub) if len(sub_cols) else X[0:3, :]
        r_all = r_cat[:, order.tolist()]
        for h in HANDS:
            box = _box_function(robot.com_offset_B, robot.p_bar_B[h])
            p_all = hand_pos(h, seg_k[th_seg], (seg_m[th_seg] + th_s) / seg_n[th_seg])
            res = box.map(n_th)(TH, r_all, p_all)
            nlp.con(f"box_{h}", res, np.tile(-eps + prm.box_margin_m, n_th), np.tile(eps - prm.box_margin_m, n_th))
            # Eq. 13 also at every sample interval's midpoint (the paper checks the box every
            # 0.05 s, twice the dynamics rate): the Hermite-Simpson midpoint attitude and the
            # exact CoM there are outputs of the segment function.
            n_mid = n_seg * substeps
            mid_seg = np.repeat(np.arange(n_seg), substeps)
            mid_s = np.tile((np.arange(substeps) + 0.5) / substeps, n_seg)
            p_mid = hand_pos(h, seg_k[mid_seg], (seg_m[mid_seg] + mid_s) / seg_n[mid_seg])
            res = box.map(n_mid)(TM, mid, p_mid)
            nlp.con(f"box_mid_{h}", res, np.tile(-eps + prm.box_margin_m, n_mid), np.tile(eps - prm.box_margin_m, n_mid))
        sf = scenario.surface
        # the height h is in the bound, not the expression: tasks on surfaces of other heights share a solver
        clear = r_all[2, :] - sf.slope[0] * r_all[0, :] - sf.slope[1] * r_all[1, :]
        nlp.con("safety_distance", clear, sf.height + robot.safety_distance_m + prm.safety_margin_m, np.inf)
        # rails under the torso's path: its lower face clears them (eva_gym.scene.torso_floor_z,
        # on the torso origin o = r - R c; with the attitude near level, o_z = r_z - c_z)
        # always present (a -inf bound when no rail runs under the path): the task's rails change
        # a bound, not the NLP's structure, so its solver is shared
        nlp.con("rail_clearance", r_all[2, :], torso_floor_z(scenario, robot) + float(robot.com_offset_B[2]), np.inf)

        # ---------------------------------------------------------------- force limits (Eq. 18)
        if prm.contact_model != "none":
            for h in HANDS:
                P1 = self.F[h][:, :-1] + ca.repmat(hseg, 3, 1) * self.D[h][:, :-1] / 3
                P2 = self.F[h][:, 1:] - ca.repmat(hseg, 3, 1) * self.D[h][:, 1:] / 3
                gidx = np.array([tl.intervals[k].grasp_index[h] for k in seg_k])
                for j, gid in enumerate(cand.rails[h]):
                    cols = np.nonzero((contact[h] > 0) & (gidx == j))[0]
                    if len(cols) == 0:
                        continue
                    A, bb = C.force_limit_rows(prm.contact_model, prm.mu, robot.grip_force_limit_N,
                                               C.contact_frame(scenario, grasp_sites[gid]))
                    nodes = sorted({int(n) for n in np.concatenate([cols, cols + 1]) if self.free[h][n]})
                    pts = ca.horzcat(P1[:, cols.tolist()], P2[:, cols.tolist()])
                    if nodes:
                        pts = ca.horzcat(pts, self.F[h][:, nodes])
                    if A.shape[0]:
                        A = nlp.par(f"force_rows_{h}_{j}", A)
                    g = ca.mtimes(A, pts)
                    nlp.con(f"force_limit_{h}", g, -np.inf, np.tile(bb[:, None], (1, g.shape[1])).ravel(order="F"))

        # ---------------------------------------------------------------- cost
        J = ca.sum2(Jseg)
        for lv in self.lift.values():
            J = J + SWING_LIFT_WEIGHT * ca.sumsqr(lv)
        if prm.force_rate_weight > 0:
            for h in HANDS:
                J = J + prm.force_rate_weight * ca.sum1(ca.sum2(ca.repmat(hseg, 3, 1) * self.D[h][:, :-1] ** 2))
        self.J, self.X, self.dT = J, X, dT
        self.n_seg, self.n_ls, self.n_dyn_rows = n_seg, n_ls, defect.shape[0]
        self.build_time_s = time.perf_counter() - t_build

    def structure_key(self) -> str:
        """Everything the NLP's symbolic structure depends on. Scenario data that only changes
        numbers (start and goal, T, rail geometry and lengths, contact frames) are bounds, the
        initial guess or NLP parameters, so variants of one task share a built solver."""
        sc, tl = self.sc, self.tl
        kinds = {h: tuple(self.sites[g].is_rail for g in self.cand.rails[h]) for h in HANDS}
        surface = sc.surface.to_dict()
        if not sc.surface.graspable:  # the height is only in a bound then (Eq. 20's, rail_clearance's)
            surface.pop("height", None)
        return repr((sorted(self.prm.to_dict().items()), tl.to_dict(), self.substeps, kinds,
                     surface, sc.weights.to_dict(), self.robot.total_mass_kg,
                     np.round(self.robot.inertia_nominal_B, 12).tolist(), len(self.nlp.p_val)))

    def _solver(self, warm: bool):
        """The IPOPT solver of this structure, built once per process (the build, CasADi's
        expansion and exact Hessian, costs seconds; a cached solve starts at once)."""
        key = (self.structure_key(), warm)
        hit = _SOLVER_CACHE.get(key)
        if hit is not None:
            _SOLVER_CACHE.move_to_end(key)
            return hit, 0.0
        nlp, prm = self.nlp, self.prm
        x, g, p = ca.vertcat(*nlp.x), ca.vertcat(*nlp.g), ca.vertcat(*nlp.p)
        opts = {
            "ipopt.max_cpu_time": float(prm.max_cpu_time_s),
            "ipopt.max_iter": int(prm.max_iter),
            "ipopt.tol": float(prm.tol),
            "ipopt.acceptable_tol": float(prm.acceptable_tol),
            "ipopt.print_level": int(prm.print_level),
            "ipopt.linear_solver": prm.linear_solver,
            "ipopt.mumps_pivot_order": int(prm.mumps_pivot_order),
            "ipopt.mumps_mem_percent": int(prm.mumps_mem_percent),
            "ipopt.mumps_permuting_scaling": 7 if prm.mumps_scaling else 0,
            "ipopt.mumps_scaling": 77 if prm.mumps_scaling else 0,
            "ipopt.mu_strategy": prm.mu_strategy,
            "ipopt.mu_oracle": prm.mu_oracle,
            "ipopt.sb": "yes",
            "ipopt.hessian_approximation": prm.hessian,
            "expand": True,
            "print_time": False,
        }
        if prm.hsllib:
            opts["ipopt.hsllib"] = prm.hsllib
        if warm:
            # A replan starts next to its optimum: keep the previous multipliers and a small
            # barrier, and do not push the warm point away from the bounds.
            opts.update({"ipopt.warm_start_init_point": "yes", "ipopt.mu_init": float(prm.replan_mu_init),
                         "ipopt.warm_start_bound_push": 1e-6, "ipopt.warm_start_mult_bound_push": 1e-6,
                         "ipopt.warm_start_slack_bound_push": 1e-6, "ipopt.mu_strategy": "monotone",
                         "ipopt.max_iter": int(prm.replan_max_iter),
                         "ipopt.acceptable_iter": int(prm.replan_acceptable_iter),
                         "ipopt.acceptable_constr_viol_tol": float(prm.replan_acceptable_constr_viol_tol),
                         "ipopt.max_cpu_time": float(prm.replan_max_cpu_time_s)})
        t0 = time.perf_counter()
        solver = ca.nlpsol("planner", "ipopt", {"x": x, "f": self.J, "g": g, "p": p}, opts)
        entry = (solver, x.shape[0], g.shape[0])
        _SOLVER_CACHE[key] = entry
        while len(_SOLVER_CACHE) > SOLVER_CACHE_SIZE:
            _SOLVER_CACHE.popitem(last=False)
        return entry, time.perf_counter() - t0

    def jacobian_rows(self):
        """Constraint Jacobian sparsity in CRS form (row pointers, column indices), cached."""
        if getattr(self, "_jac_rows", None) is None:
            x, g = ca.vertcat(*self.nlp.x), ca.vertcat(*self.nlp.g)
            rowptr, cols = ca.jacobian_sparsity(g, x).get_crs()
            self._jac_rows = (np.asarray(rowptr, int), np.asarray(cols, int))
        return self._jac_rows

    def bounds(self):
        """Flat (lbx, ubx, lbg, ubg) copies of this NLP's bounds."""
        nlp = self.nlp
        return tuple(np.concatenate(a) for a in (nlp.lbx, nlp.ubx, nlp.lbg, nlp.ubg))

    def solve(self, x_init=None, lam_x=None, lam_g=None, bounds=None, params=None) -> Solution:
        """Run IPOPT (cold, or warm from x_init and multipliers lam_x, lam_g; bounds overrides
        (lbx, ubx, lbg, ubg), params the flat parameter vector); never raises."""
        nlp = self.nlp
        warm = lam_g is not None
        (solver, n_x, n_g), build2 = self._solver(warm)
        lbx, ubx, lbg, ubg = bounds if bounds is not None else self.bounds()
        x0 = np.concatenate(nlp.x0)
        pv = np.concatenate(nlp.p_val) if nlp.p_val else np.zeros(0)
        if params is not None:
            pv = np.asarray(params, float)
        if x_init is not None:
            x0 = np.asarray(x_init, float)
        args = dict(x0=np.clip(x0, lbx, ubx), lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg, p=pv)
        if warm:
            args.update(lam_x0=lam_x, lam_g0=lam_g)
        t1, c1 = time.perf_counter(), time.process_time()
        try:
            res = solver(**args)
        except RuntimeError as e:  # IPOPT raised (e.g. NaN in a function evaluation)
            return Solution(False, f"solver error: {e}", 0, time.perf_counter() - t1, self.build_time_s + build2,
                            float("nan"), n_x, n_g)
        t_solve, c_solve = time.perf_counter() - t1, time.process_time() - c1
        st = solver.stats()
        status = str(st.get("return_status", "unknown"))
        # IPOPT leaves iter_count unset (garbage) when it stops before its first iteration.
        started = status not in _NO_ITERATION_STATUSES
        iterations = int(st.get("iter_count", 0)) if started else 0
        if status == "Invalid_Option":
            status += (f" (IPOPT refused its options; PlannerParameters.linear_solver = {self.prm.linear_solver!r}, "
                       f"hsllib = {self.prm.hsllib!r})")
        xv = np.asarray(res["x"]).ravel()
        gv = np.asarray(res["g"]).ravel()
        viol = np.maximum(lbg - gv, gv - ubg)
        worst = int(np.argmax(viol)) if len(viol) else 0
        values = {name: xv[s] for name, s in nlp.slices.items()} if started else {}
        return Solution(
            success=bool(st.get("success", False)),
            status=status,
            iterations=iterations,
            solve_time_s=t_solve,
            build_time_s=self.build_time_s + build2,
            cost=float(res["f"]),
            n_variables=int(n_x),
            n_constraints=int(n_g),
            values=values,
            worst_constraint=f"{nlp.gname[worst]} ({viol[worst]:.3g})" if len(viol) and started else "",
            solve_cpu_s=c_solve, x=xv, lam_x=np.asarray(res["lam_x"]).ravel(), lam_g=np.asarray(res["lam_g"]).ravel(),
        )
