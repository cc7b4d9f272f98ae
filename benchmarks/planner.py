"""Planner speed and robustness: `planner_solve_time_s` (IPOPT time) and iterations per scenario,
NLP size, densely checked max violation, and the success rate on random variants.

quick=True: consistency and along_rail only (well under a minute on 2 cores).
quick=False: also multi_rail, surface with N = 2, 4, 6, and 50 random variants of consistency.
"""
from __future__ import annotations

import numpy as np

from baselines.planner.solve import plan_scenario
from eva_gym.scenario import load_scenario

ROBUSTNESS_VARIANTS = 50
ROBUSTNESS_SEED = 0


def _cases(quick: bool):
    yield "consistency", load_scenario("consistency")
    yield "along_rail", load_scenario("along_rail")
    if quick:
        return
    yield "multi_rail", load_scenario("multi_rail")
    for n in (2, 4, 6):
        yield f"surface_N{n}", load_scenario("surface").replace(grasps_per_hand=n)


def robustness_variants(n: int = ROBUSTNESS_VARIANTS, seed: int = ROBUSTNESS_SEED):
    """Seeded random variants of consistency: goal dx in [0.1, 0.4] m, dy in [-0.05, 0.05] m,
    yaw in [-0.2, 0.2] rad, T in [4, 6] s."""
    rng = np.random.default_rng(seed)
    base = load_scenario("consistency")
    for i in range(n):
        dx, dy, yaw, T = rng.uniform(0.1, 0.4), rng.uniform(-0.05, 0.05), rng.uniform(-0.2, 0.2), rng.uniform(4.0, 6.0)
        yield base.replace(name=f"consistency_var{i}", duration=float(T),
                           goal={"position": [float(dx), float(dy)], "rpy": [0.0, 0.0, float(yaw)]})


def run(quick: bool) -> dict:
    """Solve the cases; returns benchmark keys -> {case: number} or a number."""
    out = {k: {} for k in ("planner_solve_time_s", "planner_build_time_s", "planner_total_time_s",
                           "planner_iterations", "planner_n_variables", "planner_n_constraints",
                           "planner_max_violation", "planner_success")}
    for name, sc in _cases(quick):
        res = plan_scenario(sc)
        out["planner_solve_time_s"][name] = res.solve_time_s
        out["planner_build_time_s"][name] = float(sum(a["build_time_s"] for a in res.attempts))
        out["planner_total_time_s"][name] = res.total_time_s
        out["planner_iterations"][name] = res.iterations
        last = res.attempts[-1] if res.attempts else {}
        out["planner_n_variables"][name] = last.get("n_variables", 0)
        out["planner_n_constraints"][name] = last.get("n_constraints", 0)
        out["planner_max_violation"][name] = (max(res.plan.status["violations"].values())
                                              if res.success else float("nan"))
        out["planner_success"][name] = float(res.success)
    if not quick:
        ok = [plan_scenario(sc).success for sc in robustness_variants()]
        out["planner_robustness_rate"] = float(np.mean(ok))
    return out


if __name__ == "__main__":
    import json
    import sys

    print(json.dumps(run(quick="--full" not in sys.argv), indent=1, default=float))
