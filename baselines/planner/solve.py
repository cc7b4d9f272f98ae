"""Plan a scenario: a discrete search over grasp sequences, an NLP per candidate, dense checks.

Rail choice. The NLP moves each grasp continuously along its graspable (arc length s in
[margin, L - margin], or (x, y) on a graspable surface) but does not switch graspables: that is
discrete. The search seeds a timeline (equal intervals, min-jerk torso from start to goal), puts
each grasp at the nominal hand position p = o(t) + R(t) p_bar at the middle of its grasp phase,
and lists for every grasp the graspables within reach of that point (distance <= 1.5 |epsilon|).
The last grasp must also meet the hand's Eq. 13 box at the goal pose (its rail segment, or the
surface's grasp plane, crosses the box: exact, and a necessary condition, since every hand holds
its last grasp at T; a hand with no such graspable ends the task at once, infeasible). Sequences are ranked by the summed squared distance of
the nominal points to their graspables, per hand and for both swing orders when first_hand is
'auto'; the best max_candidates are solved in rank order (stop at the first success, or keep the
cheapest by Eq. 9). A task with no candidate, or whose minimum phase durations exceed T, fails at
once with a reason; otherwise IPOPT's status (bounded by max_cpu_time) is the reason.
"""
from __future__ import annotations

import itertools
import time
from dataclasses import dataclass, field

import numpy as np

from eva_gym.robot import RobotInfo, min_jerk, robot_info, rpy_to_matrix
from eva_gym.scenario import Scenario, ScenarioError, load_scenario
from eva_gym.scene import RAIL_CLEARANCE_M, rails_under_torso, torso_floor_z
from eva_gym.reach import goal_graspables, goal_unreachable

from . import constraints as C
from .formulation import Boundary, Candidate, Formulation, linear_solver_problem, seed_durations
from .parameters import PlannerParameters
from .trajectory import Plan
from .variables import HANDS, Timeline

START_ON_GRASPABLE_TOL_M = 0.01
"""A hand that starts holding must be this close to a graspable's axis (or grasp height)."""
HOLD_ON_GRASPABLE_TOL_M = 0.02
"""A replan's executed hold must be this close to its planned graspable's axis (or grasp height)."""
_BEAM = 6


@dataclass
class PlanResult:
    """What :func:`plan_scenario` returns: never raises for an infeasible task."""

    success: bool
    reason: str
    plan: Plan | None = None
    attempts: list = field(default_factory=list)
    """Per solved candidate: description, status, iterations, solve_time_s, cost, max_violation."""
    total_time_s: float = 0.0
    warm: tuple | None = field(default=None, repr=False)
    """(Formulation, Solution, parameter vector) of the returned plan: what :func:`replan` warm-starts from."""

    @property
    def solve_time_s(self) -> float:
        return float(sum(a["solve_time_s"] for a in self.attempts))

    @property
    def solve_cpu_s(self) -> float:
        """IPOPT CPU seconds over all attempts (process time)."""
        return float(sum(a.get("solve_cpu_s", float("nan")) for a in self.attempts))

    @property
    def iterations(self) -> int:
        return int(sum(a["iterations"] for a in self.attempts))


def _nominal_hand(bnd: Boundary, robot: RobotInfo, T: float, t: float, hand: str) -> np.ndarray:
    b, _, _ = min_jerk(np.array([t]), T)
    th = bnd.th0 + b[0] * (bnd.thg - bnd.th0)
    R = rpy_to_matrix(th)
    r = bnd.r0_W + b[0] * (bnd.rg_W - bnd.r0_W)
    return r - R @ robot.com_offset_B + R @ robot.p_bar_B[hand]


def _distance(g: C.Graspable, p: np.ndarray, sc: Scenario) -> float:
    if g.is_rail:
        return g.project(p)[1]
    return abs(float(p[2] - C.surface_point(sc, p[:2])[2]))


