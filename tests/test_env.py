"""EvaHandrail-v0 and siblings: spec conformance, determinism, bad input, reward, physics of crawling."""
from __future__ import annotations

import os

import gymnasium as gym
import mujoco
import numpy as np
import pytest

import eva_gym  # noqa: F401  (registers the ids)
from eva_gym.env import FAILURES, OBS_DIM, EvaHandrailEnv
from eva_gym.latch import nearest_graspable
from eva_gym.rewards import REWARD_TERMS
from eva_gym.scenario import Pose, ScenarioError, load_scenario
from eva_gym.env import HAND_YAW_RANGE_RAD
from eva_gym.trackers import CartesianImpedanceTracker, HandTracker, JointServoTracker, relative_yaw

IDS = ("EvaHandrail-v0", "EvaMultiHandrail-v0", "EvaReach-v0")
MODES = ("hand_target", "joint_torque")


def _hold_action(env, grasp=1.0):
    """Zero targets (the nominal grasp points) or zero torques, both grasp commands = ``grasp``."""
    n = env.action_space.shape[0]
    a = np.zeros(n, np.float32)
    a[[3, 7] if n in (8, 10) else [14, 15]] = grasp
    return a


# ----------------------------------------------------------------------------- spec conformance
@pytest.mark.parametrize("env_id", IDS)
@pytest.mark.parametrize("mode", MODES)
def test_check_env_gymnasium_and_sb3(env_id, mode):
    from gymnasium.utils.env_checker import check_env
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    env = gym.make(env_id, control_mode=mode)
    check_env(env.unwrapped, skip_render_check=True)
    sb3_check_env(env.unwrapped, warn=True)
    assert env.unwrapped.observation_space.shape == (OBS_DIM,)
    assert env.unwrapped.action_space.shape == ((8,) if mode == "hand_target" else (16,))
    env.close()


def test_make_with_module_prefix_and_defaults():
    env = gym.make("eva_gym:EvaHandrail-v0")
    u = env.unwrapped
    assert u.scenario.name == "along_rail" and u.control_mode == "hand_target"
    assert u.dt == pytest.approx(u.frame_skip * u.model.opt.timestep)
    assert u.max_episode_steps == round(u.scenario.duration / u.dt)
    assert gym.make("EvaMultiHandrail-v0").unwrapped.scenario.name == "multi_rail"
    assert gym.make("EvaReach-v0").unwrapped.scenario.name == "reach"
    # max_episode_steps follows the scenario's T and frame_skip
    e2 = gym.make("EvaHandrail-v0", scenario="consistency", frame_skip=10).unwrapped
    assert e2.max_episode_steps == round(load_scenario("consistency").duration / 0.010)


def test_observation_structure_and_reset_values():
    env = gym.make("EvaHandrail-v0").unwrapped
    obs, info = env.reset(seed=0)
    S = env.observation_structure
    assert sum(s.stop - s.start for s in S.values()) == OBS_DIM == obs.size
    r = env.robot
    hand_B = obs[S["hand_positions_B"]].reshape(2, 3)
    np.testing.assert_allclose(hand_B, np.stack([r.p_bar_B["left"], r.p_bar_B["right"]]), atol=1e-9)
    np.testing.assert_array_equal(obs[S["latched"]], [1.0, 1.0])
    assert obs[S["time_left"]][0] == 1.0
    goal = r.torso_position_W(env.scenario.goal, env.scenario.surface)
    np.testing.assert_allclose(obs[S["torso_position_error_W"]], info["torso_position_W"] - goal, atol=1e-12)
    # goal yaw -0.25: the rotation error is +0.25 about z
    np.testing.assert_allclose(obs[S["torso_rotation_error"]], [0, 0, 0.25], atol=1e-9)
    # rails run through the nominal grasp points: nearest rail point == the hand, within the weld creep
    np.testing.assert_allclose(obs[S["hand_to_rail_B"]], 0.0, atol=1e-6)
    assert info["latched"]["left"]["graspable"] == 0 and info["latched"]["right"]["graspable"] == 1


def test_nearest_points_match_latch_geometry():
    rng = np.random.default_rng(0)
    for name in ("multi_rail", "surface", "grasp_reach"):
        env = EvaHandrailEnv(name) if name != "grasp_reach" else EvaHandrailEnv(name, task="reach")
        pts = rng.uniform([-0.6, -0.6, -0.2], [1.9, 0.6, 1.0], size=(50, 3))
        q, dist = env.nearest_points_W(pts)
        for i, p in enumerate(pts):
            hit = nearest_graspable(env.scenario, p)
            np.testing.assert_allclose(q[i], hit.point_W, atol=1e-12)
            assert dist[i] == pytest.approx(hit.distance, abs=1e-12)


# ----------------------------------------------------------------------------- vectorization
def test_make_vec_async_and_sb3_subproc():
    from stable_baselines3.common.vec_env import SubprocVecEnv

    venv = gym.make_vec("EvaReach-v0", num_envs=2, vectorization_mode="async")
    obs, _ = venv.reset(seed=[1, 2])
    assert obs.shape == (2, OBS_DIM)
    assert not np.array_equal(obs[0], obs[1])  # reach randomizes the free arm
    for _ in range(3):
        obs, rew, term, trunc, info = venv.step(venv.action_space.sample())
    assert np.isfinite(obs).all() and rew.shape == (2,)
    venv.close()

    # "eva_gym:" imports the package (and registers the ids) in the fresh worker processes
    sb = SubprocVecEnv([lambda: gym.make("eva_gym:EvaHandrail-v0") for _ in range(2)])
    o = sb.reset()
    o, r, d, infos = sb.step(np.zeros((2, 8), np.float32))
    assert o.shape == (2, OBS_DIM) and np.isfinite(o).all() and len(infos) == 2
    sb.close()


