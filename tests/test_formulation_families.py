"""The planner's NLP as constraint and cost families (baselines.planner.families).

- The composed NLP equals the one recorded before the families existed (tests/data/
  nlp_reference.npz, written by tests/data/nlp_reference.py): sizes, names, bounds, parameters,
  the objective, the constraints and the constraint Jacobian at x0 and at a random point (the
  Hessian of the Lagrangian too, in a slow test).
- Each family: its value at a point where it is known in closed form, its rows equal to the full
  NLP's, and its CasADi Jacobian against central finite differences at a random point.
- The family lists are data: a family left out drops its rows, a bad name is refused.
"""
import importlib.util
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from eva_gym.robot import robot_info
from eva_gym.scenario import load_scenario
from baselines.planner import constraints as C
from baselines.planner import families as FAM
from baselines.planner.formulation import Formulation
from baselines.planner.parameters import PlannerParameterError, PlannerParameters
from baselines.planner.solve import candidates
from baselines.planner.variables import HANDS

_spec = importlib.util.spec_from_file_location("nlp_reference", Path(__file__).parent / "data" / "nlp_reference.py")
REF = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(REF)
PRM = PlannerParameters()


def _build(name="consistency", prm=PRM) -> Formulation:
    sc, rb = load_scenario(name), robot_info()
    cands, why = candidates(sc, rb, prm)
    assert cands, why
    return Formulation(sc, rb, prm, cands[0], {g.gid: g for g in C.graspables(sc)})


@pytest.fixture(scope="module")
def form():
    return _build()


def _assert_equal_to_reference(name, snap):
    ref = np.load(REF.REFERENCE)
    for k, v in snap.items():
        a, b = ref[f"{name}/{k}"], np.asarray(v)
        assert a.shape == b.shape, (k, a.shape, b.shape)
        if a.dtype.kind == "f":
            np.testing.assert_array_equal(np.isfinite(a), np.isfinite(b), err_msg=k)
            fin = np.isfinite(a)
            np.testing.assert_array_equal(a[~fin], b[~fin], err_msg=k)
            np.testing.assert_allclose(b[fin], a[fin], rtol=1e-12, atol=1e-12, err_msg=k)
        else:
            np.testing.assert_array_equal(a, b, err_msg=k)


# ----------------------------------------------------------------------------- the NLP before and after
@pytest.mark.parametrize("name", REF.SCENARIOS)
def test_nlp_equals_the_reference(name):
    _assert_equal_to_reference(name, REF.snapshot(REF.build(name), hessian=False))


@pytest.mark.slow
@pytest.mark.parametrize("name", REF.SCENARIOS)
def test_nlp_hessian_equals_the_reference(name):
    _assert_equal_to_reference(name, REF.snapshot(REF.build(name), hessian=True))


OPTIONAL_COSTS = ("box_centre",)
"""Cost families in the registry that the default NLP leaves out."""


def test_default_lists_name_every_family_once():
    assert set(PRM.constraints) == set(FAM.CONSTRAINTS) and len(PRM.constraints) == len(FAM.CONSTRAINTS)
    assert set(PRM.costs) | set(OPTIONAL_COSTS) == set(FAM.COSTS) and len(PRM.costs) == len(set(PRM.costs))
    assert not set(PRM.costs) & set(OPTIONAL_COSTS)


# ----------------------------------------------------------------------------- each family
def _random_point(form, seed=1):
    x0, p0 = form.point()
    return x0 + np.random.default_rng(seed).normal(scale=0.05, size=x0.shape), p0


@pytest.mark.parametrize("name", PRM.constraints + PRM.costs)
def test_family_jacobian_matches_central_differences(form, name):
    fam = form.family(name)
    x, p = _random_point(form)
    f = fam.function(form)
    J = fam.jacobian(form, x, p)
    val = np.asarray(f(x, p)).ravel()
    assert J.shape == (val.size, x.size)
    rng = np.random.default_rng(2)
    used = np.flatnonzero(np.abs(J).sum(axis=0))
    assert used.size, name
    cols = np.concatenate([rng.choice(used, min(25, used.size), replace=False), rng.choice(x.size, 5, replace=False)])
    eps = 1e-6
    for col in cols:
        xp, xm = x.copy(), x.copy()
        xp[col] += eps
        xm[col] -= eps
        fd = (np.asarray(f(xp, p)).ravel() - np.asarray(f(xm, p)).ravel()) / (2 * eps)
        np.testing.assert_allclose(J[:, col], fd, rtol=1e-5, atol=1e-6 * max(1.0, np.abs(val).max()),
                                   err_msg=f"{name}, column {col}")