def start_graspables(sc: Scenario, robot: RobotInfo, sites: dict) -> tuple[dict, str]:
    """Graspable id each hand starts on, or ({}, reason)."""
    bnd = Boundary.of(sc, robot)
    out = {}
    for h in HANDS:
        p = bnd.p_start_W[h]
        best = min(sites.values(), key=lambda g: _distance(g, p, sc), default=None)
        if best is None or _distance(best, p, sc) > START_ON_GRASPABLE_TOL_M:
            return {}, (f"the {h} hand starts at {np.round(p, 3).tolist()} m, not on any graspable "
                        f"(within {START_ON_GRASPABLE_TOL_M} m)")
        out[h] = best.gid
    return out, ""


def candidates(sc: Scenario, robot: RobotInfo, prm: PlannerParameters) -> tuple[list[Candidate], str]:
    """Ranked (first hand, graspable per grasp) candidates, or ([], reason)."""
    sites = {g.gid: g for g in C.graspables(sc)}
    start, why = start_graspables(sc, robot, sites)
    if not start:
        return [], why
    bnd = Boundary.of(sc, robot)
    T, N = sc.duration, sc.grasps_per_hand
    eps = robot.workspace_half_extent_m
    reach = 1.5 * float(np.linalg.norm(eps))
    goal_ok = goal_graspables(sc, robot)
    if not all(goal_ok.values()):
        return [], goal_unreachable(sc, robot, goal_ok)
    og = robot.torso_position_W(sc.goal, sc.surface)
    Rg = rpy_to_matrix(sc.goal.rpy)
    if N == 1:
        for h in HANDS:
            res = Rg.T @ (bnd.p_start_W[h] - og) - robot.p_bar_B[h]
            if np.any(np.abs(res) > eps):
                return [], (f"grasps_per_hand = 1 leaves the {h} hand where it starts, outside its workspace "
                            f"box at the goal (Eq. 13 residual {np.round(res, 3).tolist()} m, half extent "
                            f"{eps.tolist()}): N is too small for this goal")
        return [Candidate(first_hand=HANDS[0], rails={h: (start[h],) for h in HANDS},
                          seed_points={h: [bnd.p_start_W[h]] for h in HANDS})], ""
    firsts = HANDS if prm.first_hand == "auto" else (prm.first_hand,)
    out = []
    reasons = []
    for order, first in itertools.product(prm.event_orders, firsts):
        tl = Timeline.build(N, first, prm.segments_per_interval, order)
        dT = seed_durations(tl, T, prm)
        edges = np.concatenate([[0.0], np.cumsum(dT)])
        per_hand = {}
        seeds = {}
        for h in HANDS:
            opts, pts = [], []
            for j in range(1, N):
                ks = [k for k, iv in enumerate(tl.intervals) if tl.in_contact(k, h) and iv.grasp_index[h] == j]
                t_mid = 0.5 * (edges[ks[0]] + edges[ks[-1] + 1])
                p = _nominal_hand(bnd, robot, T, t_mid, h)
                pts.append(p)
                lst = [(g.gid, _distance(g, p, sc)) for g in sites.values() if _distance(g, p, sc) <= reach]
                if j == N - 1:
                    lst = [(gid, d) for gid, d in lst if gid in goal_ok[h]]
                if not lst:
                    reasons.append(f"{h} hand, grasp {j} (first swing: {first}): no graspable within reach of "
                                   f"{np.round(p, 3).tolist()} m" + (" that also reaches the goal box" if j == N - 1 else ""))
                    break
                opts.append(lst)
            if len(opts) < N - 1:
                per_hand = None
                break
            # Beam over the product: score = summed squared distance (keep the best few).
            beam = [((start[h],), 0.0)]
            for lst in opts:
                beam = sorted(((seq + (gid,), sc_ + d * d) for seq, sc_ in beam for gid, d in lst),
                              key=lambda x: x[1])[:_BEAM]
            per_hand[h] = beam
            seeds[h] = [bnd.p_start_W[h]] + pts
        if per_hand is None:
            continue
        for (sl, scl), (sr, scr) in itertools.product(per_hand["left"], per_hand["right"]):
            out.append(Candidate(first_hand=first, rails={"left": sl, "right": sr},
                                 seed_points={h: seeds[h] for h in HANDS}, score=scl + scr, event_order=order))
    if not out:
        return [], "no reachable grasp sequence: " + "; ".join(reasons)
    # Event orders in the order given (a flight only when no alternating plan is found), then score.
    out.sort(key=lambda c: (prm.event_orders.index(c.event_order), c.score))
    return out[: prm.max_candidates], ""


