"""EvaCrawl-v0: a drawn task per reset on one compiled model, the layout in the observation."""
import gymnasium as gym
import mujoco
import numpy as np
import pytest

import eva_gym  # noqa: F401
from eva_gym import ScenarioError, load_scenario
from eva_gym.crawl import CRAWL_OBS_DIM, POOL_RAILS, RAIL_MAP_K
from eva_gym.generator import generate


def _make(**kw):
    return gym.make("EvaCrawl-v0", **kw)


def test_each_reset_draws_a_new_task_on_the_same_model():
    env = _make(level=[0, 1, 2])
    u = env.unwrapped
    model = u.model
    names = set()
    for s in range(12):
        obs, info = env.reset(seed=s)
        assert u.model is model and obs.shape == (CRAWL_OBS_DIM,) and env.observation_space.contains(obs)
        assert info["latched"]["left"]["held"] and info["latched"]["right"]["held"]
        names.add(u.scenario.name)
        # the placed rails are where the scenario says, in the model the physics runs
        for i, rail in enumerate(u.scenario.handrails):
            a, b = rail.endpoints_W(u.scenario.surface)
            g = model.geom(f"handrail_{i}").id
            assert np.allclose(u.data.geom_xpos[g], 0.5 * (a + b), atol=1e-9)
            assert model.geom_size[g][1] == pytest.approx(0.5 * np.linalg.norm(b - a))
        assert u.max_episode_steps == int(np.ceil(u.scenario.duration / u.dt - 1e-9))
        # the surface is at the task's height, and the start touches nothing (no rail under the
        # torso's face, no finger on the surface)
        assert u.data.geom_xpos[model.geom("surface").id][2] == pytest.approx(u.scenario.surface.height)
        assert u.data.ncon == 0
    assert len(names) == 12
    # reproducible: the same seed, the same task
    env.reset(seed=3)
    a = u.scenario
    env.reset(seed=3)
    assert u.scenario == a
    env.close()


def test_a_given_task_runs_like_its_own_env():
    # along_rail through options in the pool model: the same observation (first 67 entries) and
    # the same trajectory under the same actions as EvaHandrail-v0
    crawl, ref = _make(), gym.make("EvaHandrail-v0")
    o1, _ = crawl.reset(seed=0, options={"scenario": "along_rail"})
    o2, _ = ref.reset(seed=0)
    assert np.allclose(o1[:67], o2, atol=1e-9)
    rng = np.random.default_rng(0)
    for _ in range(40):
        a = rng.uniform(-0.3, 0.3, 8)
        a[[3, 7]] = 1.0
        o1, r1, *_ = crawl.step(a)
        o2, r2, *_ = ref.step(a)
    assert np.allclose(o1[:67], o2, atol=1e-6) and r1 == pytest.approx(r2, abs=1e-6)
    crawl.close(), ref.close()


def test_rail_map_and_goal_in_the_torso_frame():
    env = _make(level=2)
    u = env.unwrapped
    obs, _ = env.reset(seed=11)
    st = u.observation_structure
    R = u.data.xmat[u.torso_body_id].reshape(3, 3)
    p = u.data.xpos[u.torso_body_id]
    assert np.allclose(obs[st["goal_position_B"]], R.T @ (u.goal_position_W - p))
    rel = u.scenario.goal.yaw - u.scenario.start.yaw
    assert np.allclose(obs[st["goal_yaw_B"]], [np.cos(rel), np.sin(rel)], atol=1e-3)
    n = len(u.scenario.handrails)
    mask = obs[st["rail_map_mask"]]
    assert mask.tolist() == [1.0] * min(n, RAIL_MAP_K) + [0.0] * (RAIL_MAP_K - min(n, RAIL_MAP_K))
    rm = obs[st["rail_map_B"]].reshape(RAIL_MAP_K, 6)
    world = [tuple(np.round(R @ e + p, 6)) for row in rm[mask > 0] for e in (row[:3], row[3:])]
    axes = {tuple(np.round(q, 6)) for r in u.scenario.handrails for q in r.endpoints_W(u.scenario.surface)}
    assert set(world) <= axes and len(world) == 2 * min(n, RAIL_MAP_K)
    # sorted by the segment's distance to the torso origin (the origin of the torso frame)
    def seg_dist(a, b):
        t = np.clip(-a @ (b - a) / ((b - a) @ (b - a)), 0.0, 1.0)
        return np.linalg.norm(a + t * (b - a))
    d = [seg_dist(row[:3], row[3:]) for row in rm[mask > 0]]
    assert d == sorted(d)
    assert all(row[0] <= row[3] for row in rm[mask > 0])
    env.close()


