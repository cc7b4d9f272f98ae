"""Phase-based NLP planner (issue 4): formulation pieces, a solved plan checked densely,
persistence, and infeasible tasks that must fail with a reason, not an exception."""
from __future__ import annotations

import time

import numpy as np
import pytest

from baselines.planner import constraints as C
from baselines.planner.parameters import PlannerParameterError, PlannerParameters
from baselines.planner.trajectory import Plan
from baselines.planner.solve import plan_scenario
from baselines.planner.variables import (HANDS, Timeline, hermite_weights, momentum_basis, momentum_weights,
                                         torso_linear_at)
from eva_gym.robot import robot_info, rpy_to_matrix
from eva_gym.scenario import load_scenario


@pytest.fixture(scope="module")
def consistency_result():
    seen = []
    res = plan_scenario("consistency", progress=lambda stage, k, n: seen.append((stage, k)))
    assert res.success, res.reason
    # the progress callback saw each tried candidate built, solved and done, in order
    assert seen == [(st, k) for k in range(len(res.attempts)) for st in ("build", "solve", "done")]
    return res


# ----------------------------------------------------------------------------- pieces
def test_parameters_refuse_bad_values_naming_the_field():
    with pytest.raises(PlannerParameterError, match="contact_model.*pyramid, grip, none"):
        PlannerParameters(contact_model="magnet")
    with pytest.raises(PlannerParameterError, match="swing_min_s"):
        PlannerParameters(swing_min_s=-1.0)
    with pytest.raises(PlannerParameterError, match="unknown field 'foo'"):
        PlannerParameters.from_dict({"foo": 1})
    with pytest.raises(PlannerParameterError, match="mumps_scaling: must be True or False"):
        PlannerParameters(mumps_scaling=1)
    with pytest.raises(PlannerParameterError, match="replan_max_iter"):
        PlannerParameters(replan_max_iter=0)
    with pytest.raises(PlannerParameterError, match="mumps_mem_percent: must be an integer >= 0"):
        PlannerParameters(mumps_mem_percent=-5)
    with pytest.raises(PlannerParameterError, match="replan_acceptable_iter: must be an integer >= 0"):
        PlannerParameters(replan_acceptable_iter=1.5)
    with pytest.raises(PlannerParameterError, match="replan_mu_init: must be a positive number"):
        PlannerParameters(replan_mu_init=0.0)


def test_timeline_alternates_swings_and_keeps_force_zero_in_swings():
    tl = Timeline.build(4, "right", 2)
    kinds = [iv.kind for iv in tl.intervals]
    assert kinds.count("swing") == 6 and kinds.count("double") == 7
    swings = [iv.hand for iv in tl.intervals if iv.kind == "swing"]
    assert swings == ["right", "left"] * 3
    for h in HANDS:
        free = tl.node_force_free(h, True)
        assert not free[0] and not free[-1]  # force starts and ends at zero
        seg_contact = np.array([tl.in_contact(k, h) for _, k, _ in tl.segments()])
        # every node touching a swing segment of this hand is fixed at zero
        for n in np.flatnonzero(~seg_contact):
            assert not free[n] and not free[n + 1]


def test_closed_form_torque_integral_matches_quadrature():
    rng = np.random.default_rng(3)
    m, h, s = robot_info().total_mass_kg, 0.37, 0.63
    r0, v0 = rng.normal(size=3), rng.normal(size=3)
    E = {k: [rng.normal(size=3) for _ in range(4)] for k in HANDS}
    P = {k: rng.normal(size=3) for k in HANDS}
    c = [E["left"][a] + E["right"][a] for a in range(4)]

    def tau(u):
        r = torso_linear_at(r0, v0, c[0], c[1] / h, c[2], c[3] / h, h, u, m)[0]
        return sum(np.cross(P[k] - r, sum(hermite_weights(u)[a] * E[k][a] for a in range(4))) for k in HANDS)

    us, ws = momentum_weights(s)
    quad = sum(w * tau(u) for u, w in zip(us, ws))
    al, be, ga = momentum_basis(s)
    A = [sum(np.cross(P[k] - r0, E[k][a]) for k in HANDS) for a in range(4)]
    B = [-np.cross(h * v0, c[a]) for a in range(4)]
    closed = sum(al[a] * A[a] + be[a] * B[a] for a in range(4)) + \
        sum(g * (-(h * h / m)) * np.cross(c[b], c[a]) for (a, b), g in ga.items())
    np.testing.assert_allclose(closed, quad, atol=1e-12)


def test_friction_pyramid_rows_accept_inside_and_reject_outside():
    sc = load_scenario("along_rail")
    g = C.graspables(sc)[0]
    frame = C.contact_frame(sc, g)
    F = robot_info().grip_force_limit_N
    ok = np.array([[5.0, 0.0, 20.0]])        # mostly normal: inside
    bad = np.array([[0.6 * F, 0.0, -0.9 * F]])  # pulling hard and sliding: outside
    assert C.force_limit_violation("pyramid", 0.5, F, frame, ok)[0] == 0.0
    assert C.force_limit_violation("pyramid", 0.5, F, frame, bad)[0] > 1.0


