"""Figures and videos of the expert's crawls: ``python -m baselines.expert.report [--no-video]``.

Writes results/expert/<scenario>/{torso.png, wrenches.png, grasps.png, push.png, crawl.mp4|gif, metrics.json,
push.json}:
executed vs planned torso path, hand wrenches from the rails vs the planned f_i, the grasp
timeline (planned bands above, executed below), a video (camera ``track``, every 2nd env step).
"""
from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

import numpy as np

from eva_gym.registration import ENV_SCENARIOS
from eva_gym.scenario import HANDS

from .rollout import rollout, solved_plan

RESULTS = Path(__file__).resolve().parents[2] / "results"
"""Where the report writes (an output folder: nothing reads it as an input)."""


def figures(env_id: str, video: bool = True) -> dict:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    sc = ENV_SCENARIOS[env_id]
    out = RESULTS / "expert" / sc
    out.mkdir(parents=True, exist_ok=True)
    plan = solved_plan(sc)
    res = rollout(env_id, seed=0, plan=plan, render=video)
    L = {k: np.asarray(v) for k, v in res.log.items()}
    t = L["t"]
    S = plan.sample(t)
    from eva_gym.robot import robot_info, rpy_to_matrix
    c = robot_info().com_offset_B
    o_plan = S["r"] - np.einsum("nij,j->ni", np.stack([rpy_to_matrix(x) for x in S["rpy"]]), c)

    fig, ax = plt.subplots(2, 2, figsize=(11, 7))
    for k, lab in enumerate("xyz"):
        a = ax.flat[k]
        a.plot(t, o_plan[:, k], "k--", label="planned (torso origin)")
        a.plot(t, L["o_des_W"][:, k], "b:", label="expert reference")
        a.plot(t, L["o_W"][:, k], "r", label="executed")
        a.set_ylabel(f"torso {lab} (m)")
    a = ax.flat[3]
    for k, lab in enumerate(("roll", "pitch", "yaw")):
        a.plot(t, S["rpy"][:, k], "--", label=f"planned {lab}")
        a.plot(t, L["rpy"][:, k], label=f"executed {lab}")
    a.set_ylabel("rad")
    for a in ax.flat:
        a.set_xlabel("t (s)")
    ax.flat[0].legend(fontsize=7)
    ax.flat[3].legend(fontsize=7, ncol=2)
    fig.suptitle(f"{env_id}: executed vs planned torso")
    fig.tight_layout()
    fig.savefig(out / "torso.png", dpi=110)
    plt.close(fig)

    fig, ax = plt.subplots(2, 1, figsize=(11, 6), sharex=True)
    W = L["wrench_W"]
    for i, h in enumerate(HANDS):
        for k, lab in enumerate("xyz"):
            ax[i].plot(t, S[f"f_{h}"][:, k], "--", color=f"C{k}", label=f"planned f_{lab}")
            ax[i].plot(t, W[:, i, k], color=f"C{k}", alpha=0.7, label=f"rail on hand f_{lab}")
        ax[i].set_ylabel(f"{h} force (N)")
    ax[0].legend(fontsize=7, ncol=2)
    ax[1].set_xlabel("t (s)")
    fig.suptitle("hand wrench from the rail (latch readout, world) vs planned contact force")
    fig.tight_layout()
    fig.savefig(out / "wrenches.png", dpi=110)
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(11, 2.8))
    for i, h in enumerate(HANDS):
        for r in plan.grasp_schedule()[h]:
            ax.broken_barh([(r["t_start_s"], r["t_end_s"] - r["t_start_s"])], (2 * i + 1.05, 0.8), color="C0")
        lat = L["latched"][:, i]
        edges = np.flatnonzero(np.diff(np.r_[0, lat.astype(int), 0]))
        for s0, s1 in zip(edges[::2], edges[1::2]):
            ax.broken_barh([(t[s0], t[min(s1, len(t) - 1)] - t[s0])], (2 * i + 0.1, 0.8), color="C3")
    ax.set_yticks([0.5, 1.45, 2.5, 3.45])
    ax.set_yticklabels(["left executed", "left planned", "right executed", "right planned"])
    ax.set_xlabel("t (s)")
    ax.set_title("grasp timeline: planned (blue) and executed latches (red)")
    fig.tight_layout()
    fig.savefig(out / "grasps.png", dpi=110)
    plt.close(fig)

    files = ["torso.png", "wrenches.png", "grasps.png"]
    if video and res.frames:
        import imageio.v2 as imageio
        fps = 25
        try:
            imageio.mimsave(out / "crawl.mp4", res.frames, fps=fps)
            files.append("crawl.mp4")
        except Exception:  # no ffmpeg plugin: a gif at lower resolution
            imageio.mimsave(out / "crawl.gif", [f[::2, ::2] for f in res.frames], duration=1.0 / fps)
            files.append("crawl.gif")
    m = dict(res.metrics)
    m["figures"] = files
    m["command"] = "python -m baselines.expert.report"
    (out / "metrics.json").write_text(json.dumps(m, indent=1, default=float))
    return m


