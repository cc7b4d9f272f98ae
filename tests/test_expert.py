"""The planner's crawls executed by the env's physics through the expert (issue 6)."""
import numpy as np
import pytest

from baselines.expert import ExpertParams, PlanExpert
from baselines.expert.perturb import StartKick, TorsoPush
from baselines.expert.rollout import GRASP_POINT_TOL_M, rollout, solved_plan
from eva_gym.tasks import SUCCESS_ANGLE_RAD, SUCCESS_POSITION_M


@pytest.fixture(scope="module")
def plans():
    return {name: solved_plan(name) for name in ("along_rail", "multi_rail")}


@pytest.mark.parametrize("env_id,scenario", [("EvaHandrail-v0", "along_rail"), ("EvaMultiHandrail-v0", "multi_rail")])
def test_expert_executes_plan(plans, env_id, scenario):
    res = rollout(env_id, seed=0, plan=plans[scenario])
    m = res.metrics
    assert m["failure"] is None
    assert m["final_error_m"] <= SUCCESS_POSITION_M
    assert m["final_yaw_error_rad"] <= SUCCESS_ANGLE_RAD
    assert m["slips"] == 0 and m["missed_grasps"] == 0
    assert m["max_grasp_point_error_m"] <= GRASP_POINT_TOL_M
    assert m["success"]
    # every planned grasp due before the episode ended (success terminates it) latched once, on its rail
    sched = plans[scenario].grasp_schedule()
    n_due = 0
    for h in ("left", "right"):
        got = [e["graspable"] for e in res.events if e["hand"] == h and e["kind"] == "grasp"]
        due = [r["graspable_id"] for r in sched[h][1:] if r["t_start_s"] < m["time_s"]]
        assert got == due
        n_due += len(due)
    assert n_due >= 5  # most of the crawl was executed, not a trivially short episode


def test_actions_in_box_and_commands(plans):
    import gymnasium as gym
    env = gym.make("EvaHandrail-v0")
    ex = PlanExpert(plans["along_rail"], env)
    obs, info = env.reset(seed=0)
    ex.reset()
    for _ in range(30):
        a = ex(obs, info)
        assert a.shape == (8,) and a.dtype == np.float32 and np.all(np.abs(a) <= 1.0)
        obs, *_, info = env.step(a)
    # the left hand's first grasp ends at 0.23 s: by 0.6 s it was released and flies free
    assert obs[env.unwrapped.observation_structure["latched"]][0] == 0.0
    env.close()


def test_expert_rejects_joint_torque_env(plans):
    import gymnasium as gym
    env = gym.make("EvaHandrail-v0", control_mode="joint_torque")
    with pytest.raises(ValueError, match="control_mode"):
        PlanExpert(plans["along_rail"], env)
    with pytest.raises(ValueError, match="attitude"):
        PlanExpert(plans["along_rail"], gym.make("EvaHandrail-v0"), ExpertParams(attitude="pitch"))
    with pytest.raises(ValueError, match="unload_s"):
        PlanExpert(plans["along_rail"], gym.make("EvaHandrail-v0"), ExpertParams(unload_s=-0.1))
    with pytest.raises(ValueError, match="grip_governor_fraction"):
        PlanExpert(plans["along_rail"], gym.make("EvaHandrail-v0"), ExpertParams(grip_governor_fraction=1.5))


def test_push_wrapper_moves_torso():
    import gymnasium as gym
    base = gym.make("EvaHandrail-v0")
    pushed = TorsoPush(gym.make("EvaHandrail-v0"), force_N=20.0, duration_s=0.2, t_start_s=0.0, direction_W=[0, 1, 0])
    a = np.zeros(8, np.float32); a[3] = a[7] = 1.0
    for e in (base, pushed):
        e.reset(seed=0)
        for _ in range(10):
            e.step(a)
    dy = pushed.unwrapped.data.qvel[1] - base.unwrapped.data.qvel[1]
    # 20 N x 0.2 s = 4 N s into the (held) robot: a measurable sideways velocity, bounded by the momentum
    assert 0.0 < dy < 4.0 / base.unwrapped.robot.total_mass_kg + 1e-3
    with pytest.raises(ValueError, match="force_N"):
        TorsoPush(gym.make("EvaHandrail-v0"), force_N=-1)
    with pytest.raises(ValueError, match="v_mps"):
        StartKick(gym.make("EvaHandrail-v0"), v_mps=float("nan"))