# ----------------------------------------------------------------------------- determinism
@pytest.mark.parametrize("env_id", IDS)
def test_same_seed_same_actions_bitwise(env_id):
    def rollout(seed):
        env = gym.make(env_id, goal_noise_m=0.1, goal_yaw_noise_rad=0.2)
        obs, _ = env.reset(seed=seed)
        env.action_space.seed(123)
        out = [obs]
        for _ in range(25):
            obs, *_ = env.step(env.action_space.sample())
            out.append(obs)
        return np.stack(out)

    a, b, c = rollout(7), rollout(7), rollout(8)
    assert np.array_equal(a, b)
    assert not np.array_equal(a[0], c[0])  # goal noise (and reach's arm noise) differ with the seed


def test_paper_tasks_not_randomized_by_default():
    env = gym.make("EvaHandrail-v0")
    o1, _ = env.reset(seed=1)
    o2, _ = env.reset(seed=2)
    assert np.array_equal(o1, o2)


# ----------------------------------------------------------------------------- bad input
def test_bad_actions():
    env = gym.make("EvaHandrail-v0")
    env.reset(seed=0)
    a = np.zeros(8)
    a[5] = np.nan
    with pytest.raises(ValueError, match=r"index \[5\]"):
        env.step(a)
    a[5] = np.inf
    with pytest.raises(ValueError, match=r"index \[5\]"):
        env.step(a)
    with pytest.raises(ValueError, match=r"shape \(8,\)"):
        env.step(np.zeros(7))
    with pytest.raises(ValueError, match=r"shape \(8,\)"):
        env.step(np.zeros((2, 8)))


def test_out_of_range_actions_are_clipped():
    def run(scale):
        env = gym.make("EvaReach-v0")
        env.reset(seed=3)
        a = np.array([0.4, -0.7, 0.9, 1.0, 0.8, -1.0, 0.3, -1.0]) * scale
        return np.stack([env.step(a)[0] for _ in range(5)])

    clipped = np.clip(np.array([0.4, -0.7, 0.9, 1.0, 0.8, -1.0, 0.3, -1.0]) * 3.0, -1, 1)
    env = gym.make("EvaReach-v0")
    env.reset(seed=3)
    ref = np.stack([env.step(clipped)[0] for _ in range(5)])
    assert np.array_equal(run(3.0), ref)


def test_bad_arguments_name_allowed_values():
    with pytest.raises(ScenarioError, match="built-ins: along_rail"):
        gym.make("EvaHandrail-v0", scenario="no_such_task")
    with pytest.raises(TypeError, match="allowed: .*control_mode"):
        gym.make("EvaHandrail-v0", contol_mode="hand_target")
    with pytest.raises(ValueError, match=r"control_mode: expected one of \['hand_target', 'joint_torque'\]"):
        gym.make("EvaHandrail-v0", control_mode="velocity")
    with pytest.raises(ValueError, match="progress_weight"):
        gym.make("EvaHandrail-v0", progress_weight=-1.0)
    with pytest.raises(ValueError, match="frame_skip"):
        gym.make("EvaHandrail-v0", frame_skip=0)
    with pytest.raises(ValueError, match="goal_noise_m"):
        gym.make("EvaHandrail-v0", goal_noise_m=2.0)
    with pytest.raises(ValueError, match="render_mode"):
        gym.make("EvaHandrail-v0", render_mode="video")
    with pytest.raises(ValueError, match="task"):
        gym.make("EvaHandrail-v0", task="fly")
    with pytest.raises(TypeError, match="HandTracker"):
        gym.make("EvaHandrail-v0", tracker=object())


# ----------------------------------------------------------------------------- reward
@pytest.mark.parametrize("env_id", IDS)
def test_reward_terms_add_up(env_id):
    env = gym.make(env_id, distance_weight=0.5, grasp_weight=0.5)
    env.reset(seed=4)
    env.action_space.seed(4)
    seen = {k: False for k in REWARD_TERMS}
    for t in range(120):
        a = env.action_space.sample() if t % 2 else _hold_action(env.unwrapped) * 0.2
        obs, r, term, trunc, info = env.step(a)
        parts = [info[f"reward_{k}"] for k in REWARD_TERMS]
        assert r == pytest.approx(sum(parts), abs=1e-12)
        for k, v in zip(REWARD_TERMS, parts):
            seen[k] |= v != 0.0
        if term or trunc:
            break
    assert seen["progress"] and seen["distance"] and seen["torso_velocity"]


def test_reward_term_values():
    env = gym.make("EvaHandrail-v0", progress_weight=2.0, torso_velocity_weight=3.0, contact_force_weight=4.0)
    u = env.unwrapped
    env.reset(seed=0)
    d0 = u._goal_distance
    obs, r, *_, info = env.step(_hold_action(u))
    assert info["reward_progress"] == pytest.approx(2.0 * (d0 - info["goal_distance"]), abs=1e-12)
    v = u.data.qvel[0:3]
    sig = np.asarray(u.scenario.weights.torso_velocity)
    assert info["reward_torso_velocity"] == pytest.approx(-3.0 * u.dt * float(sig @ (v * v)), abs=1e-15)
    f = np.stack([info["wrench_W"][h][:3] for h in ("left", "right")]) / u.robot.grip_force_limit_N
    sf = np.asarray(u.scenario.weights.force)
    assert info["reward_contact_force"] == pytest.approx(-4.0 * u.dt * float(np.sum(sf * f * f)), abs=1e-15)


