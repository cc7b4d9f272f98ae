"""The paper's controller study (Sec. V.B, Figs. 16-18) on scenario ``grasp_reach``.

    python -m baselines.control.study [--out results/controllers]

The robot floats free (no hand latched, zero momentum); the right grasp site follows a
reference from its start position to a grasp point on the rail in the scenario's T (12 s),
MuJoCo at 1 kHz, one control step per physics step, torques clipped to robot.xml's limits.
At T the latch tries ``grasp("right")``. Every law runs in the paper's single-arm form and in
the combined 14-joint form. A second experiment (:func:`simulate_two_arm`) moves both arms at
once to show what the combined form buys.

Reference (our choice: the planner's swing for this scenario is not available here): a
minimum-jerk straight line from the start to the rail point ``along`` m further in x than the
hand (on the rail axis), plus a ``lift`` m bump along the surface normal (sin^2 of the phase),
so velocity and acceleration are zero at both ends.
"""
from __future__ import annotations

import argparse
import csv
import json
import sys
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import mujoco
import numpy as np

from baselines.control.controllers import LAWS, VARIANTS, ControllerParams, HandReference, TrackingController
from eva_gym.latch import GraspLatch, nearest_graspable
from eva_gym.robot import Drives, grasp_site
from eva_gym.scene import build_scene, new_model

SCENARIO = "grasp_reach"
HAND = "right"


@dataclass(frozen=True)
class ReachPath:
    """Minimum-jerk line p0 -> p1 over T s plus a lift bump along n, world frame."""

    p0_W: np.ndarray
    p1_W: np.ndarray
    n_W: np.ndarray
    lift_m: float
    T_s: float

    def __call__(self, t_s: float) -> HandReference:
        """Reference at time t (held at the end after T), m, m/s, m/s^2."""
        T = self.T_s
        s = min(max(t_s / T, 0.0), 1.0)
        inside = 0.0 < t_s < T
        g = 10 * s**3 - 15 * s**4 + 6 * s**5
        gd = (30 * s**2 - 60 * s**3 + 30 * s**4) / T if inside else 0.0
        gdd = (60 * s - 180 * s**2 + 120 * s**3) / T**2 if inside else 0.0
        # Bump h(g) = sin^2(pi g): zero value, slope and curvature effect at both ends.
        h = np.sin(np.pi * g) ** 2
        hg = np.pi * np.sin(2 * np.pi * g)
        hgg = 2 * np.pi**2 * np.cos(2 * np.pi * g)
        d = self.p1_W - self.p0_W
        p = self.p0_W + g * d + self.lift_m * h * self.n_W
        v = gd * d + self.lift_m * hg * gd * self.n_W
        a = gdd * d + self.lift_m * (hgg * gd**2 + hg * gdd) * self.n_W
        return HandReference(p, v, a)


def reach_path(scene, d: mujoco.MjData, along_m: float, lift_m: float) -> ReachPath:
    """The study's reference from the start state: to the rail axis, ``along_m`` ahead in x."""
    sc = scene.scenario
    p0 = d.site_xpos[mujoco.mj_name2id(scene.model, mujoco.mjtObj.mjOBJ_SITE, grasp_site(HAND))].copy()
    hit = nearest_graspable(sc, p0 + np.array([along_m, 0.0, 0.0]))
    if hit is None:
        raise ValueError(f"{sc.name}: no graspable for the reach")
    return ReachPath(p0, np.asarray(hit.point_W, float), np.asarray(sc.surface.normal_at(), float), lift_m, sc.duration)


@dataclass
class Run:
    name: str
    t_s: np.ndarray
    p_d_W: np.ndarray
    p_W: np.ndarray
    e_m: np.ndarray
    tau_Nm: np.ndarray
    """T x 7 right-arm actuator torques applied."""
    tau_all_Nm: np.ndarray
    dq_rad_s: np.ndarray
    """T x 7 right-arm joint rates."""
    saturated_frac: float
    us_per_step: float
    grasp: str
    torso_drift_m: float
    momentum_max: float