def test_replan_blends_back_into_plan(plans):
    import gymnasium as gym
    env = gym.make("EvaHandrail-v0")
    ex = PlanExpert(plans["along_rail"], env)
    env.reset(seed=0)
    ex.reset()
    o0, _, _ = ex.reference(0.0)
    env.unwrapped.data.qpos[0] += 0.05  # the torso displaced 5 cm
    import mujoco
    mujoco.mj_forward(env.unwrapped.model, env.unwrapped.data)
    ex.replan(0.0)
    o_start, _, _ = ex.reference(0.0)
    o_late, _, _ = ex.reference(ex.p.replan_blend_s + 0.1)
    plan_late = ex._o[int(round((ex.p.replan_blend_s + 0.1) / ex.dt))]
    assert abs(o_start[0] - o0[0] - 0.05) < 1e-9
    assert np.allclose(o_late, plan_late)
    assert ex.n_replans == 1


@pytest.mark.slow
@pytest.mark.parametrize("env_id,floor", [("EvaHandrail-v0", 0.95), ("EvaMultiHandrail-v0", 0.95)])
def test_success_rate_20_seeds(env_id, floor):
    """Held-out seeds (benchmarks/expert.py): issue 6 asks >= 95 %."""
    from benchmarks.expert import SEED0
    ok = [rollout(env_id, s, wrappers=(StartKick,)).metrics["success"] for s in range(SEED0, SEED0 + 20)]
    assert np.mean(ok) >= floor


@pytest.mark.slow
def test_push_replanning_helps():
    from benchmarks.expert import SEED0
    from baselines.expert.rollout import expert_params
    seeds = range(SEED0, SEED0 + 10)
    env_id = "EvaMultiHandrail-v0"
    with_rp = [rollout(env_id, s, wrappers=(StartKick, TorsoPush)).metrics["success"] for s in seeds]
    without = [rollout(env_id, s, wrappers=(StartKick, TorsoPush),
                       params=expert_params("multi_rail", replan=False)).metrics["success"] for s in seeds]
    assert np.mean(with_rp) > np.mean(without)


def test_planner_replan_from_the_executed_state():
    # Receding horizon with the planner itself: mid-crawl, the torso is kicked, the planner
    # re-solves from the measured state and the executed holds, and the expert finishes on the
    # new plan (issue 6). The kick is small enough for the warm start (see replanning.py).
    import gymnasium as gym

    from baselines.expert.replanning import PlannerReplanner, measured_holds
    from baselines.expert.rollout import expert_params, planner_result

    res = planner_result("along_rail")
    env = gym.make("EvaHandrail-v0")
    u = env.unwrapped
    with pytest.raises(ValueError, match="handover.*allowed: r, v, yaw"):
        PlannerReplanner(res, handover=("omega",))
    # the executed torso's velocity is far off the plan's (servo oscillation, 3-6 cm/s; see
    # replanning.py): hand over the position only, where the warm start converges
    rp = PlannerReplanner(res, handover=("r",))
    assert not rp.fallbacks  # the exact try only: see PlannerReplanner.fallbacks
    ex = PlanExpert(res.plan, env, expert_params("along_rail"), replanner=rp)
    obs, info = env.reset(seed=0)
    ex.reset()
    while u.data.time < 3.5 - 1e-9:
        obs, _, term, _, info = env.step(ex(obs, info))
        assert not term
    holds = measured_holds(env)
    assert list(holds) == ["left", "right"]
    ex.replan()
    assert rp.log and rp.log[-1]["success"], rp.log
    assert ex.n_planner_replans == 1 and ex.plan is not res.plan
    new = ex.plan
    t_n = new.status["replan_from_s"]
    assert 3.5 <= t_n < 3.5 + 0.5
    # the new plan holds where the hands hold, and the torso path moved by the measured drift
    for h in holds:
        cur = next(r for r in new.grasp_schedule()[h] if r["t_start_s"] <= t_n < r["t_end_s"])
        assert abs(cur["point_W"][0] - holds[h][0]) < 1e-9
    # the planned CoM at the replan node moved by the measured drift of the torso
    drift = rp.log[-1]["drift_m"]
    assert drift > 0.005
    shift = new.sample(np.array([t_n]))["r"][0] - res.plan.sample(np.array([t_n]))["r"][0]
    np.testing.assert_allclose(np.linalg.norm(shift), drift, rtol=1e-6)
    assert max(new.violations(t_from_s=t_n + 1e-3).values()) <= new.params.violation_tol
    # the expert carries on on the new plan: the next second without a failure or a slip, the
    # torso on the new reference (the blend from the executed pose ends at the replan node)
    events = []
    while u.data.time < 4.5 - 1e-9:
        obs, _, term, _, info = env.step(ex(obs, info))
        events += info["grasp_events"]
        assert not term
    assert not any(e["kind"] == "slip" for e in events)
    assert np.linalg.norm(u.data.xpos[u.torso_body_id] - ex.reference(u.data.time)[0]) < 0.03
    ex.reset()
    assert ex.plan is res.plan and rp.current is res


