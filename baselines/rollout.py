"""Run the expert through an env episode and score it against the plan (executed vs planned).

    from baselines.rollout import load_plan, rollout
    res = rollout("EvaHandrail-v0", seed=0)
    res.metrics  # final_error_m, final_yaw_error_rad, grasp_point_errors_m, slips, success, ...
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import gymnasium as gym
import numpy as np

import eva_gym  # noqa: F401  (registers the env ids)
from eva_gym.scenario import HANDS

from .expert import ExpertParams, PlanExpert

RESULTS = Path(__file__).resolve().parent.parent / "results"
ENV_SCENARIO = {"EvaHandrail-v0": "along_rail", "EvaMultiHandrail-v0": "multi_rail"}
"""The crawl tasks the expert runs and their built-in scenarios (eva_gym/registration.py)."""

POSITION_TOL_M = 0.03
YAW_TOL_RAD = 0.05
GRASP_POINT_TOL_M = 0.02
"""Issue 6's success criteria: final torso error, yaw error, every latch near its planned point."""

EXPERT_TUNING = {"along_rail": {"replan_threshold_m": 0.03, "stance_kp": 0.5, "unload_s": 0.45},
                 "multi_rail": {"replan_threshold_m": 0.05, "stance_kp": 0.2, "grip_governor_fraction": 0.9}}
"""Per task expert settings: gain and threshold chosen on seeds 0..9, unloading and governor on
seeds 0..19 (with StartKick); the benchmark's seeds 1000.. were not used. Success is sensitive to
them (results/expert/README.md)."""


PAPER_TRACKER_EXPERT = {"swing_lead_s": 0.16, "stance_integral_max_m": 0.06, "replan_threshold_m": 0.08,
                        "grip_governor_fraction": 0.9}
"""Expert settings on top of EXPERT_TUNING when the env's tracker is :func:`paper_tracker` (its free
hand lags the servo's: a longer swing lead; its grasps latch a few degrees tilted, which leaves a
steady stance error: a wider integrator and a later replan). Chosen on seed 0 of both tasks."""


def paper_tracker():
    """The paper's controllers as the env's tracker, as the crawl uses them: eq37 (kp 100, kd 20,
    null-space kps 100, kds 20) on free hands, with the servo IK's posture in the null space, and
    the env's joint servo on held hands (:class:`baselines.control.controllers.PaperHandTracker`)."""
    from baselines.control.controllers import ControllerParams, PaperHandTracker

    return PaperHandTracker(ControllerParams(kps=100.0, kds=20.0), latched_law="servo", ik_posture=True)


def expert_params(scenario_name: str, paper_controllers: bool = False, **overrides) -> ExpertParams:
    """The tuned :class:`ExpertParams` of a task (with :data:`PAPER_TRACKER_EXPERT` for the paper's
    controllers as the tracker), with overrides."""
    extra = PAPER_TRACKER_EXPERT if paper_controllers else {}
    return ExpertParams(**{**EXPERT_TUNING.get(scenario_name, {}), **extra, **overrides})


_PLANS: dict = {}


def load_plan(scenario_name: str):
    """The solved plan of a built-in scenario: results/planner/<name>/plan.npz when present, else solved once."""
    if scenario_name in _PLANS:
        return _PLANS[scenario_name]
    from baselines.planner.plan import Plan

    path = RESULTS / "planner" / scenario_name / "plan.npz"
    if path.exists():
        plan = Plan.load(path)
    else:
        from baselines.planner.solve import plan_scenario

        res = plan_scenario(scenario_name)
        if not res.success:
            raise RuntimeError(f"planner failed on {scenario_name}: {res.reason}")
        plan = res.plan
    _PLANS[scenario_name] = plan
    return plan


@dataclass
class RolloutResult:
    metrics: dict
    log: dict = field(default_factory=dict)
    events: list = field(default_factory=list)
    frames: list = field(default_factory=list)


def grasp_point_errors(plan, events: list, t_end_s: float = np.inf, planned_points: dict | None = None) -> tuple[dict, int]:
    """Per hand the distances (m) of each executed latch to its planned grasp point, and the missed count.

    The k-th latch of a hand after the start is matched with the hand's grasp k (grasp 0 is the
    start). ``planned_points`` (per hand, the planned point of each latch when it latched:
    ``PlanExpert.latch_plan_points``) overrides ``plan``'s points, for a plan replanned on the way.
    """
    sched = plan.grasp_schedule()
    errs, missed = {}, 0
    for h in HANDS:
        pts = [np.asarray(e["point_W"]) for e in events if e["hand"] == h and e["kind"] == "grasp"]
        # a grasp planned to start after the episode ended (the env terminates on success) is not due
        planned = [np.asarray(r["point_W"]) for r in sched[h][1:] if r["t_start_s"] < t_end_s]
        if planned_points is not None:
            planned = [q if k >= len(planned_points[h]) or planned_points[h][k] is None else planned_points[h][k]
                       for k, q in enumerate(planned)]
        errs[h] = [float(np.linalg.norm(p - q)) for p, q in zip(pts, planned)]
        missed += max(0, len(planned) - len(pts))
    return errs, missed


