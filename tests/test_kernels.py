"""The compiled per-step kernels (eva_gym.kernels) against numpy references of the same formulas
and against MuJoCo's own functions, on states the env actually visits."""
from __future__ import annotations

import math

import gymnasium as gym
import mujoco
import numpy as np
import pytest

import eva_gym  # noqa: F401
from eva_gym import kernels
from eva_gym.latch import SURFACE_ID, nearest_graspable
from eva_gym.scenario import HANDS
from eva_gym.trackers import JointServoTracker


def _visited_states(env_id="EvaHandrail-v0", n=40, seed=0, **kwargs):
    """(env, list of (qpos, qvel, eq_active)) from random actions, resets on episode end."""
    env = gym.make(env_id, **kwargs)
    env.reset(seed=seed)
    env.action_space.seed(seed)
    u = env.unwrapped
    out = []
    for _ in range(n):
        _, _, term, trunc, _ = env.step(env.action_space.sample())
        out.append((u.data.qpos.copy(), u.data.qvel.copy(), u.data.eq_active.copy()))
        if term or trunc:
            env.reset()
    return env, out


def _ik_reference(tr: JointServoTracker, model, data, robot, p_target_B, latched):
    """The DLS step of JointServoTracker written in numpy, as documented in its docstring."""
    torso = tr._torso
    R = data.xmat[torso].reshape(3, 3)
    e = np.zeros((2, 6))
    e[:, :3] = p_target_B - (data.site_xpos[tr._site] - data.xpos[torso]) @ R
    for i in range(2):
        n = np.linalg.norm(e[i, :3])
        if n > tr.max_error_m:
            e[i, :3] *= tr.max_error_m / n
    axis_B = data.xmat[tr._hand_body][:, [2, 5, 8]] @ R
    for i in range(2):
        # the tilt error: the rotation a x b taking the gripper axis a to its target b (torso frame),
        # the torso's z, or the world z for a free hand with free_hand_tilt="surface"
        z = np.array([0.0, 0.0, 1.0])
        b = R.T @ z if tr.free_hand_tilt == "surface" and not latched[i] else z
        e[i, 3:5] = np.cross(axis_B[i], b)[:2] * tr.tilt_weight_m
    out = np.zeros(14)
    jp, jr = np.zeros((3, model.nv)), np.zeros((3, model.nv))
    for i in range(2):
        mujoco.mj_jacSite(model, data, jp, jr, tr._site[i])
        cols = robot.dof_adr[HANDS[i]]
        J = np.vstack([R.T @ jp[:, cols], R.T @ jr[:, cols]])
        J[3:] *= tr.tilt_weight_m
        q = data.qpos[tr._qadr[7 * i: 7 * i + 7]]
        z = tr.null_gain * (tr._q_nom[i] - q)
        dq = J.T @ np.linalg.solve(J @ J.T + tr.ik_damping_m ** 2 * np.eye(6), e[i] - J @ z) + z
        out[7 * i: 7 * i + 7] = np.clip(q + dq, tr._lo[7 * i: 7 * i + 7], tr._hi[7 * i: 7 * i + 7])
    return out


@pytest.mark.parametrize("free_hand_tilt", ["torso", "surface"])
def test_dls_ik_matches_numpy_reference(free_hand_tilt):
    env, states = _visited_states(tracker=JointServoTracker(free_hand_tilt=free_hand_tilt))
    u = env.unwrapped
    m, d, tr = u.model, u.data, u.tracker
    rng = np.random.default_rng(1)
    worst = 0.0
    for qpos, qvel, eq in states:
        d.qpos[:], d.qvel[:], d.eq_active[:] = qpos, qvel, eq
        mujoco.mj_forward(m, d)
        # targets inside the box and far outside it (the error clip)
        for scale in (0.05, 0.6):
            target = u._p_bar + rng.uniform(-scale, scale, (2, 3))
            lat = rng.random(2) < 0.5  # both branches of the tilt task
            got = tr(m, d, target, lat)
            ref = _ik_reference(tr, m, d, u.robot, target, lat)
            worst = max(worst, float(np.abs(got - ref).max()))
    assert worst < 1e-12