def _stance_pair(plans, t_s, **change):
    """The expert's action at the same state (along_rail, seed 0, t_s) with and without ``change``:
    both targets (torso frame, m), the hands' positions there and the expert."""
    import gymnasium as gym
    env = gym.make("EvaHandrail-v0")
    u = env.unwrapped
    ex = PlanExpert(plans["along_rail"], env, ExpertParams())
    obs, info = env.reset(seed=0)
    ex.reset()
    while u.data.time < t_s - 1e-9:
        obs, _, _, _, info = env.step(ex(obs, info))
    info = change.pop("info", info)
    out = []
    for p in (ExpertParams(), ExpertParams(**change)):
        integ = ex._integ.copy()
        ex.p = p
        a = ex(obs, info)
        ex._integ = integ
        out.append(np.stack([a[0:3], a[4:7]]) * ex.eps + ex.p_bar)
    h_B = np.asarray(obs[u.observation_structure["hand_positions_B"]], float).reshape(2, 3)
    assert np.all(obs[u.observation_structure["latched"]] == 1.0)  # double support at t_s
    env.close()
    # the action clips targets to the Eq. 13 box: compare the axes inside it in both
    inside = np.all([np.abs(o - ex.p_bar) < ex.eps - 1e-6 for o in out], axis=0)
    return out[0], out[1], h_B, ex, inside


def test_unloading_fades_the_releasing_hands_stance_correction(plans):
    # left grasp 1 (from ~0.6 s) ends at ~2.08 s with the right hand holding: 0.26 s before it,
    # the left correction is scaled by (time to release) / unload_s; the right one is untouched
    t_s = 1.8
    base, unl, h_B, ex, inside = _stance_pair(plans, t_s, unload_s=0.5)
    row = next(r for r in ex.schedule["left"] if r["t_start_s"] <= t_s + ex.p.lookahead_s < r["t_end_s"])
    k = (row["t_end_s"] - (t_s + ex.p.lookahead_s)) / 0.5
    assert 0.2 < k < 0.9
    m = inside[0]
    assert m.sum() >= 2 and np.linalg.norm((base[0] - h_B[0])[m]) > 1e-3  # a correction to fade
    assert np.allclose((unl[0] - h_B[0])[m], k * (base[0] - h_B[0])[m], atol=1e-6)
    assert np.allclose(unl[1], base[1], atol=1e-6)


