"""Headless rendering of a scenario, and the benchmark runner's JSON report."""
import json
import subprocess
import sys

import numpy as np
import pytest

from eva_gym.render import render_scenario


def test_render_rgb_and_depth_headless():
    rgb, depth = render_scenario("along_rail", width=160, height=120)
    assert rgb.shape == (120, 160, 3) and rgb.dtype == np.uint8
    assert rgb.std() > 10  # a scene, not a blank frame
    assert depth.shape == (120, 160) and np.all(np.isfinite(depth))
    # the head camera sees the surface ~0.5-2.5 m away and the arms closer
    assert 0.05 < depth.min() < 0.6 and 0.8 < depth.max() < 5.0


def test_benchmark_runner_writes_json(tmp_path):
    out = tmp_path / "bench.json"
    subprocess.run([sys.executable, "-m", "benchmarks", "--quick", "--only", "physics", "--json", str(out)],
                   check=True, capture_output=True, text=True)
    report = json.loads(out.read_text())
    rates = report["raw_physics_steps_per_s"]
    assert {"along_rail", "along_rail_latched", "multi_rail", "surface", "grasp_reach"} <= set(rates)
    assert all(r > 1000 for r in rates.values())


def test_perturbed_replan_medians_count_only_successes():
    # a failed replan's time is that of giving up (the iteration or CPU cap): not a replan time
    from benchmarks.planner import perturbed_medians

    def row(ok, it, t):
        return {"success": ok, "iterations": it, "solve_time_s": t, "total_time_s": t + 0.05}
    m = perturbed_medians([row(True, 10, 0.2), row(True, 12, 0.3), row(True, 30, 0.6), row(False, 60, 2.0)])
    assert m == pytest.approx({"time_s": 0.3, "total_time_s": 0.35, "iterations": 12.0}, rel=1e-12)
    none = perturbed_medians([row(False, 60, 2.0)])
    assert set(none) == {"time_s", "total_time_s", "iterations"} and all(np.isnan(v) for v in none.values())


def test_policy_decision_benchmark_times_both_envs_and_algorithms():
    """benchmarks.amortization: one predict per env and algorithm, and the decisions per episode."""
    from benchmarks.amortization import ENV_IDS, policy_decision_us

    us, per_episode = policy_decision_us(20)
    assert set(us) == {f"{e}/{a}" for e in ENV_IDS for a in ("ppo", "sac")}
    assert all(np.isfinite(v) and 1.0 < v < 1e5 for v in us.values())
    from eva_gym.registration import ENV_SCENARIOS
    from eva_gym.scenario import load_scenario

    T = load_scenario(ENV_SCENARIOS["EvaHandrail-v0"]).duration
    assert per_episode["EvaHandrail-v0"] == round(T / 0.02)  # T / dt, dt = 20 ms


def test_tracker_benchmark_runs_the_envs_call():
    from benchmarks.control import _tracker_us

    assert 1.0 < _tracker_us("eq37", 20) < 1e4


def test_policy_benchmark_reads_the_shipped_suite_evaluations():
    """benchmarks.policies: test_success_rate / ood_success_rate are the stored evaluations' numbers."""
    import json

    from benchmarks.policies import run
    from train.policies import SHIPPED_DIR

    fig = run()
    for suite in ("test", "ood"):
        ev = json.loads((SHIPPED_DIR / "bc-EvaCrawl-v1" / f"evaluation_suite_{suite}.json").read_text())
        rates = fig[f"{suite}_success_rate"]
        assert rates["bc-EvaCrawl-v1/all"] == ev["success_rate"]["all"]
        assert rates["bc-EvaCrawl-v1/tasks"] == len(ev["episodes"])
        assert rates["best"] == "bc-EvaCrawl-v1"
    assert fig["test_success_rate"]["bc-EvaCrawl-v1/level 0"] == 0.4  # train/policies/README.md's 4/10
    assert fig["ood_success_rate"]["bc-EvaCrawl-v1/tasks"] == 38