# ----------------------------------------------------------------------------- termination
def test_success_at_goal():
    sc = load_scenario("along_rail")
    at_goal = sc.replace(goal=Pose(sc.start.position, sc.start.rpy))
    env = gym.make("EvaHandrail-v0", scenario=at_goal, success_weight=7.0)
    env.reset(seed=0)
    obs, r, term, trunc, info = env.step(_hold_action(env.unwrapped))
    assert term and info["is_success"] and info["failure"] is None
    assert info["reward_success"] == 7.0


def test_no_success_without_a_grasp():
    sc = load_scenario("along_rail")
    at_goal = sc.replace(goal=Pose(sc.start.position, sc.start.rpy))
    env = gym.make("EvaHandrail-v0", scenario=at_goal)
    env.reset(seed=0)
    obs, r, term, trunc, info = env.step(_hold_action(env.unwrapped, grasp=-1.0))  # releases both
    assert [e["kind"] for e in info["grasp_events"]] == ["release", "release"]
    assert not info["is_success"]


def test_failures_are_classified():
    env = gym.make("EvaHandrail-v0")
    u = env.unwrapped
    # diverged: a blown-up state ends the episode with finite observations, no exception
    env.reset(seed=0)
    u.data.qvel[:] = 1e12
    obs, r, term, trunc, info = env.step(_hold_action(u))
    assert term and info["failure"] == "diverged" and np.isfinite(obs).all() and np.isfinite(r)
    obs, r, term, trunc, info = env.step(_hold_action(u))  # stepping on does not raise
    assert np.isfinite(obs).all()

    # surface_too_close: torso pushed below the safety distance
    env.reset(seed=0)
    u.latch.reset()
    u.data.qpos[2] = u.robot.safety_distance_m - 0.05
    mujoco.mj_forward(u.model, u.data)
    obs, r, term, trunc, info = env.step(_hold_action(u, grasp=-1.0))
    assert term and info["failure"] == "surface_too_close"
    assert info["reward_failure"] == -u.reward_weights.failure

    # floated_away: no hand latched, torso far above every rail
    env.reset(seed=0)
    u.latch.reset()
    u.data.qpos[2] = 3.0
    mujoco.mj_forward(u.model, u.data)
    obs, r, term, trunc, info = env.step(_hold_action(u, grasp=-1.0))
    assert term and info["failure"] == "floated_away"


def test_contact_that_is_not_a_grasp_is_reported_priced_and_fails_when_hard():
    env = gym.make("EvaHandrail-v0", collision_weight=2.0)
    u = env.unwrapped
    _, info = env.reset(seed=0)
    assert info["contact_impulse"] == 0.0 and info["reward_collision"] == 0.0
    # holding both rails touches nothing: the latch carries the held rail, no contact
    for _ in range(25):
        _, _, term, _, info = env.step(_hold_action(u))
        assert info["contact_impulse"] == 0.0 and not term
    # both hands open, the whole robot sinking at 0.4 m/s: the fingers strike the surface
    env.reset(seed=0)
    env.step(_hold_action(u, grasp=-1.0))
    qvel = np.zeros(u.model.nv)
    qvel[2] = -0.4
    u.set_state(u.data.qpos.copy(), qvel)
    total, steps = 0.0, 0
    for steps in range(1, 30):
        _, r, term, _, info = env.step(_hold_action(u, grasp=-1.0))
        total += info["contact_impulse"]
        assert info["reward_collision"] == pytest.approx(-2.0 * info["contact_impulse"], abs=1e-12)
        if term:
            break
    assert term and info["failure"] == "collision"
    # the impulse over the window is what stops a 115 kg robot at 0.4 m/s (46 N s) in part, > 11.1 N s
    assert u.window_impulse_Ns > u.robot.collision_impulse_limit_Ns
    assert total > u.robot.collision_impulse_limit_Ns and total < u.robot.total_mass_kg * 0.4 * 2.1
    assert info["reward_failure"] == -u.reward_weights.failure


def test_a_soft_touch_is_priced_but_no_failure():
    env = gym.make("EvaHandrail-v0")
    u = env.unwrapped
    env.reset(seed=0)
    env.step(_hold_action(u, grasp=-1.0))
    qvel = np.zeros(u.model.nv)
    qvel[2] = -0.03  # 3 cm/s: about 3.4 N s of momentum to take out, below the limit
    u.set_state(u.data.qpos.copy(), qvel)
    total = 0.0
    for _ in range(60):
        _, _, term, _, info = env.step(_hold_action(u, grasp=-1.0))
        total += info["contact_impulse"]
        assert info["failure"] != "collision"
    assert 1.0 < total < u.robot.collision_impulse_limit_Ns
    assert info["reward_collision"] <= 0.0