# ----------------------------------------------------------------------------- a solved plan
def test_consistency_plan_meets_every_constraint_densely(consistency_result):
    plan = consistency_result.plan
    viol = plan.violations(0.001)
    assert max(viol.values()) <= plan.params.violation_tol, viol
    assert set(viol) >= {"kinematic_box_m", "force_limit_N", "swing_force_N", "grasp_slip_mps",
                         "safety_distance_m", "dynamics_attitude_drift_rad", "grasp_on_graspable_m"}
    st = plan.status
    assert st["iterations"] > 0 and st["n_variables"] > 100 and st["n_constraints"] > 100


def test_consistency_plan_reaches_goal_and_moves_by_its_forces(consistency_result):
    plan, rb = consistency_result.plan, robot_info()
    sc = plan.scenario
    S = plan.sample_rate(1000.0)
    o_goal = rb.torso_position_W(sc.goal, sc.surface)
    r_goal = o_goal + rpy_to_matrix(sc.goal.rpy) @ rb.com_offset_B
    np.testing.assert_allclose(S["r"][-1], r_goal, atol=1e-6)
    assert abs(S["r"][-1, 0] - S["r"][0, 0] - 0.3) < 1e-6
    # Eq. 6 linear part: the CoM velocity is the integral of the summed forces over m.
    ftot = S["f_left"] + S["f_right"]
    v_int = np.concatenate([[np.zeros(3)], np.cumsum(0.5 * (ftot[1:] + ftot[:-1]) * np.diff(S["t"])[:, None], axis=0)])
    np.testing.assert_allclose(S["v"], v_int / rb.total_mass_kg, atol=1e-5)
    # Nobody pushes during a swing; each hand swings at least once.
    for h in HANDS:
        assert np.all(np.abs(S[f"f_{h}"][~S[f"contact_{h}"]]) < 1e-9)
        assert (~S[f"contact_{h}"]).sum() >= 0.5 * 1000 * plan.params.swing_min_s


def test_grasp_schedule_names_rail_and_point_on_it(consistency_result):
    plan = consistency_result.plan
    sched = plan.grasp_schedule()
    sites = {g.gid: g for g in C.graspables(plan.scenario)}
    for h in HANDS:
        rows = sched[h]
        assert len(rows) == plan.scenario.grasps_per_hand
        assert rows[0]["t_start_s"] == 0.0 and abs(rows[-1]["t_end_s"] - plan.scenario.duration) < 1e-9
        for a, b in zip(rows, rows[1:]):
            assert b["t_start_s"] - a["t_end_s"] >= plan.params.swing_min_s - 1e-6
        for r in rows:
            g = sites[r["graspable_id"]]
            _, dist = g.project(np.array(r["point_W"]))
            assert r["kind"] == "rail" and dist < 1e-9
    # the rails chosen are the ones under each hand (left y > 0)
    assert sites[sched["left"][1]["graspable_id"]].a_W[1] > 0 > sites[sched["right"][1]["graspable_id"]].a_W[1]


def test_plan_save_load_round_trip_and_any_rate(consistency_result, tmp_path):
    plan = consistency_result.plan
    plan.save(tmp_path / "p")
    back = Plan.load(tmp_path / "p")
    t = np.linspace(0, plan.duration_s, 777)
    a, b = plan.sample(t), back.sample(t)
    for k in ("r", "rpy", "p_left", "f_right", "L"):
        np.testing.assert_allclose(a[k], b[k], atol=1e-12)
    assert back.grasp_schedule() == plan.grasp_schedule()
    s50 = plan.sample_rate(50.0)
    assert len(s50["t"]) == int(np.floor(plan.duration_s * 50 + 1e-9)) + 1 and np.allclose(np.diff(s50["t"]), 0.02)


@pytest.mark.parametrize("n_steps", [400, 1300])
def test_dense_attitude_check_matches_the_numpy_rk4_of_thdot(n_steps):
    """The CasADi RK4 of the 1 ms attitude check (chunks of _DRIFT_CHUNK steps, the last one
    padded) is the same integration as one written with _thdot on numpy arrays (the model's
    rotation and Euler-rate functions), to rounding: within one chunk and across chunks."""
    from baselines.planner import trajectory as P

    rng = np.random.default_rng(3)
    t = np.cumsum(np.concatenate([[0.0], rng.uniform(0.5e-3, 1.5e-3, n_steps)]))
    L = np.cumsum(rng.normal(0.0, 0.05, (len(t), 3)), axis=0)
    L_half = 0.5 * (L[:-1] + L[1:]) + rng.normal(0.0, 0.01, (len(t) - 1, 3))
    ref = np.cumsum(rng.normal(0.0, 2e-3, (len(t), 3)), axis=0) + np.array([0.1, -0.2, 0.3])
    Minv = np.linalg.inv(robot_info().inertia_nominal_B)
    th, err, errs = ref[0].copy(), 0.0, []
    for i in range(1, len(t)):
        h = t[i] - t[i - 1]
        k1 = P._thdot(th, L[i - 1], Minv)
        k2 = P._thdot(th + h / 2 * k1, L_half[i - 1], Minv)
        k3 = P._thdot(th + h / 2 * k2, L_half[i - 1], Minv)
        k4 = P._thdot(th + h * k3, L[i], Minv)
        th = th + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        errs.append(float(np.max(np.abs(th - ref[i]))))
    err = max(errs)
    assert err > 1e-3  # the reference path is not the integral: the check has something to find
    assert P._attitude_drift(t, ref, L, L_half, Minv) == pytest.approx(err, rel=1e-12, abs=1e-15)
    if n_steps > P._DRIFT_CHUNK:  # the worst step lies past the first chunk: the carry is right
        assert int(np.argmax(errs)) >= P._DRIFT_CHUNK
    R = P.rot_matrices(ref[:50])
    assert np.allclose(R, np.stack([rpy_to_matrix(x) for x in ref[:50]]), atol=1e-14)


