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
that solved), expert_episode_wall_s, and (full) expert_success_rate_paper_controllers: the same
seeds with the paper's controllers as the env's tracker (baselines.rollout.paper_tracker).
Starts are perturbed with baselines.perturb.StartKick (random torso twist within 1 cm/s, 0.01 rad/s).
quick: 5 seeds, no push study; full: 20 seeds (1000..1019, not used for tuning) and the push study.
"""
from __future__ import annotations

import time

import numpy as np

from baselines.perturb import StartKick, TorsoPush
from baselines.rollout import ENV_SCENARIO, expert_params, rollout


SEED0 = 1000
"""Benchmark seeds start here: the expert's settings were chosen on seeds 0..9, these are held out."""


def _rate(env_id, seeds, wrappers, planner_replan=False, paper_controllers=False, **kw):
    sc = ENV_SCENARIO[env_id]
    ms = [rollout(env_id, s, wrappers=wrappers, params=expert_params(sc, paper_controllers, **kw),
                  planner_replan=planner_replan, paper_controllers=paper_controllers).metrics
          for s in seeds]
    return ms, float(np.mean([m["success"] for m in ms]))


def run(quick: bool) -> dict:
    seeds = range(SEED0, SEED0 + (5 if quick else 20))
    out = {k: {} for k in ("expert_success_rate", "expert_final_error_m", "expert_final_yaw_error_rad",
                           "expert_max_grasp_point_error_m", "expert_slip_free_rate", "expert_episode_wall_s",
                           "expert_contact_impulse_Ns")}
    if not quick:
        out["expert_push_success_rate_replan"] = {}
        out["expert_push_success_rate_planner"] = {}
        out["expert_planner_replan_success_rate"] = {}
        out["expert_push_success_rate_noreplan"] = {}
        out["expert_success_rate_paper_controllers"] = {}
    for env_id, sc in ENV_SCENARIO.items():
        t0 = time.perf_counter()
        ms, rate = _rate(env_id, seeds, (StartKick,))
        out["expert_episode_wall_s"][sc] = (time.perf_counter() - t0) / len(ms)
        out["expert_success_rate"][sc] = rate
        out["expert_final_error_m"][sc] = float(np.median([m["final_error_m"] for m in ms]))
        out["expert_final_yaw_error_rad"][sc] = float(np.median([m["final_yaw_error_rad"] for m in ms]))
        out["expert_max_grasp_point_error_m"][sc] = float(np.nanmedian([m["max_grasp_point_error_m"] for m in ms]))
        out["expert_slip_free_rate"][sc] = float(np.mean([m["slips"] == 0 for m in ms]))
        out["expert_contact_impulse_Ns"][sc] = float(np.max([m["contact_impulse_Ns"] for m in ms]))
        if not quick:
            _, out["expert_push_success_rate_replan"][sc] = _rate(env_id, seeds, (StartKick, TorsoPush))
            ms_p, out["expert_push_success_rate_planner"][sc] = _rate(env_id, seeds, (StartKick, TorsoPush),
                                                                      planner_replan=True)
            tries = [r["success"] for m in ms_p for r in m["planner_replans"] if r["iterations"] > 0]
            out["expert_planner_replan_success_rate"][sc] = float(np.mean(tries)) if tries else float("nan")
            _, out["expert_push_success_rate_noreplan"][sc] = _rate(env_id, seeds, (StartKick, TorsoPush), replan=False)
            _, out["expert_success_rate_paper_controllers"][sc] = _rate(env_id, seeds, (StartKick,), paper_controllers=True)
    return out


if __name__ == "__main__":
    import json
    import sys
    print(json.dumps(run("--full" not in sys.argv), indent=1))
