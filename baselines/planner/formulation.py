"""One NLP for one discrete choice (first swinging hand, graspable per grasp): variables, and
constraint and cost families composed from a list that is data, as in TOWR; solved by IPOPT
with MUMPS.

Choice of formulation: a merged event timeline of both hands (double support, swing of one
hand, double support, ...), each interval a duration variable cut into a fixed number of
polynomial segments, so every time in the NLP is a linear function of the durations and nothing
branches on time. See :mod:`baselines.planner.variables` for the polynomials. Eq. 6 is exact for
the CoM and the angular momentum (closed-form integrals of the force polynomials); the attitude
is collocated (Hermite-Simpson) over ceil(h / sample_dt_s) sample intervals per segment, where
Eq. 13 (box) and Eq. 20 (safety distance) are imposed too. Forces are limited on their Bezier
control points, so the friction pyramid holds for every t. The NLP is written in CasADi MX with
one mapped SX segment function and expanded to SX for IPOPT with the exact Hessian.

Composition (:mod:`baselines.planner.families`, one class per family, each with its equation,
units, parameters and its value and Jacobian on its own). :class:`Formulation` builds the model
first: the variables with their seeds and no bounds (durations dT, CoM state X = (r, v, L) at the
nodes, attitude TH at the samples, force nodes F and rates D, grasp points on their graspables,
swing lifts, lifted momentum LS and midpoint attitude TM), the hand positions and the mapped
segment function. Then every family named in ``PlannerParameters.constraints`` adds its rows or
variable bounds, in that order (default, and the order of the rows of g):

- ``boundary``: start and goal at rest (Table 1; bounds);
- ``grasp_on_graspable``: a grasp stays on its rail (Eq. 15; bounds);
- ``no_force_in_swing``: no force off a graspable (Eq. 19; bounds);
- ``swing``: swing speed, a flight-spanning swing's duration, the lift height (rows, lift bounds);
- ``durations``: the intervals sum to T (Eq. 7; a row) within their bounds (Eq. 8);
- ``dynamics``: Eq. 6 and the attitude collocation, per segment;
- ``workspace_box``: Eq. 13 at the samples and their midpoints;
- ``safety_distance``: Eq. 20; ``rail_clearance``: the torso's lower face over the rails;
- ``force_limits``: Eq. 18's pyramid (or the grip box) on the force control points;

and every family in ``PlannerParameters.costs`` adds its objective terms, summed in order:
``eq9`` (Eq. 9), ``force_regularization``, ``angular_momentum`` (integrated in the segment
function, as one sum), ``swing_lift`` and ``force_rate``.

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
- swings alternate between hands and, in the default 'alternate' event order, never overlap (no
  flight phase); the event order is the discrete choice, not an NLP variable. A task that needs
  a flight (e.g. surface with N = 2: one step per hand over 0.6 m) is out of reach (the
  'overlap' order is implemented but off: PlannerParameters.event_orders);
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

from eva_gym.robot import RobotInfo, min_jerk, rpy_to_matrix
from eva_gym.scenario import Scenario
from eva_gym.reach import start_holds

from . import constraints as C
from . import families
from .costs import GAUSS_S, GAUSS_W
from .parameters import HSL_SOLVERS, PlannerParameters
from .variables import HANDS, Timeline, euler_rates, hermite_eval, rot_matrix, swing_shape, torso_linear_at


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


def clear_solver_cache() -> None:
    """Drop every built solver: the next solve of each structure builds again (a cold solve)."""
    _SOLVER_CACHE.clear()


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

    def bound(self, name, idx, lb, ub) -> ca.MX:
        """Set the bounds of entries ``idx`` of variable ``name`` (flat, in its layout); returns
        those entries (the bounded expression)."""
        i, idx = self._index[name], np.asarray(idx, int)
        self.lbx[i][idx], self.ubx[i][idx] = lb, ub
        return self.x[i][idx.tolist()]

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


def _segment_function(mass: float, M: np.ndarray, substeps: int, costs) -> ca.Function:
    """Eq. 6 over one sub-segment and its costs (:class:`~baselines.planner.families.SegmentCost`
    families, in order: the Gauss integrands summed at each Gauss point, then the Simpson terms).

    Linear part: closed form (exact). Rotational part as angular momentum about the CoM,
    L' = sum (p_i - r) x f_i, integrated exactly by 5-point Gauss quadrature (the integrand is a
    degree-8 polynomial); the attitude then follows theta' = E(theta)^-1 R M_I^-1 R^T L with one
    Hermite-Simpson step per sample interval, each between its own theta variables (no nested
    stages, so the exact Hessian stays cheap). Contact flags c (2) switch each hand's force on or off.
    """
    from .variables import momentum_basis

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
        return hermite_eval(fv[0:3], fv[3:6], fv[6:9], fv[9:12], h, s)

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
    # Hermite-Simpson collocation of the attitude between consecutive sample boundaries (4th
    # order, and no nested stages as an RK4 step would have: a much smaller exact Hessian).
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
    gauss = [fam for fam in costs if fam.quadrature == "gauss"]
    if gauss:
        for s, wq in zip(GAUSS_S, GAUSS_W):
            _, vs = linear(s)
            fs = [ci * force(fv, s) for fv, _, ci in hands]
            acc = gauss[0].integrand(fs, vs)
            for fam in gauss[1:]:
                acc = acc + fam.integrand(fs, vs)
            J = J + h * wq * acc
    for fam in costs:
        if fam.quadrature == "simpson":
            for i in range(substeps):
                J = J + fam.simpson(hs, Lpt[2 * i], Lpt[2 * i + 1], Lpt[2 * i + 2])
    r_sub = ca.horzcat(*r_sub) if r_sub else ca.SX(3, 0)
    return ca.Function("segment", [x0, x1, fl, fr, pl, pr, h, c, TH, LS, TM],
                       [ca.vertcat(*defects), ca.SX(J), r_sub, ca.horzcat(*mid)])


class Formulation:
    """Builds the NLP of one candidate from its families; :meth:`solve` runs IPOPT and returns a
    Solution.

    The model (variables with their seeds, hand positions, the mapped segment function and the
    samples) is built first; then each family of ``prm.constraints`` and ``prm.costs``, in order,
    adds its rows, bounds or objective terms (:mod:`baselines.planner.families`)."""

    def __init__(self, scenario: Scenario, robot: RobotInfo, prm: PlannerParameters,
                 cand: Candidate, grasp_sites: dict):
        t_build = time.perf_counter()
        self.sc, self.robot, self.prm, self.cand = scenario, robot, prm, cand
        self.sites = grasp_sites
        self.tl = tl = Timeline.build(scenario.grasps_per_hand, cand.first_hand, prm.segments_per_interval,
                                      cand.event_order)
        self.bnd = Boundary.of(scenario, robot)
        self.nlp = _Nlp()
        self.n_seg = tl.n_segments
        segs = list(tl.segments())
        self.seg_k = np.array([k for _, k, _ in segs])
        self.seg_m = np.array([mm for _, _, mm in segs])
        self.seg_n = np.array([tl.intervals[k].n_sub for k in self.seg_k])
        self.contact = {h: np.array([tl.in_contact(k, h) for k in self.seg_k], dtype=float) for h in HANDS}
        self.constraints = families.make(prm.constraints, families.CONSTRAINTS, self)
        self.costs = families.make(prm.costs, families.COSTS, self)
        self._variables()
        self._segments()
        self._cost_terms, self._segment_cost_added = [], False
        for fam in self.constraints + self.costs:
            fam.build(self)
        J = self._cost_terms[0] if self._cost_terms else ca.MX(0.0)
        for t in self._cost_terms[1:]:
            J = J + t
        self.J = J
        self.build_time_s = time.perf_counter() - t_build

    # ------------------------------------------------------------------ the model
    def _variables(self):
        """Every variable with its seed (a min-jerk torso from start to goal, at rest at both
        ends; the forces that carry it), unbounded: the constraint families set the bounds."""
        sc, prm, tl, bnd, nlp = self.sc, self.prm, self.tl, self.bnd, self.nlp
        T, m, inf = sc.duration, self.robot.total_mass_kg, np.inf
        n_nodes, seg_k, seg_n = self.n_seg + 1, self.seg_k, self.seg_n
        dT0 = seed_durations(tl, T, prm)
        t_nodes0 = np.concatenate([[0.0], np.cumsum(dT0[seg_k] / seg_n)])
        b, bd, bdd = min_jerk(t_nodes0, T)
        dr, dth = bnd.rg_W - bnd.r0_W, bnd.thg - bnd.th0
        a_seed = bdd[:, None] * dr[None]
        X0 = np.hstack([bnd.r0_W[None] + b[:, None] * dr[None], bd[:, None] * dr[None], np.zeros((n_nodes, 3))])
        X0[0], X0[-1] = np.concatenate([bnd.r0_W, np.zeros(6)]), np.concatenate([bnd.rg_W, np.zeros(6)])
        # Samples per segment: ceil(initial segment duration / sample_dt_s), at least 2.
        h0 = dT0 / np.array([iv.n_sub for iv in tl.intervals])
        self.substeps = substeps = max(2, int(np.ceil(h0.max() / prm.sample_dt_s - 1e-9)))
        self.dT = nlp.var("dT", tl.n_intervals, -inf, inf, dT0)
        self.X = ca.reshape(nlp.var("X", 9 * n_nodes, -inf, inf, X0.ravel()), 9, n_nodes)
        n_th = self.n_seg * substeps + 1
        t_th0 = np.interp(np.arange(n_th) / substeps, np.arange(n_nodes), t_nodes0)
        TH0 = bnd.th0[None] + min_jerk(t_th0, T)[0][:, None] * dth[None]
        self.TH = ca.reshape(nlp.var("TH", 3 * n_th, -inf, inf, TH0.ravel()), 3, n_th)

        self.F, self.D, self.free = {}, {}, {}
        n_contact = np.concatenate([self.contact["left"] + self.contact["right"], [2.0]])
        for h in HANDS:
            free = tl.node_force_free(h, prm.force_zero_at_transitions)
            f_seed = (m * a_seed / np.maximum(n_contact, 1)[:, None]) * free[:, None]
            self.F[h] = ca.reshape(nlp.var(f"F_{h}", 3 * n_nodes, -inf, inf, f_seed.ravel()), 3, n_nodes)
            self.D[h] = ca.reshape(nlp.var(f"D_{h}", 3 * n_nodes, -inf, inf, 0.0), 3, n_nodes)
            self.free[h] = free

        # Grasp points: grasp 0 is fixed where the hand starts; the others slide on their graspable.
        self.P = {h: [] for h in HANDS}
        for h in HANDS:
            for j, gid in enumerate(self.cand.rails[h]):
                g = self.sites[gid]
                if j == 0:
                    self.P[h].append(nlp.par(f"p_start_{h}", bnd.p_start_W[h]))
                    continue
                seed = self.cand.seed_points[h][j]
                if g.is_rail:
                    sv = nlp.var(f"s_{h}_{j}", 1, -inf, inf, g.project(seed, prm.rail_end_margin_m)[0])
                    a_p = nlp.par(f"rail_a_{h}_{j}", g.a_W)
                    ax_p = nlp.par(f"rail_axis_{h}_{j}", g.axis_W)
                    self.P[h].append(a_p + sv * ax_p)
                else:
                    sv = nlp.var(f"xy_{h}_{j}", 2, -inf, inf, seed[:2])
                    self.P[h].append(C.surface_point(sc, sv))
        self.Pmat = {h: ca.horzcat(*self.P[h]) for h in HANDS}

        n_W = sc.surface.normal_at()
        self.swings = swings = tl.swings()
        self.lift, self.lift_col = {}, {}
        for q, (_, _, k0, _) in enumerate(swings):
            self.lift[k0] = nlp.var(f"lift_{k0}", 3, -inf, inf, n_W * 0.5 * (prm.swing_lift_min_m + prm.swing_lift_max_m))
            self.lift_col[k0] = q
        self.Lmat = ca.horzcat(*[self.lift[k0] for _, _, k0, _ in swings]) if swings else ca.MX.zeros(3, 1)

        Ssel = np.zeros((self.n_seg, tl.n_intervals))
        Ssel[np.arange(self.n_seg), seg_k] = 1.0 / seg_n
        self.seg_h = ca.mtimes(_sparse(Ssel), self.dT).T          # 1 x n_seg, s
        self.n_ls = 2 * substeps - 1
        self.LS = nlp.var("LS", 3 * self.n_ls * self.n_seg, -inf, inf, 0.0)
        TM0 = 0.5 * (TH0[:-1] + TH0[1:])
        self.TM = ca.reshape(nlp.var("TM", 3 * self.n_seg * substeps, -inf, inf, TM0.ravel()), 3, self.n_seg * substeps)

    def hand_positions(self, h, ks, s_int):
        """Hand positions at samples (interval k, fraction s of it): a linear map of the grasp
        points and lifts where the swing is one interval; a smooth function of the durations
        where a swing spans several (the 'overlap' order's flights)."""
        tl, dT, N = self.tl, self.dT, self.sc.grasps_per_hand
        n = len(ks)
        Wg, Wl = np.zeros((N, n)), np.zeros((max(1, len(self.swings)), n))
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
                Wl[self.lift_col[k0], i] = wl
                continue
            sv = (ca.sum1(dT[k0:k]) + s * dT[k]) / ca.sum1(dT[k0:k1 + 1]) if k > k0 else s * dT[k] / ca.sum1(dT[k0:k1 + 1])
            wa, wl = 3 * sv ** 2 - 2 * sv ** 3, 16 * sv ** 2 * (1 - sv) ** 2
            pa, pb = self.P[h][gi], self.P[h][gi + 1]
            extra.append(pa + (pb - pa) * wa + wl * self.lift[k0])
            extra_cols.append(i)
        out = ca.mtimes(self.Pmat[h], _sparse(Wg)) + ca.mtimes(self.Lmat, _sparse(Wl))
        if extra:
            E = np.zeros((len(extra), n))
            E[np.arange(len(extra)), extra_cols] = 1.0
            out = out + ca.mtimes(ca.horzcat(*extra), _sparse(E))
        return out

    def _segments(self):
        """The segment function mapped over the segments (Eq. 6's defects, the segment costs, the
        CoM inside the segments), and the samples where the kinematic families are imposed."""
        n_seg, substeps, seg_k, seg_m, seg_n = self.n_seg, self.substeps, self.seg_k, self.seg_m, self.seg_n
        rb = self.robot
        seg_fun = _segment_function(rb.total_mass_kg, rb.inertia_nominal_B, substeps,
                                    [c for c in self.costs if isinstance(c, families.SegmentCost)])
        fpack = {h: ca.vertcat(self.F[h][:, :-1], self.D[h][:, :-1], self.F[h][:, 1:], self.D[h][:, 1:]) for h in HANDS}
        pseg = {h: self.hand_positions(h, seg_k, (seg_m + 0.5) / seg_n) for h in HANDS}   # contact hands: their grasp point
        cflags = ca.DM(np.vstack([self.contact["left"], self.contact["right"]]))
        TH_seg = ca.horzcat(*[self.TH[:, j * substeps:(j + 1) * substeps + 1] for j in range(n_seg)])
        self.segment_args = (self.X[:, :-1], self.X[:, 1:], fpack["left"], fpack["right"], pseg["left"], pseg["right"],
                             self.seg_h, cflags, TH_seg, ca.reshape(self.LS, 3, self.n_ls * n_seg), self.TM)
        self.defects, self.seg_cost, r_sub, self.r_midpoints = seg_fun.map(n_seg)(*self.segment_args)
        # Attitude samples: every node and every interior sample boundary (TH's columns, in order).
        th_seg = np.concatenate([np.repeat(np.arange(n_seg), substeps), [n_seg - 1]])
        th_s = np.concatenate([np.tile(np.arange(substeps) / substeps, n_seg), [1.0]])
        is_node = np.concatenate([np.tile(np.arange(substeps) == 0, n_seg), [True]])
        node_cols = np.nonzero(is_node)[0].tolist()
        sub_cols = np.nonzero(~is_node)[0].tolist()
        # r at the attitude samples: nodes from X, interior points from the segment function.
        order = np.argsort(np.concatenate([node_cols, sub_cols]), kind="stable")
        r_cat = ca.horzcat(self.X[0:3, :], r_sub) if len(sub_cols) else self.X[0:3, :]
        self.r_samples = r_cat[:, order.tolist()]
        self.samples = (seg_k[th_seg], (seg_m[th_seg] + th_s) / seg_n[th_seg])
        # Every sample interval's midpoint: the lifted attitude TM and the exact CoM there.
        mid_seg = np.repeat(np.arange(n_seg), substeps)
        mid_s = np.tile((np.arange(substeps) + 0.5) / substeps, n_seg)
        self.midpoints = (seg_k[mid_seg], (seg_m[mid_seg] + mid_s) / seg_n[mid_seg])

    # ------------------------------------------------------------------ for the families
    def add_cost(self, term) -> None:
        """Append a term to the objective (the cost families, in their order)."""
        self._cost_terms.append(term)

    def add_segment_costs(self) -> None:
        """Append the segment costs' sum over the segments, once (every SegmentCost is in it)."""
        if not self._segment_cost_added:
            self._segment_cost_added = True
            self.add_cost(ca.sum2(self.seg_cost))

    def family(self, name: str):
        """The constraint or cost family of that name in this NLP."""
        for fam in self.constraints + self.costs:
            if fam.name == name:
                return fam
        raise KeyError(f"no family {name!r} in this NLP; it has {[f.name for f in self.constraints + self.costs]}")

    def point(self):
        """The flat initial guess and parameter vector."""
        return np.concatenate(self.nlp.x0), (np.concatenate(self.nlp.p_val) if self.nlp.p_val else np.zeros(0))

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

    def _solver(self, mode: str):
        """The IPOPT solver of this structure for ``mode`` ("cold", "warm": a warm-started replan,
        "retry": a replan's cold-barrier retry from its warm primal point), built once per process
        (the build, CasADi's expansion and exact Hessian, costs seconds; a cached solve starts at
        once)."""
        key = (self.structure_key(), mode)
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
        if mode == "retry":
            # IPOPT's own barrier from the warm primal point, capped like a replan
            opts.update({"ipopt.max_iter": int(prm.replan_retry_max_iter),
                         "ipopt.acceptable_iter": int(prm.replan_acceptable_iter),
                         "ipopt.acceptable_constr_viol_tol": float(prm.replan_acceptable_constr_viol_tol),
                         "ipopt.max_cpu_time": float(prm.replan_max_cpu_time_s)})
        if mode == "warm":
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

    def solve(self, x_init=None, lam_x=None, lam_g=None, bounds=None, params=None, retry: bool = False) -> Solution:
        """Run IPOPT (cold, or warm from x_init and multipliers lam_x, lam_g; ``retry``: a
        replan's capped retry from x_init with IPOPT's own barrier, no multipliers; bounds
        overrides (lbx, ubx, lbg, ubg), params the flat parameter vector); never raises."""
        nlp = self.nlp
        warm = lam_g is not None and not retry
        (solver, n_x, n_g), build2 = self._solver("retry" if retry else "warm" if warm else "cold")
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
