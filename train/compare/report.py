"""The comparison's report: the grasp-timeline and torso-path figures, the summary and per-seed
tables, the headline and the definitions, from :func:`train.compare.job.evaluate_task`'s results.
"""
from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from eva_gym.scenario import HANDS

AGENT_NAMES = {"bc": "BC", "sac": "SAC", "ppo": "PPO", "ppo_bc": "PPO+BC"}
"""How the report's text, tables and figures name each agent (metrics rows keep the --algos key)."""


def shown(policy: str) -> str:
    """A policy's name in the report: the agent's (AGENT_NAMES), else the key (plan, expert)."""
    return AGENT_NAMES.get(policy, policy)


BUDGET_NOTE = {"small": "BC on DART demonstrations made in the run (train/hyperparams/bc.yml); SAC and PPO, when "
                        "asked for, at 8,000 and 40,000 env steps: a smoke test of their pipeline, not agents that crawl",
               "full": "each algorithm's `n_timesteps` in train/hyperparams, the benchmark budgets, chosen as "
                       "about equal training wall time per algorithm (the comment in sac.yml)"}
"""What each budget means, for the report's setup (--timesteps overrides show in the command and the steps)."""
POLICY_COLORS = {"plan": "k", "expert": "tab:blue", "bc": "tab:red", "sac": "tab:orange", "ppo": "tab:green",
                 "ppo_bc": "tab:purple"}
SUMMARY_COLS = [("env success", "success", "rate"), ("at goal at end", "at_goal", "rate"),
                ("time to goal (s)", "time_to_goal_s", ".2f"), ("final error (mm)", "final_position_error_mm", ".1f"),
                ("final yaw error (rad)", "final_yaw_error_rad", ".3f"), ("grasps L/R", ("grasps_left", "grasps_right"), ".1f"),
                ("matched grasp dist (mm)", "grasp_point_distance_mm", ".1f"), ("unmatched grasps", "unmatched_grasps", ".1f"),
                ("IoU L/R", ("iou_left", "iou_right"), ".2f"), ("Eq. 9 force (N^2 s)", "eq9_force_N2s", ".4g"),
                ("Eq. 9 velocity (m^2/s)", "eq9_velocity_m2ps", ".4g"), ("peak force (N)", "peak_contact_force_N", ".0f"),
                ("effort ((N m)^2 s)", "effort_Nm2s", ".4g"),
                ("double / single support (s)", ("double_support_s", "single_support_s"), ".2f")]


# ---------------------------------------------------------------------- figures
def _rail_colors(n: int):
    import matplotlib.pyplot as plt

    cmap = plt.get_cmap("tab10")
    return [cmap(i % 10) for i in range(n)]


def draw_timelines(env_id: str, res: dict, seed: int, policies: list[str], out: Path) -> Path:
    """The paper's grasp bands: one row per hand per policy, coloured by rail, on one seed."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    plan = res["plan"]
    colors = _rail_colors(len(plan.scenario.handrails))
    rows = [(p, h) for p in policies for h in HANDS]
    fig, ax = plt.subplots(figsize=(9, 0.42 * len(rows) + 1.2))
    T = plan.duration_s
    for i, (p, h) in enumerate(rows):
        seq = res["seqs"]["plan"] if p == "plan" else res["seqs"][(p, seed)]
        y = len(rows) - 1 - i
        for iv in seq.intervals[h]:
            c = "0.6" if iv.graspable < 0 else colors[iv.graspable]
            ax.broken_barh([(iv.t_start_s, iv.duration_s)], (y - 0.38, 0.76), facecolors=c,
                           edgecolors="k" if iv.end == "slip" else "none", hatch="//" if iv.end == "slip" else None)
            if iv.duration_s > 0.35:
                ax.text(iv.t_start_s + iv.duration_s / 2, y, f"r{iv.graspable} s={iv.s_m:.2f}", ha="center",
                        va="center", fontsize=6)
        if seq.duration_s < T - 1e-6:
            ax.plot([seq.duration_s] * 2, [y - 0.45, y + 0.45], "r-", lw=1.5)
    ax.set_yticks(range(len(rows)), [f"{shown(p)} {h}" for p, h in reversed(rows)])
    ax.set(xlim=(0, T), xlabel="t (s)", title=f"{env_id}: held intervals per hand (colour = rail, "
           f"label = rail and arc length s in m; red tick = episode end), seed {seed}")
    ax.title.set_fontsize(9)
    fig.tight_layout()
    path = out / f"timelines_{env_id}.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plan_torso_path(plan, rate_hz: float = 100.0) -> np.ndarray:
    """The plan's torso origin (world, m; n x 3) sampled at ``rate_hz``: o = r - R(rpy) c, the
    system CoM r less the CoM's offset c in the torso frame (``robot.com_offset_B``)."""
    from baselines.planner.trajectory import rot_matrices

    S = plan.sample_rate(rate_hz)
    return S["r"] - np.einsum("nij,j->ni", rot_matrices(S["rpy"]), plan.robot.com_offset_B)


