"""Reachability (eva_gym.reach): the Eq. 13 box test, start holds anywhere, and the IK that reaches them."""
import mujoco
import numpy as np
import pytest

from eva_gym import ScenarioError, load_scenario
from eva_gym.reach import (BOX_MARGIN_M, box_interval, goal_graspables, goal_unreachable, graspables_in_box,
                           rails_meet_boxes, start_holds, start_qpos)
from eva_gym.robot import robot_info, rpy_to_matrix
from eva_gym.scene import RAIL_CLEARANCE_M, RAIL_RADIUS_M, build_scene, rails_under_torso, torso_floor_z


def _sites(scene, qpos):
    d = mujoco.MjData(scene.model)
    d.qpos[:] = qpos
    mujoco.mj_kinematics(scene.model, d)
    return {h: d.site_xpos[scene.model.site(f"{h}_grasp_site").id].copy() for h in ("left", "right")}


def test_batched_box_test_agrees_with_the_per_pose_one():
    # rails_meet_boxes (the generator's screen, K poses at once) against graspables_in_box pose by
    # pose, on drawn layouts and random torso poses around their starts (both answers occur)
    from eva_gym.generator import generate

    rb, rng, seen = robot_info(), np.random.default_rng(0), set()
    for seed in range(12):
        sc = generate(seed, seed % 3)
        o0 = rb.torso_position_W(sc.start, sc.surface)
        O = o0 + rng.uniform(-0.4, 0.4, (40, 3)) * [1, 1, 0.3]
        Rs = np.stack([rpy_to_matrix((0.0, 0.0, y)) for y in rng.uniform(-np.pi, np.pi, 40)])
        got = rails_meet_boxes(sc, rb, O, Rs, BOX_MARGIN_M)
        want = [any(graspables_in_box(sc, rb, o, R, BOX_MARGIN_M).values()) for o, R in zip(O, Rs)]
        assert got.tolist() == want
        seen |= set(want)
    assert seen == {True, False}


def test_box_interval_is_exact():
    # a rail through the box centre meets it over exactly 2 eps_x of its length; one moved 1 mm
    # beyond the box's half width does not
    rb = robot_info()
    o, R, pb, eps = np.zeros(3), np.eye(3), rb.p_bar_B["left"], rb.workspace_half_extent_m
    a, b = pb - [1.0, 0, 0], pb + [1.0, 0, 0]
    lo, hi = box_interval(a, b, o, R, pb, eps)
    assert (hi - lo) * 2.0 == pytest.approx(2 * eps[0])
    side = np.array([0, eps[1] + 1e-3, 0])
    assert box_interval(a + side, b + side, o, R, pb, eps) is None
    assert box_interval(a + side * 0.99, b + side * 0.99, o, R, pb, eps) is not None


def test_builtin_start_holds_are_the_nominal_sites_and_the_keyframe_is_unchanged():
    rb = robot_info()
    for name in ("along_rail", "multi_rail", "consistency"):
        sc = load_scenario(name)
        holds = start_holds(sc, rb)
        o, R = rb.torso_position_W(sc.start, sc.surface), rpy_to_matrix(sc.start.rpy)
        for h, g in holds.items():
            assert g.distance < 1e-9 and np.allclose(g.point_W, o + R @ rb.p_bar_B[h])
        scene = build_scene(sc)
        # the IK start keeps the nominal arms exactly where the nominal site is on the rail
        q, _ = start_qpos(scene.model, scene.robot, sc)
        for h in ("left", "right"):
            assert np.allclose(q[rb.qpos_adr[h]], rb.nominal_q[h], atol=1e-6)


@pytest.mark.parametrize("left_y,right_y,standoff", [(0.33, -0.17, 0.10), (0.17, -0.33, 0.05), (0.17, -0.17, 0.05),
                                                     (0.33, -0.33, 0.12)])
def test_start_grasps_anywhere_in_the_box(left_y, right_y, standoff):
    # rails 0.34 / 0.50 / 0.66 m apart, off-centre, at a 0.10-0.12 m standoff: refused before
    # (the nominal site had to lie on a rail); now each hand starts on its nearest rail point by IK
    sc = load_scenario("along_rail").replace(handrails=[
        {"start": [-0.4, left_y], "end": [1.4, left_y], "standoff": standoff},
        {"start": [-0.4, right_y], "end": [1.4, right_y]}])
    rb = robot_info()
    holds = start_holds(sc, rb)
    assert holds["left"].graspable == 0 and holds["right"].graspable == 1
    assert holds["left"].point_W[1] == pytest.approx(left_y) and holds["left"].point_W[2] == pytest.approx(standoff)
    scene = build_scene(sc)
    sites = _sites(scene, scene.model.key_qpos[scene.start_key])
    for h, g in holds.items():
        assert np.linalg.norm(sites[h] - g.point_W) < 1e-3
        q = scene.model.key_qpos[scene.start_key][rb.qpos_adr[h]]
        lo, hi = rb.joint_range_rad[h][:, 0], rb.joint_range_rad[h][:, 1]
        assert np.all(q >= lo - 1e-9) and np.all(q <= hi + 1e-9)


