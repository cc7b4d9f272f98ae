"""CLI: plan a scenario with the phase-based NLP planner and write the plan, a summary and figures.

    python -m baselines.plan SCENARIO [--out DIR] [--grasps N] [--hessian exact|limited-memory]

SCENARIO is a built-in name (along_rail, consistency, multi_rail, surface, ...) or a YAML path.
Writes DIR/plan.npz, DIR/plan.json, DIR/summary.json and DIR/*.png (default DIR:
results/planner/<scenario>[_N<n>]). Exit status 0 on success, 1 when no plan was found.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from baselines.planner.parameters import LINEAR_SOLVERS, PlannerParameters
from baselines.planner.solve import plan_scenario
from eva_gym.scenario import load_scenario


def main(argv=None) -> int:
    """Parse arguments, plan, write outputs; returns the exit status."""
    ap = argparse.ArgumentParser(prog="python -m baselines.plan", description=__doc__.splitlines()[0])
    ap.add_argument("scenario")
    ap.add_argument("--out", default=None, help="output folder (default results/planner/<scenario>)")
    ap.add_argument("--grasps", type=int, default=None, help="override grasps_per_hand (N)")
    ap.add_argument("--hessian", default=None, choices=("exact", "limited-memory"))
    ap.add_argument("--max-cpu-time", type=float, default=None, help="IPOPT max_cpu_time per solve, s")
    ap.add_argument("--linear-solver", default=None, choices=LINEAR_SOLVERS,
                    help="IPOPT's KKT solver (default mumps; the ma* HSL solvers need an HSL library)")
    ap.add_argument("--hsllib", default=None, help="file name or path of the HSL library for --linear-solver ma*")
    ap.add_argument("--no-figures", action="store_true")
    args = ap.parse_args(argv)

    sc = load_scenario(args.scenario)
    tag = sc.name
    if args.grasps is not None:
        sc = sc.replace(grasps_per_hand=args.grasps)
        tag = f"{sc.name}_N{args.grasps}"
    kw = {}
    if args.hessian:
        kw["hessian"] = args.hessian
    if args.max_cpu_time:
        kw["max_cpu_time_s"] = args.max_cpu_time
    if args.linear_solver:
        kw["linear_solver"] = args.linear_solver
    if args.hsllib:
        kw["hsllib"] = args.hsllib
    prm = PlannerParameters(**kw)
    res = plan_scenario(sc, prm)
    out = Path(args.out) if args.out else Path("results/planner") / tag
    out.mkdir(parents=True, exist_ok=True)
    summary = {"scenario": sc.name, "grasps_per_hand": sc.grasps_per_hand, "duration_s": sc.duration,
               "success": res.success, "reason": res.reason, "total_time_s": res.total_time_s,
               "solve_time_s": res.solve_time_s, "iterations": res.iterations, "attempts": res.attempts,
               "command": "python -m baselines.plan " + " ".join(argv if argv is not None else sys.argv[1:])}
    if res.plan is not None and res.success:
        viol = res.plan.violations()
        summary.update({"max_constraint_violation": max(viol.values()), "violations": viol,
                        "eq9_cost_dense": res.plan.eq9_cost(), "grasp_schedule": res.plan.grasp_schedule(),
                        "durations_s": [float(x) for x in res.plan.durations_s]})
        res.plan.save(out / "plan")
        if not args.no_figures:
            from baselines.planner.figures import save_figures
            summary["figures"] = [str(p) for p in save_figures(res.plan, out)]
    (out / "summary.json").write_text(json.dumps(summary, indent=1, default=float))
    print(f"{tag}: success={res.success} solve={res.solve_time_s:.2f}s iterations={res.iterations} "
          f"total={res.total_time_s:.2f}s" + (f" max_violation={summary['max_constraint_violation']:.2e}" if res.success else f" reason={res.reason}"))
    if res.success:
        for h, rows in summary["grasp_schedule"].items():
            print(f"  {h}: " + ", ".join(f"[{r['t_start_s']:.2f}-{r['t_end_s']:.2f}s {r['kind']} {r['graspable_id']} x={r['point_W'][0]:.3f}]" for r in rows))
    print(f"  wrote {out}/")
    return 0 if res.success else 1


if __name__ == "__main__":
    sys.exit(main())