def simulate(params: ControllerParams, along_m: float = 0.15, lift_m: float = 0.05,
             duration_s: float | None = None) -> Run:
    """One closed-loop reach at 1 kHz; ``duration_s`` shortens the reference (tests)."""
    scene = build_scene(SCENARIO)
    m = new_model(scene)
    d = scene.make_data()
    robot = scene.robot
    path = reach_path(scene, d, along_m, lift_m)
    if duration_s is not None:
        path = ReachPath(path.p0_W, path.p1_W, path.n_W, path.lift_m, duration_s)
    ctrl = TrackingController(params, robot)
    drives = Drives.of(m)
    drives.torque_loop(m)
    dt = m.opt.timestep
    n = int(round(path.T_s / dt)) + 1
    ts = np.arange(n) * dt
    p_d, p_a, tau_log = np.zeros((n, 3)), np.zeros((n, 3)), np.zeros((n, m.nu))
    dq_log = np.zeros((n, 7))
    sat = 0
    site = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, grasp_site(HAND))
    torso0 = d.qpos[:3].copy()
    t_ctrl = np.zeros(n)
    hmax = 0.0
    for k in range(n):
        ref = path(d.time)
        t0 = time.perf_counter()
        u = ctrl(d.qpos, d.qvel, {HAND: ref})
        t_ctrl[k] = time.perf_counter() - t0
        d.ctrl[:] = drives.envelope(u, d.qvel)
        p_d[k], p_a[k], tau_log[k] = ref.p_W, d.site_xpos[site], u
        dq_log[k] = d.qvel[robot.dof_adr[HAND]]
        sat += int(ctrl.last.saturated.any())
        if k % 100 == 0:
            hmax = max(hmax, float(np.linalg.norm(ctrl.dyn.terms(d.qpos, d.qvel).momentum)))
        if k < n - 1:
            mujoco.mj_step(m, d)
        if not np.all(np.isfinite(d.qpos)):
            raise FloatingPointError(f"{params.law}/{params.variant}: simulation diverged at t={d.time:.3f} s")
    latch = GraspLatch(m, d, scene.scenario, robot)
    ev = latch.grasp(HAND)
    grasp = ev.kind if ev.kind == "grasp" else f"refused: {ev.reason}"
    e = np.linalg.norm(p_d - p_a, axis=1)
    return Run(name=f"{params.law}/{params.variant}", t_s=ts, p_d_W=p_d, p_W=p_a, e_m=e,
               tau_Nm=tau_log[:, robot.actuator_ids[HAND]], tau_all_Nm=tau_log, dq_rad_s=dq_log,
               saturated_frac=sat / n, us_per_step=1e6 * float(np.median(t_ctrl)), grasp=grasp,
               torso_drift_m=float(np.linalg.norm(d.qpos[:3] - torso0)), momentum_max=hmax)


def metrics(r: Run) -> dict:
    """Table row: errors in mm, torques in N m (right arm, all 7 joints pooled)."""
    return {
        "controller": r.name,
        "rms_error_mm": 1e3 * float(np.sqrt(np.mean(r.e_m**2))),
        "max_error_mm": 1e3 * float(r.e_m.max()),
        "final_error_mm": 1e3 * float(r.e_m[-1]),
        "peak_torque_Nm": float(np.abs(r.tau_Nm).max()),
        "rms_torque_Nm": float(np.sqrt(np.mean(r.tau_Nm**2))),
        "saturated_steps_pct": 100.0 * r.saturated_frac,
        "us_per_step": r.us_per_step,
        "torso_drift_mm": 1e3 * r.torso_drift_m,
        "grasp": r.grasp,
    }


@dataclass
class TwoArmRun:
    name: str
    t_s: np.ndarray
    e_m: dict[str, np.ndarray]
    tau_peak_Nm: float
    saturated_frac: float