@pytest.mark.parametrize("name", PRM.constraints)
def test_constraint_family_is_its_rows_and_bounds(form, name):
    # its value is its rows of the full NLP, then the entries of x it bounds; left out of the
    # list, exactly those rows go and those entries are unbounded
    fam = form.family(name)
    x, p = _random_point(form)
    g = np.asarray(ca.Function("g", [ca.vertcat(*form.nlp.x), ca.vertcat(*form.nlp.p)],
                               [ca.vertcat(*form.nlp.g)])(x, p)).ravel()
    n_rows = fam.rows.stop - fam.rows.start
    np.testing.assert_array_equal(fam.value(form, x, p), np.concatenate([g[fam.rows], x[fam.columns]]))
    assert n_rows or fam.columns
    less = _build(prm=PlannerParameters(constraints=tuple(n for n in PRM.constraints if n != name)))
    keep = np.r_[0:fam.rows.start, fam.rows.stop:len(form.nlp.gname)]
    assert less.nlp.gname == [form.nlp.gname[i] for i in keep]
    lbx, ubx, lbg, ubg = form.bounds()
    lbx2, ubx2, lbg2, ubg2 = less.bounds()
    np.testing.assert_array_equal(lbg2, lbg[keep])
    np.testing.assert_array_equal(ubg2, ubg[keep])
    other = np.setdiff1d(np.arange(x.size), fam.columns)
    np.testing.assert_array_equal(lbx2[other], lbx[other])
    np.testing.assert_array_equal(ubx2[other], ubx[other])
    assert (lbx2[fam.columns] == -np.inf).all() and (ubx2[fam.columns] == np.inf).all()
    assert less.structure_key() != form.structure_key()


def test_boundary_and_grasp_values_at_the_seed(form):
    bnd, x0 = form.bnd, form.point()[0]
    np.testing.assert_array_equal(form.family("boundary").value(form)[:18],
                                  np.concatenate([bnd.r0_W, np.zeros(6), bnd.rg_W, np.zeros(6)]))
    np.testing.assert_allclose(form.family("boundary").value(form)[18:], np.concatenate([bnd.th0, bnd.thg]), atol=1e-12)
    s = form.family("grasp_on_graspable").value(form)
    assert s.size == sum(form.sites[g].is_rail for h in HANDS for g in form.cand.rails[h][1:])
    lbx, ubx, _, _ = form.bounds()
    sl = [form.nlp.slices[n] for n in form.nlp.slices if n.startswith("s_")]
    np.testing.assert_array_equal(s, np.concatenate([x0[q] for q in sl]))
    assert (np.concatenate([lbx[q] for q in sl]) == PRM.rail_end_margin_m).all()
    np.testing.assert_array_equal(form.family("no_force_in_swing").value(form), 0.0)


