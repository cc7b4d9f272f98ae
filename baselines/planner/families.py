"""The NLP's constraint and cost families, one object each (TOWR's constraint and cost classes).

A family reads its own parameters (from :class:`~baselines.planner.parameters.PlannerParameters`,
the scenario and the robot) in :meth:`Family.of`, adds itself to a
:class:`~baselines.planner.formulation.Formulation` under construction in :meth:`Family.build`
(constraint rows, bounds on variables, or objective terms), and can evaluate itself alone:
:meth:`Family.expression` (CasADi, in the NLP's variables and parameters), :meth:`Family.value`
and :meth:`Family.jacobian` at a point. Which families make up the NLP, and in which order, is
data: ``PlannerParameters.constraints`` and ``PlannerParameters.costs`` are lists of the names in
:data:`CONSTRAINTS` and :data:`COSTS` (the factory), as TOWR's ``Parameters::constraints_``.

Constraint families set either rows (``g``, named per row for a failed solve's report) or bounds
on the variables (the boundary conditions, grasps on their rails, forces off in a swing,
phase durations): the variables are created unbounded and carry only their seed. Cost families
add terms to the objective; the three whose integrands live on a polynomial segment (Eq. 9 and
two regularisers, :class:`SegmentCost`) are integrated by the one mapped segment function that
also gives the dynamics' defects (one SX function: the exact Hessian stays cheap), and are
evaluated alone by a segment function of their own.
"""
from __future__ import annotations

from typing import ClassVar

import casadi as ca
import numpy as np

from eva_gym.scene import torso_floor_z

from . import constraints as C
from .costs import eq9_integrand
from .variables import HANDS


class Family:
    """One constraint or cost family of the NLP (see the module docstring)."""

    name: ClassVar[str] = ""
    """The family's name in ``PlannerParameters.constraints`` or ``.costs``."""
    kind: ClassVar[str] = "constraint"
    """'constraint' or 'cost'."""
    parameters: ClassVar[dict] = {}
    """Its parameters: constructor keyword -> where :meth:`of` reads it on the Formulation
    ('prm.<field>' of PlannerParameters, 'robot.<field>' of RobotInfo, 'sc.<path>' of the Scenario)."""

    def __init__(self, **values):
        if set(values) != set(self.parameters):
            raise TypeError(f"{type(self).__name__}: parameters {sorted(self.parameters)}, got {sorted(values)}")
        for k, v in values.items():
            setattr(self, k, v)
        self._rows, self._bounded, self._terms = [], [], []   # MX: its rows, bounded entries, cost terms
        self.rows = slice(0, 0)   # its rows of g once built (a constraint family's: contiguous)
        self.columns = []         # the flat indices of x whose bounds it sets

    @classmethod
    def of(cls, form) -> "Family":
        """The family with its :attr:`parameters` read from a Formulation (its prm, sc and robot)."""
        def read(path):
            obj = form
            for attr in path.split("."):
                obj = getattr(obj, attr)
            return obj

        return cls(**{k: read(path) for k, path in cls.parameters.items()})

    def build(self, form) -> None:
        """Add this family to the NLP of ``form`` (rows, variable bounds or objective terms)."""
        raise NotImplementedError

    # ------------------------------------------------------------------ helpers of build
    def _row(self, form, name: str, expr, lb, ub) -> None:
        n0 = len(form.nlp.gname)
        form.nlp.con(name, expr, lb, ub)
        if len(form.nlp.gname) > n0:
            self._rows.append(form.nlp.g[-1])
            start = self.rows.start if self.rows.stop > self.rows.start else n0
            self.rows = slice(start, len(form.nlp.gname))

    def _bound(self, form, var: str, idx, lb, ub) -> None:
        self._bounded.append(form.nlp.bound(var, idx, lb, ub))
        self.columns.extend((form.nlp.slices[var].start + np.asarray(idx, int)).tolist())

    def _term(self, form, expr) -> None:
        self._terms.append(expr)
        form.add_cost(expr)

    # ------------------------------------------------------------------ evaluation alone
    def expression(self, form) -> ca.MX:
        """This family alone, as an expression of the NLP's variables and parameters: its rows of
        g, then the variable entries it bounds, stacked; or its cost."""
        if self.kind == "cost":
            out = ca.MX(0.0)
            for t in self._terms:
                out = out + t
            return out
        parts = self._rows + self._bounded
        return ca.vertcat(*parts) if parts else ca.MX(0, 1)

    def function(self, form, jacobian: bool = False) -> ca.Function:
        """(x, p) -> :meth:`expression` (or its Jacobian with respect to x) as a CasADi Function."""
        x, p = ca.vertcat(*form.nlp.x), ca.vertcat(*form.nlp.p)
        e = self.expression(form)
        return ca.Function(self.name, [x, p], [ca.jacobian(e, x) if jacobian else e])

    def value(self, form, x=None, p=None) -> np.ndarray:
        """This family's value at the flat point x (default: the NLP's initial guess) and
        parameters p (default: the scenario's): rows of g, bounded entries or the cost."""
        x0, p0 = form.point()
        return np.asarray(self.function(form)(x0 if x is None else x, p0 if p is None else p)).ravel()

    def jacobian(self, form, x=None, p=None) -> np.ndarray:
        """CasADi's exact Jacobian of :meth:`value` with respect to x (dense)."""
        x0, p0 = form.point()
        return np.asarray(self.function(form, True)(x0 if x is None else x, p0 if p is None else p))