def test_grip_governor_scales_an_overloaded_hands_correction(plans):
    f = 400.0  # N on the right hand, over 0.9 x 300 N
    info = {"wrench_W": {"left": np.zeros(6), "right": np.array([0.0, f, 0.0, 0.0, 0.0, 0.0])}}
    base, gov, h_B, _, inside = _stance_pair(plans, 1.5, grip_governor_fraction=0.9, info=info)
    k = (0.9 * 300.0 / f) ** 2
    m = inside[1]
    assert m.sum() >= 2 and np.linalg.norm((base[1] - h_B[1])[m]) > 1e-3
    assert np.allclose((gov[1] - h_B[1])[m], k * (base[1] - h_B[1])[m], atol=1e-6)
    assert np.allclose(gov[0], base[0], atol=1e-6)  # the left hand carries nothing: unchanged


def test_expert_with_the_papers_controllers_reaches_the_goal(plans):
    # The env's tracker is the paper's eq37 on the free hands (the servo on held ones): the same
    # expert, with its PAPER_TRACKER_EXPERT settings on the default set, carries the multi_rail
    # crawl out (along_rail's seed 0 ends 4.2 cm off with them: see PAPER_TRACKER_EXPERT)
    res = rollout("EvaMultiHandrail-v0", seed=0, plan=plans["multi_rail"], paper_controllers=True)
    m = res.metrics
    assert m["tracker"] == "PaperHandTracker" and m["success"], m
    assert m["slips"] == 0 and m["missed_grasps"] == 0 and m["max_grasp_point_error_m"] <= GRASP_POINT_TOL_M
    with pytest.raises(ValueError, match="paper_controllers"):
        import gymnasium as gym
        rollout(env=gym.make("EvaHandrail-v0"), paper_controllers=True)
    with pytest.raises(ValueError, match="paper_controllers = 'eq99'; allowed: .*eq37, eq41, eq42"):
        rollout("EvaHandrail-v0", paper_controllers="eq99")


def test_hand_yaw_expert_on_the_papers_controllers_crawls():
    # the paper's eq37 on free hands under the hand-yaw expert: the held hand's yaw command goes to
    # the tracker's stance servo (seeds 1000..1019 with StartKick: along_rail and multi_rail 20/20;
    # python -m benchmarks.expert --seeds 20 --paper). It is the hand-yaw expert's default tracker
    # (EXPERT_PAPER_CONTROLLERS); the 8-entry expert's stays the env's servo.
    res = rollout("EvaHandrail-v0", seed=1000, wrappers=(StartKick,), env_kwargs={"hand_yaw": True})
    m = res.metrics
    assert m["tracker"] == "PaperHandTracker" and m["success"], m["failure_class"]
    a, lat = np.array(res.log["action"]), np.array(res.log["latched"])
    single = lat[:, 0] ^ lat[:, 1]
    assert a.shape[1] == 10 and np.abs(a[single][:, 8:]).max() > 0.01  # the yaw was commanded


# ---------------------------------------------------------------- any task (issue 21, item 6)
def test_expert_settings_depend_on_the_task_not_its_name():
    from baselines.expert.rollout import expert_params
    from eva_gym.scenario import load_scenario

    sc = load_scenario("along_rail")
    renamed = sc.replace(name="a_renamed_copy", description="the same layout under another name")
    assert expert_params(sc) == expert_params(renamed) == expert_params("along_rail")
    # overrides and the paper tracker's additions still apply on top
    assert expert_params(renamed, replan=False).replan is False
    assert expert_params(renamed, True).swing_lead_s == 0.16


def test_renamed_scenario_runs_like_the_original(plans):
    # a task the expert has never seen by name (a renamed copy of along_rail, planned in process by
    # plan_for) is carried out exactly as the built-in: nothing is keyed by the scenario's name
    import gymnasium as gym
    from baselines.expert.rollout import plan_for
    from eva_gym.scenario import load_scenario

    renamed = load_scenario("along_rail").replace(name="unseen_task_7")
    res = plan_for(renamed)
    assert res.success and plan_for(renamed.replace()) is res  # an equal Scenario is not solved again
    env = gym.make("EvaHandrail-v0", scenario=renamed)
    a = rollout(env=env, seed=0).metrics
    b = rollout("EvaHandrail-v0", seed=0).metrics
    assert env.unwrapped.scenario.name == "unseen_task_7"
    assert a["success"] and b["success"] and a["failure_class"] is None
    assert a["final_error_m"] == pytest.approx(b["final_error_m"], abs=1e-9)
    assert a["final_yaw_error_rad"] == pytest.approx(b["final_yaw_error_rad"], abs=1e-9)
    assert a["time_s"] == b["time_s"]