def test_a_hand_that_holds_the_surface_is_not_a_collision():
    env = gym.make("EvaHandrail-v0", scenario="surface")
    u = env.unwrapped
    env.reset(seed=0)
    assert all(u.latched)
    for _ in range(10):
        _, _, term, _, info = env.step(_hold_action(u))
        assert info["contact_impulse"] == 0.0 and not term
    # the held grippers 1 cm into the surface and moving into it: contact forces on them
    qpos, qvel = u.data.qpos.copy(), np.zeros(u.model.nv)
    qpos[2] -= 0.045
    qvel[2] = -0.3
    u.set_state(qpos, qvel)
    u.data.eq_active[:] = 0  # welds off, holds kept: the contacts alone carry the hands (forces > 0)
    mujoco.mj_forward(u.model, u.data)
    f, raw = np.zeros(6), 0.0
    for i in range(u.data.ncon):
        mujoco.mj_contactForce(u.model, u.data, i, f)
        raw += np.linalg.norm(f[:3])
    assert raw > 10.0
    u.contact_impulse_Ns = 0.0
    u._count_contacts()
    assert u.contact_impulse_Ns == 0.0  # both hands hold the surface: their contact is the grasp
    u.latch.release("left")
    mujoco.mj_forward(u.model, u.data)
    u._count_contacts()
    assert u.contact_impulse_Ns > 0.0  # the free left hand's fingers on the surface are a strike


def test_truncated_at_T():
    env = gym.make("EvaReach-v0")
    u = env.unwrapped
    env.reset(seed=0)
    a = _hold_action(u, grasp=-1.0)
    a[3] = 1.0  # the left hand holds, the right stays open: never succeeds
    for t in range(u.max_episode_steps):
        obs, r, term, trunc, info = env.step(a)
        assert not term
        if trunc:
            break
    assert trunc and t == u.max_episode_steps - 1
    assert u.data.time == pytest.approx(u.scenario.duration)
    assert obs[u.observation_structure["time_left"]][0] == 0.0


# ----------------------------------------------------------------------------- physics
def scripted_crawl(env, n_ramp=25, n_pull=50):
    """One crawl cycle: move each hand in turn 0.15 m forward and re-grasp, then pull both back.

    The torso height is held by lowering both hand targets when the torso sinks (a P-term on the
    observation's z error). Returns the last info.
    """
    S = env.unwrapped.observation_structure
    state = {"obs": env.reset(seed=0)[0], "info": None}

    def run(lx, rx, lg, rg, n):
        for _ in range(n):
            az = float(np.clip(15.0 * state["obs"][S["torso_position_error_W"]][2], -1, 1))
            obs, _, term, trunc, info = env.step(np.array([lx, 0, az, lg, rx, 0, az, rg], np.float32))
            state["obs"], state["info"] = obs, info
            assert not term, info["failure"]

    for k in range(n_ramp):
        run(0.0, (k + 1) / n_ramp, 1, -1, 1)
    run(0.0, 1.0, 1, -1, 10)
    run(0.0, 1.0, 1, 1, 10)
    for k in range(n_ramp):
        run((k + 1) / n_ramp, 1.0, -1, 1, 1)
    run(1.0, 1.0, -1, 1, 10)
    run(1.0, 1.0, 1, 1, 10)
    for k in range(n_pull):
        x = 1.0 - 2.0 * (k + 1) / n_pull
        run(x, x, 1, 1, 1)
    run(-1.0, -1.0, 1, 1, 10)
    return state["info"]


def test_scripted_crawl_moves_torso_forward():
    env = gym.make("EvaHandrail-v0")
    x0 = env.unwrapped.robot.torso_position_W(env.unwrapped.scenario.start, env.unwrapped.scenario.surface)[0]
    info = scripted_crawl(env)
    assert info["torso_position_W"][0] - x0 > 0.2  # the pull's 0.3 m stroke, less the servos' lag
    assert info["latched"]["left"]["held"] and info["latched"]["right"]["held"]
    assert info["latched"]["right"]["s"] > 0.4 + 0.3  # re-grasped ahead of the start point (rail from x=-0.4)
    assert abs(info["torso_rpy"][1]) < 0.1  # the tilt task keeps the torso level


def test_scripted_reach_latches():
    env = gym.make("EvaReach-v0")
    u = env.unwrapped
    S = u.observation_structure
    for seed in range(3):
        obs, _ = env.reset(seed=seed)
        for _ in range(60):
            hp = obs[S["hand_positions_B"]].reshape(2, 3)[1]
            h2r = obs[S["hand_to_rail_B"]].reshape(2, 3)[1]
            a = np.zeros(8, np.float32)
            a[3] = 1.0
            a[4:7] = np.clip((hp + h2r - u._p_bar[1]) / u._eps, -1, 1)
            a[7] = 1.0 if np.linalg.norm(h2r) < 0.02 else -1.0
            obs, r, term, trunc, info = env.step(a)
            if term:
                break
        assert info["is_success"] and info["reward_success"] > 0
        assert any(e["kind"] == "grasp" and e["hand"] == "right" for e in info["grasp_events"])


def test_default_tracker_reaches_targets():
    env = gym.make("EvaReach-v0", reset_noise_scale=0.0)
    u = env.unwrapped
    env.reset(seed=0)
    a = np.array([0, 0, 0, 1, 0.5, 0.5, -0.5, -1], np.float32)
    for _ in range(40):
        obs, *_ = env.step(a)
    target = u._p_bar[1] + u._eps * a[4:7]
    hand = obs[u.observation_structure["hand_positions_B"]].reshape(2, 3)[1]
    assert np.linalg.norm(hand - target) < 0.01