# ============================================================================ constraints: bounds
class BoundaryConditions(Family):
    """Table 1, rows 1-2: the CoM r (m) and the attitude theta (rad) at t = 0 and t = T are the
    scenario's start and goal (:class:`~baselines.planner.formulation.Boundary`), and the robot
    is at rest there: v = 0 (m/s), L = 0 (N m s). Variable bounds (IPOPT drops fixed variables)."""

    name = "boundary"

    def build(self, form):
        bnd, n_nodes, n_th = form.bnd, form.n_seg + 1, form.TH.shape[1]
        for node, r in ((0, bnd.r0_W), (n_nodes - 1, bnd.rg_W)):
            fixed = np.concatenate([r, np.zeros(6)])
            self._bound(form, "X", 9 * node + np.arange(9), fixed, fixed)
        for col, th in ((0, bnd.th0), (n_th - 1, bnd.thg)):
            self._bound(form, "TH", 3 * col + np.arange(3), th, th)


class GraspOnGraspable(Family):
    """Eq. 15 (Table 1, "robot-end is in the grasping position"): a grasp point on a rail is
    a + s axis with s (m) within the rail, ``rail_end_margin_m`` (m) from either end (variable
    bounds). On a graspable surface the point is (x, y, h_w(x, y) + d) by construction
    (:func:`~baselines.planner.constraints.surface_point`): no bound."""

    name = "grasp_on_graspable"

    parameters = {"margin_m": "prm.rail_end_margin_m"}

    def build(self, form):
        for h in HANDS:
            for j, gid in enumerate(form.cand.rails[h]):
                g = form.sites[gid]
                if j == 0 or not g.is_rail:
                    continue
                lo, hi = self.margin_m, max(self.margin_m, g.length_m - self.margin_m)
                self._bound(form, f"s_{h}_{j}", [0], lo, hi)


class NoForceInSwing(Family):
    """Eq. 19: a hand exerts no force (N) off its graspable. The force nodes (value, N, and rate,
    N/s) of a swing are fixed at zero; with ``force_zero_at_transitions`` also those where a grasp
    starts or ends (:meth:`~baselines.planner.variables.Timeline.node_force_free`). Variable
    bounds; inside a segment the contact flags switch a swinging hand's force off."""

    name = "no_force_in_swing"

    def build(self, form):
        for h in HANDS:
            fixed = np.flatnonzero(np.repeat(~form.free[h], 3))  # (3, n_nodes) column-major, flat
            for var in (f"F_{h}", f"D_{h}"):
                self._bound(form, var, fixed, 0.0, 0.0)


