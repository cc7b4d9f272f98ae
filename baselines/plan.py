"""CLI: plan a scenario with the phase-based NLP planner and write the plan, a summary and figures.

    python -m baselines.plan SCENARIO [--out DIR] [--overwrite] [--grasps N] [--hessian exact|limited-memory]
                             [--max-cpu-time S] [--linear-solver NAME] [--hsllib PATH] [--no-figures] [--quiet]

SCENARIO is a built-in name (along_rail, consistency, multi_rail, surface, ...) or a YAML path.
Writes DIR/plan.npz, DIR/plan.json, DIR/summary.json and DIR/*.png (default DIR:
results/planner/<scenario>[_N<n>]); a DIR holding an earlier output is refused unless
``--overwrite``, and is replaced only once the new one is complete. A bad argument or scenario is
refused in one line (exit status 2) before anything is built. Exit status 0 on success, 1 when no
plan was found (DIR/summary.json says why). A progress bar counts the candidates' builds and
solves on a terminal (``--quiet``: none).

summary.json, besides the run's facts (success, reason, times, iterations, attempts, command):

- ``status``: one of
  an IPOPT return status name (``Solve_Succeeded``, ``Solved_To_Acceptable_Level``,
  ``Infeasible_Problem_Detected``, ``Maximum_CpuTime_Exceeded``, ``Maximum_Iterations_Exceeded``,
  ``Restoration_Failed``, ``Invalid_Option``, ...): of the solve that produced the plan, or, when
  no plan was found, of the last attempted solve;
  ``"dense_check_failed"``: no plan, and the last solve converged but its plan failed the dense check;
  ``"solver_error"``: no plan, and IPOPT raised in the last attempt;
  ``"refused"``: no plan, and the task was refused before any NLP was solved (``reason`` says why).
- ``n_variables``, ``n_constraints``: the NLP's sizes (of the last attempted NLP when no plan
  was found; null when none was).
- ``final_position_error_m``, ``final_yaw_error_rad``: the returned polynomials' torso origin and
  yaw at T against the goal (:meth:`baselines.planner.trajectory.Plan.final_errors`); null when no plan.
- ``grasps``: per hand, the list of its grasps in order, each {``t_start_s``, ``t_end_s``,
  ``graspable_id`` (rail index in the scenario's handrails, -1 for the surface), ``point_W``
  (m, world)}; null when no plan.
"""
from __future__ import annotations

import json
import sys
from contextlib import contextmanager
from pathlib import Path

from baselines.planner.parameters import LINEAR_SOLVERS, PlannerParameterError, PlannerParameters
from baselines.planner.solve import plan_scenario
from eva_gym import cli
from eva_gym.scenario import load_scenario

PROG = "python -m baselines.plan"


def parse_args(argv=None):
    ap = cli.ArgumentParser(prog=PROG, description=__doc__.splitlines()[0])
    ap.add_argument("scenario", help="a built-in name or a YAML path")
    ap.add_argument("--out", default=None, help="output folder (default results/planner/<scenario>)")
    ap.add_argument("--overwrite", action="store_true", help="replace an earlier output in --out")
    ap.add_argument("--grasps", type=cli.integer(1), default=None, help="override grasps_per_hand (N >= 1)")
    ap.add_argument("--hessian", default=None, choices=("exact", "limited-memory"))
    ap.add_argument("--max-cpu-time", type=cli.number(0, lo_open=True), default=None,
                    help="IPOPT max_cpu_time per solve, s (> 0)")
    ap.add_argument("--linear-solver", default=None, choices=LINEAR_SOLVERS,
                    help="IPOPT's KKT solver (default mumps; the ma* HSL solvers need an HSL library)")
    ap.add_argument("--hsllib", default=None, help="file name or path of the HSL library for --linear-solver ma*")
    ap.add_argument("--no-figures", action="store_true")
    ap.add_argument("--quiet", action="store_true", help="no progress bar")
    return ap.parse_args(argv)


@contextmanager
def planner_progress(quiet: bool = False):
    """A progress bar over the planner's candidate builds and solves (two steps per candidate):
    yields the ``progress`` callback of :func:`baselines.planner.solve.plan_scenario`."""
    bar = cli.progress(total=None, desc="plan", unit="step", quiet=quiet)
    tried = [0]

    def report(stage: str, k: int, n: int) -> None:
        if bar.total != 2 * n:
            bar.reset(total=2 * n)
        tried[0] = k + 1
        if stage == "done":
            bar.update()
        else:
            if stage == "solve":
                bar.update()
            bar.set_postfix_str(f"candidate {k + 1}: {'building' if stage == 'build' else 'solving'}")

    try:
        yield report
        bar.total = bar.n  # the planner stops at the first success: that was all of it
        bar.set_postfix_str(f"{tried[0]} candidate{'s' if tried[0] != 1 else ''} tried")
    finally:
        bar.close()