def test_timing_swing_and_kinematic_values(form):
    sc, rb, bnd = form.sc, form.robot, form.bnd
    assert form.family("durations").value(form)[0] == pytest.approx(sc.duration, abs=1e-12)
    fam = form.family("swing")
    n_rows, n_sw = fam.rows.stop - fam.rows.start, len(form.swings)
    swing = fam.value(form)  # rows (speed per swing, then n . lift per swing), then the lifts
    lift_h = 0.5 * (PRM.swing_lift_min_m + PRM.swing_lift_max_m)
    np.testing.assert_allclose(swing[n_rows - n_sw:n_rows], lift_h, atol=1e-12)
    np.testing.assert_allclose(swing[n_rows:], np.tile(sc.surface.normal_at() * lift_h, n_sw), atol=1e-12)
    x0, p0 = form.point()
    xs, ps = form.nlp.slices, form.nlp.pslices

    def grasp_point(h, j):  # consistency's grasps are all on rails
        if j == 0:
            return p0[ps[f"p_start_{h}"]]
        return p0[ps[f"rail_a_{h}_{j}"]] + x0[xs[f"s_{h}_{j}"]][0] * p0[ps[f"rail_axis_{h}_{j}"]]

    for (hand, j, k0, k1), speed in zip(form.swings, swing[:n_sw]):
        step = grasp_point(hand, j + 1) - grasp_point(hand, j)
        dur = x0[xs["dT"]][k0:k1 + 1].sum()
        assert speed == pytest.approx(step @ step - (PRM.swing_speed_max_mps * dur / 1.5) ** 2, abs=1e-12)
    # Eq. 13 at t = 0: the numpy residual of the start pose and the start holds
    box = form.family("workspace_box").value(form)
    np.testing.assert_allclose(box[:3], C.box_residual(bnd.th0, bnd.r0_W, bnd.p_start_W["left"], rb.com_offset_B,
                                                       rb.p_bar_B["left"], np), atol=1e-12)
    clear = C.clearance(sc, bnd.r0_W, with_height=False)
    assert form.family("safety_distance").value(form)[0] == pytest.approx(clear, abs=1e-12)
    assert form.family("rail_clearance").value(form)[0] == pytest.approx(bnd.r0_W[2], abs=1e-12)
    # Eq. 18 is linear in the forces: zero at zero force
    x = form.point()[0].copy()
    for h in HANDS:
        for v in (f"F_{h}", f"D_{h}"):
            x[form.nlp.slices[v]] = 0.0
    np.testing.assert_array_equal(form.family("force_limits").value(form, x), 0.0)


def _with(form, x, name, rows):
    """x with variable ``name`` (reshaped (n, rows), column per node) set to ``rows`` per column."""
    sl = form.nlp.slices[name]
    v = x[sl].reshape(-1, len(rows))
    v[:] = rows
    x[sl] = v.ravel()
    return x


def test_cost_values_in_closed_form(form):
    sc, T = form.sc, form.sc.duration
    x = form.point()[0].copy()
    x[form.nlp.slices["dT"]] = x[form.nlp.slices["dT"]] * T / x[form.nlp.slices["dT"]].sum()
    vel, mom, rate = np.array([0.1, -0.2, 0.05]), np.array([0.3, 0.1, -0.2]), np.array([2.0, -1.0, 0.5])
    x = _with(form, x, "X", np.concatenate([np.zeros(3), vel, mom]))
    x = _with(form, x, "LS", mom)
    for h in HANDS:
        x = _with(form, x, f"F_{h}", np.zeros(3))
        x = _with(form, x, f"D_{h}", rate)
    # no force acting: Eq. 9 is the velocity term, T sigma . v^2 (the forces' rates alone: a cubic
    # that is zero at the nodes, so the force terms are not zero; set D = 0 for Eq. 9's check)
    x9 = x.copy()
    for h in HANDS:
        x9 = _with(form, x9, f"D_{h}", np.zeros(3))
    w = np.asarray(sc.weights.torso_velocity)
    assert form.family("eq9").value(form, x9)[0] == pytest.approx(T * w @ vel ** 2, rel=1e-12)
    assert form.family("force_regularization").value(form, x9)[0] == pytest.approx(0.0, abs=1e-15)
    assert form.family("angular_momentum").value(form, x)[0] == pytest.approx(PRM.angular_momentum_weight * T * mom @ mom,
                                                                               rel=1e-12)
    assert form.family("force_rate").value(form, x)[0] == pytest.approx(PRM.force_rate_weight * 2 * T * rate @ rate,
                                                                         rel=1e-12)
    lifts = np.concatenate([x[form.nlp.slices[f"lift_{k}"]] for k in form.lift])
    assert form.family("swing_lift").value(form, x)[0] == pytest.approx(PRM.swing_lift_weight * lifts @ lifts, rel=1e-12)
    # force_regularization is the weight times Eq. 9 with unit force weights and no velocity term
    unit = FAM.Eq9Cost(force_weights=(1.0, 1.0, 1.0), velocity_weights=(0.0, 0.0, 0.0))
    xr, p = _random_point(form)
    assert form.family("force_regularization").value(form, xr, p)[0] == pytest.approx(
        PRM.force_regularization_weight * unit.value(form, xr, p)[0], rel=1e-10)


def test_objective_is_the_sum_of_the_cost_families(form):
    x, p = _random_point(form)
    J = float(ca.Function("J", [ca.vertcat(*form.nlp.x), ca.vertcat(*form.nlp.p)], [form.J])(x, p))
    parts = sum(form.family(n).value(form, x, p)[0] for n in PRM.costs)
    assert J == pytest.approx(parts, rel=1e-12)