def _min_duration(sc: Scenario, prm: PlannerParameters) -> float:
    """Shortest T the phase bounds allow, over the enabled event orders, s."""
    pairs = sc.grasps_per_hand - 1
    alternate = pairs * (2 * prm.swing_min_s + 2 * prm.double_support_min_s) + prm.double_support_min_s
    overlap = pairs * (prm.swing_min_s + 2 * prm.double_support_min_s) + prm.double_support_min_s
    hold = max(0.0, prm.final_hold_min_s - prm.double_support_min_s)  # the last interval's longer floor
    return hold + min(alternate if o == "alternate" else overlap for o in prm.event_orders)


def plan_from_solution(sc: Scenario, prm: PlannerParameters, form: Formulation, sol, params=None) -> Plan:
    """Numbers of one NLP solve -> Plan (``params``: the flat parameter vector it was solved with,
    when not the formulation's own, e.g. a replan from other held points)."""
    v = sol.values
    pv = np.concatenate(form.nlp.p_val) if params is None else np.asarray(params, float)
    tl = form.tl
    n_nodes = tl.n_segments + 1
    pts, ids = {}, {}
    for h in HANDS:
        rows = []
        for j, gid in enumerate(form.cand.rails[h]):
            g = form.sites[gid]
            if j == 0:
                rows.append(pv[form.nlp.pslices[f"p_start_{h}"]].copy())
            elif g.is_rail:
                rows.append(g.point(float(v[f"s_{h}_{j}"][0])))
            else:
                rows.append(C.surface_point(sc, np.asarray(v[f"xy_{h}_{j}"], float)))
        pts[h] = np.array(rows)
        ids[h] = np.array(form.cand.rails[h], dtype=int)
    lifts = np.zeros((tl.n_intervals, 3))
    for k in form.lift:
        lifts[k] = v[f"lift_{k}"]
    return Plan(
        scenario=sc, params=prm, timeline=tl, durations_s=np.asarray(v["dT"], float),
        X=np.asarray(v["X"], float).reshape(n_nodes, 9),
        TH=np.asarray(v["TH"], float).reshape(-1, 3), substeps=form.substeps,
        F={h: np.asarray(v[f"F_{h}"], float).reshape(n_nodes, 3) for h in HANDS},
        D={h: np.asarray(v[f"D_{h}"], float).reshape(n_nodes, 3) for h in HANDS},
        grasp_points_W=pts, grasp_ids=ids, lifts_W=lifts,
        status={"solver_status": sol.status, "iterations": sol.iterations, "solve_time_s": sol.solve_time_s,
                "solve_cpu_s": sol.solve_cpu_s,
                "build_time_s": sol.build_time_s, "nlp_cost": sol.cost, "n_variables": sol.n_variables,
                "n_constraints": sol.n_constraints, "candidate": form.cand.describe()},
    )