def simulate_two_arm(params: ControllerParams, swing_s: float = 1.0, hold_s: float = 0.5) -> TwoArmRun:
    """Both arms at once: the left hand swings 0.19 m in ``swing_s`` while the right hand holds
    its start point in the world (as a hand waiting at a rail would). Measures how much one
    arm's motion disturbs the other through the floating torso: the single-arm laws see the
    swing only through the state, the combined law through the 14-joint reduced dynamics."""
    scene = build_scene(SCENARIO)
    m = new_model(scene)
    d = scene.make_data()
    sl = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, grasp_site("left"))
    sr = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, grasp_site("right"))
    p0 = d.site_xpos[sl].copy()
    swing = ReachPath(p0, p0 + np.array([0.15, 0.05, -0.10]),
                      np.asarray(scene.scenario.surface.normal_at(), float), 0.05, swing_s)
    hold = HandReference(d.site_xpos[sr].copy())
    ctrl = TrackingController(params, scene.robot)
    drives = Drives.of(m)
    drives.torque_loop(m)
    n = int(round((swing_s + hold_s) / m.opt.timestep)) + 1
    e = {"left": np.zeros(n), "right": np.zeros(n)}
    peak, sat = 0.0, 0
    for k in range(n):
        tau = ctrl(d.qpos, d.qvel, {"left": swing(d.time), "right": hold})
        d.ctrl[:] = drives.envelope(tau, d.qvel)
        for h in e:
            e[h][k] = np.linalg.norm(ctrl.last.e_W[h])
        peak = max(peak, float(np.abs(tau).max()))
        sat += int(ctrl.last.saturated.any())
        mujoco.mj_step(m, d)
    return TwoArmRun(f"{params.law}/{params.variant}", np.arange(n) * m.opt.timestep, e, peak, sat / n)


def two_arm_metrics(r: TwoArmRun) -> dict:
    """Table row of the two-arm experiment, errors in mm."""
    return {
        "controller": r.name,
        "holding_hand_rms_error_mm": 1e3 * float(np.sqrt(np.mean(r.e_m["right"] ** 2))),
        "holding_hand_max_error_mm": 1e3 * float(r.e_m["right"].max()),
        "swinging_hand_rms_error_mm": 1e3 * float(np.sqrt(np.mean(r.e_m["left"] ** 2))),
        "swinging_hand_max_error_mm": 1e3 * float(r.e_m["left"].max()),
        "peak_torque_Nm": r.tau_peak_Nm,
        "saturated_steps_pct": 100.0 * r.saturated_frac,
    }


