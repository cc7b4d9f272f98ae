"""Run the expert through an env episode and score it against the plan (executed vs planned).

    from baselines.expert.rollout import plan_for, rollout
    res = rollout("EvaHandrail-v0", seed=0)
    res.metrics  # final_error_m, final_yaw_error_rad, grasp_point_errors_m, slips, success, failure_class, ...
    rollout("EvaHandrail-v0", seed=0, scenario="my_task.yaml")   # any task: planned in process (plan_for)
"""
from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache

import gymnasium as gym
import numpy as np

import eva_gym  # noqa: F401  (registers the env ids)
from eva_gym.episodes import Episode, EpisodeLog, GraspSequence, match_grasps, schedule_sequence
from eva_gym.scenario import HANDS, Scenario, load_scenario
from eva_gym.tasks import SUCCESS_ANGLE_RAD, SUCCESS_POSITION_M

from .policy import ExpertParams, PlanExpert

GRASP_POINT_TOL_M = 0.02
"""Issue 6's success criteria: the final torso error within :data:`eva_gym.tasks.SUCCESS_POSITION_M`,
the final yaw error (:func:`eva_gym.episodes.yaw_error_rad`) within
:data:`eva_gym.tasks.SUCCESS_ANGLE_RAD`, and every latch within this of its planned point, m."""

DEFAULT_EXPERT = {"replan_threshold_m": 0.03, "stance_kp": 0.4, "unload_s": 0.45}
"""The expert's settings on every task, on top of :class:`ExpertParams`' defaults: nothing is keyed
by a scenario's name or derived from its layout: one set met the target (>= 0.90) on both crawl
tasks, and two tasks are too few to fit or check a rule from task features. Success over the benchmark's seeds 1000..1019 with
StartKick (along_rail / multi_rail), 2026-12-18:

- this set (stance gain 0.4, local replan at 3 cm drift, unloading over the last 0.45 s of a
  grasp): 0.95 / 0.95 when chosen; re-measured on the code of 2026-12-18 evening
  (``python -m benchmarks.expert --full``, results/expert/benchmark_full.json): 0.95 / 0.90 (multi_rail
  misses a grasp on seeds 1008 and 1019; 0.90 already at 4503d5e~1); on seeds 0..19, not used to choose it: 0.95 / 0.85 (multi_rail's three
  failures are missed grasps, 11-14 cm off at the end);
- the former per-name sets: along_rail's (gain 0.5, 3 cm, unloading 0.45 s) 1.00 / 0.80, and
  multi_rail's (gain 0.2, 5 cm, grip governor at 0.9 of the rating) 0.25 / 1.00;
- neighbours on multi_rail: gain 0.45 / 0.5 / 0.6: 0.85 / 0.80 / 0.80 (along_rail 1.00 at 0.45
  and 0.5); at gain 0.5, unloading 0 / 0.38 / 0.40 / 0.42 / 0.50 s: 0.00 / 0.55 / 0.90 / 0.75 /
  0.70 and threshold 2.5 / 4 / 5 cm: 0.70 / 0.60 / 0.05; gain 0.4 with 0.40 s: 0.70 (along_rail
  1.00).

Why these: the stance gain trades yaw tracking (along_rail turns 0.25 rad; its failures at low
gain end 0.08-0.6 rad off in yaw) against stance pushes through the grips (multi_rail's failures
at gain 0.5-0.6 are missed grasps, a collision and drift); unloading hands the load to the other hand
before a release (without it the release kicks the torso: multi_rail 0.00); the 3 cm threshold
re-anchors the reference before the servo's correction pushes a grip over its rating (slips at
4-5 cm). Success is rough in every setting (neighbouring values succeed on 0.55-0.90 of the seeds
on multi_rail), so these numbers are not a margin: a changed plan can move them."""


PAPER_TRACKER_EXPERT = {"swing_lead_s": 0.16, "stance_integral_max_m": 0.06, "replan_threshold_m": 0.08,
                        "grip_governor_fraction": 0.9}
"""Expert settings on top of DEFAULT_EXPERT when the env's tracker is :func:`paper_tracker` (its free
hand lags the servo's: a longer swing lead; its grasps latch a few degrees tilted, which leaves a
steady stance error: a wider integrator and a later replan). Chosen on seed 0 of both crawl tasks
with the former per-name sets. On top of DEFAULT_EXPERT, seed 0: multi_rail reaches the goal,
along_rail ends 4.2 cm off (drift); no stance gain tried (0.4, 0.45, 0.5, with or without
unloading) reached it on both (0.5: along_rail yes, multi_rail a collision). Success on seeds
1000..1019: 0.40 / 0.65 (along_rail / multi_rail) with the tracker's free grippers parallel to the
torso z, 1.00 / 0.85 with them levelled (:func:`paper_tracker`'s default since 2026-12-21), and
1.00 / 1.00 under the hand-yaw expert (``env_kwargs={"hand_yaw": True}``; 1.00 / 1.00 on seeds
2000..2019 too: ``python -m benchmarks.expert --seeds 20 --paper [--seed0 2000]``,
results/expert/README.md)."""