def plan_scenario(scenario, params: PlannerParameters | None = None, robot: RobotInfo | None = None,
                  progress=None) -> PlanResult:
    """Plan a scenario (name, path or Scenario). Never raises for an infeasible task.

    ``progress``: called as ``progress(stage, k, n)`` with stage ``"build"`` before candidate k
    (of n ranked candidates) is built, ``"solve"`` before it is solved and ``"done"`` after;
    the search stops at the first success, so fewer than n may run."""
    t0 = time.perf_counter()
    sc = load_scenario(scenario)
    prm = params or PlannerParameters()
    rb = robot or robot_info()

    def fail(reason, attempts=(), plan=None):
        return PlanResult(False, reason, plan, list(attempts), time.perf_counter() - t0)

    if set(sc.start.grasping) != set(HANDS):
        return fail(f"start.grasping = {list(sc.start.grasping)}: this planner starts with both hands holding "
                    f"(allowed: {list(HANDS)}); a free-floating start needs a reach plan, not a crawl plan")
    why = linear_solver_problem(prm)
    if why:
        return fail(why)
    t_min = _min_duration(sc, prm)
    if t_min > sc.duration + 1e-9:
        return fail(f"duration T = {sc.duration} s is shorter than the {2 * (sc.grasps_per_hand - 1)} swings "
                    f"(swing_min_s) and double-support minima need ({t_min:.2f} s): T is too short for N = "
                    f"{sc.grasps_per_hand}")
    floor = torso_floor_z(sc, rb)
    for field, pose in (("start", sc.start), ("goal", sc.goal)):
        z = float(rb.torso_position_W(pose, sc.surface)[2])
        if z < floor - 1e-6:
            return fail(f"{field}.position: the torso origin at z = {z:.3f} m is below {floor:.3f} m, the height at which "
                        f"its lower face clears rail(s) {rails_under_torso(sc, rb)} under its path by "
                        f"{RAIL_CLEARANCE_M} m (eva_gym.scene.torso_floor_z): give {field}.position a z of at least that")
    try:
        cands, why = candidates(sc, rb, prm)
    except ScenarioError as e:  # a start hold no box meets (eva_gym.reach.start_holds)
        return fail(str(e))
    if not cands:
        return fail(why)
    sites = {g.gid: g for g in C.graspables(sc)}
    attempts, best, best_cost, last, best_warm = [], None, np.inf, None, None
    report = progress or (lambda stage, k, n: None)
    for k, cand in enumerate(cands):
        report("build", k, len(cands))
        form = Formulation(sc, rb, prm, cand, sites)
        report("solve", k, len(cands))
        sol = form.solve()
        report("done", k, len(cands))
        row = {"candidate": cand.describe(), "status": sol.status, "iterations": sol.iterations,
               "solve_time_s": sol.solve_time_s, "solve_cpu_s": sol.solve_cpu_s, "build_time_s": sol.build_time_s,
               "cost": sol.cost,
               "n_variables": sol.n_variables, "n_constraints": sol.n_constraints,
               "worst_constraint": sol.worst_constraint, "max_violation": None}
        attempts.append(row)
        if not sol.values:
            continue
        plan = plan_from_solution(sc, prm, form, sol)
        last = plan
        if not sol.success:
            continue
        viol = plan.violations()
        worst = max(viol, key=viol.get)
        row["max_violation"] = viol[worst]
        plan.status.update({"violations": viol})
        if viol[worst] > prm.violation_tol:
            row["status"] += f" but dense check failed: {worst} = {viol[worst]:.3g}"
            continue
        if sol.cost < best_cost:
            best, best_cost, best_warm = plan, sol.cost, (form, sol, np.concatenate(form.nlp.p_val))
        if prm.stop_at_first_success:
            break
    if best is None:
        reasons = "; ".join(f"[{a['candidate']}] {a['status']}" + (f" (worst: {a['worst_constraint']})" if a["worst_constraint"] else "")
                            for a in attempts)
        return fail(f"no candidate solved: {reasons}", attempts, last)
    best.status.update({"success": True, "reason": "", "attempts": attempts})
    return PlanResult(True, "", best, attempts, time.perf_counter() - t0, warm=best_warm)