def _single_support_push(tracker, n_ramp=100, n_hold=25):
    """Left hand lets go, the right holds; its target slides back along torso x (the torso is pushed
    forward through a hand 0.25 m beside its CoM). Torso yaw change (per step), relative yaw of the
    right hand at the end minus at the start, torso displacement."""
    env = gym.make("EvaHandrail-v0", tracker=tracker)
    u = env.unwrapped
    env.reset(seed=0)
    yaw = lambda: float(np.arctan2(u.data.xmat[u.torso_body_id][3], u.data.xmat[u.torso_body_id][0]))  # noqa: E731
    y0, x0 = yaw(), u.data.xpos[u.torso_body_id].copy()
    psi0 = tracker.relative_yaw(u.data)[1]
    a = _hold_action(u)
    a[3] = -1.0
    dyaw = []
    for k in range(5 + n_ramp + n_hold):
        a[4] = -min(1.0, max(0, k - 4) / n_ramp)
        _, _, term, _, info = env.step(a)
        assert not term, info["failure"]
        assert info["latched"]["right"]["held"] and not info["latched"]["left"]["held"]
        dyaw.append(yaw() - y0)
    return np.array(dyaw), tracker.relative_yaw(u.data)[1] - psi0, u.data.xpos[u.torso_body_id] - x0


def test_yaw_hold_in_single_support():
    free, dpsi_free, d_free = _single_support_push(JointServoTracker())  # default: yaw about the grip free
    held, dpsi_held, d_held = _single_support_push(JointServoTracker(hold_yaw_weight_m=1.0))
    # the push went through in both: the torso moved forward along the rail
    assert d_free[0] > 0.1 and d_held[0] > 0.1
    # the welded hand does not turn in the world: the torso's yaw is minus the hand's relative yaw
    assert abs(dpsi_free + free[-1]) < 2e-3 and abs(dpsi_held + held[-1]) < 2e-3
    # measured: free 0.168 rad peak, 0.147 at the end; held 0.036 peak (0.044 with yaw_damping_s=0) (a 12 N m wrist-yaw joint
    # and the servo's stiffness bound the hold, so not zero)
    assert np.abs(free).max() > 0.12
    assert np.abs(held).max() < 0.35 * np.abs(free).max()
    assert abs(held[-1]) < 0.4 * abs(free[-1])


def test_yaw_hold_off_in_double_support_and_validated():
    # with both hands held the hold is off: the same steps, bit for bit, as the default tracker
    def run(tracker):
        env = gym.make("EvaHandrail-v0", tracker=tracker)
        env.reset(seed=0)
        a = _hold_action(env.unwrapped)
        out = []
        for k in range(40):
            a[0] = a[4] = -0.5 * min(1.0, k / 20)
            out.append(env.step(a)[0])
        return np.array(out)
    assert np.array_equal(run(JointServoTracker()), run(JointServoTracker(hold_yaw_weight_m=1.0)))
    assert not np.array_equal(run(JointServoTracker()),
                              run(JointServoTracker(hold_yaw_weight_m=1.0, hold_yaw_double_support=True)))
    for kw in ({"hold_yaw_weight_m": -1.0}, {"hold_yaw_weight_m": float("nan")}, {"max_yaw_error_rad": 0.0}):
        with pytest.raises(ValueError, match=next(iter(kw))):
            JointServoTracker(**kw)


def test_per_physics_step_tracker_protocol():
    tracker = CartesianImpedanceTracker()
    assert isinstance(tracker, HandTracker) and isinstance(JointServoTracker(), HandTracker)
    env = gym.make("EvaReach-v0", tracker=tracker, reset_noise_scale=0.0)
    u = env.unwrapped
    env.reset(seed=0)
    a = np.array([0, 0, 0, 1, 0.0, 0.8, 0.0, -1], np.float32)
    S = u.observation_structure
    y0 = env.step(a)[0][S["hand_positions_B"]][4]
    for _ in range(30):
        obs, *_ = env.step(a)
    y = obs[S["hand_positions_B"]][4]
    target_y = u._p_bar[1][1] + u._eps[1] * 0.8
    assert abs(y - target_y) < 0.5 * abs(y0 - target_y) + 0.01  # moved most of the way
    assert np.isfinite(obs).all()


def test_joint_torque_mode_drives_joints():
    env = gym.make("EvaReach-v0", control_mode="joint_torque", frame_skip=1, reset_noise_scale=0.0)
    u = env.unwrapped
    env.reset(seed=0)
    a = _hold_action(u)
    a[15] = -1.0
    a[7 + 3] = 0.5  # right elbow +43.5 N m
    elbow, dof = u.robot.actuator_ids["right"][3], u.robot.dof_adr["right"][3]
    for _ in range(20):
        w0 = u.data.qvel[dof]
        obs, *_ = env.step(a)
    S = u.observation_structure
    assert obs[S["joint_velocities"]][10] > 0.1
    # the drive's current loop: the torque asked for, inside the torque-speed envelope at the
    # step's speed (the elbow passes its 1.09 rad/s corner in these 20 ms)
    assert w0 > 1.09 and u.data.actuator_force[elbow] < 0.5 * 87.0
    assert u.data.actuator_force[elbow] == pytest.approx(min(0.5 * 87.0, 174.0 - 80.0 * w0), abs=1e-9)
    assert u.dt == pytest.approx(0.001)


# ----------------------------------------------------------------------------- rendering
@pytest.mark.parametrize("mode", ["rgb_array", "depth_array"])
def test_render_headless(mode):
    env = gym.make("EvaHandrail-v0", render_mode=mode, width=96, height=64)
    env.reset(seed=0)
    img = env.render()
    if mode == "rgb_array":
        assert img.shape == (64, 96, 3) and img.dtype == np.uint8 and img.std() > 1.0
    else:
        assert img.shape == (64, 96)
        # the head camera looks down at the hands and the surface ~0.5-3 m away
        assert 0.05 < float(np.median(img)) < 5.0
    env.close()