def draw_paths(env_id: str, res: dict, seeds: list[int], policies: list[str], out: Path) -> Path:
    """Torso origin paths from above (world x, y), with the rails and each policy's grasp points."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    plan = res["plan"]
    sc = plan.scenario
    fig, ax = plt.subplots(figsize=(7.5, 5.5))
    for i, rail in enumerate(sc.handrails):
        a, b = rail.endpoints_W(sc.surface)
        ax.plot([a[0], b[0]], [a[1], b[1]], "-", color="0.75", lw=6, solid_capstyle="round", zorder=0)
        ax.text(a[0], a[1] + 0.03, f"rail {i}", fontsize=7, color="0.4")
    o = plan_torso_path(plan)
    marks = {"left": "^", "right": "v"}
    for p in policies:
        c = POLICY_COLORS.get(p, "tab:purple")
        if p == "plan":
            ax.plot(o[:, 0], o[:, 1], "-", color=c, lw=2, label="plan (torso origin)")
            pts = [(h, iv.point_W) for h in HANDS for iv in res["seqs"]["plan"].intervals[h]]
        else:
            pts = []
            for k, s in enumerate(seeds):
                xy = res["paths"][(p, s)]
                ax.plot(xy[:, 0], xy[:, 1], "-", color=c, lw=1, alpha=0.8, label=shown(p) if k == 0 else None)
                pts += [(h, iv.point_W) for h in HANDS for iv in res["seqs"][(p, s)].intervals[h]]
        for h, q in pts:
            ax.plot(q[0], q[1], marks[h], color=c, ms=7 if p == "plan" else 5, mfc="none" if p == "plan" else c,
                    alpha=1.0 if p == "plan" else 0.6)
    g = plan.robot.torso_position_W(sc.goal, sc.surface)
    st = plan.robot.torso_position_W(sc.start, sc.surface)
    ax.plot(*st[:2], "ks", ms=8, mfc="none", label="start")
    ax.plot(*g[:2], "k*", ms=12, label="goal")
    ax.plot([], [], "k^", mfc="none", label="left grasp point")
    ax.plot([], [], "kv", mfc="none", label="right grasp point")
    ax.set(xlabel="x (m, world)", ylabel="y (m, world)", title=f"{env_id}: torso paths from above, seeds {seeds}")
    ax.set_aspect("equal", adjustable="datalim")
    ax.legend(fontsize=7, loc="best")
    fig.tight_layout()
    path = out / f"paths_{env_id}.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


# ---------------------------------------------------------------------- tables and report
def _mean(rows: list[dict], key: str) -> float:
    v = [float(r[key]) for r in rows if r.get(key) is not None and np.isfinite(float(r[key]))]
    return float(np.mean(v)) if v else np.nan


def _fmt(x: float, f: str) -> str:
    return "n/a" if x is None or not np.isfinite(x) else format(x, f)


def summary_table(rows: list[dict], policies: list[str]) -> list[str]:
    head = "| policy | " + " | ".join(c[0] for c in SUMMARY_COLS) + " |"
    lines = [head, "|" + "---|" * (len(SUMMARY_COLS) + 1)]
    for p in policies:
        mine = [r for r in rows if r["policy"] == p]
        cells = []
        for _, key, f in SUMMARY_COLS:
            if f == "rate":
                cells.append(f"{sum(bool(r[key]) for r in mine)}/{len(mine)}")
            elif isinstance(key, tuple):
                cells.append(" / ".join(_fmt(_mean(mine, k), f) for k in key))
            else:
                cells.append(_fmt(_mean(mine, key), f))
        lines.append(f"| {shown(p)} | " + " | ".join(cells) + " |")
    return lines


def per_seed_table(rows: list[dict]) -> list[str]:
    cols = [("success", None), ("failure", None), ("episode_time_s", ".2f"), ("final_position_error_mm", ".1f"),
            ("final_yaw_error_rad", ".3f"), ("grasps_left", "d"), ("grasps_right", "d"), ("grasp_point_distance_mm", ".1f"), ("unmatched_grasps", "d"),
            ("iou_left", ".2f"), ("iou_right", ".2f"), ("eq9_force_N2s", ".4g"), ("eq9_velocity_m2ps", ".4g"),
            ("peak_contact_force_N", ".0f"), ("effort_Nm2s", ".4g"), ("double_support_s", ".2f"), ("none_support_s", ".2f")]
    lines = ["| policy | seed | " + " | ".join(c for c, _ in cols) + " |", "|" + "---|" * (len(cols) + 2)]
    for r in rows:
        cells = []
        for c, f in cols:
            v = r.get(c)
            cells.append(str(v) if f is None else _fmt(float(v), f) if f != "d" else str(int(v)))
        lines.append(f"| {shown(r['policy'])} | {r['seed']} | " + " | ".join(cells) + " |")
    return lines


def budget_text(agent: dict) -> str:
    """An agent's training budget in words: env steps, or bc's demonstrations."""
    if "demo_episodes" in agent:
        return (f"{agent['demo_episodes']:,} DART demonstrations made in the run ({agent['labels']:,} labelled steps; "
                f"the noisy expert's env success in {agent['demo_success']} of them)")
    return f"{agent['steps']:,} env steps"


def headline(results: dict, algos: list[str]) -> list[str]:
    """Three sentences from the run's numbers (means over seeds)."""
    out = []
    parts1, parts2, parts3 = [], [], []
    for env_id, res in results.items():
        rows = res["rows"]
        by = {p: [r for r in rows if r["policy"] == p] for p in ["plan", "expert", *algos]}
        n = len(by["expert"])
        succ = lambda p, k="success": sum(bool(r[k]) for r in by[p])  # noqa: E731
        fails = lambda p: sorted({r["failure"] for r in by[p] if r["failure"]})  # noqa: E731
        res_of = lambda p: (f"{succ(p, 'at_goal')}/{n} ({succ(p)}/{n}; {_fmt(_mean(by[p], 'final_position_error_mm'), '.0f')} mm"  # noqa: E731
                            + (f"; failures: {', '.join(fails(p))}" if fails(p) else "") + ")")
        steps = ", ".join(f"{shown(a)} {budget_text(res['facts']['agents'][a])}" for a in algos)
        parts1.append(f"on {env_id} the executed expert ended within 3 cm and 0.05 rad of the goal on {res_of('expert')}, "
                      + ", ".join(f"{shown(a)} on {res_of(a)}" for a in algos) + f" after {steps}")
        iou = lambda p: 0.5 * (_mean(by[p], "iou_left") + _mean(by[p], "iou_right"))  # noqa: E731
        g = lambda p: _mean(by[p], "grasps_left") + _mean(by[p], "grasps_right")  # noqa: E731
        parts2.append(f"on {env_id} the plan makes {g('plan'):.0f} new grasps (both hands); the expert "
                      f"{g('expert'):.1f} with timeline IoU {_fmt(iou('expert'), '.2f')} against the plan, "
                      + ", ".join(f"{shown(a)} {g(a):.1f} (IoU {_fmt(iou(a), '.2f')})" for a in algos))
        ratio = lambda p: _mean(by[p], "eq9_force_N2s") / _mean(by["plan"], "eq9_force_N2s")  # noqa: E731
        parts3.append(f"on {env_id} the executed expert's Eq. 9 force term is {_fmt(ratio('expert'), '.3g')}x the plan's "
                      f"(peak rail force {_fmt(_mean(by['expert'], 'peak_contact_force_N'), '.0f')} N against "
                      f"{_fmt(_mean(by['plan'], 'peak_contact_force_N'), '.0f')} N planned), the agents' "
                      + ", ".join(f"{shown(a)} {_fmt(ratio(a), '.2g')}x" for a in algos))
    out.append("Success (at goal at end, then in brackets env success, which also asks for rest, and the mean final "
               "error): " + "; ".join(parts1) + ".")
    out.append("Grasp sequences: " + "; ".join(parts2) + ".")
    out.append("Forces (rollout forces include the squeeze between two held hands, which the plan's do not): "
               + "; ".join(parts3) + ".")
    return out