def test_env_starts_latched_on_off_nominal_rails():
    import gymnasium as gym
    import eva_gym  # noqa: F401

    sc = load_scenario("along_rail").replace(goal={"position": [0.6, 0.08], "rpy": [0, 0, 0]}, handrails=[
        {"start": [-0.4, 0.33], "end": [1.4, 0.33], "standoff": 0.1}, {"start": [-0.4, -0.17], "end": [1.4, -0.17]}])
    env = gym.make("EvaHandrail-v0", scenario=sc)
    _, info = env.reset(seed=0)
    for h, y in (("left", 0.33), ("right", -0.17)):
        assert info["latched"][h]["held"] and info["latched"][h]["point_W"][1] == pytest.approx(y, abs=1e-3)
    env.close()


def test_a_rail_outside_the_box_is_refused_naming_the_hand():
    sc = load_scenario("along_rail").replace(handrails=[{"start": [-0.4, 0.25 + 0.1 - BOX_MARGIN_M + 0.005],
                                                         "end": [1.4, 0.25 + 0.1 - BOX_MARGIN_M + 0.005]},
                                                        {"start": [-0.4, -0.25], "end": [1.4, -0.25]}])
    with pytest.raises(ScenarioError, match="start.grasping lists 'left'"):
        start_holds(sc, robot_info())


def test_goal_reachability_and_its_reason():
    rb = robot_info()
    sc = load_scenario("along_rail")
    assert goal_graspables(sc, rb) == {"left": [0], "right": [1]} and goal_unreachable(sc, rb) == ""
    far = sc.replace(goal={"position": [0.6, 0.5], "rpy": [0, 0, 0]})
    assert "left hand" in goal_unreachable(far, rb) and "right" not in goal_unreachable(far, rb)


def test_torso_floor_over_a_rail_under_the_path():
    rb = robot_info()
    sc = load_scenario("along_rail")
    assert rails_under_torso(sc, rb) == [] and torso_floor_z(sc, rb) == -np.inf
    mid = sc.replace(handrails=[r.to_dict() for r in sc.handrails] + [{"start": [-0.4, 0.0], "end": [1.4, 0.0], "standoff": 0.1}])
    assert rails_under_torso(mid, rb) == [2]
    # lower face (half height below the origin) RAIL_CLEARANCE_M over the rail's top (axis + radius)
    assert torso_floor_z(mid, rb) == pytest.approx(0.1 + RAIL_RADIUS_M + rb.torso_half_extent_B[2] + RAIL_CLEARANCE_M)


def test_an_omitted_height_clears_a_rail_under_the_path_and_a_given_one_is_kept():
    # A scenario file's two-entry position means the nominal height; over a rail that runs under
    # the torso's path that height would put the torso's lower face on the rail (the planner
    # refuses it), so loading raises it just over the floor, as the generator's tasks are.
    from eva_gym.scene import FLOOR_MARGIN_M

    rb = robot_info()
    sc = load_scenario("along_rail")
    assert sc.start.z is None and sc.goal.z is None  # nothing under along_rail's path: left implicit
    rails = [r.to_dict() for r in sc.handrails] + [{"start": [-0.4, 0.0], "end": [1.4, 0.0], "standoff": 0.1}]
    mid = sc.replace(handrails=rails)
    floor = torso_floor_z(mid, rb)
    assert floor > rb.nominal_torso_z(mid.surface, 0.0, 0.0)
    assert mid.start.z == mid.goal.z == pytest.approx(floor + FLOOR_MARGIN_M, abs=1e-4)
    low = sc.replace(handrails=rails, start={"position": [0.0, 0.0, 0.5], "rpy": [0, 0, 0], "grasping": ["left", "right"]})
    assert low.start.z == 0.5 and low.goal.z == pytest.approx(floor + FLOOR_MARGIN_M, abs=1e-4)  # a given height is the user's