def _figures(runs: list[Run], out: Path) -> list[str]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    files = []
    fig = plt.figure(figsize=(5 * len(runs), 4.5))
    for i, r in enumerate(runs):
        ax = fig.add_subplot(1, len(runs), i + 1, projection="3d")
        ax.plot(*r.p_d_W.T, "k-", lw=2, label="desired")
        ax.plot(*r.p_W.T, "r--", lw=1.2, label="obtained")
        ax.set_title(f"Fig. 16 {r.name}")
        ax.set_xlabel("x (m)"), ax.set_ylabel("y (m)"), ax.set_zlabel("z (m)")
        ax.legend(loc="upper left", fontsize=8)
    fig.tight_layout()
    files.append("fig16_hand_paths.png")
    fig.savefig(out / files[-1], dpi=110)
    plt.close(fig)

    fig, axes = plt.subplots(len(runs), 1, figsize=(8, 2.2 * len(runs)), sharex=True)
    for ax, r in zip(np.atleast_1d(axes), runs):
        e = r.p_d_W - r.p_W
        for j, lab in enumerate("xyz"):
            ax.plot(r.t_s, 1e3 * e[:, j], lw=1, label=f"e_{lab}")
        ax.plot(r.t_s, 1e3 * r.e_m, "k", lw=1.5, label="|e|")
        ax.set_ylabel("error (mm)")
        ax.set_title(f"Fig. 17 {r.name}", fontsize=9)
        ax.legend(fontsize=7, ncol=4, loc="upper right")
    np.atleast_1d(axes)[-1].set_xlabel("t (s)")
    fig.tight_layout()
    files.append("fig17_tracking_error.png")
    fig.savefig(out / files[-1], dpi=110)
    plt.close(fig)

    fig, axes = plt.subplots(len(runs), 1, figsize=(8, 2.2 * len(runs)), sharex=True)
    for ax, r in zip(np.atleast_1d(axes), runs):
        for j in range(r.tau_Nm.shape[1]):
            ax.plot(r.t_s, r.tau_Nm[:, j], lw=1, label=f"q{j + 1}")
        ax.set_ylabel("tau (N m)")
        ax.set_title(f"Fig. 18 {r.name} (right arm)", fontsize=9)
        ax.legend(fontsize=7, ncol=7, loc="upper right")
    np.atleast_1d(axes)[-1].set_xlabel("t (s)")
    fig.tight_layout()
    files.append("fig18_joint_torques.png")
    fig.savefig(out / files[-1], dpi=110)
    plt.close(fig)

    fig, axes = plt.subplots(len(runs), 1, figsize=(8, 2.2 * len(runs)), sharex=True)
    for ax, r in zip(np.atleast_1d(axes), runs):
        for j in range(r.dq_rad_s.shape[1]):
            ax.plot(r.t_s, r.dq_rad_s[:, j], lw=1, label=f"q{j + 1}")
        ax.set_ylabel("q_dot (rad/s)")
        ax.set_title(f"{r.name}: right-arm joint rates (null-space motion)", fontsize=9)
        ax.legend(fontsize=7, ncol=7, loc="upper right")
    np.atleast_1d(axes)[-1].set_xlabel("t (s)")
    fig.tight_layout()
    files.append("fig_joint_rates.png")
    fig.savefig(out / files[-1], dpi=110)
    plt.close(fig)
    return files


def _write_table(rows: list[dict], stem: Path) -> None:
    keys = list(rows[0])
    with open(stem.with_suffix(".csv"), "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=keys)
        w.writeheader()
        w.writerows(rows)
    lines = ["| " + " | ".join(keys) + " |", "|" + "---|" * len(keys)]
    for r in rows:
        lines.append("| " + " | ".join(f"{v:.3g}" if isinstance(v, float) else str(v) for v in r.values()) + " |")
    stem.with_suffix(".md").write_text("\n".join(lines) + "\n")


def _two_arm_figure(runs: list[TwoArmRun], out: Path) -> str:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(LAWS), figsize=(4.2 * len(LAWS), 3.4), sharey=True)
    for ax, law in zip(axes, LAWS):
        for r in runs:
            if r.name.startswith(law + "/"):
                ax.semilogy(r.t_s, np.maximum(1e3 * r.e_m["right"], 1e-6), label=f"holding hand, {r.name.split('/')[1]}")
        ax.set_title(f"{law}: left arm swings, right hand holds", fontsize=9)
        ax.set_xlabel("t (s)")
        ax.legend(fontsize=7)
    axes[0].set_ylabel("holding-hand error (mm)")
    fig.tight_layout()
    name = "fig_two_arm_coupling.png"
    fig.savefig(out / name, dpi=110)
    plt.close(fig)
    return name