def test_batched_attitude_rates_and_cross_match_the_plain_ones():
    """The Plan's batched Euler rates and cross product are _thdot and np.cross, row by row."""
    from baselines.planner import trajectory as P

    rng = np.random.default_rng(0)
    th, L = rng.normal(0.0, 0.4, (60, 3)), rng.normal(0.0, 2.0, (60, 3))
    Minv = np.linalg.inv(robot_info().inertia_nominal_B)
    ref = np.array([P._thdot(th[i], L[i], Minv) for i in range(len(th))])
    assert np.allclose(P._thdot_rows(th, L, Minv), ref, rtol=1e-12, atol=1e-15)
    a, b = rng.normal(size=(7, 1, 3)), rng.normal(size=(7, 4, 3))
    assert np.allclose(P._cross(a, b), np.cross(a, b), rtol=1e-14, atol=1e-15)


def test_dense_check_catches_a_grasp_off_its_rail_and_a_force_over_the_limit(consistency_result):
    plan = consistency_result.plan
    moved = Plan(plan.scenario, plan.params, plan.timeline, plan.durations_s, plan.X, plan.TH, plan.substeps,
                 plan.F, plan.D, {h: p.copy() for h, p in plan.grasp_points_W.items()}, plan.grasp_ids, plan.lifts_W)
    moved.grasp_points_W["left"][1, 1] += 0.02
    assert moved.violations()["grasp_on_graspable_m"] > 0.019
    F = {h: f.copy() for h, f in plan.F.items()}
    n = int(np.flatnonzero(np.abs(F["right"]).sum(axis=1) > 0)[0])
    F["right"][n] = [0.0, 0.0, -5 * robot_info().grip_force_limit_N]
    big = Plan(plan.scenario, plan.params, plan.timeline, plan.durations_s, plan.X, plan.TH, plan.substeps,
               F, plan.D, plan.grasp_points_W, plan.grasp_ids, plan.lifts_W)
    assert big.violations()["force_limit_N"] > 100.0


def test_dense_check_measures_the_hands_height_from_the_rails_not_the_surfaces_standoff(consistency_result):
    # the consistency rails stand 0.05 m off a non-graspable surface; a surface standoff above that
    # (a setting for surface grasps) does not move the rails, nor the height the hands grasp at
    import dataclasses

    plan = consistency_result.plan
    sc = plan.scenario
    assert not sc.surface.graspable and all(r.standoff == pytest.approx(0.05) for r in sc.handrails)
    raised = dataclasses.replace(sc, surface=dataclasses.replace(sc.surface, standoff=0.09))
    other = Plan(raised, plan.params, plan.timeline, plan.durations_s, plan.X, plan.TH, plan.substeps,
                 plan.F, plan.D, plan.grasp_points_W, plan.grasp_ids, plan.lifts_W)
    assert other.violations()["hand_below_grasp_height_m"] == plan.violations()["hand_below_grasp_height_m"] == 0.0
    # a grasp point 2 cm below its rail is still caught
    low = {h: p.copy() for h, p in plan.grasp_points_W.items()}
    low["left"][1, 2] -= 0.02
    sunk = Plan(raised, plan.params, plan.timeline, plan.durations_s, plan.X, plan.TH, plan.substeps,
                plan.F, plan.D, low, plan.grasp_ids, plan.lifts_W)
    assert sunk.violations()["hand_below_grasp_height_m"] > 0.015


