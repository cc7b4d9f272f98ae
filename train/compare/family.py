"""The comparison across the task family: plan, expert and trained agents on the tasks of a suite.

    python -m train.compare --suite test|ood|FILE.yaml|DIR [--suite-tasks N] [--agents NAME|RUN ...]
                            [--out DIR] [--overwrite] [--quiet]

Per task ``k`` of the suite (:func:`eva_gym.suites.load_suite`):

- **plan**: the hand-yaw expert's plan of the task (:func:`baselines.expert.rollout.plan_for` with
  ``hand_yaw=True``, solved in this run);
- **expert**: that plan executed by the hand-yaw expert on EvaCrawl-v1's servo tracker
  (:class:`train.dagger.EpisodeExpert`: the expert the family's demonstrations come from);
- **each agent** (``--agents``: run folders or shipped policies, :mod:`train.policies`; default:
  the shipped policies trained on a crawl id) in the env id it was trained on: a crawl id is reset
  with ``options={"scenario": task}``, another id (EvaHandrail-v0's 67-D observation) is made with
  ``scenario=task``.

Every episode starts from ``reset(seed=k)`` with the compare job's start kick
(:class:`baselines.expert.perturb.StartKick`). Metrics per episode are
:func:`train.compare.scoring.rollout_metrics` against the plan (success, final errors, Eq. 9 terms,
grasps per hand, matched grasp points, timeline IoU), plus the task's level and goal distance, the
rails each hand latched (``rails_left`` / ``rails_right``), and where the episode departs from the
plan: ``departure`` lists "another rail" (a rail the plan's hand never takes), "more grasps" and
"fewer grasps" (per hand), empty when it grasps as planned.

Writes ``OUT`` (default ``results/compare/family/<suite>``): ``report.md`` (per level: success,
final error, Eq. 9 cost, grasps per hand, rails, IoU; the departures and whether they still
reached the goal; the command and its wall time), ``metrics.json``, ``metrics.csv``,
``success_vs_distance.png`` (success against the goal distance, per level) and ``paths.png`` (top
views of plan, expert and agents on up to 12 tasks). An earlier report is refused unless
``--overwrite`` and replaced only when the new one is complete.
"""
from __future__ import annotations

import csv
import json
import time
from collections import Counter
from pathlib import Path

import numpy as np

from eva_gym.scenario import HANDS, ScenarioError

FAMILY_FILES = ("report.md", "metrics.json", "metrics.csv", "success_vs_distance.png", "paths.png")
"""What a family comparison writes into its folder."""
FAMILY_OUT = Path("results/compare/family")
"""The default folder of a suite's report: ``FAMILY_OUT / <suite name>``."""
EXPERT_ENV = "EvaCrawl-v1"
"""Where the plan's expert runs: the hand-yaw action space its family demonstrations are made in."""
PATH_TASKS = 12
"""Tasks drawn in ``paths.png``."""


def default_agents() -> list[str]:
    """The shipped policies trained on a crawl id (the family's)."""
    import yaml

    from eva_gym.registration import CRAWL_IDS
    from train.policies import names, path

    return [n for n in names() if yaml.safe_load((path(n) / "config.yml").read_text()).get("env_id") in CRAWL_IDS]


def suite_name(suite: str) -> str:
    from eva_gym.suites import SUITES

    return suite if suite in SUITES else Path(suite).stem


def rails(seq, hand: str, before_s: float = np.inf) -> list[int]:
    """The rails (scenario indices) a hand latched during the episode (before ``before_s``), in order,
    repeats merged."""
    out: list[int] = []
    for iv in seq.new_grasps(hand):
        if iv.t_start_s >= before_s:
            continue
        if not out or out[-1] != iv.graspable:
            out.append(int(iv.graspable))
    return out