def replan(previous: PlanResult, t_s: float, state: dict | None = None, holds: dict | None = None,
           fallbacks: bool = True) -> PlanResult:
    """Re-solve the rest of a plan from a (measured) torso state, warm-started (receding horizon).

    ``holds`` {hand: point_W (3,), m} gives where the hands that hold *now* actually hold (an
    executed latch lands a little off the planned point): each must be a hand the plan has in a
    grasp at the replan node, on that grasp's graspable (within HOLD_ON_GRASPABLE_TOL_M); the
    committed grasp point becomes the held one. A hand the plan has holding there but that
    ``holds`` does not name (or the reverse) is a schedule mismatch: refused with a reason.

    The state {r (m), v (m/s), L (N m s, about the CoM, world), rpy (rad)} is imposed at the
    first polynomial node at or after t_s (nodes are h = dT / segments_per_interval apart; the
    default state is the plan's own there). Everything before that node, and the contact
    forces and their rates at it, are committed: its
    variables are fixed at the previous solution and its constraints dropped; so are the
    timing of the current event interval and every grasp point and swing already begun. The
    NLP keeps its structure, so the built solver is reused and IPOPT starts from the previous
    primal-dual point. Never raises; the plan is densely checked from that node on.

    When the exact goal at rest fails, the replan is solved once more, from the same warm point,
    to end within its terminal set (:func:`terminal_tolerances`: ``PlannerParameters``
    ``replan_goal_tol_m``, ``replan_goal_tol_rad``, ``replan_rest_tol_mps``,
    ``replan_rest_tol_Nms``; bounds only, the built solver is reused) and checked against that set;
    ``attempts`` then has both rows (``terminal_set`` False, True) and ``plan.status["terminal_set"]``
    says which one the plan is. All tolerances 0 turns the second try off. When that fails too
    and ``PlannerParameters.replan_retry`` is on, a last try starts IPOPT's own (cold, adaptive)
    barrier from the same primal point, capped at ``replan_retry_max_iter`` and the replan's
    CPU time (its row has ``retry`` True; its solver is built the first time it is needed).
    ``fallbacks=False``: the exact warm try only.

    Limit (measured, see results/planner/README.md): from the plan's own state it re-converges
    in ~5 iterations; from a perturbed state the correction must come from the force nodes
    still free. Late in a plan there are too few: with the current interval's duration and the
    node's force committed, T fixed, and single support (one contact cannot set the torque about
    its own lever arm independently of the force) or a last double support of two cubic pieces,
    the remaining force nodes cannot both absorb a 5 mm / 5 mm/s error and arrive at rest on
    the goal, and IPOPT rightly reports Infeasible_Problem_Detected (consistency: replans from
    nodes in its first 0.82 s succeed, from its last single support and final double support
    they do not). The terminal set is the answer to that case: those replans then solve in 12-17
    iterations (tests/test_planner.py); executed latches a centimetre off their planned points
    bring the same case about from the robot's own state (results/planner/README.md, "Receding
    horizon").
    """
    t0 = time.perf_counter()
    if previous is None or not previous.success or previous.warm is None:
        return PlanResult(False, "replan: the previous result has no solved plan to start from")
    form, sol, pv = previous.warm
    pv = pv.copy()
    plan = previous.plan
    nlp, ns = form.nlp, form.substeps
    t_nodes = plan.t_nodes
    n0 = max(1, int(np.searchsorted(t_nodes, float(t_s) - 1e-9)))
    if n0 >= len(t_nodes) - 1:
        return PlanResult(False, f"replan: t_s = {t_s} s leaves no segment to replan (T = {plan.duration_s:.3f} s)")
    t_n = float(t_nodes[n0])
    S = plan.sample(np.array([t_n]))
    st = {"r": S["r"][0], "v": S["v"][0], "L": S["L"][0], "rpy": S["rpy"][0]}
    for k, v in (state or {}).items():
        if k not in st:
            return PlanResult(False, f"replan: state key {k!r} unknown; allowed: {', '.join(st)}")
        st[k] = np.asarray(v, float).reshape(3)
    lbx, ubx, lbg, ubg = form.bounds()
    x_prev = sol.x.copy()

    def fix(name, idx=None, value=None):
        sl = nlp.slices[name]
        ids = np.arange(sl.start, sl.stop) if idx is None else sl.start + np.asarray(idx, int)
        val = x_prev[ids] if value is None else np.asarray(value, float).ravel()
        lbx[ids], ubx[ids], x_prev[ids] = val, val, val

    seg_k = plan.seg_k
    fix("dT", np.arange(0, seg_k[n0 - 1] + 1))
    fix("X", np.arange(9 * n0))
    fix("X", 9 * n0 + np.arange(9), np.concatenate([st["r"], st["v"], st["L"]]))
    fix("TH", np.arange(3 * n0 * ns))
    fix("TH", 3 * n0 * ns + np.arange(3), st["rpy"])
    fix("LS", np.arange(3 * form.n_ls * n0))
    fix("TM", np.arange(3 * ns * n0))
    for h in HANDS:
        # The force at the node too: it is the force acting now (C1 with the committed past).
        fix(f"F_{h}", np.arange(3 * (n0 + 1)))
        fix(f"D_{h}", np.arange(3 * (n0 + 1)))
    # Grasps and swings already begun are committed.
    sched = plan.grasp_schedule()
    if holds is not None:
        why = _apply_holds(form, plan, sched, t_n, holds, pv, fix)
        if why:
            return PlanResult(False, f"replan: {why}", None, [], time.perf_counter() - t0)
    for h in HANDS:
        for j, row in enumerate(sched[h]):
            began = row["t_start_s"] < t_n - 1e-9 or (j > 0 and sched[h][j - 1]["t_end_s"] < t_n - 1e-9)
            for name in (f"s_{h}_{j}", f"xy_{h}_{j}"):
                if began and name in nlp.slices:
                    fix(name)
    edges = np.concatenate([[0.0], np.cumsum(plan.durations_s)])
    for k0 in form.lift:
        if edges[k0] < t_n - 1e-9:
            fix(f"lift_{k0}")
    # The exact goal at rest first; when that fails, the terminal set (a fallback: widening the
    # goal always moves the optimum and costs iterations even where the exact goal solves).
    # Then, with PlannerParameters.replan_retry, IPOPT's own barrier from the same primal point.
    rows = []
    terminal = terminal_tolerances(form.prm)
    widen = any(v > 0 for v in terminal.values())
    tries = [(False, False)]
    if fallbacks:
        tries += ([(True, False)] if widen else []) + ([(widen, True)] if form.prm.replan_retry else [])
    for wide, retry in tries:
        lbx_k, ubx_k = lbx.copy(), ubx.copy()
        if wide:
            _terminal_set(form, terminal, lbx_k, ubx_k)
        res = _replan_solve(form, sol, x_prev, (lbx_k, ubx_k, lbg.copy(), ubg.copy()), pv, t_n,
                            terminal if wide else None, rows, t0, retry)
        if res.success:
            return res
    return res


