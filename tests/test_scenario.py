"""Scenarios as data: built-ins, YAML round trips, and errors that name the field."""
import math

import mujoco
import numpy as np
import pytest
import yaml

from eva_gym import Scenario, ScenarioError, builtin_names, load_scenario
from eva_gym.scene import build_scene, new_model

BUILTINS = ["along_rail", "consistency", "grasp_reach", "multi_rail", "surface"]


def test_builtins_present():
    assert builtin_names() == BUILTINS


def test_paper_numbers():
    a = load_scenario("along_rail")
    assert (a.goal.xy - a.start.xy).tolist() == [0.6, 0.0] and a.goal.yaw == -0.25
    assert a.weights.force == (1, 1, 0) and a.weights.torso_velocity == (1, 1, 1)
    s = load_scenario("surface")
    assert s.duration == 5.4 and not s.handrails and s.surface.graspable
    assert s.weights.force == (1, 1, 1) and s.weights.torso_velocity == (0.5, 0.5, 0.5)
    assert [s.replace(grasps_per_hand=n).grasps_per_hand for n in (2, 4, 6)] == [2, 4, 6]
    assert load_scenario("multi_rail").goal.xy.tolist() == [1.0, 0.0]
    assert load_scenario("consistency").goal.xy.tolist() == [0.3, 0.0]
    g = load_scenario("grasp_reach")
    assert g.duration == 12.0 and g.start.grasping == ()


def test_multi_rail_forces_rail_changes():
    sc = load_scenario("multi_rail")
    for y in (0.25, -0.25):
        side = [r for r in sc.handrails if r.start[1] == y]
        assert len(side) >= 2
        assert all(r.end[0] - r.start[0] < sc.goal.xy[0] + 0.5 for r in side)


@pytest.mark.parametrize("name", BUILTINS)
def test_yaml_round_trip(tmp_path, name):
    sc = load_scenario(name)
    path = sc.to_yaml(tmp_path / f"{name}.yaml")
    assert load_scenario(path) == sc
    assert Scenario.from_dict(yaml.safe_load(path.read_text())) == sc


@pytest.mark.parametrize("name", BUILTINS)
def test_builtin_compiles_and_steps_one_second_cleanly(name):
    scene = build_scene(name)
    m = new_model(scene)
    d = scene.make_data()
    from eva_gym.latch import GraspLatch

    latch = GraspLatch(m, d, scene.scenario, scene.robot)
    for hand in scene.scenario.start.grasping:
        assert latch.grasp(hand).kind == "grasp"
    mujoco.mj_step(m, d, nstep=int(1.0 / m.opt.timestep))
    assert all(w.number == 0 for w in d.warning), [w.number for w in d.warning]
    assert np.all(np.isfinite(d.qpos)) and d.time == pytest.approx(1.0)
    assert d.qpos[2] > scene.robot.safety_distance_m


def good():
    return load_scenario("along_rail").to_dict()


def bad(path, value):
    d = good()
    node = d
    for k in path[:-1]:
        node = node[k]
    if value is KeyError:
        del node[path[-1]]
    else:
        node[path[-1]] = value
    return d


@pytest.mark.parametrize(
    "doc, field",
    [
        ({**good(), "durtion": 3}, "unknown key 'durtion'"),
        (bad(["handrails", 1, "end"], [-0.4, -0.25]), "handrails[1]: zero-length rail"),
        (bad(["duration"], -1.0), "duration: must be > 0.0"),
        (bad(["duration"], math.nan), "duration: must be finite"),
        (bad(["goal", "position"], [0.6, math.nan]), "goal.position[1]: must be finite"),
        (bad(["goal"], KeyError), "goal: missing"),
        (bad(["grasps_per_hand"], 0), "grasps_per_hand: expected an integer >= 1"),
        (bad(["start", "grasping"], ["left", "foot"]), "start.grasping"),
        (bad(["handrails", 0, "stat"], [0, 0]), "handrails[0]: unknown key 'stat'; allowed: start, end, standoff"),
        (bad(["weights", "force"], [1, -1, 0]), "weights.force[1]: must be >= 0.0"),
        (bad(["surface", "slope"], [0.1]), "surface.slope"),
    ],
)
def test_malformed_is_refused_naming_the_field(tmp_path, doc, field):
    with pytest.raises(ScenarioError) as e:
        Scenario.from_dict(doc)
    assert field in str(e.value)
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(doc))
    with pytest.raises(ScenarioError, match="bad.yaml"):
        load_scenario(path)


def test_unknown_name_lists_builtins():
    with pytest.raises(ScenarioError, match="along_rail"):
        load_scenario("along_rial")


def test_start_grasp_out_of_reach_refused_before_physics():
    sc = load_scenario("along_rail").replace(handrails=[{"start": [-0.4, 0.6], "end": [1.4, 0.6]}])
    with pytest.raises(ScenarioError, match="start.grasping lists 'left'"):
        build_scene(sc)


def test_failed_save_leaves_no_half_file(tmp_path):
    target = tmp_path / "missing_dir" / "x.yaml"
    with pytest.raises(OSError):
        load_scenario("along_rail").to_yaml(target)
    assert not target.exists()
