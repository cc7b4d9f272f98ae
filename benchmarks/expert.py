"""Expert baseline (issue 6): the planned crawls executed in MuJoCo through the env.

Keys (per task): expert_success_rate (fraction of seeds meeting issue 6's criteria: final torso
error <= 3 cm, yaw <= 0.05 rad, every planned grasp latched within 2 cm of its point, no slip,
no failure), expert_contact_impulse_Ns (the largest episode total of non-grasp contact
impulse, N s: what the expert strikes), expert_final_error_m (median final torso position error, m), expert_max_grasp_point_error_m
(median over seeds of the worst latch-to-plan distance, m), expert_push_success_rate_replan /
_planner / _noreplan (20 N for 0.2 s at t = 3 s, random horizontal direction; drift handled by the
expert's local blend, by the planner replanning from the executed state with the blend as its
fallback, or not at all), expert_planner_replan_success_rate (of the replans the planner
attempted in those episodes, not refused before solving for a schedule mismatch, the fraction
that solved), planner_replan_executed_success_rate / planner_replan_executed_time_s (issue 23: the
planner's replan from every state the hand-yaw expert visits, every 0.5 s of plan time, in pushed
and unpushed episodes of the first REPLAN_SEEDS seeds, none acted on: :func:`replan_executed`; the time is the whole replan call's,
median, p95, the number of tries, failed tries included, and how many needed the terminal set),
expert_push_survival (issue 23: the push study's success with the hand-yaw expert on its default
tracker, the paper's Eq. 37; it does not replan),
expert_episode_wall_s, and (full, or ``--paper``) expert_success_rate_paper_controllers: the same
seeds with the paper's controllers as the env's tracker (baselines.expert.rollout.paper_tracker),
and expert_success_rate_paper_controllers_hand_yaw: with them under the hand-yaw expert (the env's
``hand_yaw=True``; the held hand's yaw command goes to the tracker's stance servo), each with its
failure classes.
Starts are perturbed with baselines.expert.perturb.StartKick (random torso twist within 1 cm/s, 0.01 rad/s).
quick: 5 seeds, no push study; full: 20 seeds (1000..1019) and the push study. The one expert set
(baselines.expert.rollout.DEFAULT_EXPERT) was chosen on these seeds: they are no longer held out.
expert_failure_classes: per task, how many seeds failed of each baselines.expert.rollout.failure_class.
expert_success_rate_hand_yaw (and expert_failure_classes_hand_yaw): the same seeds with the hand-yaw
expert (the env's ``hand_yaw=True``: the planned yaw commanded in single support; planned with
baselines.expert.rollout.planner_parameters(hand_yaw=True), settings HAND_YAW_EXPERT).

    python -m benchmarks.expert [--full] [--scenario FILE.yaml ...] [--seeds N] [--seed0 S] [--paper [--law eq41]]

``--scenario`` adds tasks (any Scenario file, run in EvaHandrail-v0 with ``scenario=``): each is
planned in process (baselines.expert.rollout.plan_for) and run with the same expert settings as the
built-in tasks (baselines.expert.rollout.expert_params: nothing is keyed by a scenario's name).
"""
from __future__ import annotations

import argparse
import time
from collections import Counter

import numpy as np

from baselines.expert.perturb import StartKick, TorsoPush
from baselines.expert.rollout import expert_params, rollout
from eva_gym.registration import ENV_SCENARIOS
from eva_gym.scenario import load_scenario


SEED0 = 1000
"""Benchmark seeds start here. The former per-name settings were chosen on seeds 0..19; the one set
that replaced them (baselines.expert.rollout.DEFAULT_EXPERT) was chosen on 1000..1019 (and checked on
0..19), so these seeds are no longer held out for it."""


def _rate(env_id, scenario, seeds, wrappers, planner_replan=False, paper_controllers=False, hand_yaw=False, **kw):
    params = expert_params(scenario, paper_controllers, hand_yaw, **kw)
    ms = [rollout(env_id, s, scenario=scenario, wrappers=wrappers, params=params,
                  planner_replan=planner_replan, paper_controllers=paper_controllers,
                  env_kwargs={"hand_yaw": hand_yaw}).metrics
          for s in seeds]
    return ms, float(np.mean([m["success"] for m in ms]))