def test_cli_writes_plan_summary_and_figures(tmp_path):
    from baselines.plan import main

    assert main(["consistency", "--out", str(tmp_path)]) == 0
    for f in ("plan.npz", "plan.json", "summary.json", "torso.png", "hands.png", "accelerations.png", "top_view.png"):
        assert (tmp_path / f).stat().st_size > 0, f
    # the summary's solver facts, end errors and grasps (issue 23), against the written plan
    import json

    summary = json.loads((tmp_path / "summary.json").read_text())
    plan = Plan.load(tmp_path / "plan")
    sc = plan.scenario
    assert summary["status"] in ("Solve_Succeeded", "Solved_To_Acceptable_Level")
    assert summary["status"] == plan.status["solver_status"]
    assert summary["n_variables"] == plan.status["n_variables"] > 0
    assert summary["n_constraints"] == plan.status["n_constraints"] > 0
    assert 0.0 <= summary["final_position_error_m"] < 1e-3
    assert 0.0 <= summary["final_yaw_error_rad"] < 1e-3
    assert {k: summary[k] for k in ("final_position_error_m", "final_yaw_error_rad")} == pytest.approx(plan.final_errors())
    assert set(summary["grasps"]) == {"left", "right"}
    rails = set(range(len(sc.handrails))) | {-1}
    for h, rows in summary["grasps"].items():
        assert len(rows) == sc.grasps_per_hand, h
        for row, ref in zip(rows, plan.grasp_schedule()[h]):
            assert set(row) == {"t_start_s", "t_end_s", "graspable_id", "point_W"}
            assert 0.0 <= row["t_start_s"] < row["t_end_s"] <= sc.duration + 1e-9
            assert row["graspable_id"] in rails and row["graspable_id"] == ref["graspable_id"]
            assert row["point_W"] == pytest.approx(ref["point_W"]) and len(row["point_W"]) == 3
        assert rows[0]["t_start_s"] == 0.0 and rows[-1]["t_end_s"] == pytest.approx(sc.duration)
        assert all(a["t_end_s"] < b["t_start_s"] for a, b in zip(rows, rows[1:]))  # a swing between grasps


def test_final_errors_measure_the_torso_origin_and_yaw_at_T(consistency_result):
    # o = r(T) - R(rpy(T)) c against the goal's torso position, yaw wrapped: a plan whose goal
    # is moved by 5 cm in x and 0.1 rad in yaw (plus a turn) ends that far from it
    from eva_gym.robot import robot_info

    plan = consistency_result.plan
    e = plan.final_errors(robot_info())
    assert e["final_position_error_m"] < 1e-3 and e["final_yaw_error_rad"] < 1e-3
    g = plan.scenario.goal
    moved = Plan(plan.scenario.replace(goal={"position": [g.position[0] + 0.05, *g.position[1:]],
                                             "rpy": [g.rpy[0], g.rpy[1], g.rpy[2] + 0.1 + 2 * np.pi]}),
                 plan.params, plan.timeline, plan.durations_s, plan.X, plan.TH, plan.substeps,
                 plan.F, plan.D, plan.grasp_points_W, plan.grasp_ids, plan.lifts_W)
    m = moved.final_errors()
    assert m["final_position_error_m"] == pytest.approx(0.05, abs=1e-3)
    assert m["final_yaw_error_rad"] == pytest.approx(0.1, abs=1e-3)


# ----------------------------------------------------------------------------- infeasible tasks
def test_goal_5m_away_fails_with_reason():
    sc = load_scenario("along_rail").replace(goal={"position": [5.0, 0.0], "rpy": [0, 0, 0]})
    t0 = time.process_time()
    res = plan_scenario(sc)
    assert not res.success and "at the goal pose no graspable meets the Eq. 13 box of the left and right hand" in res.reason
    assert not res.attempts  # refused before any NLP
    assert time.process_time() - t0 < 5.0


def test_goal_box_check_is_exact_on_a_rail():
    # The box test is exact: a rail through the goal box meets it; moved out across by 1 mm
    # beyond the box's half extent (y) it does not, nor does a segment that stops 1 mm short.
    from eva_gym.reach import box_interval, goal_graspables, goal_unreachable
    from eva_gym.robot import robot_info, rpy_to_matrix
    rb = robot_info()
    sc = load_scenario("along_rail")
    o = rb.torso_position_W(sc.goal, sc.surface)
    R = rpy_to_matrix(sc.goal.rpy)
    eps, pb = rb.workspace_half_extent_m, rb.p_bar_B["left"]
    centre = o + R @ pb
    along = R @ np.array([1.0, 0.0, 0.0])
    side = R @ np.array([0.0, 1.0, 0.0])
    def meets_box(a, b):
        return box_interval(np.asarray(a, float), np.asarray(b, float), o, R, pb, eps) is not None
    assert meets_box(centre - along, centre + along)
    off = centre + (eps[1] - 1e-3) * side
    assert meets_box(off - along, off + along)
    off = centre + (eps[1] + 1e-3) * side
    assert not meets_box(off - along, off + along)
    short = centre - (eps[0] + 1e-3) * along
    assert not meets_box(short - along, short)
    assert goal_graspables(sc, rb) == {"left": [0], "right": [1]} and goal_unreachable(sc, rb) == ""


def test_duration_too_short_fails_with_reason():
    res = plan_scenario(load_scenario("along_rail").replace(duration=1.0))
    assert not res.success and "T is too short" in res.reason


def test_too_few_grasps_fails_with_reason():
    res = plan_scenario(load_scenario("along_rail").replace(grasps_per_hand=1))
    assert not res.success and "N is too small" in res.reason


