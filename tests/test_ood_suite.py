"""The ``ood`` suite (eva_gym/suites/ood/*.yaml): every task loads, is named after its file, passes
the generator's reachability screen, builds, and starts with both hands latched in EvaCrawl-v0.

No planning here (benchmarks/ood_planner.py plans them; results/family/ood_planner.md)."""
from importlib import resources
from pathlib import Path

import gymnasium as gym
import pytest

import eva_gym  # noqa: F401  (registers EvaCrawl-v0)
from eva_gym import load_scenario
from eva_gym.crawl import POOL_RAILS
from eva_gym.generator import screen
from eva_gym.robot import robot_info
from eva_gym.scene import build_scene, torso_floor_z

OOD_DIR = Path(str(resources.files("eva_gym.suites") / "ood"))
FILES = sorted(OOD_DIR.glob("*.yaml"))


def test_the_suite_has_at_least_20_tasks():
    assert len(FILES) >= 20
    assert all(f.stem.startswith("ood_") for f in FILES)


@pytest.mark.parametrize("path", FILES, ids=[f.stem for f in FILES])
def test_task_loads_passes_the_screen_and_builds(path):
    sc = load_scenario(path)
    assert sc.name == path.stem
    assert sc.description and len(sc.description) > 20
    assert set(sc.start.grasping) == {"left", "right"}
    assert 1 <= len(sc.handrails) <= POOL_RAILS and not any(sc.surface.slope)
    assert screen(sc, robot_info()) == ""
    # above the height at which the torso clears the rails under its path (the planner refuses lower)
    floor = torso_floor_z(sc, robot_info())
    assert all(robot_info().torso_position_W(p, sc.surface)[2] >= floor for p in (sc.start, sc.goal))
    build_scene(sc)


@pytest.fixture(scope="module")
def crawl_env():
    env = gym.make("EvaCrawl-v0")
    yield env
    env.close()


@pytest.mark.parametrize("path", FILES, ids=[f.stem for f in FILES])
def test_task_starts_latched_in_evacrawl(crawl_env, path):
    obs, info = crawl_env.reset(seed=0, options={"scenario": str(path)})
    assert crawl_env.unwrapped.scenario == load_scenario(path)
    assert info["latched"]["left"]["held"] and info["latched"]["right"]["held"]
    assert crawl_env.observation_space.contains(obs)