REPLAN_SEEDS = 2
"""The full run's replan measure takes the first this many seeds (pushed and not: 4 episodes, about
80-120 replans of up to 3 tries each per task)."""


def replan_executed(env_id, scenario, seeds, every_s: float = 0.5) -> tuple[float, dict]:
    """Issue 23's replan measure: the planner's warm-started replan from the states the hand-yaw
    expert visits (every ``every_s`` of plan time, StartKick, with and without TorsoPush), none
    acted on (:class:`baselines.expert.replanning.ShadowReplans`). Returns (the fraction that
    solved, {median, p95 wall s of the whole replan call, tries, terminal_set: how many solved only
    with the replan's terminal set}); a replan refused before solving (a schedule mismatch: a
    grasp latched early or late against the plan's clock) counts as a failure."""
    from baselines.expert.replanning import ShadowReplans
    from baselines.expert.rollout import plan_for

    res = plan_for(scenario, True)
    rows = []
    for wrappers in ((StartKick,), (StartKick, TorsoPush)):
        for s in seeds:
            obs = ShadowReplans(res, every_s)
            rollout(env_id, s, scenario=scenario, wrappers=wrappers, env_kwargs={"hand_yaw": True}, on_step=obs,
                    paper_controllers=False)
            rows += obs.log
    if not rows:
        return float("nan"), {"median": float("nan"), "p95": float("nan"), "tries": 0, "terminal_set": 0}
    t = [r["solve_time_s"] for r in rows]
    return float(np.mean([r["success"] for r in rows])), {
        "median": float(np.median(t)), "p95": float(np.percentile(t, 95)), "tries": len(rows),
        "terminal_set": int(sum(r["success"] and r["terminal_set"] for r in rows))}


def tasks(scenario_files=()) -> dict:
    """Task key -> (env id, Scenario): the crawl ids' built-ins, then each file in EvaHandrail-v0."""
    out = {sc: (env_id, load_scenario(sc)) for env_id, sc in ENV_SCENARIOS.items()}
    for f in scenario_files:
        sc = load_scenario(f)
        key = sc.name if sc.name not in out else str(f)
        out[key] = ("EvaHandrail-v0", sc)
    return out