def test_observe_matches_numpy_reference():
    env, states = _visited_states("EvaMultiHandrail-v0")
    u = env.unwrapped
    m, d = u.model, u.data
    S = u.observation_structure
    for qpos, qvel, eq in states[::4]:
        d.qpos[:], d.qvel[:], d.eq_active[:] = qpos, qvel, eq
        obs = u.set_state(qpos, qvel)
        R = d.xmat[u.torso_body_id].reshape(3, 3)
        p = d.xpos[u.torso_body_id]
        sites = d.site_xpos[list(u.grasp_site_ids)]
        np.testing.assert_allclose(obs[S["torso_position_error_W"]], p - u.goal_position_W, atol=1e-14)
        np.testing.assert_allclose(obs[S["torso_linear_velocity_W"]], qvel[0:3], atol=0)
        np.testing.assert_allclose(obs[S["hand_positions_B"]].reshape(2, 3), (sites - p) @ R, atol=1e-14)
        jac = np.zeros((3, m.nv))
        for i, h in enumerate(HANDS):
            mujoco.mj_jacSite(m, d, jac, None, u.grasp_site_ids[i])
            adr = u.robot.dof_adr[h]
            np.testing.assert_allclose(obs[S["hand_velocities_B"]][3 * i: 3 * i + 3], R.T @ (jac[:, adr] @ qvel[adr]),
                                       atol=1e-13)
            hit = nearest_graspable(u.scenario, sites[i])
            np.testing.assert_allclose(obs[S["nearest_rail_point_B"]][3 * i: 3 * i + 3], R.T @ (hit.point_W - p), atol=1e-13)
            assert u.rail_dist_m[i] == pytest.approx(hit.distance, abs=1e-13)
        assert u.position_error_m == pytest.approx(np.linalg.norm(p - u.goal_position_W), abs=1e-14)
        assert u.speed_mps == pytest.approx(np.linalg.norm(qvel[0:3]), abs=1e-14)
        assert u._height_m == pytest.approx(p[2] - u.scenario.surface.height_at(p[0], p[1]), abs=1e-14)
        shoulders = d.xpos[u._shoulder_body]
        assert u._shoulder_dist_m == pytest.approx(min(nearest_graspable(u.scenario, s).distance for s in shoulders),
                                                   abs=1e-13)


@pytest.mark.parametrize("scenario", ["multi_rail", "surface"])
def test_nearest_points_ids_and_arc_length(scenario):
    env = gym.make("EvaHandrail-v0", scenario=scenario).unwrapped
    rng = np.random.default_rng(2)
    pts = rng.uniform([-0.6, -0.6, -0.2], [1.9, 0.6, 1.0], size=(200, 3))
    q, dist = np.zeros_like(pts), np.zeros(len(pts))
    ids, arcs = np.zeros(len(pts), np.int64), np.zeros(len(pts))
    lat = env.latch
    kernels.nearest_points(pts, lat.rails, lat.surf, lat.surf_graspable, q, dist, ids, arcs)
    seen = set()
    for i, p in enumerate(pts):
        hit = nearest_graspable(env.scenario, p)
        assert ids[i] == hit.graspable and arcs[i] == pytest.approx(hit.s, abs=1e-12)
        np.testing.assert_allclose(q[i], hit.point_W, atol=1e-12)
        assert dist[i] == pytest.approx(hit.distance, abs=1e-12)
        seen.add(hit.graspable)
    if env.scenario.surface.graspable:
        assert SURFACE_ID in seen
    else:
        assert len(seen) >= 2  # several rails won somewhere
    # nothing graspable: distance inf, id -2
    empty = np.zeros((0, 8))
    kernels.nearest_points(pts[:1], empty, lat.surf, False, q[:1], dist[:1], ids[:1], arcs[:1])
    assert math.isinf(dist[0]) and ids[0] == -2


def test_weld_wrench_matches_mujoco_jacobian_transpose():
    env = gym.make("EvaHandrail-v0")
    env.reset(seed=0)
    u = env.unwrapped
    m, d, lat = u.model, u.data, u.latch
    a = np.zeros(8, np.float32)
    a[[3, 7]] = 1.0
    checked = 0
    for t in range(30):
        a[0] = 0.8 * math.sin(t / 4.0)  # pull the left target around: loaded welds
        env.step(a)
        for i, hand in enumerate(HANDS):
            held = (i == 0, i == 1)
            w = lat._read_wrenches(held)[0][i]
            lat._only_welds = False  # the general path: mj_mulJacTVec over every row
            np.testing.assert_allclose(lat._read_wrenches(held)[0][i], w, rtol=1e-12, atol=1e-9)
            lat._only_welds = True
            rows = (d.efc_type[:d.nefc] == mujoco.mjtConstraint.mjCNSTR_EQUALITY) & (d.efc_id[:d.nefc] == lat._eq[hand])
            qfrc = np.zeros(m.nv)
            mujoco.mj_mulJacTVec(m, d, qfrc, np.where(rows, d.efc_force[:d.nefc], 0.0))
            R = d.xmat[u.torso_body_id].reshape(3, 3)
            r = d.site_xpos[lat._site[hand]] - d.xpos[u.torso_body_id]
            f = qfrc[0:3]
            np.testing.assert_allclose(w[0:3], f, rtol=1e-12, atol=1e-9)
            np.testing.assert_allclose(w[3:6], R @ qfrc[3:6] - np.cross(r, f), rtol=1e-12, atol=1e-9)
            checked += np.linalg.norm(f) > 1.0
    assert checked > 10  # the comparison ran on loaded welds, not on zeros