# ----------------------------------------------------------------------------- fuzz and memory
def _fuzz(env_id, episodes, max_steps, seed):
    rng = np.random.default_rng(seed)
    env = gym.make(env_id)
    counts = {f: 0 for f in (*FAILURES, "success", "truncated", "running")}
    for ep in range(episodes):
        obs, _ = env.reset(seed=int(rng.integers(2**31)))
        env.action_space.seed(int(rng.integers(2**31)))
        assert np.isfinite(obs).all()
        for _ in range(max_steps):
            obs, r, term, trunc, info = env.step(env.action_space.sample())
            assert np.isfinite(obs).all() and np.isfinite(r)
            assert info["failure"] in (None, *FAILURES)
            assert not (info["is_success"] and info["failure"])
            if term:
                assert info["is_success"] or info["failure"] in FAILURES
                counts["success" if info["is_success"] else info["failure"]] += 1
                break
            if trunc:
                counts["truncated"] += 1
                break
        else:
            counts["running"] += 1
    env.close()
    return counts


@pytest.mark.parametrize("env_id", IDS)
def test_fuzz_short(env_id):
    counts = _fuzz(env_id, episodes=20, max_steps=40, seed=11)
    assert sum(counts.values()) == 20


@pytest.mark.slow
@pytest.mark.parametrize("env_id", IDS)
def test_fuzz_200_episodes(env_id):
    counts = _fuzz(env_id, episodes=200, max_steps=10_000, seed=12)
    assert sum(counts.values()) == 200 and counts["running"] == 0


@pytest.mark.slow
def test_memory_flat_over_100k_steps():
    def rss_mb():
        with open(f"/proc/{os.getpid()}/status") as f:
            for line in f:
                if line.startswith("VmRSS:"):
                    return int(line.split()[1]) / 1024.0
        raise RuntimeError("no VmRSS")

    env = gym.make("EvaHandrail-v0")
    env.reset(seed=0)
    env.action_space.seed(0)
    for _ in range(5_000):  # warm up allocator and caches
        if any(env.step(env.action_space.sample())[2:4]):
            env.reset()
    before = rss_mb()
    for _ in range(100_000):
        if any(env.step(env.action_space.sample())[2:4]):
            env.reset()
    assert rss_mb() - before < 20.0


def test_info_rpy_matches_robot_convention():
    from eva_gym.robot import matrix_to_rpy

    env = gym.make("EvaHandrail-v0")
    env.reset(seed=0)
    env.action_space.seed(0)
    for _ in range(20):
        info = env.step(env.action_space.sample())[4]
        u = env.unwrapped
        np.testing.assert_allclose(info["torso_rpy"], matrix_to_rpy(u.data.xmat[u.torso_body_id]), atol=1e-14)


def test_refused_grasp_reported_on_rising_edge_only():
    env = gym.make("EvaReach-v0")
    env.reset(seed=0)
    a = np.zeros(8, np.float32)
    a[3], a[7] = 1.0, 1.0  # right hand starts > 6 cm from its rail: refused
    kinds = [[(e["hand"], e["kind"]) for e in env.step(a)[4]["grasp_events"]] for _ in range(3)]
    assert kinds[0] == [("right", "refused")] and kinds[1] == [] and kinds[2] == []
    a[7] = -1.0
    env.step(a)
    a[7] = 1.0
    ev = env.step(a)[4]["grasp_events"]
    assert [(e["hand"], e["kind"]) for e in ev] == [("right", "refused")] and "capture" in ev[0]["reason"]


def test_reach_from_free_floating_scenario():
    env = gym.make("EvaReach-v0", scenario="grasp_reach")
    u = env.unwrapped
    obs, info = env.reset(seed=0)
    assert not u.latched.any()
    from eva_gym.tasks import REACH_OPEN_GRIPPER_M

    assert info["goal_distance"] == pytest.approx(u.rail_dist_m.min() + REACH_OPEN_GRIPPER_M)
    assert info["goal_distance"] > 2 * u.robot.capture_distance_m


def test_grasp_term_counts_latches_and_releases():
    env = gym.make("EvaReach-v0")
    u = env.unwrapped
    assert u.reward_weights.grasp == 2.0 and gym.make("EvaHandrail-v0").unwrapped.reward_weights.grasp == 0.0
    env.reset(seed=0)
    a = np.zeros(8, np.float32)
    a[3], a[7] = -1.0, -1.0  # let go of the left rail
    info = env.step(a)[4]
    assert [e["kind"] for e in info["grasp_events"]] == ["release"] and info["reward_grasp"] == -2.0
    a[3] = 1.0  # the left hand is still on its rail and slow: it latches again
    info = env.step(a)[4]
    assert [e["kind"] for e in info["grasp_events"]] == ["grasp"] and info["reward_grasp"] == 2.0


def test_public_accessors():
    env = gym.make("EvaHandrail-v0", goal_noise_m=0.1)
    env.reset(seed=3)
    u = env.unwrapped
    m = u.model
    assert u.torso_body_id == m.body("torso").id
    assert u.grasp_site_ids == (m.site("left_grasp_site").id, m.site("right_grasp_site").id)
    names = [m.actuator(i).name for i in u.arm_actuator_ids]
    assert names[0] == "left_shoulder_pitch" and names[-1] == "right_wrist_yaw" and len(names) == 14
    obs = u._obs
    s = u.observation_structure
    np.testing.assert_allclose(u.data.xpos[u.torso_body_id] - u.goal_position_W, obs[s["torso_position_error_W"]])
    assert np.linalg.norm(u.goal_position_W[:2] - [0.6, 0.0]) > 0  # goal noise applied
    np.testing.assert_allclose(np.linalg.norm(u.goal_quat_wxyz), 1.0)
    u.goal_position_W[0] = 99.0  # a copy: the env's goal is not changed through it
    assert u.goal_position_W[0] != 99.0
    env.close()