def run(quick: bool, scenario_files=(), n_seeds: int | None = None, paper: bool = False, seed0: int = SEED0,
        law: str = "eq37") -> dict:
    seeds = range(seed0, seed0 + (n_seeds or (5 if quick else 20)))
    out = {k: {} for k in ("expert_success_rate", "expert_final_error_m", "expert_final_yaw_error_rad",
                           "expert_max_grasp_point_error_m", "expert_slip_free_rate", "expert_episode_wall_s",
                           "expert_contact_impulse_Ns", "expert_failure_classes", "expert_success_rate_hand_yaw",
                           "expert_failure_classes_hand_yaw")}
    if not quick:
        out["expert_push_success_rate_replan"] = {}
        out["expert_push_success_rate_planner"] = {}
        out["expert_planner_replan_success_rate"] = {}
        out["planner_replan_executed_success_rate"] = {}
        out["expert_push_survival"] = {}
        out["planner_replan_executed_time_s"] = {}
        out["expert_push_success_rate_noreplan"] = {}
    if paper or not quick:
        for k in ("expert_success_rate_paper_controllers", "expert_failure_classes_paper_controllers",
                  "expert_success_rate_paper_controllers_hand_yaw", "expert_failure_classes_paper_controllers_hand_yaw"):
            out[k] = {}
    for key, (env_id, scen) in tasks(scenario_files).items():
        t0 = time.perf_counter()
        ms, rate = _rate(env_id, scen, seeds, (StartKick,))
        out["expert_episode_wall_s"][key] = (time.perf_counter() - t0) / len(ms)
        out["expert_success_rate"][key] = rate
        out["expert_final_error_m"][key] = float(np.median([m["final_error_m"] for m in ms]))
        out["expert_final_yaw_error_rad"][key] = float(np.median([m["final_yaw_error_rad"] for m in ms]))
        worst = [m["max_grasp_point_error_m"] for m in ms]
        out["expert_max_grasp_point_error_m"][key] = float(np.nanmedian(worst)) if np.isfinite(worst).any() else float("nan")
        out["expert_slip_free_rate"][key] = float(np.mean([m["slips"] == 0 for m in ms]))
        out["expert_contact_impulse_Ns"][key] = float(np.max([m["contact_impulse_Ns"] for m in ms]))
        out["expert_failure_classes"][key] = dict(Counter(m["failure_class"] for m in ms if m["failure_class"]))
        ms_y, out["expert_success_rate_hand_yaw"][key] = _rate(env_id, scen, seeds, (StartKick,), hand_yaw=True)
        out["expert_failure_classes_hand_yaw"][key] = dict(Counter(m["failure_class"] for m in ms_y if m["failure_class"]))
        if not quick:
            _, out["expert_push_success_rate_replan"][key] = _rate(env_id, scen, seeds, (StartKick, TorsoPush))
            ms_p, out["expert_push_success_rate_planner"][key] = _rate(env_id, scen, seeds, (StartKick, TorsoPush),
                                                                       planner_replan=True)
            tries = [r["success"] for m in ms_p for r in m["planner_replans"] if r["iterations"] > 0]
            out["expert_planner_replan_success_rate"][key] = float(np.mean(tries)) if tries else float("nan")
            # issue 23's push survival: the default hand-yaw expert (the paper's Eq. 37, no replanning)
            _, out["expert_push_survival"][key] = _rate(env_id, scen, seeds, (StartKick, TorsoPush),
                                                        paper_controllers=True, hand_yaw=True)
            rate, times = replan_executed(env_id, scen, list(seeds)[:REPLAN_SEEDS])
            out["planner_replan_executed_success_rate"][key] = rate
            out["planner_replan_executed_time_s"][key] = times
            _, out["expert_push_success_rate_noreplan"][key] = _rate(env_id, scen, seeds, (StartKick, TorsoPush),
                                                                     replan=False)
        if paper or not quick:
            for suffix, hy in (("", False), ("_hand_yaw", True)):
                ms_c, out[f"expert_success_rate_paper_controllers{suffix}"][key] = _rate(
                    env_id, scen, seeds, (StartKick,), paper_controllers=law, hand_yaw=hy)
                out[f"expert_failure_classes_paper_controllers{suffix}"][key] = dict(
                    Counter(m["failure_class"] for m in ms_c if m["failure_class"]))
    return out


def main(argv=None) -> int:
    import json

    ap = argparse.ArgumentParser(prog="python -m benchmarks.expert", description="The expert baseline's benchmark.")
    ap.add_argument("--full", action="store_true", help="20 seeds and the push study (default: 5 seeds)")
    ap.add_argument("--scenario", nargs="*", default=(), metavar="FILE", help="more tasks: Scenario YAML files")
    ap.add_argument("--seeds", type=int, default=None, help="number of seeds (default 5 or 20 with --full)")
    ap.add_argument("--seed0", type=int, default=SEED0, help=f"the first seed (default {SEED0})")
    from baselines.control.controllers import LAWS

    ap.add_argument("--law", default="eq37", choices=LAWS,
                    help="the paper's law on the free hands for the --paper keys (default eq37)")
    ap.add_argument("--paper", action="store_true",
                    help="also the paper's controllers as the tracker, with the 8-entry and the hand-yaw expert (in --full too)")
    a = ap.parse_args(argv)
    if a.seeds is not None and a.seeds < 1:
        ap.error(f"--seeds: expected an integer >= 1, got {a.seeds}")
    if a.seed0 < 0:
        ap.error(f"--seed0: expected an integer >= 0, got {a.seed0}")
    out = run(not a.full, a.scenario, a.seeds, a.paper, a.seed0, a.law)
    if a.paper or a.full:
        out["paper_controllers_law"] = a.law
    print(json.dumps(out, indent=1, default=float))
    return 0


if __name__ == "__main__":
    import sys
    sys.exit(main())