_RESULTS: dict = {}


def planner_result(scenario_name: str):
    """The planner's solved PlanResult of a built-in scenario, solved once per process (the
    planner replanner warm-starts from its solver state, which a saved plan does not keep)."""
    if scenario_name not in _RESULTS:
        from baselines.planner.solve import plan_scenario

        res = plan_scenario(scenario_name)
        if not res.success:
            raise RuntimeError(f"planner failed on {scenario_name}: {res.reason}")
        _RESULTS[scenario_name] = res
    return _RESULTS[scenario_name]


def rollout(env_id: str = "EvaHandrail-v0", seed: int = 0, *, plan=None, params: ExpertParams | None = None,
            env_kwargs: dict | None = None, wrappers=(), render: bool = False, env=None,
            planner_replan: bool = False, paper_controllers: bool = False) -> RolloutResult:
    """One expert episode; metrics per issue 6 (units in the keys).

    ``planner_replan``: replan with the planner itself from the executed state
    (:class:`baselines.replanning.PlannerReplanner` on :func:`planner_result`; the expert follows
    that result's plan); otherwise drift is handled by the expert's local blend.
    ``paper_controllers``: the env's tracker is :func:`paper_tracker` (the paper's laws on the
    free hands) and the expert's default settings add :data:`PAPER_TRACKER_EXPERT`.
    """
    own = env is None
    if paper_controllers and not own:
        raise ValueError("rollout: paper_controllers builds its own env; pass env_kwargs, not env")
    if own:
        kw = dict(env_kwargs or {})
        if paper_controllers:
            kw.setdefault("tracker", paper_tracker())
        if render:
            kw.setdefault("render_mode", "rgb_array")
        env = gym.make(env_id, **kw)
        for w in wrappers:
            env = w(env)
    u = env.unwrapped
    replanner = None
    if planner_replan:
        from .replanning import PlannerReplanner

        replanner = PlannerReplanner(planner_result(u.scenario.name))
        plan = replanner.initial.plan
    if plan is None:
        plan = load_plan(u.scenario.name)
    expert = PlanExpert(plan, env, params or expert_params(u.scenario.name, paper_controllers), replanner=replanner)
    obs, info = env.reset(seed=seed)
    expert.reset()
    events, frames = [], []
    ret, impulse, term, trunc = 0.0, 0.0, False, False
    while not (term or trunc):
        a = expert(obs, info)
        obs, r, term, trunc, info = env.step(a)
        ret += r
        impulse += info["contact_impulse"]
        events += info["grasp_events"]
        if render and len(frames) < 10_000 and int(round(u.data.time / u.dt)) % 2 == 0:
            frames.append(env.render())
    errs, missed = grasp_point_errors(expert.plan, events, float(u.data.time), expert.latch_plan_points)
    slips = sum(e["kind"] == "slip" for e in events)
    yaw_err = float(abs(np.angle(np.exp(1j * (info["torso_rpy"][2] - _goal_yaw(u))))))
    all_errs = [x for v in errs.values() for x in v]
    metrics = {
        "final_error_m": float(u.position_error_m),
        "final_yaw_error_rad": yaw_err,
        "final_angle_error_rad": float(u.angle_error_rad),
        "grasp_point_errors_m": errs,
        "max_grasp_point_error_m": float(max(all_errs, default=np.nan)),
        "missed_grasps": missed,
        "slips": slips,
        "failure": info["failure"],
        "env_success": bool(info["is_success"]),
        "time_s": float(u.data.time),
        "return": float(ret),
        "contact_impulse_Ns": float(impulse),
        "n_replans": expert.n_replans,
        "n_planner_replans": expert.n_planner_replans,
        "tracker": type(u.tracker).__name__,
        "planner_replans": [] if replanner is None else replanner.log,
    }
    metrics["success"] = bool(metrics["final_error_m"] <= POSITION_TOL_M and yaw_err <= YAW_TOL_RAD
                              and missed == 0 and slips == 0 and info["failure"] is None
                              and (not all_errs or max(all_errs) <= GRASP_POINT_TOL_M))
    if own:
        env.close()
    return RolloutResult(metrics, expert.log, events, frames)


def _goal_yaw(u) -> float:
    from eva_gym.robot import matrix_to_rpy
    q = u.goal_quat_wxyz
    import mujoco
    R = np.zeros(9)
    mujoco.mju_quat2Mat(R, q)
    return float(matrix_to_rpy(R)[2])