def departure(seq, plan_seq, end_s: float) -> list[str]:
    """How a grasp sequence departs from the plan's: another rail, more or fewer grasps (any hand).
    The plan's grasps count up to ``end_s``, the episode's end: a success ends the episode, and a
    latch the plan makes after that time is not one the episode skipped."""
    out = []
    n = seq.n_grasps()
    m = {h: sum(iv.t_start_s < end_s for iv in plan_seq.new_grasps(h)) for h in HANDS}
    if any(set(rails(seq, h)) - set(rails(plan_seq, h)) for h in HANDS):
        out.append("another rail")
    if any(n[h] > m[h] for h in HANDS):
        out.append("more grasps")
    if any(n[h] < m[h] for h in HANDS):
        out.append("fewer grasps")
    return out


def goal_distance_m(sc) -> float:
    """Horizontal distance from the start to the goal torso position, m."""
    return float(np.linalg.norm(sc.goal.xy - sc.start.xy))


class _Agent:
    """A trained agent's policy and the env it runs in (one per agent, reused across tasks)."""

    def __init__(self, name: str):
        from train.policies import resolve_run
        from train.policy_eval import sb3_policy
        from train.run import load_run

        self.name, self.run = name, resolve_run(name)
        model, vecnorm, cfg = load_run(self.run)
        self.env_id, self.env_kwargs = cfg["env_id"], {k: v for k, v in (cfg.get("env_kwargs") or {}).items()
                                                        if k not in ("scenario", "level")}
        act = sb3_policy(model, vecnorm)
        self.policy = lambda obs, info: act(obs)
        self._env = None

    def env(self, scenario):
        """(env, reset options) for a task."""
        from eva_gym.registration import CRAWL_IDS

        if self.env_id in CRAWL_IDS:
            if self._env is None:
                self._env = _kicked(self.env_id, **self.env_kwargs)
            return self._env, {"scenario": scenario}
        if self._env is not None:
            self._env.close()
        self._env = _kicked(self.env_id, scenario=scenario, **self.env_kwargs)
        return self._env, None

    def close(self):
        if self._env is not None:
            self._env.close()


def _kicked(env_id: str, **kw):
    import gymnasium as gym

    import eva_gym  # noqa: F401
    from baselines.expert.perturb import StartKick

    from .job import KICK

    return StartKick(gym.make(env_id, **kw), **KICK)


class _NoPlan(Exception):
    """The expert's env task had no plan."""


def evaluate_task(k: int, task, agents: list[_Agent], expert_env) -> dict:
    """Plan, expert and agents on one task: metric rows, and the paths and sequences for the figures."""
    from baselines.expert.rollout import plan_for, plan_sequence
    from train.dagger import EpisodeExpert

    from .job import _derived
    from .report import plan_torso_path
    from .scoring import plan_metrics, record_episode, rollout_metrics

    sc = task.scenario
    base = {"task": sc.name, "level": task.level, "seed": k, "goal_distance_m": goal_distance_m(sc)}
    t0 = time.perf_counter()
    res = plan_for(sc, hand_yaw=True)
    plan_s = time.perf_counter() - t0
    rows, paths = [], {}
    plan_seq = None
    if res.success:
        plan_seq = plan_sequence(res.plan)
        paths["plan"] = plan_torso_path(res.plan)[:, :2]
        row = _derived(plan_metrics(res.plan))
        rows.append({**base, "policy": "plan", "plan_s": plan_s, **row,
                     "rails_left": rails(plan_seq, "left"), "rails_right": rails(plan_seq, "right"), "departure": []})
    else:
        rows.append({**base, "policy": "plan", "plan_s": plan_s, "success": False, "failure": "plan_failed",
                     "reason": res.reason})

    runs = [("expert", lambda: (expert_env, {"scenario": sc}), None)]
    runs += [(a.name, lambda a=a: a.env(sc), a.policy) for a in agents]
    for name, make_env, policy in runs:
        if name == "expert" and not res.success:
            rows.append({**base, "policy": name, "success": False, "failure": "plan_failed"})
            continue
        try:
            env, options = make_env()
            if name == "expert":
                experts, holder = EpisodeExpert(EXPERT_ENV, env), [None]

                def start():
                    holder[0] = experts.start({})
                    if holder[0] is None:  # the env's task did not plan (it is the suite's, planned above)
                        raise _NoPlan

                rec = record_episode(env, lambda obs, info: holder[0](obs, info), k, options=options, on_reset=start)
            else:
                rec = record_episode(env, policy, k, options=options)
        except ScenarioError as e:  # a task this env cannot start (e.g. a goal no hand can hold)
            rows.append({**base, "policy": name, "success": False, "failure": "refused", "reason": str(e)})
            continue
        except _NoPlan:
            rows.append({**base, "policy": name, "success": False, "failure": "plan_failed"})
            continue
        row = _derived(rollout_metrics(rec, plan_seq))
        seq = rec.episode.sequence
        rows.append({**base, "policy": name, **row, "rails_left": rails(seq, "left"), "rails_right": rails(seq, "right"),
                     "departure": departure(seq, plan_seq, float(rec.t_s[-1])) if plan_seq is not None else None})
        paths[name] = rec.torso_position_W[:, :2]
    return {"rows": rows, "paths": paths, "scenario": sc, "plan": res.plan if res.success else None}