HAND_YAW_EXPERT = {"clock": True, "replan": False, "grip_governor_fraction": 0.8, "clock_catchup": 2.0,
                   "clock_slow_m": 0.05, "clock_stop_m": 0.12}
"""Expert settings on top of DEFAULT_EXPERT when the env takes the hands' relative-yaw commands
(``hand_yaw=True``; the expert then commands the planned yaw in single support): the plan clock
(waits for a due grasp, slows from 5 to 12 cm of torso lag, catches up at 2x), no local replan
(its re-anchoring ratchets the reference back, results/family/README.md), the grip governor at
0.8 of the rating; the env's default tracker there keeps a free hand level
(``JointServoTracker(free_hand_tilt="surface")``). Measured on 2026-12-21 with :data:`HAND_YAW_PLANNER`
(StartKick, seed 1000 + k, ``python -m benchmarks.family --per-level 67 --workers 2``,
``python -m benchmarks.expert --seeds 20``): 199 of the 200 ``test`` tasks reached;
results/family/README.md has the tables. Without the yaw command the clock cannot hold a late
grasp's point in the box (the torso turns 0.1-0.2 rad about one grip while it waits)."""

HAND_YAW_PLANNER = {"costs": ("box_centre",), "final_hold_min_s": 0.5}
"""Planner settings of the hand-yaw expert (:func:`planner_parameters`): the ``box_centre`` cost
family added (grasps off the edges of the Eq. 13 boxes, where a torso that lags leaves them out of
reach) and a final hold of at least 0.5 s (time for the clock's waits before T)."""


def planner_parameters(hand_yaw: bool = False):
    """The :class:`~baselines.planner.parameters.PlannerParameters` the expert plans with: the
    default, or with :data:`HAND_YAW_PLANNER` for the hand-yaw expert."""
    import dataclasses

    from baselines.planner.parameters import PlannerParameters

    prm = PlannerParameters()
    if not hand_yaw:
        return prm
    costs = prm.costs + tuple(c for c in HAND_YAW_PLANNER["costs"] if c not in prm.costs)
    return dataclasses.replace(prm, costs=costs, final_hold_min_s=HAND_YAW_PLANNER["final_hold_min_s"])


def paper_tracker(free_hand_tilt: str = "surface", law: str = "eq37"):
    """The paper's controllers as the env's tracker, as the crawl uses them: ``law`` (eq37 by
    default; eq41, eq42: baselines.control.controllers.LAWS) with kp 100, kd 20, null-space kps
    100, kds 20 on free hands, with the servo IK's posture in the null space (its free grippers
    level: ``free_hand_tilt="surface"``; "torso", the posture before 2026-12-21), and the env's
    joint servo on held hands (:class:`baselines.control.controllers.PaperHandTracker`)."""
    from baselines.control.controllers import ControllerParams, PaperHandTracker

    return PaperHandTracker(ControllerParams(law=law, kps=100.0, kds=20.0), latched_law="servo", ik_posture=True,
                            free_hand_tilt=free_hand_tilt)


EXPERT_PAPER_CONTROLLERS = {False: False, True: True}
"""The expert's default tracker by action space (the env's ``hand_yaw``): True, the paper's
controllers (:func:`paper_tracker`, Eq. 37 on the free hands), where they meet issue 23's bar of
>= 95 % on 20 held-out seeds of both crawl tasks. Measured with StartKick (python -m
benchmarks.expert --seeds 20 --paper [--seed0 2000]; results/expert/paper_seeds20*.json): hand-yaw
1.00 / 1.00 on seeds 1000.. and 2000..; the 8-entry action space 1.00 / 0.85 and 1.00 / 0.90
(multi_rail's torso strikes a rail after a handover), so it keeps the env's servo tracker."""