def result_status(res) -> str:
    """summary.json's ``status`` of a :class:`baselines.planner.solve.PlanResult` (the values
    are listed in this module's docstring)."""
    if res.success and res.plan is not None:
        return str(res.plan.status["solver_status"])
    if not res.attempts:
        return "refused"
    last = str(res.attempts[-1]["status"])
    if " but dense check failed" in last:
        return "dense_check_failed"
    if last.startswith("solver error"):
        return "solver_error"
    return last.split()[0] if last.split() else "unknown"


def result_facts(res) -> dict:
    """summary.json's ``status``, ``n_variables``, ``n_constraints``, ``final_position_error_m``,
    ``final_yaw_error_rad`` and ``grasps`` of a PlanResult (null where there is none)."""
    src = res.plan.status if res.success and res.plan is not None else (res.attempts[-1] if res.attempts else {})
    out = {"status": result_status(res),
           "n_variables": src.get("n_variables"), "n_constraints": src.get("n_constraints"),
           "final_position_error_m": None, "final_yaw_error_rad": None, "grasps": None}
    if res.success and res.plan is not None:
        out.update(res.plan.final_errors())
        out["grasps"] = {h: [{k: row[k] for k in ("t_start_s", "t_end_s", "graspable_id", "point_W")} for row in rows]
                         for h, rows in res.plan.grasp_schedule().items()}
    return out


@cli.command(PROG, user_errors=(PlannerParameterError,))
def main(argv=None) -> int:
    """Parse arguments, plan, write outputs; returns the exit status."""
    args = parse_args(argv)
    sc = load_scenario(args.scenario)
    tag = sc.name
    if args.grasps is not None:
        sc = sc.replace(grasps_per_hand=args.grasps)
        tag = f"{sc.name}_N{args.grasps}"
    kw = {}
    if args.hessian:
        kw["hessian"] = args.hessian
    if args.max_cpu_time is not None:
        kw["max_cpu_time_s"] = args.max_cpu_time
    if args.linear_solver:
        kw["linear_solver"] = args.linear_solver
    if args.hsllib:
        kw["hsllib"] = args.hsllib
    prm = PlannerParameters(**kw)
    out = Path(args.out) if args.out else Path("results/planner") / tag
    cli.refuse_existing(out, args.overwrite)
    with planner_progress(args.quiet) as report:
        res = plan_scenario(sc, prm, progress=report)
    summary = {"scenario": sc.name, "grasps_per_hand": sc.grasps_per_hand, "duration_s": sc.duration,
               "success": res.success, "reason": res.reason, "total_time_s": res.total_time_s,
               "solve_time_s": res.solve_time_s, "iterations": res.iterations, "attempts": res.attempts,
               "command": f"{PROG} " + " ".join(argv if argv is not None else sys.argv[1:])}
    summary.update(result_facts(res))
    with cli.atomic_dir(out, args.overwrite) as tmp:
        if res.plan is not None and res.success:
            viol = res.plan.violations()
            summary.update({"max_constraint_violation": max(viol.values()), "violations": viol,
                            "eq9_cost_dense": res.plan.eq9_cost(), "grasp_schedule": res.plan.grasp_schedule(),
                            "durations_s": [float(x) for x in res.plan.durations_s]})
            res.plan.save(tmp / "plan")
            if not args.no_figures:
                from baselines.planner.figures import save_figures
                summary["figures"] = [str(out / p.name) for p in save_figures(res.plan, tmp)]
        (tmp / "summary.json").write_text(json.dumps(summary, indent=1, default=float))
    print(f"{tag}: success={res.success} solve={res.solve_time_s:.2f}s iterations={res.iterations} "
          f"total={res.total_time_s:.2f}s" + (f" max_violation={summary['max_constraint_violation']:.2e}" if res.success else f" reason={res.reason}"))
    if res.success:
        for h, rows in summary["grasp_schedule"].items():
            print(f"  {h}: " + ", ".join(f"[{r['t_start_s']:.2f}-{r['t_end_s']:.2f}s {r['kind']} {r['graspable_id']} x={r['point_W'][0]:.3f}]" for r in rows))
    print(f"  wrote {out}/")
    return 0 if res.success else 1


if __name__ == "__main__":
    sys.exit(main())
