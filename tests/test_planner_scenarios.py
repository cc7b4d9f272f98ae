"""The paper's planner scenarios end to end (slow: each solve takes 10-60 s on 2 cores)."""
from __future__ import annotations

import numpy as np
import pytest

from baselines.planner import constraints as C
from baselines.planner.solve import plan_scenario
from eva_gym.scenario import load_scenario

pytestmark = pytest.mark.slow

ROBUSTNESS_TARGET = 0.95


def _check(res):
    assert res.success, res.reason
    viol = res.plan.violations(0.001)
    assert max(viol.values()) <= res.plan.params.violation_tol, viol
    return res.plan


def test_along_rail_moves_and_turns_on_its_two_rails():
    plan = _check(plan_scenario("along_rail"))
    S = plan.sample_rate(100.0)
    assert abs(S["rpy"][-1, 2] + 0.25) < 1e-6
    assert set(plan.grasp_ids["left"]) == {0} and set(plan.grasp_ids["right"]) == {1}


def test_multi_rail_changes_rail_with_both_hands():
    plan = _check(plan_scenario("multi_rail"))
    assert set(plan.grasp_ids["left"]) == {0, 1}
    assert set(plan.grasp_ids["right"]) == {2, 3, 4}
    # rails are used in order along x
    for h in ("left", "right"):
        assert list(plan.grasp_ids[h]) == sorted(plan.grasp_ids[h])


@pytest.mark.parametrize("n", [
    pytest.param(2, marks=pytest.mark.xfail(strict=True, reason="one step per hand over 0.6 m needs a flight "
                                            "phase; the default alternating timeline has none (see README)")),
    4, 6])
def test_surface_with_n_grasps(n):
    plan = _check(plan_scenario(load_scenario("surface").replace(grasps_per_hand=n)))
    for h in ("left", "right"):
        assert len(plan.grasp_points_W[h]) == n
        assert all(g == C.SURFACE_ID for g in plan.grasp_ids[h])


@pytest.mark.parametrize("base", [
    "along_rail",
    "multi_rail"])
def test_robustness_sweep(base):
    # Issue 4: >= 95 % of 50 randomized feasible variants solved (benchmarks.planner has the sweep).
    from benchmarks.planner import robustness

    rate, rows = robustness(base)
    assert sum(not r["infeasible"] for r in rows) >= 45  # the proof sets few apart
    assert rate >= ROBUSTNESS_TARGET, f"{base}: {rate:.2f}; failures: " + "; ".join(
        f"{r['name']}: {r['reason'][:80]}" for r in rows if not r["success"])