def expert_params(task=None, paper_controllers: bool = False, hand_yaw: bool = False, **overrides) -> ExpertParams:
    """The expert's :class:`ExpertParams` for ``task``: :data:`DEFAULT_EXPERT` (with
    :data:`PAPER_TRACKER_EXPERT` for the paper's controllers as the tracker, with
    :data:`HAND_YAW_EXPERT` for an env with ``hand_yaw=True``), then ``overrides``.

    ``task`` (a :class:`Scenario`, a built-in name or YAML path, a Plan, or None) is accepted for
    the callers that pass one and is not read: the settings are the same on every task
    (:data:`DEFAULT_EXPERT`, one set measured at 0.95 on both crawl tasks, where the former
    per-name sets each failed the other task), so two scenarios that differ only in their names
    get the same settings by construction."""
    extra = {**(PAPER_TRACKER_EXPERT if paper_controllers else {}), **(HAND_YAW_EXPERT if hand_yaw else {})}
    return ExpertParams(**{**DEFAULT_EXPERT, **extra, **overrides})


PLAN_CACHE_SIZE = 32
"""Solved tasks kept per process (:func:`plan_for`); a PlanResult keeps its CasADi solver for
warm-started replans, so the cache is bounded."""


def plan_for(scenario, hand_yaw: bool = False):
    """The planner's :class:`~baselines.planner.solve.PlanResult` for any task (a :class:`Scenario`,
    a built-in name or a YAML path), from :func:`baselines.planner.solve.plan_scenario` with
    :func:`planner_parameters` (``hand_yaw``: the hand-yaw expert's), solved
    once per process per Scenario and settings (the frozen dataclass is the cache key: equal scenarios share a
    solve). Never raises for a task the planner cannot solve: ``success`` is False and ``reason``
    says why (an exception inside the planner is reported the same way, as its type and message)."""
    return _solve(load_scenario(scenario), bool(hand_yaw))


@lru_cache(maxsize=PLAN_CACHE_SIZE)
def _solve(sc: Scenario, hand_yaw: bool = False):
    from baselines.planner.solve import PlanResult, plan_scenario

    try:
        return plan_scenario(sc, planner_parameters(hand_yaw))
    except Exception as e:  # noqa: BLE001  (an expert episode reports a planner failure, it does not raise)
        return PlanResult(False, f"planner raised {type(e).__name__}: {e}")


def planner_result(scenario):
    """:func:`plan_for`'s result, raising RuntimeError when the planner failed (for callers that
    need a plan, e.g. :class:`baselines.expert.replanning.PlannerReplanner`)."""
    res = plan_for(scenario)
    if not res.success:
        name = scenario.name if isinstance(scenario, Scenario) else scenario
        raise RuntimeError(f"planner failed on {name}: {res.reason}")
    return res


def solved_plan(scenario):
    """The solved :class:`~baselines.planner.trajectory.Plan` of any task (:func:`planner_result`'s plan;
    solved in process, results/ is not read)."""
    return planner_result(scenario).plan


def plan_sequence(plan) -> GraspSequence:
    """A Plan's grasp sequence (:func:`eva_gym.episodes.schedule_sequence` of its grasp schedule)."""
    return schedule_sequence(plan.grasp_schedule(), plan.duration_s, plan.scenario)


@dataclass
class RolloutResult:
    metrics: dict
    log: dict = field(default_factory=dict)
    events: list = field(default_factory=list)
    frames: list = field(default_factory=list)


FAILURE_CLASSES = ("plan_failed", "slip", "surface", "collision", "floated_away", "diverged", "missed_grasp", "drift")
"""What an unsuccessful expert episode is classified as (:func:`failure_class`), in precedence order."""

ENV_FAILURE_CLASS = {"surface_too_close": "surface", "collision": "collision", "floated_away": "floated_away",
                     "diverged": "diverged"}
"""The env's terminal failures (``info["failure"]``, eva_gym/env.py) and their classes; a failure
the env may add later is classified by its own name."""


def reached(metrics: dict) -> bool:
    """The task family's success (issue 21): the torso within :data:`eva_gym.tasks.SUCCESS_POSITION_M`
    and its yaw within :data:`eva_gym.tasks.SUCCESS_ANGLE_RAD` of the goal, no slip, no env failure. Unlike ``success`` (issue 6's, for
    a plan's own crawl), where the hands grasped is not scored: on a drawn task the expert may
    latch off its planned point (:attr:`baselines.expert.ExpertParams.reach_margin_m`) and still
    arrive."""
    return bool(metrics["final_error_m"] <= SUCCESS_POSITION_M and metrics["final_yaw_error_rad"] <= SUCCESS_ANGLE_RAD
                and metrics["slips"] == 0 and metrics["failure"] is None and metrics.get("plan_ok", True))


