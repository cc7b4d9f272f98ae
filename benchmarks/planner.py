"""Planner speed and robustness: `planner_solve_time_s` (IPOPT wall time, median of repeats) and
`planner_solve_cpu_s` (its process time), iterations per scenario, NLP size, build time, the
densely checked max violation, a warm-started replan, and the success rate on random variants.

Solve times are those of a cold IPOPT start (the plain seed), with the solver already built:
the issue's targets (along_rail <= 0.6 s, multi_rail <= 1.0 s) are solve times; build time
(CasADi expansion and exact Hessian, once per NLP structure and process) is reported apart,
and `planner_total_time_s` is the end-to-end plan_scenario time of the first, building call.

quick=True: consistency and along_rail (3 repeats), and a replan of consistency.
quick=False: also multi_rail and surface with N = 2, 4, 6 (5 repeats), replans of along_rail and
multi_rail (from the plan's own state at T/2, and from every node of a perturbed state:
`planner_replan_perturbed_success_rate`, and over the replans that succeed the median
`planner_replan_perturbed_time_s` (IPOPT), `planner_replan_perturbed_total_time_s` (the whole
`replan` call) and `planner_replan_perturbed_iterations`, see :func:`replan_perturbed`; the
own-state replan is the best case, a 10 Hz receding-horizon loop replans from measured states
like these), and 50 random variants
each of along_rail and multi_rail
(`planner_robustness_rate`): goal moved by up to 0.2 m along the rails and 0.02 m across, goal
yaw drawn in [-0.3, 0.3] rad, every rail end moved by up to 0.05 m along and (unless a hand
starts on it) 0.01 m across; the rate is over the variants not proven infeasible
(:func:`robustness`). Slow: a failing variant can take minutes (max_candidates NLPs).
"""
from __future__ import annotations

import numpy as np

from baselines.planner.solve import plan_scenario, replan
from eva_gym.reach import goal_unreachable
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


def robustness_variants(base_name: str, n: int = ROBUSTNESS_VARIANTS, seed: int = ROBUSTNESS_SEED):
    """Seeded random variants of a rail scenario: goal dx in [-0.2, 0.2] m, dy in [-0.02, 0.02] m,
    yaw in [-0.3, 0.3] rad (the nominal goals turn by -0.25 and 0); each rail end moved by [-0.05, 0.05] m in x, and by [-0.01, 0.01] m
    in y unless a hand starts on that rail."""
    rng = np.random.default_rng(seed)
    base = load_scenario(base_name)
    held_y = _start_rail_y(base)
    for i in range(n):
        dx, dy, yaw = rng.uniform(-0.2, 0.2), rng.uniform(-0.02, 0.02), rng.uniform(-0.3, 0.3)
        g = base.goal
        goal = {"position": [g.position[0] + dx, g.position[1] + dy],
                "rpy": [g.rpy[0], g.rpy[1], yaw]}
        rails = []
        for r in base.handrails:
            # A rail a hand starts on keeps its line (the start keyframe holds it there): only
            # its ends move along it. Other rails also move across.
            across = 0.0 if r.start[1] in held_y else 0.01
            j = rng.uniform([-0.05, -across, -0.05, -across], [0.05, across, 0.05, across])
            rails.append({"start": [r.start[0] + j[0], r.start[1] + j[1]],
                          "end": [r.end[0] + j[2], r.end[1] + j[3]], "standoff": r.standoff})
        yield base.replace(name=f"{base_name}_var{i}", goal=goal, handrails=rails)


def _start_rail_y(sc) -> set:
    """y of the rails the hands start on (straight rails along x in these scenarios)."""
    from baselines.planner import constraints as C
    from baselines.planner.solve import start_graspables
    from eva_gym.robot import robot_info

    sites = {g.gid: g for g in C.graspables(sc)}
    start, _ = start_graspables(sc, robot_info(), sites)
    return {sc.handrails[g].start[1] for g in start.values() if g >= 0}


def robustness(base_name: str, n: int = ROBUSTNESS_VARIANTS) -> tuple[float, list]:
    """(success rate over the feasible variants, per-variant rows) over :func:`robustness_variants`.

    The issue asks for the rate on *feasible* variants; the generator does not ensure that, so a
    variant is set apart (row ``infeasible``: the proof) when
    :func:`baselines.planner.solve.goal_unreachable` proves it infeasible: a hand whose Eq. 13
    box at the goal pose meets no rail cannot hold its last grasp at T. The planner refuses those
    itself, at once. Every other variant counts, solved or not."""
    rows = []
    for sc in robustness_variants(base_name, n):
        res = plan_scenario(sc)
        rows.append({"name": sc.name, "success": res.success, "iterations": res.iterations,
                     "solve_time_s": res.solve_time_s, "solve_cpu_s": res.solve_cpu_s,
                     "reason": res.reason[:300], "infeasible": goal_unreachable(sc)})
    feasible = [r["success"] for r in rows if not r["infeasible"]]
    return float(np.mean(feasible)) if feasible else float("nan"), rows


def replan_mid(res, frac: float = 0.5) -> dict:
    """Warm-started replan of a solved plan from its own state at frac * T."""
    q = replan(res, frac * res.plan.duration_s)
    a = q.attempts[-1] if q.attempts else {}
    return {"success": q.success, "solve_time_s": a.get("solve_time_s", float("nan")), "total_time_s": q.total_time_s,
            "solve_cpu_s": a.get("solve_cpu_s", float("nan")), "iterations": a.get("iterations", 0)}