# ---------------------------------------------------------------------- report
def _rate(rows, key="success") -> float:
    v = [bool(r.get(key)) for r in rows]
    return float(np.mean(v)) if v else float("nan")


def _median(rows, key) -> float:
    v = [r[key] for r in rows if r.get(key) is not None and np.isfinite(r[key])]
    return float(np.median(v)) if v else float("nan")


def level_table(rows: list[dict], policies: list[str]) -> list[str]:
    """Per level and policy: success, final error, Eq. 9 cost, grasps per hand, rails, IoU."""
    out = ["| level | policy | tasks | success | median final error (cm) | median Eq. 9 cost | grasps L / R (mean) "
           "| rails L / R (most common) | IoU L / R (mean) |", "|---|---|---|---|---|---|---|---|---|"]
    levels = sorted({r["level"] for r in rows})
    levels += ["all"] if len(levels) > 1 else []
    for lv in levels:
        for p in policies:
            sel = [r for r in rows if r["policy"] == p and (lv == "all" or r["level"] == lv)]
            if not sel:
                continue
            ok = [r for r in sel if "grasps_left" in r]

            def mean(key):
                v = [r[key] for r in ok if r.get(key) is not None and np.isfinite(r[key])]
                return f"{np.mean(v):.2f}" if v else "-"

            def common(key):
                c = Counter(tuple(r[key]) for r in ok if r.get(key) is not None)
                return "-" if not c else str(list(c.most_common(1)[0][0]))

            fe = _median(sel, "final_position_error_m")
            out.append(f"| {lv} | {p} | {len(sel)} | {_rate(sel):.2f} | {100 * fe:.1f} | {_median(sel, 'eq9_total'):.3g} "
                       f"| {mean('grasps_left')} / {mean('grasps_right')} | {common('rails_left')} / {common('rails_right')} "
                       f"| {mean('iou_left')} / {mean('iou_right')} |")
    return out


def departure_table(rows: list[dict], agents: list[str]) -> list[str]:
    """Per agent and kind of departure from the plan: how many episodes, how many still reached the goal."""
    out = ["| policy | as planned (reached) | another rail (reached) | more grasps (reached) | fewer grasps (reached) |",
           "|---|---|---|---|---|"]
    for p in ["expert", *agents]:
        sel = [r for r in rows if r["policy"] == p and r.get("departure") is not None]
        cells = []
        for kind in (None, "another rail", "more grasps", "fewer grasps"):
            hit = [r for r in sel if (kind in r["departure"] if kind else not r["departure"])]
            cells.append(f"{len(hit)} ({sum(bool(r['success']) for r in hit)})")
        out.append(f"| {p} | " + " | ".join(cells) + " |")
    return out