def test_set_state_observes_the_new_state_and_checks_its_input():
    env = gym.make("EvaHandrail-v0")
    u = env.unwrapped
    env.reset(seed=0)
    sl = u.observation_structure
    qvel = u.data.qvel.copy()
    qvel[0] += 0.02  # the torso's x velocity (world frame, free joint)
    obs = u.set_state(u.data.qpos.copy(), qvel)
    assert obs[sl["torso_linear_velocity_W"]][0] == pytest.approx(qvel[0])
    np.testing.assert_array_equal(obs, u._obs)
    assert u.latch.holds["left"] is not None and u.latch.holds["right"] is not None
    with pytest.raises(ValueError, match=r"qpos must have shape"):
        u.set_state(u.data.qpos[:-1], qvel)
    bad = qvel.copy()
    bad[3] = np.nan
    with pytest.raises(ValueError, match=r"qvel has a non-finite value at index \[3\]"):
        u.set_state(u.data.qpos, bad)


# ----------------------------------------------------------------------------- bad input (issue 24)
def test_bool_actions_are_numbers():
    env_b, env_f = gym.make("EvaHandrail-v0"), gym.make("EvaHandrail-v0")
    env_b.reset(seed=0), env_f.reset(seed=0)
    a = np.array([True, False, True, True, False, False, True, True])
    ob, rb, *_ = env_b.step(a)
    of, rf, *_ = env_f.step(a.astype(np.float64))
    assert np.array_equal(ob, of) and rb == rf
    env_b.close(), env_f.close()


@pytest.mark.parametrize("kwargs,field", [({"width": -10, "render_mode": "rgb_array"}, "width"), ({"height": 0}, "height"),
                                          ({"width": 5000}, "width"), ({"height": 2.5}, "height"),
                                          ({"camera_name": "nope"}, "camera_name"), ({"camera_name": 3}, "camera_name")])
def test_render_arguments_checked_in_the_constructor(kwargs, field):
    with pytest.raises(ValueError, match=field):
        gym.make("EvaHandrail-v0", **kwargs)


def test_unreachable_goal_is_refused_with_the_planners_test():
    far = load_scenario("along_rail").replace(goal={"position": [10.0, 0.0], "rpy": [0, 0, 0]})
    with pytest.raises(ScenarioError, match="goal: unreachable.*Eq. 13 box"):
        gym.make("EvaHandrail-v0", scenario=far)


# ----------------------------------------------------------------------------- hand_yaw action
def _torso_yaw(u) -> float:
    R = u.data.xmat[u.torso_body_id].reshape(3, 3)
    return float(np.arctan2(R[1, 0], R[0, 0]))


def _single_support_yaw_command(dpsi: float, steps: int = 150):
    """Left hand lets go, the right holds, the right hand's relative yaw is commanded to its value
    at the release plus ``dpsi``: (torso yaw change, the right hand's psi minus its command) at the
    end, and the largest torso yaw change on the way."""
    env = gym.make("EvaHandrail-v0", hand_yaw=True)
    u = env.unwrapped
    env.reset(seed=0)
    a = _hold_action(u)
    a[3] = -1.0
    psi0 = u.tracker.relative_yaw(u.data)[1]
    y0 = _torso_yaw(u)
    a[9] = (psi0 + dpsi) / HAND_YAW_RANGE_RAD
    peak = 0.0
    for _ in range(steps):
        _, _, term, _, info = env.step(a)
        assert not term, info["failure"]
        assert info["latched"]["right"]["held"] and not info["latched"]["left"]["held"]
        peak = max(peak, abs(_torso_yaw(u) - y0))
    return _torso_yaw(u) - y0, u.tracker.relative_yaw(u.data)[1] - (psi0 + dpsi), peak


def test_hand_yaw_turns_the_torso_about_a_single_grip():
    env = gym.make("EvaHandrail-v0", hand_yaw=True)
    assert env.action_space.shape == (10,)
    # the command held at its start value: the torso stays put; 0.15 rad more: within 3 s it has
    # turned by -0.15 (measured: 0.19 at the peak, 1.5 s, then -0.149 at 3 s, psi 0.7 mrad off)
    dyaw0, err0, peak0 = _single_support_yaw_command(0.0)
    dyaw, err, peak = _single_support_yaw_command(0.15)
    assert peak0 < 0.01 and abs(err0) < 0.01
    assert abs(err) < 0.01, err  # the psi reached its command
    assert dyaw == pytest.approx(-0.15, abs=0.01)  # the welded hand does not turn: the torso does
    assert peak < 0.15 + 0.06
    dyaw_n, err_n, _ = _single_support_yaw_command(-0.15)
    assert dyaw_n == pytest.approx(0.15, abs=0.01) and abs(err_n) < 0.01