def test_clip_action_and_divergence_kernels():
    out, none = np.zeros(4), np.zeros((0, 3))
    assert kernels.clip_action(np.array([0.5, -3.0, 2.0, -1.0], np.float32), out, none, np.zeros(3), none) == -1
    np.testing.assert_array_equal(out, [0.5, -1.0, 1.0, -1.0])
    assert kernels.clip_action(np.array([0.0, 0.0, np.nan, np.inf]), out, none, np.zeros(3), none) == 2
    # hand targets: p_bar + eps * (clipped action), per hand, the grasp commands left out
    out, p_bar, eps, target = np.zeros(8), np.array([[0.3, 0.2, -0.1], [0.3, -0.2, -0.1]]), np.array([0.1, 0.2, 0.3]), np.zeros((2, 3))
    a = np.array([1.0, -0.5, 2.0, 0.7, 0.25, -9.0, 0.0, -0.3])
    assert kernels.clip_action(a, out, p_bar, eps, target) == -1
    np.testing.assert_allclose(target, p_bar + eps * np.clip(a, -1, 1).reshape(2, 4)[:, :3], rtol=0, atol=1e-15)
    qv, qp = np.zeros(27), np.zeros(3)
    warn = np.zeros(8, np.int32)
    assert not kernels.diverged(qv, qp, warn, 0, 1e6)
    qv[5] = np.nan
    assert kernels.diverged(qv, qp, warn, 0, 1e6)
    qv[5], qp[1] = 0.0, -2e6
    assert kernels.diverged(qv, qp, warn, 0, 1e6)
    qp[1] = 0.0
    warn[int(mujoco.mjtWarning.mjWARN_BADQACC)] = 1  # MuJoCo reset the data since the last check
    assert kernels.diverged(qv, qp, warn, 0, 1e6) and not kernels.diverged(qv, qp, warn, 1, 1e6)


def test_rotation_error_matches_mujoco_quaternion_functions():
    rng = np.random.default_rng(3)
    qs = rng.normal(size=(300, 2, 4))
    qs /= np.linalg.norm(qs, axis=2, keepdims=True)
    qs[0, 1] = qs[0, 0]  # no rotation: the zero vector
    qs[1, 1] = -qs[1, 0]  # the same rotation, the other sign of the quaternion
    got, ref, qe = np.zeros(3), np.zeros(3), np.zeros(4)
    for goal, q in qs:
        kernels.rotation_error(got, goal, q)
        mujoco.mju_negQuat(qe, goal)
        mujoco.mju_mulQuat(qe, qe, q)
        mujoco.mju_quat2Vel(ref, qe, 1.0)
        np.testing.assert_allclose(got, ref, rtol=0, atol=1e-12)
        assert np.linalg.norm(got) <= math.pi + 1e-12
    kernels.rotation_error(got, qs[0, 0], qs[0, 1])
    np.testing.assert_allclose(got, 0.0, atol=1e-7)


def test_copied_env_observes_its_own_data():
    """The env and its tracker keep views into their MjData: a deep copy must not read the
    original's arrays (nor write its observation from them)."""
    import copy

    env = gym.make("EvaHandrail-v0")
    env.reset(seed=0)
    twin = copy.deepcopy(env)
    a = np.zeros(8, np.float32)
    a[[3, 7]] = 1.0
    a[0] = 1.0
    for _ in range(10):
        obs, *_ = env.step(a)
    for _ in range(10):
        obs_twin, *_ = twin.step(a)
    np.testing.assert_array_equal(obs_twin, obs)  # the same actions from the same state
    u, t = env.unwrapped, twin.unwrapped
    assert t.data is not u.data
    assert np.shares_memory(t.p_torso_W, t.data.xpos) and not np.shares_memory(t.p_torso_W, u.data.xpos)


def test_copied_tracker_reads_the_data_it_is_given():
    import copy

    env = gym.make("EvaHandrail-v0")
    env.reset(seed=0)
    u = env.unwrapped
    tr = u.tracker
    a = np.zeros(8, np.float32)
    a[[3, 7]] = 1.0
    env.step(a)
    twin = copy.deepcopy(tr)  # the same MjData later: its views must not be frozen copies
    a[0] = 1.0
    for _ in range(5):
        env.step(a)
    target = u._p_bar + 0.02
    np.testing.assert_array_equal(twin(u.model, u.data, target, u.latched), tr(u.model, u.data, target, u.latched))