def replan_perturbed(res, offset_m: float = 0.005) -> tuple[float, list]:
    """(success rate, rows) of warm-started replans from every interior node of a solved plan,
    from a perturbed state: torso CoM +offset in x and -0.6 offset in y, velocity +offset per
    second in x, each current hold moved offset along its rail (what an executed crawl hands
    the planner; see results/planner/README.md for why late nodes fail)."""
    plan = res.plan
    sched = plan.grasp_schedule()
    rows = []
    for n0 in range(1, len(plan.t_nodes) - 2):
        t_n = float(plan.t_nodes[n0])
        holds = {h: np.asarray(r["point_W"]) + [offset_m, 0.0, 0.0] for h, r in plan.held_grasps(t_n, sched).items()}
        S = plan.sample(np.array([t_n]))
        state = {"r": S["r"][0] + [offset_m, -0.6 * offset_m, 0.0], "v": S["v"][0] + [offset_m, 0.0, 0.0]}
        q = replan(res, t_n, state, holds=holds)
        a = q.attempts[-1] if q.attempts else {}
        rows.append({"t_node_s": t_n, "holds": sorted(holds), "success": q.success,
                     "iterations": a.get("iterations", 0), "solve_time_s": a.get("solve_time_s", 0.0),
                     "total_time_s": q.total_time_s, "reason": q.reason[:200]})
    return float(np.mean([r["success"] for r in rows])), rows


def perturbed_medians(rows: list) -> dict:
    """Medians over the successful rows of :func:`replan_perturbed`: ``time_s`` (IPOPT),
    ``total_time_s`` (the whole replan call) and ``iterations``; NaN where none succeeded (a
    failed replan's time is that of giving up, not of replanning)."""
    ok = [r for r in rows if r["success"]]
    cols = {"time_s": "solve_time_s", "total_time_s": "total_time_s", "iterations": "iterations"}
    return {k: float(np.median([r[c] for r in ok])) if ok else float("nan") for k, c in cols.items()}


def run(quick: bool) -> dict:
    """Solve the cases; returns benchmark keys -> {case: number} or a number."""
    keys = ("planner_solve_time_s", "planner_solve_cpu_s", "planner_build_time_s", "planner_total_time_s",
            "planner_iterations", "planner_n_variables", "planner_n_constraints", "planner_max_violation",
            "planner_success", "planner_replan_time_s", "planner_replan_total_time_s", "planner_replan_cpu_s", "planner_replan_iterations",
            "planner_replan_success", "planner_replan_perturbed_success_rate", "planner_replan_perturbed_time_s",
            "planner_replan_perturbed_total_time_s", "planner_replan_perturbed_iterations")
    out = {k: {} for k in keys}
    repeats = 3 if quick else 5
    replan_cases = ("consistency",) if quick else ("consistency", "along_rail", "multi_rail")
    for name, sc in _cases(quick):
        res = plan_scenario(sc)          # builds the solver (first call in this process)
        out["planner_total_time_s"][name] = res.total_time_s
        out["planner_build_time_s"][name] = float(sum(a["build_time_s"] for a in res.attempts))
        runs = [res] + [plan_scenario(sc) for _ in range(repeats - 1)]
        out["planner_solve_time_s"][name] = float(np.median([r.solve_time_s for r in runs]))
        out["planner_solve_cpu_s"][name] = float(np.median([r.solve_cpu_s for r in runs]))
        out["planner_iterations"][name] = res.iterations
        last = res.attempts[-1] if res.attempts else {}
        out["planner_n_variables"][name] = last.get("n_variables", 0)
        out["planner_n_constraints"][name] = last.get("n_constraints", 0)
        out["planner_max_violation"][name] = (max(res.plan.status["violations"].values())
                                              if res.success else float("nan"))
        out["planner_success"][name] = float(res.success)
        if name in replan_cases and res.success:
            replan_mid(runs[-1])  # builds the warm-start solver of this structure (once per process)
            rp = replan_mid(runs[-1])
            out["planner_replan_time_s"][name] = rp["solve_time_s"]
            out["planner_replan_total_time_s"][name] = rp["total_time_s"]
            out["planner_replan_cpu_s"][name] = rp["solve_cpu_s"]
            out["planner_replan_iterations"][name] = rp["iterations"]
            out["planner_replan_success"][name] = float(rp["success"])
            if not quick:
                rate, rows = replan_perturbed(runs[-1])
                out["planner_replan_perturbed_success_rate"][name] = rate
                for key, v in perturbed_medians(rows).items():
                    out[f"planner_replan_perturbed_{key}"][name] = v
    if not quick:
        rob = {b: robustness(b) for b in ("along_rail", "multi_rail")}
        out["planner_robustness_rate"] = {b: v[0] for b, v in rob.items()}
        out["planner_robustness_infeasible"] = {b: [r["name"] for r in v[1] if r["infeasible"]] for b, v in rob.items()}
    return out


if __name__ == "__main__":
    import json
    import sys

    print(json.dumps(run(quick="--full" not in sys.argv), indent=1, default=float))