def test_plan_failure_is_reported_not_raised():
    # T = 1 s is shorter than the swings N = 4 needs: the planner refuses, rollout reports it
    from baselines.expert.rollout import plan_for
    from eva_gym.scenario import load_scenario

    short = load_scenario("along_rail").replace(name="too_short", duration=1.0)
    assert not plan_for(short).success
    m = rollout("EvaHandrail-v0", seed=0, scenario=short).metrics
    assert m["success"] is False and m["failure_class"] == "plan_failed" and not m["plan_ok"]
    assert "too short" in m["plan_failure_reason"]
    assert m["time_s"] == 0.0 and m["final_error_m"] > 0.5  # nothing ran: the goal is 0.6 m away
    with pytest.raises(RuntimeError, match="too_short"):
        solved_plan(short)


def test_failure_classes():
    from baselines.expert.rollout import FAILURE_CLASSES, failure_class

    ok = {"success": True, "plan_ok": True, "slips": 0, "failure": None, "missed_grasps": 0,
          "max_grasp_point_error_m": 0.01, "final_error_m": 0.01, "final_yaw_error_rad": 0.01}
    bad = {**ok, "success": False}
    cases = [
        (ok, None),
        ({**bad, "plan_ok": False, "max_grasp_point_error_m": float("nan"), "final_error_m": 0.6}, "plan_failed"),
        ({**bad, "slips": 1, "failure": "surface_too_close", "missed_grasps": 2}, "slip"),  # the slip comes first
        ({**bad, "failure": "surface_too_close", "missed_grasps": 1}, "surface"),
        ({**bad, "failure": "collision"}, "collision"),
        ({**bad, "failure": "floated_away", "missed_grasps": 3}, "floated_away"),
        ({**bad, "failure": "diverged"}, "diverged"),
        ({**bad, "missed_grasps": 1, "final_error_m": 0.2}, "missed_grasp"),
        ({**bad, "max_grasp_point_error_m": 0.025}, "missed_grasp"),  # latched, but off its planned point
        ({**bad, "final_error_m": 0.04}, "drift"),
        ({**bad, "final_yaw_error_rad": 0.08, "max_grasp_point_error_m": float("nan")}, "drift"),
        ({**bad, "failure": "a_new_env_failure"}, "a_new_env_failure"),
    ]
    for m, want in cases:
        assert failure_class(m) == want, (m, want)
    assert {w for _, w in cases if w} - {"a_new_env_failure"} == set(FAILURE_CLASSES)


def test_reach_fallback_grasps_the_planned_rail_inside_the_box(plans):
    # a due grasp whose planned point lies beyond the hand's box of the torso as it is goes to
    # the nearest point of the same rail inside the box (shrunk by reach_margin_m); one inside
    # the box is kept; with the fallback off (the default) the plan's point is kept
    import gymnasium as gym
    from eva_gym.robot import rpy_to_matrix

    env = gym.make("EvaHandrail-v0")
    u = env.unwrapped
    env.reset(seed=0)
    ex = PlanExpert(plans["along_rail"], env, ExpertParams(reach_margin_m=0.01))
    o, R = u.data.xpos[u.torso_body_id].copy(), rpy_to_matrix((0.0, 0.0, 0.0))
    i, eps = 0, ex.eps - ex.p.reach_margin_m
    inside = {"point_W": o + ex.p_bar[i] + np.array([0.05, 0.0, 0.0]), "graspable_id": 0}
    assert np.allclose(ex._reachable(i, inside, o, R), inside["point_W"])
    far = {"point_W": o + ex.p_bar[i] + np.array([0.30, 0.0, 0.0]), "graspable_id": 0}  # 0.3 m ahead, on rail 0
    q = ex._reachable(i, far, o, R)
    assert np.allclose(R.T @ (q - o) - ex.p_bar[i], [eps[0], 0.0, 0.0], atol=1e-9)  # the box's front edge
    ex.p = ExpertParams(reach_margin_m=-1.0)
    assert np.allclose(ex._reachable(i, far, o, R), far["point_W"])
    env.close()