def push_figure(env_id: str, seed: int = 1000) -> dict:
    """Torso path under a 20 N, 0.2 s push at t = 3 s, with and without replanning (push.png)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from .perturb import StartKick, TorsoPush
    from .rollout import expert_params

    sc = ENV_SCENARIOS[env_id]
    out = RESULTS / "expert" / sc
    fig, ax = plt.subplots(1, 3, figsize=(13, 3.6))
    summary = {}
    for replan, col in ((True, "C2"), (False, "C3")):
        res = rollout(env_id, seed, wrappers=(StartKick, TorsoPush), params=expert_params(sc, replan=replan))
        L = {k: np.asarray(v) for k, v in res.log.items()}
        lab = f"replan={replan}: success={res.metrics['success']}, slips={res.metrics['slips']}"
        for k in range(2):
            ax[k].plot(L["t"], L["o_W"][:, k], color=col, label=lab)
        ax[2].plot(L["t"], L["rpy"][:, 2], color=col, label=lab)
        summary[f"replan_{replan}"] = {k: res.metrics[k] for k in ("success", "final_error_m", "final_yaw_error_rad",
                                                                    "slips", "missed_grasps", "n_replans")}
    plan = solved_plan(sc)
    S = plan.sample_rate(50.0)
    for k, name in enumerate(("torso x (m)", "torso y (m)")):
        ax[k].plot(S["t"], S["r"][:, k], "k--", label="plan (CoM)")
        ax[k].set_ylabel(name)
    ax[2].plot(S["t"], S["rpy"][:, 2], "k--", label="plan")
    ax[2].set_ylabel("yaw (rad)")
    for a in ax:
        a.axvspan(3.0, 3.2, color="0.85")
        a.set_xlabel("t (s)")
    ax[2].legend(fontsize=7)
    fig.suptitle(f"{env_id}, seed {seed}: 20 N push for 0.2 s at t = 3 s (grey), with and without replanning")
    fig.tight_layout()
    fig.savefig(out / "push.png", dpi=110)
    plt.close(fig)
    (out / "push.json").write_text(json.dumps(summary, indent=1, default=float))
    return summary


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m baselines.expert.report")
    ap.add_argument("--no-video", action="store_true")
    a = ap.parse_args(argv)
    os.environ.setdefault("MUJOCO_GL", "egl")
    for env_id in ENV_SCENARIOS:
        m = figures(env_id, video=not a.no_video)
        print(env_id, {k: m[k] for k in ("success", "final_error_m", "final_yaw_error_rad", "max_grasp_point_error_m", "slips")})
        print(env_id, "push", push_figure(env_id))
    return 0


if __name__ == "__main__":
    sys.exit(main())