def failure_class(metrics: dict) -> str | None:
    """Why an expert episode failed, from its :func:`rollout` metrics; None on success.

    The first that applies, in this order (an earlier cause explains the later symptoms):
    ``"plan_failed"`` (the planner found no plan: nothing ran); ``"slip"`` (a latched grip let go
    over its force rating: the hold the plan counts on is gone, whatever follows);
    the env's terminal failure that ended the episode (:data:`ENV_FAILURE_CLASS`: ``"surface"``
    for surface_too_close, ``"collision"``, ``"floated_away"``, ``"diverged"``);
    ``"missed_grasp"`` (a planned grasp due before the end never latched, or latched more than
    :data:`GRASP_POINT_TOL_M` from its planned point); ``"drift"`` (every grasp made, no slip, no
    env failure, but the final torso error is over :data:`eva_gym.tasks.SUCCESS_POSITION_M` or the
    yaw error over :data:`eva_gym.tasks.SUCCESS_ANGLE_RAD`)."""
    if metrics["success"]:
        return None
    if not metrics.get("plan_ok", True):
        return "plan_failed"
    if metrics["slips"] > 0:
        return "slip"
    if metrics["failure"] is not None:
        return ENV_FAILURE_CLASS.get(metrics["failure"], metrics["failure"])
    worst = metrics["max_grasp_point_error_m"]
    if metrics["missed_grasps"] > 0 or (np.isfinite(worst) and worst > GRASP_POINT_TOL_M):
        return "missed_grasp"
    return "drift"


def rollout(env_id: str = "EvaHandrail-v0", seed: int = 0, *, plan=None, params: ExpertParams | None = None,
            env_kwargs: dict | None = None, wrappers=(), render: bool = False, env=None,
            planner_replan: bool = False, paper_controllers: bool | str | None = None,
            scenario=None, on_step=None) -> RolloutResult:
    """One expert episode on any task; metrics per issue 6 (units in the keys), with
    ``failure_class`` (:func:`failure_class`) and ``plan_ok`` / ``plan_failure_reason``.

    The task is the env's scenario: ``env`` (any EvaHandrailEnv, wrapped or not, e.g.
    ``gym.make("EvaHandrail-v0", scenario=sc)``), else ``gym.make(env_id, scenario=scenario,
    **env_kwargs)`` (``scenario``: a :class:`Scenario`, built-in name or YAML path; None: the id's
    own). Without ``plan`` the task is planned by :func:`plan_for` (cached per scenario); when the
    planner fails, the episode is not run and the metrics say so (``success`` False,
    ``failure_class`` "plan_failed", the state at reset): rollout does not raise for it.
    ``params``: the expert's settings, default :func:`expert_params` of the task.
    ``planner_replan``: replan with the planner itself from the executed state
    (:class:`baselines.expert.replanning.PlannerReplanner` on :func:`plan_for`'s result; the expert follows
    that result's plan); otherwise drift is handled by the expert's local blend.
    ``on_step``: called as ``on_step(expert)`` before each action (an observer, e.g.
    :class:`baselines.expert.replanning.ShadowReplans`).
    ``paper_controllers``: the env's tracker is :func:`paper_tracker` (the paper's laws on the
    free hands; True: Eq. 37, or a law's name, "eq37", "eq41", "eq42") and the expert's default
    settings add :data:`PAPER_TRACKER_EXPERT`; None (the
    default): the expert's default tracker, :data:`EXPERT_PAPER_CONTROLLERS` of the action space
    (the paper's controllers for ``hand_yaw``), when rollout builds the env and ``env_kwargs``
    names no ``tracker``; with ``env=`` or a named tracker, that env's own tracker.
    An env with ``hand_yaw=True`` (``env_kwargs={"hand_yaw": True}``) runs the hand-yaw expert:
    planned with :func:`planner_parameters` ``(hand_yaw=True)``, settings with
    :data:`HAND_YAW_EXPERT`.
    """
    own = env is None
    if isinstance(paper_controllers, str):
        from baselines.control.controllers import LAWS

        if paper_controllers not in LAWS:
            raise ValueError(f"rollout: paper_controllers = {paper_controllers!r}; allowed: True, False, None "
                             f"or one of {', '.join(LAWS)}")
    if paper_controllers and not own:
        raise ValueError("rollout: paper_controllers builds its own env; pass env_kwargs, not env")
    if scenario is not None and not own:
        raise ValueError("rollout: scenario= builds the env; with env= the task is that env's scenario")
    kw = dict(env_kwargs or {})
    if paper_controllers is None:
        paper_controllers = (own and "tracker" not in kw and EXPERT_PAPER_CONTROLLERS[
            bool(kw.get("hand_yaw", gym.spec(env_id).kwargs.get("hand_yaw", False)))])
    if own:
        if scenario is not None:
            kw["scenario"] = scenario
        if paper_controllers:
            kw.setdefault("tracker", paper_tracker(law="eq37" if paper_controllers is True else paper_controllers))
        if render:
            kw.setdefault("render_mode", "rgb_array")
        env = gym.make(env_id, **kw)
        for w in wrappers:
            env = w(env)
    try:
        return _episode(env, seed, plan, params, render, planner_replan, paper_controllers, on_step)
    finally:
        if own:
            env.close()