def test_nlp_infeasible_task_ends_within_cpu_bound():
    # One step per hand cannot carry the torso 0.6 m with a 0.15 m box: only IPOPT can tell.
    # (With an 8 s bound it ran into the bound too, Maximum_CpuTime_Exceeded after 141 iterations.)
    cpu_s = 2.0
    prm = PlannerParameters(max_cpu_time_s=cpu_s, max_candidates=1)
    t0 = time.process_time()
    res = plan_scenario(load_scenario("along_rail").replace(grasps_per_hand=2), prm)
    assert not res.success and res.reason and res.attempts
    assert "Infeasible" in res.attempts[0]["status"] or "CpuTime" in res.attempts[0]["status"] or \
        "Iterations" in res.attempts[0]["status"] or "Restoration" in res.attempts[0]["status"]
    # IPOPT itself stopped at its bound (it checks it between iterations; unbounded, this solve
    # runs past 8 s). The margin is wide because a shared, loaded machine inflates CPU time: 3.58 s
    # was measured there against a former bound of cpu_s + 1 s
    assert res.attempts[0]["solve_cpu_s"] < 2.5 * cpu_s
    assert time.process_time() - t0 < cpu_s + 15.0  # the CPU bound plus building the NLP


def test_free_floating_start_is_refused_with_reason():
    res = plan_scenario("grasp_reach")
    assert not res.success and "start.grasping" in res.reason


def test_overlap_order_has_a_flight_between_the_swings():
    tl = Timeline.build(3, "left", 2, "overlap")
    flights = [iv for iv in tl.intervals if set(iv.swinging) == set(HANDS)]
    assert len(flights) == 2
    swings = tl.swings()
    assert [(h, k1 - k0 + 1) for h, _, k0, k1 in swings] == [("left", 2), ("right", 2)] * 2
    # each hand still makes N - 1 swings and the force is zero during the flight
    for h in HANDS:
        assert sum(1 for x in swings if x[0] == h) == 2
        seg_contact = np.array([tl.in_contact(k, h) for _, k, _ in tl.segments()])
        assert not tl.node_force_free(h, True)[np.flatnonzero(~seg_contact)].any()


# ----------------------------------------------------------------------------- speed machinery
def test_segment_function_jacobian_matches_finite_differences():
    # The lifted dynamics (Eq. 6 closed form, lifted momentum, Hermite-Simpson attitude): CasADi's
    # exact Jacobian against central differences at a random point.
    import casadi as ca

    from baselines.planner import families as FAM
    from baselines.planner.formulation import _segment_function

    rb = robot_info()
    costs = [FAM.Eq9Cost(force_weights=(1, 1, 0), velocity_weights=(1, 1, 1)), FAM.ForceRegularization(weight=1e-3),
             FAM.AngularMomentumCost(weight=0.1)]
    f = _segment_function(rb.total_mass_kg, rb.inertia_nominal_B, 2, costs)
    rng = np.random.default_rng(0)
    args = [rng.normal(scale=0.3, size=f.size_in(i)) for i in range(f.n_in())]
    args[6] = np.array([[0.4]])          # h, s
    args[7] = np.array([[1.0], [1.0]])   # both hands in contact
    z = ca.vertcat(*[ca.vec(ca.SX.sym(f"a{i}", *f.size_in(i))) for i in range(f.n_in())])
    parts, k = [], 0
    for i in range(f.n_in()):
        n = f.numel_in(i)
        parts.append(ca.reshape(z[k:k + n], *f.size_in(i)))
        k += n
    out = f(*parts)
    g = ca.vertcat(out[0], out[1])
    jac = ca.Function("j", [z], [ca.jacobian(g, z), g])
    z0 = np.concatenate([np.asarray(a, float).ravel(order="F") for a in args])
    J, _ = (np.asarray(v) for v in jac(z0))
    eps = 1e-6
    for col in rng.choice(len(z0), 25, replace=False):
        zp, zm = z0.copy(), z0.copy()
        zp[col] += eps
        zm[col] -= eps
        fd = (np.asarray(jac(zp)[1]) - np.asarray(jac(zm)[1])).ravel() / (2 * eps)
        np.testing.assert_allclose(J[:, col], fd, rtol=1e-5, atol=1e-6)


def test_solver_is_built_once_per_structure():
    from baselines.planner import formulation as F

    prm = PlannerParameters(first_hand="right", max_candidates=1)
    sc = load_scenario("consistency")
    first = plan_scenario(sc, prm)
    assert first.success, first.reason
    n_cached = len(F._SOLVER_CACHE)
    moved = sc.replace(goal={"position": [sc.goal.position[0] - 0.04, sc.goal.position[1] + 0.01], "rpy": [0.0, 0.0, 0.1]})
    res = plan_scenario(moved, prm)
    assert res.success, res.reason
    assert res.warm[0].structure_key() == first.warm[0].structure_key()
    assert len(F._SOLVER_CACHE) == n_cached            # same structure: no new solver
    S = res.plan.sample(np.array([res.plan.duration_s]))
    np.testing.assert_allclose(S["rpy"][0, 2], 0.1, atol=1e-6)