def test_hand_yaw_ignored_in_double_support_and_validated():
    def run(hand_yaw):
        env = gym.make("EvaHandrail-v0", hand_yaw=hand_yaw)
        env.reset(seed=0)
        a = _hold_action(env.unwrapped)
        rng = np.random.default_rng(0)
        out = []
        for k in range(30):
            a[0] = a[4] = -0.5 * min(1.0, k / 15)
            if hand_yaw:
                a[8:10] = rng.uniform(-1, 1, 2)  # ignored: both hands hold
            out.append(env.step(a)[0])
        return np.array(out)
    assert np.array_equal(run(False), run(True))
    # the angle the command means: relative_yaw of the torso and hand rotations
    env = gym.make("EvaHandrail-v0", hand_yaw=True)
    u = env.unwrapped
    env.reset(seed=0)
    R = u.data.xmat[u.torso_body_id].reshape(3, 3)
    Rh = u.data.xmat[u.model.body("right_link7").id].reshape(3, 3)
    assert relative_yaw(R, Rh) == pytest.approx(u.tracker.relative_yaw(u.data)[1])
    Rz = np.array([[np.cos(0.3), -np.sin(0.3), 0], [np.sin(0.3), np.cos(0.3), 0], [0, 0, 1]])
    assert relative_yaw(R, Rh @ Rz) == pytest.approx(relative_yaw(R, Rh) + 0.3)
    # bad input, before any physics
    with pytest.raises(ValueError, match="hand_yaw"):
        gym.make("EvaHandrail-v0", hand_yaw=True, control_mode="joint_torque")
    with pytest.raises(ValueError, match="hand_yaw.*command_yaw"):
        gym.make("EvaHandrail-v0", hand_yaw=True, tracker=CartesianImpedanceTracker())
    with pytest.raises(ValueError, match="hand_yaw: expected true or false"):
        gym.make("EvaHandrail-v0", hand_yaw="yes")
    with pytest.raises(ValueError, match=r"shape \(10,\)"):
        env.step(np.zeros(8))
    a = _hold_action(u)
    a[8] = np.nan
    with pytest.raises(ValueError, match=r"index \[8\]"):
        env.step(a)
    for kw in ({"yaw_command_weight_m": -1.0}, {"yaw_damping_s": float("nan")}):
        with pytest.raises(ValueError, match=next(iter(kw))):
            JointServoTracker(**kw)


def test_hand_yaw_env_passes_the_checkers():
    from gymnasium.utils.env_checker import check_env
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    env = gym.make("EvaHandrail-v0", hand_yaw=True)
    check_env(env.unwrapped, skip_render_check=True)
    sb3_check_env(env.unwrapped, warn=True)
    crawl = gym.make("EvaCrawl-v1")  # the family with the yaw commands
    assert crawl.action_space.shape == (10,) and crawl.unwrapped.hand_yaw
    check_env(crawl.unwrapped, skip_render_check=True)
    assert gym.make("EvaCrawl-v0").action_space.shape == (8,)


def _free_hand_axes_after_tilt(tracker, pitch=0.12, steps=25):
    """Both hands free, the torso pitched by ``pitch`` (rad) at rest: each hand's gripper-axis angle
    to the world z and to the torso's z after ``steps`` env steps at the nominal targets (rad, (2, 2))."""
    from dataclasses import replace

    from eva_gym.scenario import load_scenario

    sc = load_scenario("along_rail")
    sc = replace(sc, start=replace(sc.start, grasping=()))
    env = gym.make("EvaHandrail-v0", scenario=sc, tracker=tracker)
    u = env.unwrapped
    env.reset(seed=0)
    q = u.data.qpos.copy()
    c, s = np.cos(pitch / 2), np.sin(pitch / 2)
    w, x, y, z = q[3:7]
    q[3:7] = (c * w - s * y, c * x + s * z, c * y + s * w, c * z - s * x)  # q * (rotation about the torso's y)
    u.set_state(q, np.zeros(u.model.nv))
    a = np.zeros(8, np.float32)
    a[3] = a[7] = -1.0  # open: nothing is grasped
    for _ in range(steps):
        _, _, term, _, info = env.step(a)
        assert not term, info["failure"]
    R = u.data.xmat[u.torso_body_id].reshape(3, 3)
    out = np.zeros((2, 2))
    for i, h in enumerate(("left", "right")):
        axis = u.data.xmat[u.model.body(f"{h}_link7").id].reshape(3, 3)[:, 2]
        out[i] = np.arccos(np.clip(axis[2], -1, 1)), np.arccos(np.clip(axis @ R[:, 2], -1, 1))
    return out, float(np.arccos(np.clip(R[2, 2], -1, 1)))


def test_free_hands_level_to_the_surface_normal():
    """free_hand_tilt="surface": a free gripper's axis turns to the world z (the surface normal)
    whatever the torso's tilt; "torso" (the default): it stays parallel to the torso's z. The
    hand-yaw env's default tracker levels (a hand then latches level, and does not hand the
    torso's tilt on to the next stance)."""
    torso, tilt_t = _free_hand_axes_after_tilt(JointServoTracker())
    surface, tilt_s = _free_hand_axes_after_tilt(JointServoTracker(free_hand_tilt="surface"))
    assert 0.08 < tilt_t and 0.08 < tilt_s  # the torso stays tilted (nothing held: no moment to right it)
    assert np.all(torso[:, 1] < 0.02) and np.all(torso[:, 0] > 0.06)  # with the torso's z, not level
    assert np.all(surface[:, 0] < 0.02) and np.all(surface[:, 1] > 0.06)  # level, against the torso's z
    assert gym.make("EvaHandrail-v0", hand_yaw=True).unwrapped.tracker.free_hand_tilt == "surface"
    assert gym.make("EvaCrawl-v1").unwrapped.tracker.free_hand_tilt == "surface"
    assert gym.make("EvaHandrail-v0").unwrapped.tracker.free_hand_tilt == "torso"
    with pytest.raises(ValueError, match="free_hand_tilt"):
        JointServoTracker(free_hand_tilt="world")