class PhaseDurations(Family):
    """Eq. 7-8 (Table 1, "duration of the trajectory"): the event intervals' durations dT (s) sum
    to T (one row); bounds on dT: an interval that is a whole swing at least swing_min_s, any
    other at least double_support_min_s; a swing interval at most swing_max_s, any other at most
    T; and none stretches its sample intervals beyond twice sample_dt_s."""

    name = "durations"

    parameters = {"swing_min_s": "prm.swing_min_s", "swing_max_s": "prm.swing_max_s",
                  "double_support_min_s": "prm.double_support_min_s", "sample_dt_s": "prm.sample_dt_s",
                  "final_hold_min_s": "prm.final_hold_min_s"}

    def build(self, form):
        tl, T = form.tl, form.sc.duration
        kinds = [iv.kind for iv in tl.intervals]
        n_sub = np.array([iv.n_sub for iv in tl.intervals])
        single = {k0 for _, _, k0, k1 in tl.swings() if k0 == k1}
        lb = np.array([self.swing_min_s if k in single else self.double_support_min_s for k in range(len(kinds))])
        if kinds[-1] == "double":  # the crawl ends held at the goal for at least final_hold_min_s
            lb[-1] = max(lb[-1], self.final_hold_min_s)
        ub = np.minimum(np.array([self.swing_max_s if kd == "swing" else T for kd in kinds]),
                        n_sub * form.substeps * 2.0 * self.sample_dt_s)
        self._bound(form, "dT", np.arange(tl.n_intervals), lb, np.maximum(ub, lb))
        self._row(form, "duration", ca.sum1(form.dT), T, T)


# ============================================================================ constraints: rows
def box_function(com_offset_B, p_bar_B) -> ca.Function:
    """(theta, r, p) -> Eq. 13's residual R^T (p - o) - p_bar of one hand (torso frame, m)."""
    th, r, p = ca.SX.sym("th", 3), ca.SX.sym("r", 3), ca.SX.sym("p", 3)
    return ca.Function("box", [th, r, p], [C.box_residual(th, r, p, com_offset_B, p_bar_B)])


class SwingConstraint(Family):
    """The swing path (our Eq. 10: a smooth step plus a lift vector, m): per swing, its peak hand
    speed 1.5 |p_b - p_a| / dT is at most swing_speed_max_mps (m/s; a row on the squares, m^2) and
    a swing over several intervals lasts [swing_min_s, swing_max_s] (s); every lift's height over
    the chord, along the surface normal, is in [swing_lift_min_m, swing_lift_max_m] (m, one row
    per swing), and each lift component within +-swing_lift_max_m (bounds)."""

    name = "swing"

    parameters = {"speed_max_mps": "prm.swing_speed_max_mps", "swing_min_s": "prm.swing_min_s",
                  "swing_max_s": "prm.swing_max_s", "lift_min_m": "prm.swing_lift_min_m",
                  "lift_max_m": "prm.swing_lift_max_m"}

    def build(self, form):
        swings = form.tl.swings()
        for hand, gfrom, k0, k1 in swings:
            self._bound(form, f"lift_{k0}", np.arange(3), -self.lift_max_m, self.lift_max_m)
            dur = ca.sum1(form.dT[k0:k1 + 1])
            step = form.P[hand][gfrom + 1] - form.P[hand][gfrom]
            self._row(form, "swing_speed", ca.sumsqr(step) - (self.speed_max_mps * dur / 1.5) ** 2, -np.inf, 0.0)
            if k1 > k0:
                self._row(form, "swing_duration", dur, self.swing_min_s, self.swing_max_s)
        if swings:
            n_W = form.sc.surface.normal_at()
            self._row(form, "swing_lift", ca.mtimes(ca.DM(n_W).T, form.Lmat), self.lift_min_m, self.lift_max_m)