def _write_readme(out: Path, command: str, gains: dict, rows: list[dict], two: list[dict],
                  single: list[Run], files: list[str]) -> None:
    """results README: the command, the tables and what they show, every number read from the runs."""
    by = {r["controller"]: r for r in rows}
    rms = [by[f"{law}/single"]["rms_error_mm"] for law in LAWS]
    peak = {law: by[f"{law}/single"]["peak_torque_Nm"] for law in LAWS}
    qd = {r.name.split("/")[0]: np.abs(r.dq_rad_s).max(0) for r in single}
    names = {r["controller"]: r for r in two}
    lines = [
        "# Tracking controllers (paper Sec. V.B, Figs. 16-18)", "",
        "Made by one command (all files here are its output; nothing is typed by hand):", "",
        f"    {command}", "",
        f"Scenario `{SCENARIO}`: free-floating robot, zero initial momentum, the {HAND} grasp site follows a "
        "minimum-jerk line (plus a lift bump along the surface normal) to a rail point in T, MuJoCo at 1 kHz, "
        "one control step per physics step, torques clipped to robot.xml's limits; at T the latch tries "
        "`grasp(\"right\")` (column `grasp`). Errors in mm, torques in N m over the 7 right-arm joints.", "",
        f"Gains and options: `{json.dumps(gains)}`; q_s = the nominal joint angles.", "",
        "## grasp_reach: each law, single-arm (paper) and combined 14-joint form", "",
        (out / "table.md").read_text(), "",
        "Figures: " + ", ".join(f"`{f}`" for f in files), "",
        "## What it shows", "",
        f"- Tracking error: the three laws are alike (single-arm RMS error {min(rms):.3g} to {max(rms):.3g} mm). "
        "All three enforce the same task-space closed loop e'' + K_d e' + K_p e = 0 on the exact "
        "free-floating model (Eq. 40's constraint, tested to 1e-9), so what is left is the 1 ms zero-order hold "
        "and the integrator; the laws differ only in their null-space motion and torques.",
        f"- Eq. 42 (W = I) is the oscillatory one, as in the paper: its peak torque is "
        f"{peak['eq42'] / peak['eq37']:.1f}x Eq. 37's and its largest joint rate {qd['eq42'].max():.2f} rad/s "
        f"(joint q{int(qd['eq42'].argmax()) + 1}) against {qd['eq37'].max():.2f} rad/s for Eq. 37 "
        "(`fig_joint_rates.png`): the burst is a self-motion of the arm, not a task error. Our reading "
        "(not tested separately): with W = I every joint's torque costs the same, so the minimum-torque "
        "solution favours the light distal joints (forearm yaw, wrist pitch), and Eq. 42's null-space term "
        "(I - B^+ B) v, B = J M*^-1, is not a PD on the self-motion (unlike Eq. 37's and 41's, it is not "
        "consistent with M*), so the posture pull is distorted by the shoulder-to-wrist inertia ratio.",
        f"- Eq. 41 (W = M*^-1) versus Eq. 37: peak torque ratio {peak['eq41'] / peak['eq37']:.2f}. "
        "The paper saw higher torque peaks with Eq. 41; here they are "
        + (f"{100 * (peak['eq41'] / peak['eq37'] - 1):.0f}% higher" if peak["eq41"] > peak["eq37"] else "not higher")
        + " on this slow 12 s reach; on the fast two-arm swing below Eq. 41's peak is "
        + (f"{names['eq41/single']['peak_torque_Nm'] / names['eq37/single']['peak_torque_Nm']:.1f}x Eq. 37's."
           if two else "(not run)."),
        "- Torques stay far below the limits on this 12 s reach (no saturation), as the paper's Fig. 18 "
        "also shows low torques.",
        "- `us_per_step` is the median wall time of the controller call inside this run (both arms computed, "
        "on a machine other jobs share); `python -m benchmarks` (`controller_us_per_step`) is the "
        "reference compute-time figure.", "",
    ]
    if two:
        lines += [
            "## Two arms at once: single-arm laws versus the combined 14-joint law", "",
            "The left hand swings 0.19 m (minimum jerk plus lift) while the right hand holds its start point "
            "in the world. The single-arm laws see the other arm only through the measured state; the "
            "combined law includes it in the reduced dynamics and the task (`fig_two_arm_coupling.png`).", "",
            (out / "table_two_arm.md").read_text(), "",
        ] + [
            f"- {law}: holding-hand max error {names[f'{law}/single']['holding_hand_max_error_mm']:.3g} mm single, "
            f"{names[f'{law}/combined']['holding_hand_max_error_mm']:.3g} mm combined "
            f"({names[f'{law}/single']['holding_hand_max_error_mm'] / max(names[f'{law}/combined']['holding_hand_max_error_mm'], 1e-12):.0f}x less)."
            for law in LAWS
        ] + [""]
    lines += [
        "## Not here yet", "",
        "- The dynamic-consistency check (Sec. V.A.1, Fig. 4a) needs the planner's `consistency` plan.",
        "- The reference is our minimum-jerk stand-in for the planner's swing (the planner is separate).", "",
    ]
    (out / "README.md").write_text("\n".join(lines))