DEFINITIONS = """\
- **env success**: the env terminated on its own success (torso within 3 cm and 0.05 rad of the goal,
  slower than 0.05 m/s and 0.1 rad/s, a hand latched). **at goal at end**: within 3 cm and 0.05 rad
  when the episode ended (no speed condition). For the plan both come from its solver status and its
  boundary condition at T. **time to goal**: the time of the env's success (mean over the seeds that
  succeeded; the plan's T by construction).
- **final error**: torso position error at the episode's end (env), or the planned CoM's distance to the
  goal CoM at T (plan). **final yaw error**: |yaw - goal yaw|.
- **grasps L/R**: latches made during the episode per hand (the start grasps are not counted).
- **matched grasp dist**: mean distance between the k-th new grasp point of a hand and the plan's k-th
  (grasps due before the shorter of the two horizons); **unmatched grasps**: how many grasps one side
  has that the other lacks.
- **IoU L/R**: per hand |held(policy) and held(plan)| / |held(policy) or held(plan)| over [0, min(episode
  end, T)].
- **Eq. 9 force / velocity**: the two terms of the paper's Eq. 9 with the scenario's sigma weights,
  sum over hands of the integral of sigma_f . f^2 (N^2 s; f the rail's force on the hand from the latch's
  weld, world axes) and the integral of sigma_v . v^2 (m^2/s; v the system CoM velocity). Rollouts
  sample once per env step (50 Hz), the plan at 1 kHz; the rollout's force includes the internal
  (squeeze) force between two held hands, which Eq. 9's planned forces do not have.
- **double / single support**: time with both hands held / exactly one; `none_support_s` (per seed):
  neither (free flight).
- **peak force**: max over time and hands of |f|. **effort**: integral of the sum of the 14 arm
  actuator torques squared (data.actuator_force at each env step's end); the plan has no joint torques.
"""