def _clock_expert(plans, **params):
    import gymnasium as gym

    env = gym.make("EvaHandrail-v0")
    env.reset(seed=0)
    ex = PlanExpert(plans["along_rail"], env, ExpertParams(clock=True, **params))
    ex.reset()
    return ex, env.unwrapped


def _tick(ex, u, t_s, latched, lag_m=0.0):
    """Set the env's time to t_s, the torso lag_m (x) off the reference at the expert's plan
    time, and move the expert's clock on by one step."""
    u.data.time = t_s
    o = ex.reference(ex.plan_time())[0] + np.array([lag_m, 0.0, 0.0])
    ex._advance_clock(np.asarray(latched, bool), o)
    return ex.plan_time()


def test_plan_clock_waits_for_a_due_grasp_then_gives_up(plans):
    """ExpertParams.clock: with nothing late the plan time is the env's; a due grasp that has
    not latched stops it (for at most clock_max_wait_s); a torso lagging past clock_stop_m stops
    it, between clock_slow_m and clock_stop_m slows it in proportion; behind and on track it
    runs at clock_catchup x the env's rate, never ahead of the env's time."""
    ex, u = _clock_expert(plans, clock_max_wait_s=0.5)
    dt = ex.dt
    sched = ex.schedule
    # the first swing's grasp: hand h, due at t_g
    h, row = min(((h, sched[h][1]) for h in ("left", "right")), key=lambda x: x[1]["t_start_s"])
    i = ("left", "right").index(h)
    t_g = row["t_start_s"] - ex.p.lookahead_s
    both = [True, True]
    _tick(ex, u, 0.0, both)
    k0 = int(np.floor(t_g / dt)) - 1
    for k in range(1, k0 + 1):  # on time, on track: tau = t
        assert _tick(ex, u, k * dt, both) == pytest.approx(k * dt, abs=1e-9)
    free = [True, True]
    free[i] = False
    t = k0 * dt
    taus = []
    for _ in range(int(round(1.0 / dt))):  # the grasp does not latch for 1 s
        t += dt
        taus.append(_tick(ex, u, t, free))
    taus = np.array(taus)
    still = np.diff(taus) == 0
    assert still.sum() == pytest.approx(0.5 / dt, abs=1)  # stood still at most clock_max_wait_s ...
    tau_wait = taus[int(np.argmax(still))]
    assert row["t_start_s"] - dt - 1e-9 <= tau_wait + ex.p.lookahead_s <= row["t_start_s"] + dt + 1e-9  # ... at the grasp
    assert taus[-1] > tau_wait + 0.3  # ... then ran on
    assert ex.clock_wait_s == pytest.approx(0.5, abs=1.5 * dt)
    # latched now: behind the env's time and on track, it catches up at clock_catchup
    t += dt
    tau0 = _tick(ex, u, t, both)
    t += dt
    assert _tick(ex, u, t, both) - tau0 == pytest.approx(ex.p.clock_catchup * dt, rel=1e-6)
    # a lag half-way between clock_slow_m and clock_stop_m: half the rate
    mid = 0.5 * (ex.p.clock_slow_m + ex.p.clock_stop_m)
    t += dt
    tau0 = ex.plan_time()
    assert _tick(ex, u, t, both, lag_m=mid) - tau0 == pytest.approx(0.5 * dt, rel=1e-3)
    t += dt
    tau0 = ex.plan_time()
    assert _tick(ex, u, t, both, lag_m=ex.p.clock_stop_m + 0.01) == pytest.approx(tau0, abs=1e-12)
    for _ in range(int(round(20.0 / dt))):  # never ahead of the env
        t += dt
        assert _tick(ex, u, t, both) <= t + 1e-12
    assert ex.plan_time() == pytest.approx(t)