# ----------------------------------------------------------------------------- the lists are data
def test_the_objective_sums_the_cost_families_listed():
    less = _build(prm=PlannerParameters(costs=("eq9", "swing_lift")))
    x, p = _random_point(less)
    J = float(ca.Function("J", [ca.vertcat(*less.nlp.x), ca.vertcat(*less.nlp.p)], [less.J])(x, p))
    assert J == pytest.approx(less.family("eq9").value(less, x, p)[0] + less.family("swing_lift").value(less, x, p)[0],
                              rel=1e-12)


@pytest.mark.parametrize("field,value", [("constraints", ("dynamics", "friction")), ("costs", ("eq9", "eq9")),
                                         ("costs", "eq9")])
def test_bad_family_lists_are_refused_naming_the_field(field, value):
    with pytest.raises(PlannerParameterError, match=f"PlannerParameters.{field}"):
        PlannerParameters(**{field: value})


def test_lists_round_trip_through_a_dict():
    d = PRM.to_dict()
    d["constraints"], d["costs"] = list(d["constraints"]), list(d["costs"])
    assert PlannerParameters.from_dict(d) == PRM


# ----------------------------------------------------------------------------- the optional box-centre cost
@pytest.fixture(scope="module")
def centred():
    return _build(prm=PlannerParameters(costs=PRM.costs + ("box_centre",), box_centre_weight=3.0))


def test_box_centre_cost_is_the_scaled_box_residual(centred):
    fam = centred.family("box_centre")
    rb = robot_info()
    eps = np.asarray(rb.workspace_half_extent_m, float)
    x, p = _random_point(centred)
    # its value is the weight times the mean squared residual of the workspace_box rows (their
    # sample part: box_<hand>, not box_mid_<hand>) over the half extent
    g = centred.family("workspace_box").value(centred, x, p)
    names = [n for n in centred.nlp.gname[centred.family("workspace_box").rows]]
    want = 0.0
    for h in HANDS:
        rows = g[[i for i, n in enumerate(names) if n.startswith(f"box_{h}")]].reshape(-1, 3)
        want += 3.0 * np.mean(np.sum((rows / eps) ** 2, axis=1))
    assert fam.value(centred, x, p)[0] == pytest.approx(want, rel=1e-10)
    # and it is part of the objective, which is otherwise the default one
    J = ca.Function("J", [ca.vertcat(*centred.nlp.x), ca.vertcat(*centred.nlp.p)], [centred.J])
    assert float(J(x, p)) == pytest.approx(sum(centred.family(n).value(centred, x, p)[0] for n in PRM.costs) + want,
                                           rel=1e-12)


def test_box_centre_cost_jacobian_matches_central_differences(centred):
    fam = centred.family("box_centre")
    x, p = _random_point(centred)
    J = fam.jacobian(centred, x, p).ravel()
    used = np.flatnonzero(J)
    assert used.size
    f = fam.function(centred)
    for col in np.random.default_rng(3).choice(used, min(25, used.size), replace=False):
        xp, xm = x.copy(), x.copy()
        xp[col] += 1e-6
        xm[col] -= 1e-6
        fd = (float(f(xp, p)) - float(f(xm, p))) / 2e-6
        assert J[col] == pytest.approx(fd, rel=1e-5, abs=1e-8), col


def test_box_centre_weight_is_checked():
    with pytest.raises(PlannerParameterError, match="box_centre_weight"):
        PlannerParameters(box_centre_weight=-1.0)


def test_final_hold_floors_the_last_interval_only():
    form = _build()
    held = _build(prm=PlannerParameters(final_hold_min_s=0.8))
    cols = form.nlp.slices["dT"]
    lb, lb_held = form.bounds()[0][cols], held.bounds()[0][cols]
    assert form.tl.intervals[-1].kind == "double"
    assert lb_held[-1] == pytest.approx(0.8) and lb[-1] == pytest.approx(PRM.double_support_min_s)
    np.testing.assert_array_equal(lb_held[:-1], lb[:-1])
    with pytest.raises(PlannerParameterError, match="final_hold_min_s"):
        PlannerParameters(final_hold_min_s=-0.1)