class Dynamics(Family):
    """Eq. 6 and Eq. 3 (Table 1, "system dynamics"): per polynomial segment, the CoM position (m)
    and velocity (m/s) and the angular momentum about the CoM (N m s) at its end equal Eq. 6
    integrated exactly from its start (closed form), the lifted momentum at every half sample
    equals the exact torque integral (N m s), and the attitude (rad) follows
    theta' = E(theta)^-1 R M_I^-1 R^T L by Hermite-Simpson collocation between the samples (with
    its lifted midpoints). One block of rows per segment, in that order, all equalities: the
    rows of :func:`~baselines.planner.formulation._segment_function`, mapped over the segments."""

    name = "dynamics"

    def build(self, form):
        self._row(form, "dyn", form.defects, 0.0, 0.0)


class WorkspaceBox(Family):
    """Eq. 13 (Table 1, "system kinematics"): per hand, R^T (p - o) - p_bar (m, torso frame)
    within the workspace box's half extent epsilon less box_margin_m (m), at every sample boundary
    and every sample midpoint (every ~0.05 s, the paper's density): rows box_<hand> then
    box_mid_<hand>."""

    name = "workspace_box"

    parameters = {"half_extent_m": "robot.workspace_half_extent_m", "margin_m": "prm.box_margin_m",
                  "com_offset_B": "robot.com_offset_B", "p_bar_B": "robot.p_bar_B"}

    def build(self, form):
        eps, n_th, n_mid = self.half_extent_m, form.TH.shape[1], form.TM.shape[1]
        for h in HANDS:
            box = box_function(self.com_offset_B, self.p_bar_B[h])
            res = box.map(n_th)(form.TH, form.r_samples, form.hand_positions(h, *form.samples))
            self._row(form, f"box_{h}", res, np.tile(-eps + self.margin_m, n_th), np.tile(eps - self.margin_m, n_th))
            res = box.map(n_mid)(form.TM, form.r_midpoints, form.hand_positions(h, *form.midpoints))
            self._row(form, f"box_mid_{h}", res, np.tile(-eps + self.margin_m, n_mid), np.tile(eps - self.margin_m, n_mid))


class SafetyDistance(Family):
    """Eq. 20: the CoM's height above the surface plane, r_z - slope . (r_x, r_y) (m), is at least
    h_w + sd + safety_margin_m at every sample boundary (sd: RobotInfo.safety_distance_m). The
    surface height sits in the bound, not the expression: surfaces of other heights share a
    solver."""

    name = "safety_distance"

    parameters = {"safety_distance_m": "robot.safety_distance_m", "margin_m": "prm.safety_margin_m"}

    def build(self, form):
        r = form.r_samples
        clear = C.clearance(form.sc, [r[0, :], r[1, :], r[2, :]], with_height=False)
        self._row(form, "safety_distance", clear, form.sc.surface.height + self.safety_distance_m + self.margin_m, np.inf)


class RailClearance(Family):
    """Rails under the torso's path: its lower face clears them, the CoM height r_z (m) at every
    sample boundary at least :func:`eva_gym.scene.torso_floor_z` + c_z (on the torso origin
    o = r - R c; with the attitude near level, o_z = r_z - c_z). Always present (a -inf bound when
    no rail runs under the path): the task's rails change a bound, not the NLP's structure."""

    name = "rail_clearance"

    def build(self, form):
        floor = torso_floor_z(form.sc, form.robot) + float(form.robot.com_offset_B[2])
        self._row(form, "rail_clearance", form.r_samples[2, :], floor, np.inf)


