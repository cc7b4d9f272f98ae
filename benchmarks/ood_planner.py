"""Plan every task of the ``ood`` suite (eva_gym/suites/ood/*.yaml) and print a markdown table.

    python -m benchmarks.ood_planner [--expert] [STEM_OR_PATH ...] > results/family/ood_planner.md
    python -m benchmarks.ood_planner --expert --hand-yaw > results/family/ood_hand_yaw.md

One ``baselines.planner.solve.plan_scenario`` per task, one after the other, with the default
:class:`~baselines.planner.parameters.PlannerParameters`. Per task: success, the IPOPT solve
time summed over the solved candidates (wall, s), the whole ``plan_scenario`` time (candidate
search, NLP build and dense check included), the IPOPT iterations summed over the candidates,
the candidates solved, and the reason of a failure. ``--expert`` also executes each plan
(:func:`baselines.expert.rollout.rollout` on ``EvaHandrail-v0`` with the task, StartKick, seed 1000) and
adds whether it reached the goal (:func:`baselines.expert.rollout.reached`: 3 cm, 0.05 rad, no slip, no
failure), the final errors and the failure class. ``--hand-yaw``: the hand-yaw expert instead
(planned with ``baselines.expert.rollout.planner_parameters(hand_yaw=True)``, run with
``hand_yaw=True``: the planned yaw commanded in single support). Progress goes to stderr.

Not part of ``python -m benchmarks`` (it defines no ``run``): a full pass takes minutes.
"""
from __future__ import annotations

import argparse
import platform
import sys
import time
from importlib import resources
from pathlib import Path

from baselines.planner.solve import plan_scenario
from eva_gym.scenario import load_scenario

COMMAND = "python -m benchmarks.ood_planner --expert > results/family/ood_planner.md"


def ood_files() -> list[Path]:
    return sorted(Path(str(resources.files("eva_gym.suites") / "ood")).glob("*.yaml"))


def _select(args: list[str]) -> list[Path]:
    files = ood_files()
    if not args:
        return files
    by_stem = {f.stem: f for f in files}
    out = []
    for a in args:
        p = Path(a)
        if p.suffix in (".yaml", ".yml") and p.exists():
            out.append(p)
        elif a in by_stem:
            out.append(by_stem[a])
        else:
            raise SystemExit(f"ood_planner: {a!r} is neither an ood task stem nor a YAML file")
    return out


def plan_all(files, progress=sys.stderr, expert: bool = False, hand_yaw: bool = False) -> list[dict]:
    """One row per file (see the module docstring)."""
    from baselines.expert.rollout import planner_parameters

    rows = []
    for f in files:
        sc = load_scenario(f)
        res = plan_scenario(sc, planner_parameters(hand_yaw))
        row = {"task": sc.name, "N": sc.grasps_per_hand, "T": sc.duration, "rails": len(sc.handrails),
               "success": res.success, "solve_time_s": res.solve_time_s, "total_time_s": res.total_time_s,
               "iterations": res.iterations, "candidates": len(res.attempts), "reason": res.reason}
        if expert and res.success:
            from baselines.expert.perturb import StartKick
            from baselines.expert.rollout import rollout

            m = rollout("EvaHandrail-v0", seed=1000, scenario=sc, plan=res.plan, wrappers=(StartKick,),
                        env_kwargs={"hand_yaw": hand_yaw}, paper_controllers=False).metrics
            row.update({"reached": m["reached"], "final_error_m": m["final_error_m"],
                        "final_yaw_error_rad": m["final_yaw_error_rad"],
                        "failure_class": None if m["reached"] else m["failure_class"]})
        rows.append(row)
        if progress is not None:
            print(f"{sc.name}: {'ok' if res.success else 'FAILED'} in {res.total_time_s:.1f} s "
                  f"({res.iterations} it){'' if res.success else ': ' + res.reason[:300]}", file=progress, flush=True)
    return rows


def _cell(s: str, limit: int = 400) -> str:
    s = " ".join(str(s).split()).replace("|", "\\|")
    return s if len(s) <= limit else s[:limit - 3] + "..."


def table(rows: list[dict]) -> str:
    ex = any("reached" in r for r in rows)
    head = ("| task | N | T (s) | rails | success | IPOPT solve (s) | plan_scenario total (s) | iterations "
            "| candidates | reason (failures) |" + (" expert reached | final error (m, rad) | failure class |" if ex else "")
            + "\n|---|---|---|---|---|---|---|---|---|---|" + ("---|---|---|" if ex else ""))

    def expert_cells(r):
        if not ex:
            return ""
        if "reached" not in r:
            return " - | - | plan_failed |"
        return (f" {'yes' if r['reached'] else '**no**'} | {r['final_error_m']:.3f}, {r['final_yaw_error_rad']:.3f} "
                f"| {r['failure_class'] or ''} |")

    body = [f"| {r['task']} | {r['N']} | {r['T']:.0f} | {r['rails']} | {'yes' if r['success'] else '**no**'} "
            f"| {r['solve_time_s']:.1f} | {r['total_time_s']:.1f} | {r['iterations']} | {r['candidates']} "
            f"| {_cell(r['reason'])} |" + expert_cells(r) for r in rows]
    ok = sum(r["success"] for r in rows)
    tail = [f"Solved {ok} of {len(rows)}."]
    if ex:
        tail.append(f"The expert reached the goal on {sum(bool(r.get('reached')) for r in rows)} of {len(rows)}.")
    return "\n".join([head, *body, "", *tail])


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m benchmarks.ood_planner", description=__doc__.splitlines()[0])
    p.add_argument("tasks", nargs="*", help="ood task stems or YAML paths (default: every ood task)")
    p.add_argument("--expert", action="store_true", help="also execute each plan with the expert")
    p.add_argument("--hand-yaw", action="store_true",
                   help="the hand-yaw expert's planner settings and, with --expert, the hand-yaw expert")
    args = p.parse_args(argv)
    files = _select(args.tasks)
    t0 = time.perf_counter()
    rows = plan_all(files, expert=args.expert, hand_yaw=args.hand_yaw)
    wall = time.perf_counter() - t0
    print("# Planner on the ood suite\n")
    cmd = COMMAND if args.expert else COMMAND.replace(" --expert", "")
    if args.hand_yaw:
        cmd = cmd.replace(" >", " --hand-yaw >").replace("ood_planner.md", "ood_hand_yaw.md")
    print(f"Made by `{cmd}`" + (f" (tasks: {' '.join(args.tasks)})" if args.tasks else "") +
          f" on {time.strftime('%Y-%m-%d')}, Python {platform.python_version()}, {platform.machine()}; "
          + ("planner_parameters(hand_yaw=True) and the hand-yaw expert" if args.hand_yaw else "default PlannerParameters")
          + f", one task at a time, {wall:.0f} s in all. Times are wall-clock on a "
          "shared 2-core machine (other jobs running): compare them with care.\n")
    print("Tasks: `eva_gym/suites/ood/*.yaml` (each file's `description` says what is out of the generator's "
          "distribution). IPOPT solve = summed over the candidates solved; iterations likewise.\n")
    print(table(rows))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