def test_moved_rails_collide_where_they_are():
    # a rail placed under the torso by reset is hit by the torso, one parked is not
    sc = load_scenario("along_rail")
    low = sc.replace(handrails=[r.to_dict() for r in sc.handrails] + [{"start": [-0.4, 0.0], "end": [1.4, 0.0], "standoff": 0.05}],
                     start={"position": [0.0, 0.0, 0.5], "rpy": [0, 0, 0], "grasping": ["left", "right"]})
    env = _make()
    u = env.unwrapped
    env.reset(seed=0, options={"scenario": low})
    d, m = u.data, u.model
    d.qpos[2] -= 0.03  # push the torso's lower face 3 cm into the middle rail
    mujoco.mj_forward(m, d)
    hit = {m.geom(d.contact.geom1[i]).name + "/" + m.geom(d.contact.geom2[i]).name for i in range(d.ncon)}
    assert any("handrail_2" in h and "torso_geom" in h for h in hit)
    env.reset(seed=0, options={"scenario": "along_rail"})
    d.qpos[2] -= 0.03
    mujoco.mj_forward(m, d)
    assert not any("handrail_2" in m.geom(d.contact.geom1[i]).name + m.geom(d.contact.geom2[i]).name for i in range(d.ncon))
    env.close()


@pytest.mark.parametrize("kwargs,match", [({"level": 3}, "level"), ({"level": "0"}, "level"), ({"level": []}, "level"),
                                          ({"scenario": "along_rail"}, "options")])
def test_bad_arguments(kwargs, match):
    with pytest.raises((ValueError, TypeError), match=match):
        _make(**kwargs)


def test_bad_options_name_the_field():
    env = _make()
    too_many = load_scenario("multi_rail")
    rails = [r.to_dict() for r in too_many.handrails] * 2
    with pytest.raises(ScenarioError, match="handrails"):
        env.reset(options={"scenario": too_many.replace(handrails=rails)})
    with pytest.raises(ValueError, match="unknown option"):
        env.reset(options={"scenery": "along_rail"})
    with pytest.raises(ScenarioError, match="duration"):
        env.reset(options={"scenario": {**load_scenario("along_rail").to_dict(), "duration": -1}})
    with pytest.raises(ScenarioError, match="start.grasping"):
        one = load_scenario("along_rail")
        env.reset(options={"scenario": one.replace(start={**one.start.to_dict(), "grasping": ["left"]})})
    obs, info = env.reset(seed=1)  # still usable after a refusal
    assert info["latched"]["left"]["held"]
    env.close()


def test_v0_ids_refuse_options():
    env = gym.make("EvaHandrail-v0")
    with pytest.raises(ValueError, match="EvaCrawl-v0"):
        env.reset(options={"scenario": "multi_rail"})
    env.close()


def test_generated_task_in_yaml_round_trip(tmp_path):
    sc = generate(5, 2)
    path = sc.to_yaml(tmp_path / "t.yaml")
    env = _make()
    env.reset(options={"scenario": str(path)})
    assert env.unwrapped.scenario == load_scenario(path)
    env.close()
    assert len(env.unwrapped.scenario.handrails) <= POOL_RAILS


def test_info_names_the_drawn_task():
    env = _make(level=[1, 2])
    _, info = env.reset(seed=4)
    u = env.unwrapped
    assert generate(info["task_seed"], info["task_level"]) == u.scenario
    _, info = env.step(np.zeros(8))[-1], env.step(np.zeros(8))[-1]
    assert info["task_seed"] == u.task_seed
    _, info = env.reset(options={"scenario": "along_rail"})
    assert (info["task_seed"], info["task_level"]) == (-1, -1)
    env.close()