def test_replan_from_mid_plan_state_keeps_the_state_and_the_constraints(consistency_result):
    from baselines.planner.solve import replan

    plan = consistency_result.plan
    t = 0.5 * plan.duration_s
    q = replan(consistency_result, t)
    assert q.success, q.reason
    t_n = q.plan.status["replan_from_s"]
    assert t <= t_n < plan.duration_s
    a, b = plan.sample(np.array([t_n])), q.plan.sample(np.array([t_n]))
    for k in ("r", "v", "L", "rpy"):
        np.testing.assert_allclose(b[k], a[k], atol=1e-9)
    # the committed past is unchanged, the future is densely feasible
    early = np.linspace(0.0, 0.9 * t_n, 50)
    np.testing.assert_allclose(q.plan.sample(early)["r"], plan.sample(early)["r"], atol=1e-9)
    assert max(q.plan.violations(t_from_s=t_n + 1e-3).values()) <= plan.params.violation_tol
    # from its own optimum it stops at the first acceptable iterate (replan_acceptable_iter = 1;
    # with IPOPT's 15 it took 45 iterations here), at the same cost
    assert q.attempts[0]["iterations"] <= 10
    assert q.attempts[0]["cost"] == pytest.approx(consistency_result.attempts[-1]["cost"], rel=1e-4)


def test_replan_from_a_perturbed_state_and_executed_holds(consistency_result):
    # What an executed crawl hands the planner: a torso state off the plan and latches a
    # centimetre from the planned points. The replan starts there, holds there, and is feasible.
    from baselines.planner.solve import replan

    plan = consistency_result.plan
    # early: a perturbed replan needs force nodes left to correct with (see replan's docstring)
    t = 0.1 * plan.duration_s
    t_n = float(plan.t_nodes[np.searchsorted(plan.t_nodes, t - 1e-9)])
    sched = plan.grasp_schedule()
    cur = {h: next(r for r in rows if r["t_start_s"] <= t_n < r["t_end_s"])
           for h, rows in sched.items() if any(r["t_start_s"] <= t_n < r["t_end_s"] for r in rows)}
    assert cur, "the replan node must have a hand holding"
    holds = {h: np.asarray(r["point_W"]) + np.array([0.005, 0.002, 0.0]) for h, r in cur.items()}
    S = plan.sample(np.array([t_n]))
    state = {"r": S["r"][0] + [0.005, -0.003, 0.0], "v": S["v"][0] + [0.005, 0.0, 0.0]}
    q = replan(consistency_result, t, state, holds=holds)
    assert q.success, q.reason
    b = q.plan.sample(np.array([t_n]))
    for k in ("r", "v"):
        np.testing.assert_allclose(b[k][0], state[k], atol=1e-9)
    new = q.plan.grasp_schedule()
    for h, r in cur.items():
        held = np.asarray(new[h][r["index"]]["point_W"])
        # on the rail axis: the along-rail offset is kept, the small off-axis part projected away
        np.testing.assert_allclose(held[0], holds[h][0], atol=1e-9)
        assert np.linalg.norm(held - holds[h]) <= 0.0021
    assert max(q.plan.violations(t_from_s=t_n + 1e-3).values()) <= plan.params.violation_tol
    # and it chains: a replan of the replan, from its own state, converges in a few iterations
    q2 = replan(q, t_n + 0.3 * (plan.duration_s - t_n))
    assert q2.success, q2.reason
    assert q2.attempts[0]["iterations"] <= 10
    # a schedule mismatch is refused with a reason, before any solve: a hand whose grasp began
    # before the node does not hold (a grasp that starts at the node itself may still latch there)
    hand = next(h for h, r in cur.items() if r["t_start_s"] < t_n - 1e-9)
    bad = replan(consistency_result, t, holds={h: p for h, p in holds.items() if h != hand})
    assert not bad.success and "schedule mismatch" in bad.reason and not bad.attempts
    far = replan(consistency_result, t, holds={**holds, hand: holds[hand] + [0.0, 0.1, 0.0]})
    assert not far.success and "from the planned graspable" in far.reason


