"""The task generator (eva_gym.generator): pure, seeded, screened, and within its documented ranges."""
import math

import numpy as np
import pytest

from eva_gym import ScenarioError
from eva_gym.generator import LEVELS, MAX_LATERAL_M, draw, generate, rejection_rate, screen
from eva_gym.reach import goal_graspables, start_holds
from eva_gym.robot import robot_info
from eva_gym.scene import build_scene, torso_floor_z

SEEDS = range(40)


def _local_goal(sc):
    """Goal displacement in the start torso's frame (x, y), m, and the yaw change, rad."""
    d = np.array(sc.goal.position[:2]) - np.array(sc.start.position[:2])
    c, s = math.cos(sc.start.yaw), math.sin(sc.start.yaw)
    dyaw = (sc.goal.yaw - sc.start.yaw + math.pi) % (2 * math.pi) - math.pi
    return np.array([c * d[0] + s * d[1], -s * d[0] + c * d[1]]), dyaw


def test_same_seed_same_task_and_seeds_differ():
    assert generate(7, 1) == generate(7, 1)
    assert generate(7, 1) != generate(8, 1) and generate(7, 0) != generate(7, 1)
    assert len({generate(s, 0) for s in range(20)}) == 20


@pytest.mark.parametrize("level", LEVELS)
def test_every_draw_is_feasible_and_builds(level):
    rb = robot_info()
    for s in SEEDS:
        sc = generate(s, level)
        assert screen(sc, rb) == ""
        assert set(start_holds(sc, rb)) == {"left", "right"} and all(goal_graspables(sc, rb).values())
        assert 2 <= len(sc.handrails) <= 6 and sc.grasps_per_hand >= 2
        assert sc.duration == pytest.approx(1.0 + 3.0 * (sc.grasps_per_hand - 1)) and sc.grasps_per_hand >= 3
        floor = torso_floor_z(sc, rb)
        assert all(rb.torso_position_W(p, sc.surface)[2] >= floor for p in (sc.start, sc.goal))
    for s in range(5):
        build_scene(generate(s, level))  # start holds reached by IK, start above the safety distance


def test_levels_draw_their_distributions():
    rb = robot_info()
    stats = {}
    for level in LEVELS:
        d, yaw, phi, n_rails = [], [], [], []
        for s in SEEDS:
            sc = generate(s, level)
            g, dyaw = _local_goal(sc)
            d.append(np.linalg.norm(g))
            yaw.append(dyaw)
            phi.append(math.atan2(g[1], g[0]))
            n_rails.append(len(sc.handrails))
            assert abs(g[1]) <= MAX_LATERAL_M + 0.16  # lateral part, plus a 0.15 rad skew at level 2
        stats[level] = (np.array(d), np.array(yaw), np.array(phi), np.array(n_rails))
    d0, yaw0, phi0, r0 = stats[0]
    assert d0.min() >= 0.2 - 1e-6 and d0.max() <= 1.2 + 1e-6 and np.all(yaw0 == 0) and np.all(np.abs(phi0) < 0.06)
    assert np.all(r0 == 2)
    _, yaw1, phi1, r1 = stats[1]
    assert np.abs(yaw1).max() <= 0.5 and np.abs(yaw1).max() > 0.3 and np.abs(phi1).max() > 0.8
    assert np.all(np.abs(phi1) <= math.pi / 2 + 0.05) and r1.max() >= 4
    _, _, phi2, r2 = stats[2]
    assert np.abs(phi2).max() > math.pi / 2 + 0.3  # backwards
    assert r2.max() >= 4


def test_rejection_rate_is_reported_and_bounded():
    for level in LEVELS:
        r = rejection_rate(level, range(30))
        assert 0.0 <= r < 0.8


@pytest.mark.parametrize("seed,level,field", [(-1, 0, "seed"), (1.5, 0, "seed"), ("3", 0, "seed"), (True, 0, "seed"),
                                              (0, 3, "level"), (0, -1, "level"), (0, "1", "level")])
def test_bad_arguments_name_the_field(seed, level, field):
    with pytest.raises(ScenarioError, match=f"generator {field}"):
        draw(seed, level)