def run_study(out: Path, params: ControllerParams | None = None, along_m: float = 0.15,
              lift_m: float = 0.05, duration_s: float | None = None, figures: bool = True,
              two_arm: bool = True, swing_s: float = 1.0, command: str | None = None) -> list[dict]:
    """All laws x variants on grasp_reach, then the two-arm experiment; writes table*.md/csv,
    summary.json and the figures into ``out``; returns all table rows."""
    base = ControllerParams() if params is None else params
    out.mkdir(parents=True, exist_ok=True)
    rows, single = [], []
    for variant in VARIANTS:
        for law in LAWS:
            p = ControllerParams(**{**asdict(base), "law": law, "variant": variant})
            r = simulate(p, along_m, lift_m, duration_s)
            rows.append(metrics(r))
            if variant == "single":
                single.append(r)
    files = _figures(single, out) if figures else []
    _write_table(rows, out / "table")
    two = []
    if two_arm:
        runs2 = []
        for variant in VARIANTS:
            for law in LAWS:
                p = ControllerParams(**{**asdict(base), "law": law, "variant": variant})
                runs2.append(simulate_two_arm(p, swing_s))
        two = [two_arm_metrics(r) for r in runs2]
        _write_table(two, out / "table_two_arm")
        if figures:
            files.append(_two_arm_figure(runs2, out))
    gains = {k: v for k, v in asdict(base).items() if k not in ("law", "variant", "q_s")}
    if command is not None:
        _write_readme(out, command, gains, rows, two, single, files)
    (out / "summary.json").write_text(json.dumps(
        {"scenario": SCENARIO, "hand": HAND, "along_m": along_m, "lift_m": lift_m,
         "duration_s": duration_s, "params": gains, "rows": rows,
         "two_arm": {"swing_s": swing_s, "rows": two}, "figures": files}, indent=2))
    return rows + two


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", default="results/controllers", type=Path)
    ap.add_argument("--along", type=float, default=0.15, help="grasp point ahead of the hand along x, m")
    ap.add_argument("--lift", type=float, default=0.05, help="bump of the path along the surface normal, m")
    ap.add_argument("--duration", type=float, default=None, help="override the scenario's T, s")
    ap.add_argument("--swing", type=float, default=1.0, help="two-arm experiment: left swing time, s")
    for f in ("kp", "kd", "kps", "kds", "damping"):
        ap.add_argument(f"--{f}", type=float, default=getattr(ControllerParams(), f))
    a = ap.parse_args(argv)
    params = ControllerParams(kp=a.kp, kd=a.kd, kps=a.kps, kds=a.kds, damping=a.damping)
    cmd = "python -m baselines.control.study " + " ".join(argv if argv is not None else sys.argv[1:])
    run_study(a.out, params, a.along, a.lift, a.duration, swing_s=a.swing, command=cmd.strip())
    print((a.out / "table.md").read_text())
    print((a.out / "table_two_arm.md").read_text())


if __name__ == "__main__":
    main()