def _replan_solve(form: Formulation, sol, x_prev, bounds, pv, t_n: float, terminal, rows: list, t0: float,
                  retry: bool = False) -> PlanResult:
    """One solve of :func:`replan` (``terminal``: its terminal set, or None for the exact goal at
    rest; ``retry``: IPOPT's cold barrier from the warm primal point instead of the warm start);
    its attempt row is appended to ``rows``."""
    lbx, ubx, lbg, ubg = bounds
    # Every constraint whose variables are all committed is dropped: it is a constant now, and
    # IPOPT cannot cope with a constant row that is active (its Jacobian row is zero).
    lam_g = sol.lam_g.copy()
    rowptr, cols = form.jacobian_rows()
    free_entries = np.bincount(np.repeat(np.arange(len(lbg)), np.diff(rowptr)), weights=(lbx != ubx)[cols],
                               minlength=len(lbg))
    const = free_entries == 0  # no Jacobian entry, or every one on a committed variable
    lbg[const], ubg[const], lam_g[const] = -np.inf, np.inf, 0.0
    new = form.solve(x_init=x_prev, lam_x=sol.lam_x, lam_g=lam_g, bounds=(lbx, ubx, lbg, ubg), params=pv, retry=retry)
    row = {"candidate": form.cand.describe(), "status": new.status, "iterations": new.iterations,
           "solve_time_s": new.solve_time_s, "solve_cpu_s": new.solve_cpu_s, "build_time_s": new.build_time_s,
           "cost": new.cost,
           "n_variables": new.n_variables, "n_constraints": new.n_constraints,
           "worst_constraint": new.worst_constraint, "max_violation": None, "replan_from_s": t_n,
           "terminal_set": terminal is not None, "retry": bool(retry)}
    rows.append(row)
    tag = (" (terminal set)" if terminal is not None else "") + (" (retry)" if retry else "")
    if not new.values:
        return PlanResult(False, f"replan{tag}: {new.status}", None, list(rows), time.perf_counter() - t0)
    out = plan_from_solution(form.sc, form.prm, form, new, params=pv)
    out.status["replan_from_s"] = t_n
    out.status["terminal_set"] = terminal is not None
    if not new.success:
        return PlanResult(False, f"replan{tag}: {new.status} (worst: {new.worst_constraint})", out, list(rows),
                          time.perf_counter() - t0)
    viol = out.violations(t_from_s=t_n + 1e-3, terminal=terminal)
    worst = max(viol, key=viol.get)
    row["max_violation"] = viol[worst]
    out.status.update({"violations": viol, "success": viol[worst] <= form.prm.violation_tol})
    if viol[worst] > form.prm.violation_tol:
        return PlanResult(False, f"replan{tag}: dense check failed: {worst} = {viol[worst]:.3g}", out, list(rows),
                          time.perf_counter() - t0)
    return PlanResult(True, "", out, list(rows), time.perf_counter() - t0, warm=(form, new, pv))