def task_table(rows: list[dict], agents: list[str]) -> list[str]:
    """Per task: level, goal distance, and per executed policy the outcome, final error and departure."""
    pol = ["expert", *agents]
    out = ["| task | level | goal distance (m) | " + " | ".join(pol) + " |", "|---|---|---|" + "---|" * len(pol)]
    for task in dict.fromkeys(r["task"] for r in rows):
        by = {r["policy"]: r for r in rows if r["task"] == task}
        cells = []
        for p in pol:
            r = by.get(p)
            if r is None or "final_position_error_m" not in r:
                cells.append(f"x ({r.get('failure') if r else '-'})")
                continue
            what = "ok" if r["success"] else f"x ({r.get('failure') or 'not reached'})"
            dep = "no plan to compare" if r.get("departure") is None else ", ".join(r["departure"]) or "as planned"
            cells.append(f"{what}, {100 * r['final_position_error_m']:.1f} cm, {dep}")
        first = next(iter(by.values()))
        out.append(f"| {task} | {first['level']} | {first['goal_distance_m']:.2f} | " + " | ".join(cells) + " |")
    return out


def draw_success_vs_distance(rows: list[dict], policies: list[str], out: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    levels = sorted({r["level"] for r in rows})
    d = np.array([r["goal_distance_m"] for r in rows])
    edges = np.unique(np.round(np.quantile(d, np.linspace(0, 1, min(6, len(set(d))) + 1)), 3))
    fig, axes = plt.subplots(1, len(levels), figsize=(4.2 * len(levels), 3.4), squeeze=False, sharey=True)
    for ax, lv in zip(axes[0], levels):
        for p in policies:
            sel = [r for r in rows if r["policy"] == p and r["level"] == lv]
            if not sel:
                continue
            x, y = [], []
            for a, b in zip(edges[:-1], edges[1:]):
                inb = [r for r in sel if a <= r["goal_distance_m"] <= b]
                if inb:
                    x.append(np.mean([r["goal_distance_m"] for r in inb]))
                    y.append(_rate(inb))
            ax.plot(x, y, "o-", label=p)
        ax.set(title=f"level {lv}", xlabel="goal distance (m)", ylim=(-0.05, 1.05))
    axes[0][0].set_ylabel("success")
    axes[0][-1].legend(fontsize=7)
    fig.tight_layout()
    path = out / "success_vs_distance.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def draw_path_grid(results: list[dict], policies: list[str], out: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from eva_gym.robot import robot_info

    rb = robot_info()
    shown = results[:PATH_TASKS]
    cols = min(4, len(shown))
    nrow = -(-len(shown) // cols)
    fig, axes = plt.subplots(nrow, cols, figsize=(3.6 * cols, 3.2 * nrow), squeeze=False)
    colors = dict(zip(policies, ["k", "tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple"]))
    for ax, res in zip(axes.flat, shown):
        sc = res["scenario"]
        for rail in sc.handrails:
            a, b = rail.endpoints_W(sc.surface)
            ax.plot([a[0], b[0]], [a[1], b[1]], "-", color="0.8", lw=4, solid_capstyle="round", zorder=0)
        ok = {r["policy"]: bool(r["success"]) for r in res["rows"]}
        for p in policies:
            if p in res["paths"]:
                xy = res["paths"][p]
                ax.plot(xy[:, 0], xy[:, 1], "--" if p == "plan" else "-", color=colors[p], lw=1.5 if p == "plan" else 1,
                        label=f"{p} {'ok' if ok.get(p) else 'x'}")
        st, g = rb.torso_position_W(sc.start, sc.surface), rb.torso_position_W(sc.goal, sc.surface)
        ax.plot(*st[:2], "ks", ms=6, mfc="none")
        ax.plot(*g[:2], "k*", ms=9)
        ax.set_title(sc.name, fontsize=7)
        ax.set_aspect("equal", adjustable="datalim")
        ax.tick_params(labelsize=6)
        ax.legend(fontsize=5, loc="best")
    for ax in list(axes.flat)[len(shown):]:
        ax.axis("off")
    fig.suptitle("torso paths from above (x, y in m): plan dashed; ok = reached the goal", fontsize=9)
    fig.tight_layout()
    path = out / "paths.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def write_report(out: Path, suite: str, rows: list[dict], agents: list[str], command: str, wall_s: float) -> Path:
    policies = ["plan", "expert", *agents]
    from .job import KICK

    lines = [f"# The family comparison on `{suite}`", "",
             f"Made by `{command}` in {wall_s:.0f} s ({len({r['task'] for r in rows})} tasks; every episode from "
             f"`reset(seed=k)` of task k with the start kick {KICK}). Plan: the hand-yaw expert's plan; expert: that "
             "plan executed (EvaCrawl-v1, servo tracker); agents: " + (", ".join(f"`{a}`" for a in agents) or "none") + ".",
             "", "Success is the env's (3 cm, 0.05 rad, at rest, no failure); the plan's row is the solve's success. "
             "Eq. 9 cost: its force and velocity terms with the task's weights; executed forces include the squeeze "
             "between two held hands, which the plan's do not (train.compare.scoring).", "",
             "## Per level", "", *level_table(rows, policies), "",
             "## Where the grasp sequence departs from the plan", "",
             "Episodes per kind of departure (a rail the plan's hand never takes; more or fewer latches than "
             "planned, any hand), and in brackets how many of them still reached the goal.", "",
             *departure_table(rows, agents), "",
             "## Failures", ""]
    for p in policies[1:]:
        c = Counter(r.get("failure") or "not reached" for r in rows if r["policy"] == p and not r["success"])
        lines.append(f"- {p}: " + (", ".join(f"{k} {v}" for k, v in c.most_common()) or "none"))
    lines += ["", "![success against goal distance](success_vs_distance.png)", "", "![paths](paths.png)", "",
              "## Per task", "", "Outcome (ok, or x and the failure), final error and departure from the plan.", "",
              *task_table(rows, agents), ""]
    path = out / "report.md"
    path.write_text("\n".join(lines))
    return path


def run_family(suite: str, n: int | None, agents: list[str], out: Path, overwrite: bool, command: str,
               quiet: bool = False) -> Path:
    """The family comparison into ``out`` (see the module docstring); returns the report's path."""
    from eva_gym import cli
    from eva_gym.suites import load_suite

    from .job import _jsonable

    tasks = load_suite(suite, n)  # a bad suite is refused before any agent loads
    loaded = [_Agent(a) for a in agents]
    expert_env = _kicked(EXPERT_ENV)
    t0 = time.perf_counter()
    results = []
    try:
        with cli.atomic_dir(out, overwrite, owned=FAMILY_FILES) as tmp, \
                cli.progress(total=len(tasks), desc=f"compare {suite_name(suite)}", unit="task", quiet=quiet) as bar:
            for k, task in enumerate(tasks):
                res = evaluate_task(k, task, loaded, expert_env)
                results.append(res)
                reached = {}
                for r in (r for x in results for r in x["rows"] if r["policy"] != "plan"):
                    reached[r["policy"]] = reached.get(r["policy"], 0) + bool(r["success"])
                bar.set_postfix_str(" ".join(f"{p} {v}/{k + 1}" for p, v in reached.items()), refresh=False)
                bar.update()
            wall = time.perf_counter() - t0
            rows = [r for res in results for r in res["rows"]]
            names = [a.name for a in loaded]
            (tmp / "metrics.json").write_text(json.dumps(_jsonable(
                {"command": command, "wall_time_s": wall, "suite": str(suite), "agents": names,
                 "runs": {a.name: str(a.run) for a in loaded}, "rows": rows}), indent=1))
            keys = list(dict.fromkeys(k for r in rows for k in r))
            with open(tmp / "metrics.csv", "w", newline="") as f:
                w = csv.DictWriter(f, fieldnames=keys)
                w.writeheader()
                w.writerows(rows)
            draw_success_vs_distance(rows, ["expert", *names], tmp)
            draw_path_grid(results, ["plan", "expert", *names], tmp)
            write_report(tmp, suite_name(suite), rows, names, command, wall)
    finally:
        expert_env.close()
        for a in loaded:
            a.close()
    return out / "report.md"