def test_replan_late_in_a_plan_ends_in_its_terminal_set(consistency_result):
    # Late in a crawl, with a latch 5 mm along its rail from the planned point and the torso 5 mm
    # off, the final double support cannot end exactly at rest on the goal (IPOPT proves it
    # infeasible); the replan then ends within its terminal set (PlannerParameters.replan_goal_tol_m
    # and the rest), densely checked against that set.
    from baselines.planner.solve import replan, terminal_tolerances

    plan = consistency_result.plan
    prm = plan.params
    t = 0.8 * plan.duration_s
    t_n = float(plan.t_nodes[np.searchsorted(plan.t_nodes, t - 1e-9)])
    sched = plan.grasp_schedule()
    cur = plan.held_grasps(t_n, sched)
    holds = {h: np.asarray(sched[h][r["index"]]["point_W"]) + np.array([0.005, 0.0, 0.0]) for h, r in cur.items()}
    S = plan.sample(np.array([t_n]))
    state = {"r": S["r"][0] + [0.005, -0.003, 0.0], "v": S["v"][0] + [0.005, 0.0, 0.0]}
    q = replan(consistency_result, t, state, holds=holds)
    assert q.success, q.reason
    assert len(q.attempts) == 2
    assert not q.attempts[0]["terminal_set"] and "Infeasible" in q.attempts[0]["status"]
    assert q.attempts[1]["terminal_set"] and q.plan.status["terminal_set"]
    b = q.plan.sample(np.array([t_n]))
    for k in ("r", "v"):
        np.testing.assert_allclose(b[k][0], state[k], atol=1e-9)
    fin = q.plan.final_errors()
    assert 1e-4 < fin["final_position_error_m"] <= prm.replan_goal_tol_m + 1e-6  # off the goal, inside the set
    assert fin["final_yaw_error_rad"] <= prm.replan_goal_tol_rad + 1e-6
    end = q.plan.sample(np.array([plan.duration_s]))
    assert np.linalg.norm(end["v"][0]) <= prm.replan_rest_tol_mps + 1e-6
    assert np.linalg.norm(end["L"][0]) <= prm.replan_rest_tol_Nms + 1e-6
    viol = q.plan.violations(t_from_s=t_n + 1e-3, terminal=terminal_tolerances(prm))
    assert max(viol.values()) <= prm.violation_tol
    # the same plan fails the exact goal's check: the set is what it relies on
    assert q.plan.violations(t_from_s=t_n + 1e-3)["goal_position_m"] > prm.violation_tol


def test_replan_retry_without_a_terminal_set_is_capped_and_says_so():
    # With the terminal set off (all tolerances 0) the same late replan is infeasible: the warm
    # try fails, the cold-barrier retry runs into the replan's CPU cap (uncapped it ends
    # Infeasible_Problem_Detected after 55 iterations, 0.64 s here), and the reason says which try
    # it was. Nothing raises.
    from baselines.planner.solve import plan_scenario, replan

    prm = PlannerParameters(replan_goal_tol_m=0.0, replan_goal_tol_rad=0.0, replan_rest_tol_mps=0.0,
                            replan_rest_tol_Nms=0.0, replan_max_cpu_time_s=0.25)
    res = plan_scenario("consistency", prm)
    assert res.success, res.reason
    plan = res.plan
    t_n = float(plan.t_nodes[np.searchsorted(plan.t_nodes, 0.8 * plan.duration_s - 1e-9)])
    sched = plan.grasp_schedule()
    holds = {h: np.asarray(sched[h][r["index"]]["point_W"]) + np.array([0.005, 0.0, 0.0])
             for h, r in plan.held_grasps(t_n, sched).items()}
    S = plan.sample(np.array([t_n]))
    q = replan(res, t_n, {"r": S["r"][0] + [0.005, -0.003, 0.0]}, holds=holds)
    assert not q.success and "(retry)" in q.reason and "terminal set" not in q.reason
    assert [(a["terminal_set"], a["retry"]) for a in q.attempts] == [(False, False), (False, True)]
    # IPOPT stopped the retry at the cap, before the 55 iterations it takes uncapped (iteration
    # counts do not depend on the machine; a machine more than 2.5x faster than this one would need
    # a smaller cap). Wall time, loosely: the process's CPU time also counts casadi's OpenBLAS
    # threads (1.24 s CPU in 0.76 s wall uncapped, 0.64 s of both with OPENBLAS_NUM_THREADS=1), which
    # failed a CPU-time form of this check in CI.
    cap = prm.replan_max_cpu_time_s
    retry = q.attempts[1]
    assert retry["status"] == "Maximum_CpuTime_Exceeded" and retry["iterations"] < 55, q.attempts
    assert all(a["solve_time_s"] < 4 * cap for a in q.attempts), q.attempts


def test_replan_mu_init_reaches_the_warm_solver(consistency_result):
    # A larger warm-start barrier re-centres a perturbed replan: over consistency's interior
    # nodes the median replan takes fewer iterations (measured 52 against 28.5; see
    # PlannerParameters.replan_mu_init for the trade-off). The cold solve does not use it.
    from baselines.planner.solve import plan_scenario
    from benchmarks.planner import replan_perturbed

    big = plan_scenario("consistency", PlannerParameters(replan_mu_init=0.1))
    assert big.success and big.plan.params.replan_mu_init == 0.1
    assert big.attempts[-1]["cost"] == pytest.approx(consistency_result.attempts[-1]["cost"], rel=1e-9)
    _, rows_default = replan_perturbed(consistency_result)
    _, rows_big = replan_perturbed(big)
    it_default = [r["iterations"] for r in rows_default]
    it_big = [r["iterations"] for r in rows_big]
    assert it_big != it_default
    assert np.median(it_big) < np.median(it_default)