class ForceLimits(Family):
    """Eq. 18 (Table 1, "friction pyramid"): per hand and grasp, A f <= b (N) on every Bezier
    control point of the contact force in its grasp phase (so for every t, by the convex hull):
    the pyramid made two-sided by the gripper's clamp ('pyramid', friction coefficient mu), the
    grip box ('grip') or nothing ('none'), :func:`~baselines.planner.constraints.force_limit_rows`.
    A (in the contact frame) is an NLP parameter: rail directions change numbers, not structure."""

    name = "force_limits"

    parameters = {"contact_model": "prm.contact_model", "mu": "prm.mu", "grip_force_N": "robot.grip_force_limit_N"}

    def build(self, form):
        if self.contact_model == "none":
            return
        nlp, tl, hseg = form.nlp, form.tl, form.seg_h
        for h in HANDS:
            F, D = form.F[h], form.D[h]
            P1 = F[:, :-1] + ca.repmat(hseg, 3, 1) * D[:, :-1] / 3
            P2 = F[:, 1:] - ca.repmat(hseg, 3, 1) * D[:, 1:] / 3
            gidx = np.array([tl.intervals[k].grasp_index[h] for k in form.seg_k])
            for j, gid in enumerate(form.cand.rails[h]):
                cols = np.nonzero((form.contact[h] > 0) & (gidx == j))[0]
                if len(cols) == 0:
                    continue
                A, bb = C.force_limit_rows(self.contact_model, self.mu, self.grip_force_N,
                                           C.contact_frame(form.sc, form.sites[gid]))
                nodes = sorted({int(n) for n in np.concatenate([cols, cols + 1]) if form.free[h][n]})
                pts = ca.horzcat(P1[:, cols.tolist()], P2[:, cols.tolist()])
                if nodes:
                    pts = ca.horzcat(pts, F[:, nodes])
                if A.shape[0]:
                    A = nlp.par(f"force_rows_{h}_{j}", A)
                g = ca.mtimes(A, pts)
                self._row(form, f"force_limit_{h}", g, -np.inf, np.tile(bb[:, None], (1, g.shape[1])).ravel(order="F"))


# ============================================================================ costs
class SegmentCost(Family):
    """A cost integrated inside each polynomial segment by the shared segment function: at the
    Gauss points from the forces f (N, one 3-vector per hand, zero when free) and the CoM velocity
    v (m/s) (:meth:`integrand`), or by Simpson's rule on the lifted angular momentum
    (:meth:`simpson`)."""

    kind = "cost"
    quadrature: ClassVar[str] = "gauss"
    """'gauss' (:meth:`integrand`) or 'simpson' (:meth:`simpson`)."""

    def integrand(self, forces, velocity):
        """The integrand at one time (SX), for 'gauss'."""
        raise NotImplementedError

    def simpson(self, hs, L0, Lm, L1):
        """One sample interval's integral (SX) from L at its ends and midpoint, for 'simpson'."""
        raise NotImplementedError

    def build(self, form):
        form.add_segment_costs()

    def expression(self, form):
        """This cost alone: a segment function with only this integrand, mapped over the
        segments on the NLP's own arguments."""
        if not self._terms:
            from .formulation import _segment_function

            rb = form.robot
            f = _segment_function(rb.total_mass_kg, rb.inertia_nominal_B, form.substeps, [self])
            self._terms.append(ca.sum2(f.map(form.n_seg)(*form.segment_args)[1]))
        return self._terms[0]


class Eq9Cost(SegmentCost):
    """Eq. 9: sum over hands of sigma_i . f_i^2 (N^2) plus sigma_4..6 . v^2 ((m/s)^2), integrated
    over [0, T] (N^2 s + m^2/s); the weights are the scenario's (Scenario.weights)."""

    name = "eq9"

    parameters = {"force_weights": "sc.weights.force", "velocity_weights": "sc.weights.torso_velocity"}

    def integrand(self, forces, velocity):
        return eq9_integrand(forces, velocity, self.force_weights, self.velocity_weights)


class ForceRegularization(SegmentCost):
    """force_regularization_weight times the integral of |f_i|^2 over every axis and hand
    (N^2 s), added to Eq. 9: see PlannerParameters.force_regularization_weight for why."""

    name = "force_regularization"

    parameters = {"weight": "prm.force_regularization_weight"}

    def integrand(self, forces, velocity):
        return self.weight * sum(ca.sumsqr(f) for f in forces)