def test_plan_clock_settings_are_checked(plans):
    import gymnasium as gym

    env = gym.make("EvaHandrail-v0")
    with pytest.raises(ValueError, match="clock_stop_m"):
        PlanExpert(plans["along_rail"], env, ExpertParams(clock=True, clock_slow_m=0.05, clock_stop_m=0.05))
    with pytest.raises(ValueError, match="clock_catchup"):
        PlanExpert(plans["along_rail"], env, ExpertParams(clock=True, clock_catchup=0.9))
    with pytest.raises(ValueError, match="clock_max_wait_s"):
        PlanExpert(plans["along_rail"], env, ExpertParams(clock=True, clock_max_wait_s=float("nan")))
    with pytest.raises(ValueError, match="ExpertParams.clock: expected true or false"):
        ExpertParams(clock="yes").check()
    with pytest.raises(ValueError, match="ExpertParams.stance_kp: expected a finite number"):
        ExpertParams(stance_kp="x").check()
    assert ExpertParams(clock=True).check().clock


def test_hand_yaw_expert_commands_the_planned_yaw_and_crawls():
    """On an env with hand_yaw=True the expert (HAND_YAW_EXPERT, planner_parameters(hand_yaw=True))
    commands, in single support, the relative yaw that puts the torso at the planned yaw; it
    crawls along_rail (seeds 1000..1019 with StartKick: 1.00, the 8-entry expert 0.95; multi_rail
    1.00 and 0.90; python -m benchmarks.expert --seeds 20)."""
    from baselines.expert.rollout import HAND_YAW_EXPERT, expert_params, plan_for
    from eva_gym.env import HAND_YAW_RANGE_RAD

    res = rollout("EvaHandrail-v0", seed=1000, wrappers=(StartKick,), env_kwargs={"hand_yaw": True},
                  paper_controllers=False)
    m = res.metrics
    assert m["tracker"] == "JointServoTracker"
    assert m["success"], m["failure_class"]
    assert m["slips"] == 0 and m["final_error_m"] <= SUCCESS_POSITION_M
    a = np.array(res.log["action"])
    lat = np.array(res.log["latched"])
    assert a.shape[1] == 10
    single = lat[:, 0] ^ lat[:, 1]
    held = np.where(lat[:, 0], 0, 1)
    cmd = a[np.arange(len(a)), 8 + held] * HAND_YAW_RANGE_RAD
    assert single.sum() > 50 and np.abs(cmd[single]).max() > 0.02  # commanded while one hand holds ...
    assert np.all(a[~single][:, 8:] == 0.0)  # ... and left at 0 (ignored) otherwise
    # the settings and the plan are the hand-yaw expert's
    p = expert_params("along_rail", hand_yaw=True)
    assert all(getattr(p, k) == v for k, v in HAND_YAW_EXPERT.items())
    assert plan_for("along_rail", True).plan is not plan_for("along_rail").plan


def test_shadow_replans_observe_without_acting():
    # issue 23's replan measure: replans from the states the expert visits, none acted on. The
    # episode is the same bit for bit with and without the observer, and each try is logged.
    from baselines.expert.replanning import ShadowReplans
    from baselines.expert.rollout import plan_for, rollout

    res = plan_for("along_rail", True)
    with pytest.raises(ValueError, match="every_s"):
        ShadowReplans(res, every_s=0.0)
    obs = ShadowReplans(res, every_s=4.0)
    kw = dict(scenario="along_rail", env_kwargs={"hand_yaw": True}, paper_controllers=False)
    seen = rollout("EvaHandrail-v0", 1000, on_step=obs, **kw).metrics
    plain = rollout("EvaHandrail-v0", 1000, **kw).metrics
    assert seen["final_error_m"] == plain["final_error_m"] and seen["success"] == plain["success"]
    assert [round(r["t_s"]) for r in obs.log] == [0, 4, 8]
    for r in obs.log:
        assert set(r) >= {"success", "reason", "solve_time_s", "iterations", "terminal_set", "refused", "drift_m"}
        assert r["success"] or r["reason"]