def terminal_tolerances(prm: PlannerParameters) -> dict:
    """A replan's terminal set (:class:`PlannerParameters` ``replan_goal_tol_m`` ...): how far from
    the goal at rest a replanned crawl may end, by the names of :meth:`Plan.violations`."""
    return {"goal_position_m": prm.replan_goal_tol_m, "goal_attitude_rad": prm.replan_goal_tol_rad,
            "final_velocity_mps": prm.replan_rest_tol_mps, "final_angular_momentum_Nms": prm.replan_rest_tol_Nms}


def _terminal_set(form: Formulation, terminal: dict, lbx: np.ndarray, ubx: np.ndarray) -> None:
    """Widen the fixed goal-at-rest bounds of the last node (BoundaryConditions) to the replan's
    terminal set: a box inscribed in each ball of :func:`terminal_tolerances` (per axis tol/sqrt 3
    for the position, velocity and momentum norms; per Euler angle the attitude's). The bound
    multipliers stay warm: zeroed, the replans from the expert's visited states of along_rail
    took 40-55 iterations instead of 15-21 and solved less often (28 / 36 against 34 / 36)."""
    sx, sth = form.nlp.slices["X"], form.nlp.slices["TH"]
    last = sx.stop - 9  # the last node's (r, v, L)
    for off, key in ((0, "goal_position_m"), (3, "final_velocity_mps"), (6, "final_angular_momentum_Nms")):
        i = last + off + np.arange(3)
        lbx[i] -= terminal[key] / np.sqrt(3.0)
        ubx[i] += terminal[key] / np.sqrt(3.0)
    i = np.arange(sth.stop - 3, sth.stop)
    lbx[i] -= terminal["goal_attitude_rad"]
    ubx[i] += terminal["goal_attitude_rad"]


def _apply_holds(form: Formulation, plan: Plan, sched: dict, t_n: float, holds: dict, pv: np.ndarray, fix) -> str:
    """Commit the executed holds as the current grasps' points (see :func:`replan`); '' or a reason."""
    nlp = form.nlp
    for h in holds:
        if h not in HANDS:
            return f"holds: unknown hand {h!r}; allowed: {', '.join(HANDS)}"
    begun = plan.held_grasps(t_n, sched)
    for h in HANDS:
        held = holds.get(h)
        # a grasp the plan starts at the node itself is not begun: a free hand may still latch there
        began = [begun[h]] if h in begun else []
        cur = began or [row for row in sched[h] if abs(row["t_start_s"] - t_n) <= 1e-9]
        if began and held is None:
            return f"the plan has the {h} hand holding at t = {t_n:.3f} s but it does not hold (schedule mismatch)"
        if held is None:
            continue
        if not cur:
            return f"the {h} hand holds at t = {t_n:.3f} s but the plan has it in a swing (schedule mismatch)"
        j = cur[0]["index"]
        p = np.asarray(held, float).reshape(3)
        g = form.sites[form.cand.rails[h][j]]
        dist = _distance(g, p, form.sc)
        if dist > HOLD_ON_GRASPABLE_TOL_M:
            return (f"the {h} hand holds at {np.round(p, 3).tolist()} m, {dist:.3f} m from the planned graspable "
                    f"{g.gid} of its grasp {j} (tolerance {HOLD_ON_GRASPABLE_TOL_M} m)")
        if j == 0:
            pv[nlp.pslices[f"p_start_{h}"]] = g.point(g.project(p)[0]) if g.is_rail else C.surface_point(form.sc, p[:2])
        elif g.is_rail:
            fix(f"s_{h}_{j}", value=[g.project(p)[0]])
        else:
            fix(f"xy_{h}_{j}", value=p[:2])
    return ""