def _episode(env, seed, plan, params, render, planner_replan, paper_controllers, on_step=None) -> RolloutResult:
    u = env.unwrapped
    # reset first: an env may draw its task at reset (EvaCrawl-v0), the plan is for that task
    obs, info = env.reset(seed=seed)
    log = EpisodeLog(info, seed)
    replanner = None
    hand_yaw = u.hand_yaw
    if plan is None:
        res = plan_for(u.scenario, hand_yaw)
        if not res.success:
            return _plan_failed(log.finish(env), u, res.reason)
        plan = res.plan
        if planner_replan:
            from .replanning import PlannerReplanner

            replanner = PlannerReplanner(res)
    elif planner_replan:
        raise ValueError("rollout: planner_replan replans plan_for(scenario)'s own result; pass no plan")
    expert = PlanExpert(plan, env, params or expert_params(u.scenario, paper_controllers, hand_yaw), replanner=replanner)
    expert.reset()
    frames = []
    term = trunc = False
    while not (term or trunc):
        if on_step is not None:
            on_step(expert)
        a = expert(obs, info)
        obs, r, term, trunc, info = env.step(a)
        log.add(r, info)
        if render and len(frames) < 10_000 and int(round(u.data.time / u.dt)) % 2 == 0:
            frames.append(env.render())
    ep = log.finish(env)
    # the plan the expert ended on (a planner replan replaces it); each latch against the point
    # planned when it latched
    match = match_grasps(ep.sequence, plan_sequence(expert.plan), expert.latch_plan_points)
    errs, missed = match.distances_m, match.missed
    metrics = _metrics(ep, u, errs, missed, "")
    metrics.update({
        "return": ep.episode_return,
        "contact_impulse_Ns": ep.contact_impulse_Ns,
        "n_replans": expert.n_replans,
        "n_planner_replans": expert.n_planner_replans,
        "planner_replans": [] if replanner is None else replanner.log,
        "clock_wait_s": expert.clock_wait_s,
        "plan_clock_end_s": expert.plan_time(),
    })
    metrics["reached"] = reached(metrics)
    # issue 6's success: the goal reached, and every due grasp made near its planned point (a
    # NaN worst error: no latch after the start)
    metrics["success"] = bool(metrics["reached"] and missed == 0
                              and not metrics["max_grasp_point_error_m"] > GRASP_POINT_TOL_M)
    metrics["failure_class"] = failure_class(metrics)
    return RolloutResult(metrics, expert.log, ep.grasp_events, frames)


def _metrics(ep: Episode, u, errs: dict, missed: int, plan_failure_reason: str) -> dict:
    """The metrics both an executed and an unplanned episode report (:class:`eva_gym.episodes.Episode`)."""
    all_errs = [x for v in errs.values() for x in v]
    return {
        "final_error_m": ep.final_position_error_m,
        "final_yaw_error_rad": ep.final_yaw_error_rad,
        "final_angle_error_rad": ep.final_angle_error_rad,
        "grasp_point_errors_m": errs,
        "max_grasp_point_error_m": float(max(all_errs, default=np.nan)),
        "missed_grasps": int(missed),
        "slips": int(ep.slips),
        "failure": ep.failure,
        "env_success": ep.success,
        "time_s": ep.time_s,
        "tracker": type(u.tracker).__name__,
        "plan_ok": not plan_failure_reason,
        "plan_failure_reason": plan_failure_reason,
    }


def _plan_failed(ep: Episode, u, reason: str) -> RolloutResult:
    """The metrics of an episode not run because the planner failed: the state at reset."""
    metrics = _metrics(ep, u, {h: [] for h in HANDS}, 0, reason or "planner failed")
    metrics.update({"return": 0.0, "contact_impulse_Ns": 0.0, "n_replans": 0, "n_planner_replans": 0,
                    "planner_replans": [], "clock_wait_s": 0.0, "plan_clock_end_s": 0.0, "success": False, "reached": False})
    metrics["failure_class"] = failure_class(metrics)
    return RolloutResult(metrics)