class AngularMomentumCost(SegmentCost):
    """angular_momentum_weight times the integral of |L|^2 ((N m s)^2 s), L the angular momentum
    about the CoM, by Simpson's rule on the lifted points (a regulariser: exactness is moot)."""

    name = "angular_momentum"
    quadrature = "simpson"

    parameters = {"weight": "prm.angular_momentum_weight"}

    def simpson(self, hs, L0, Lm, L1):
        return self.weight * hs / 6 * (ca.sumsqr(L0) + 4 * ca.sumsqr(Lm) + ca.sumsqr(L1))


class SwingLiftCost(Family):
    """swing_lift_weight times |lift|^2 (m^2) per swing: the smallest lift the swing's bounds
    allow, instead of a flat direction for IPOPT."""

    name = "swing_lift"
    kind = "cost"

    parameters = {"weight": "prm.swing_lift_weight"}

    def build(self, form):
        for lv in form.lift.values():
            self._term(form, self.weight * ca.sumsqr(lv))


class ForceRateCost(Family):
    """force_rate_weight times the integral of |df/dt|^2 (N^2/s), each segment's node rate times
    its duration h: a regulariser that removes the flat directions in the force rates (see
    PlannerParameters.force_rate_weight). Off (no term) at weight 0."""

    name = "force_rate"
    kind = "cost"

    parameters = {"weight": "prm.force_rate_weight"}

    def build(self, form):
        if self.weight > 0:
            for h in HANDS:
                self._term(form, self.weight * ca.sum1(ca.sum2(ca.repmat(form.seg_h, 3, 1) * form.D[h][:, :-1] ** 2)))


class BoxCentreCost(Family):
    """Optional (not in the default ``PlannerParameters.costs``): box_centre_weight times, per
    hand, the mean over the attitude samples of |(R^T (p - o) - p_bar) / epsilon|^2, Eq. 13's
    residual scaled by the box's half extent (dimensionless). It keeps the grasps and the torso
    path near the middle of the hands' boxes, instead of on their edges where Eq. 9 alone leaves
    them (nothing else prices where a hand holds; drawn tasks' plans step a hand backwards and
    then 0.3-0.4 m forwards, edge to edge): a plan on the box's edge leaves no room for an executed
    torso that lags it. Measured (2026-12-18, the expert of
    :data:`baselines.expert.rollout.DEFAULT_EXPERT`, StartKick): on the first 30 ``test`` tasks
    the expert reached 20 goals with it (weight 10) against 12 without; on the built-in crawls,
    whose plans the expert's settings were chosen on, its success fell from 0.95 / 0.95 to
    0.20 / 0.50 (along_rail / multi_rail, seeds 1000..1019; weight 2: 0.10 / 0.20), so it is off
    by default."""

    name = "box_centre"
    kind = "cost"

    parameters = {"weight": "prm.box_centre_weight", "half_extent_m": "robot.workspace_half_extent_m",
                  "com_offset_B": "robot.com_offset_B", "p_bar_B": "robot.p_bar_B"}

    def build(self, form):
        n_th = form.TH.shape[1]
        scale = ca.repmat(ca.DM(1.0 / np.asarray(self.half_extent_m, float)), 1, n_th)
        for h in HANDS:
            res = box_function(self.com_offset_B, self.p_bar_B[h]).map(n_th)(
                form.TH, form.r_samples, form.hand_positions(h, *form.samples))
            self._term(form, self.weight / n_th * ca.sumsqr(res * scale))


CONSTRAINTS = {c.name: c for c in (BoundaryConditions, GraspOnGraspable, NoForceInSwing, SwingConstraint,
                                   PhaseDurations, Dynamics, WorkspaceBox, SafetyDistance, RailClearance, ForceLimits)}
"""The constraint families by name (the factory of ``PlannerParameters.constraints``)."""
COSTS = {c.name: c for c in (Eq9Cost, ForceRegularization, AngularMomentumCost, SwingLiftCost, ForceRateCost,
                           BoxCentreCost)}
"""The cost families by name (the factory of ``PlannerParameters.costs``)."""


def make(names, registry: dict, form) -> list[Family]:
    """The families named in ``names``, in that order, with their parameters read from ``form``."""
    return [registry[n].of(form) for n in names]