def test_replan_refuses_bad_requests_with_a_reason(consistency_result):
    from baselines.planner.solve import PlanResult, replan

    q = replan(consistency_result, 0.5, {"omega": [0, 0, 0]})
    assert not q.success and "omega" in q.reason and "rpy" in q.reason
    q = replan(consistency_result, 10 * consistency_result.plan.duration_s)
    assert not q.success and "no segment" in q.reason
    assert not replan(PlanResult(False, "x"), 0.5).success


def test_solver_parameters_are_checked():
    with pytest.raises(PlannerParameterError, match="mu_strategy.*adaptive, monotone"):
        PlannerParameters(mu_strategy="fast")
    with pytest.raises(PlannerParameterError, match="mu_oracle"):
        PlannerParameters(mu_oracle="guess")
    with pytest.raises(PlannerParameterError, match="mumps_pivot_order"):
        PlannerParameters(mumps_pivot_order=1)
    with pytest.raises(PlannerParameterError, match="linear_solver: 'pardiso'; allowed: mumps, spral, ma27"):
        PlannerParameters(linear_solver="pardiso")
    with pytest.raises(PlannerParameterError, match="hsllib: must be a string"):
        PlannerParameters(hsllib=None)


def test_missing_hsl_library_fails_with_reason_before_building():
    # An HSL linear solver whose library cannot be loaded: refused at once (no seconds-long
    # solver build, no attempt), naming the parameter and the file.
    res = plan_scenario("consistency", PlannerParameters(linear_solver="ma27", hsllib="/nonexistent/libhsl.so"))
    assert not res.success and res.attempts == [] and res.plan is None
    assert "linear_solver = 'ma27'" in res.reason and "/nonexistent/libhsl.so" in res.reason


def test_cli_passes_the_linear_solver_and_writes_the_refusal(tmp_path):
    import json

    from baselines.plan import main

    assert main(["consistency", "--out", str(tmp_path), "--linear-solver", "ma86", "--hsllib", "/nonexistent/libhsl.so"]) == 1
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["success"] is False and summary["iterations"] == 0 and summary["attempts"] == []
    assert "linear_solver = 'ma86'" in summary["reason"]
    assert summary["status"] == "refused"  # nothing ran: no NLP sizes, no end errors, no grasps
    for k in ("n_variables", "n_constraints", "final_position_error_m", "final_yaw_error_rad", "grasps"):
        assert k in summary and summary[k] is None, k
    assert not (tmp_path / "plan.npz").exists()


def test_solver_that_refuses_its_options_reports_no_iterations():
    # A library that loads but holds no HSL routines (the C maths library): IPOPT stops before
    # its first iteration with Invalid_Option. Its iteration counter is then unset memory, so the
    # attempt must report 0 iterations, no constraint diagnosis and no plan.
    import ctypes.util

    libm = ctypes.util.find_library("m")
    if libm is None:
        pytest.skip("no C maths library to stand in for a non-HSL library")
    res = plan_scenario("consistency", PlannerParameters(linear_solver="ma57", hsllib=libm, max_candidates=1))
    assert not res.success and res.plan is None
    (a,) = res.attempts
    assert a["status"].startswith("Invalid_Option") and "linear_solver = 'ma57'" in a["status"]
    assert a["iterations"] == 0 and res.iterations == 0 and a["worst_constraint"] == ""
    # summary.json's facts of a failed attempt: its status word and its NLP's sizes, no errors
    from baselines.plan import result_facts

    facts = result_facts(res)
    assert facts["status"] == "Invalid_Option"
    assert facts["n_variables"] == a["n_variables"] > 0 and facts["n_constraints"] == a["n_constraints"] > 0
    assert facts["final_position_error_m"] is None and facts["final_yaw_error_rad"] is None and facts["grasps"] is None


def test_goal_yaw_is_the_nearest_turn_from_the_start():
    # a file may give yaws on either side of +/-pi: the planner turns 0.18 rad, not 6.1 the long way
    from baselines.planner.formulation import Boundary
    from eva_gym.robot import robot_info

    sc = load_scenario("along_rail")
    d = sc.to_dict()
    d["start"]["rpy"], d["goal"]["rpy"] = [0, 0, 3.0], [0, 0, -3.1]
    b = Boundary.of(type(sc).from_dict(d), robot_info())
    assert b.thg[2] - b.th0[2] == pytest.approx(2 * np.pi - 6.1)


def test_a_start_below_the_rail_floor_is_refused_naming_the_field():
    # a rail under the torso's path at a 0.10 m standoff: a given start height of 0.50 m (the
    # nominal) puts the torso's lower face into it; the planner says which field to raise, before
    # any solve (an omitted height is raised over the rail when the scenario loads:
    # tests/test_reach.py)
    sc = load_scenario("along_rail")
    mid = sc.replace(handrails=[r.to_dict() for r in sc.handrails] + [{"start": [-0.4, 0.0], "end": [1.4, 0.0], "standoff": 0.1}],
                     start={"position": [0.0, 0.0, 0.5], "rpy": [0, 0, 0], "grasping": ["left", "right"]})
    res = plan_scenario(mid)
    assert not res.success and res.reason.startswith("start.position") and "rail(s) [2]" in res.reason
    assert res.attempts == []