def write_report(out: Path, results: dict, seeds: list[int], algos: list[str], budget: str, command: str,
                 wall_s: float, kick: dict) -> Path:
    """``out/report.md``; ``kick``: the StartKick of every evaluated episode (v_mps, w_radps)."""
    policies = ["plan", "expert", *algos]
    L = ["# Learned and planned grasp sequences", "",
         f"Made by `{command}` in {wall_s:.0f} s on {os.cpu_count()} CPU cores. Every number below is this run's "
         "(`metrics.json`, `metrics.csv`).", "", "## Setup", "",
         f"- Budget `{budget}` ({BUDGET_NOTE[budget]}); evaluation reset seeds {seeds}; every episode starts with "
         f"`baselines.expert.perturb.StartKick(v_mps={kick['v_mps']}, w_radps={kick['w_radps']})`; deterministic actions.",
         "- Plan: the paper's optimizer (`baselines.planner`); expert: `baselines.expert.PlanExpert` with "
         "`baselines.expert.rollout.expert_params` (`DEFAULT_EXPERT`, the same on every task)."]
    for env_id, res in results.items():
        f = res["facts"]
        L.append(f"- {env_id} (scenario `{f['scenario']}`): plan "
                 "solved in this run"
                 f" ({f['plan_wall_s']:.1f} s).")
        for a, ag in f["agents"].items():
            L.append(f"  - {shown(a)}: {budget_text(ag)}, train seed {ag['seed']}, `{ag['run']}` "
                     + "(" + (f"behaviour-cloned on `{ag['demos']}` first; " if ag.get("demos") else "")
                     + f"{'reused' if ag['reused'] else 'trained in this run'}; training wall time {ag['train_wall_time_s']:.0f} s).")
    L += ["", "## Headline", "", *headline(results, algos), "", "## Summary (means over seeds)", ""]
    for env_id, res in results.items():
        L += [f"### {env_id}", "", *summary_table(res["rows"], policies), ""]
    L += ["## Per seed", ""]
    for env_id, res in results.items():
        L += [f"### {env_id}", "", *per_seed_table([r for r in res["rows"] if r["policy"] != "plan" or r["seed"] == seeds[0]]), ""]
    L += ["## Grasp timelines", "",
          f"The paper's bands, one row per hand per policy, seed {seeds[0]} (colour = rail; hatched = ended in a slip).", ""]
    for env_id in results:
        L += [f"![grasp timelines {env_id}](timelines_{env_id}.png)", ""]
    L += ["## Torso paths", "", "From above, all seeds; rails grey; grasp points as triangles (left up, right down; "
          "the plan's hollow).", ""]
    for env_id in results:
        L += [f"![torso paths {env_id}](paths_{env_id}.png)", ""]
    L += ["## Definitions", "", DEFINITIONS]
    path = out / "report.md"
    path.write_text("\n".join(L))
    return path
