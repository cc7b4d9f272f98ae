"""MuJoCo and Pinocchio, both built from robot.xml, compute the same dynamics and kinematics."""
import mujoco
import numpy as np
import pinocchio as pin
import pytest

from eva_gym.pin_model import (
    bias_mj,
    build_pinocchio_model,
    mass_matrix_mj,
    q_mj_to_pin,
    q_pin_to_mj,
    v_mj_to_pin,
    v_pin_to_mj,
    velocity_map,
)
from eva_gym.robot import grasp_site, robot_info, robot_xml_path


def random_states(n, seed=0):
    m = mujoco.MjModel.from_xml_path(str(robot_xml_path()))
    rng = np.random.default_rng(seed)
    for _ in range(n):
        qpos = np.zeros(m.nq)
        qpos[:3] = rng.normal(size=3)
        quat = rng.normal(size=4)
        qpos[3:7] = quat / np.linalg.norm(quat)
        lo, hi = m.jnt_range[1:, 0], m.jnt_range[1:, 1]
        qpos[7:] = rng.uniform(lo, hi)
        qvel = rng.normal(size=m.nv) * np.r_[0.5 * np.ones(6), 2.0 * np.ones(14)]
        yield qpos, qvel


@pytest.fixture(scope="module")
def models():
    m = mujoco.MjModel.from_xml_path(str(robot_xml_path()))
    pm = build_pinocchio_model()
    return m, mujoco.MjData(m), pm, pm.createData()


def test_same_joints(models):
    m, _, pm, _ = models
    assert pm.nq == m.nq and pm.nv == m.nv
    assert [pm.names[i] for i in range(1, pm.njoints)] == [m.joint(j).name for j in range(m.njnt)]
    np.testing.assert_array_equal(pm.gravity.linear, 0.0)


@pytest.mark.parametrize("k,state", list(enumerate(random_states(20))))
def test_mass_matrix_and_bias(models, k, state):
    m, d, pm, pd = models
    d.qpos[:], d.qvel[:] = state
    mujoco.mj_forward(m, d)
    M = np.zeros((m.nv, m.nv))
    mujoco.mj_fullM(m, d, M)
    Mp = mass_matrix_mj(pm, pd, d.qpos)
    assert np.abs(M - Mp).max() <= 1e-8 * np.abs(M).max()
    cp = bias_mj(pm, pd, d.qpos, d.qvel)
    assert np.abs(d.qfrc_bias - cp).max() <= 1e-8 * np.abs(d.qfrc_bias).max()


@pytest.mark.parametrize("k,state", list(enumerate(random_states(20, seed=1))))
def test_grasp_sites_and_jacobians(models, k, state):
    m, d, pm, pd = models
    d.qpos[:], d.qvel[:] = state
    mujoco.mj_forward(m, d)
    q = q_mj_to_pin(d.qpos)
    pin.forwardKinematics(pm, pd, q)
    pin.updateFramePlacements(pm, pd)
    pin.computeJointJacobians(pm, pd, q)
    S = velocity_map(d.qpos)
    for hand in ("left", "right"):
        name = grasp_site(hand)
        sid = m.site(name).id
        fid = pm.getFrameId(name)
        np.testing.assert_allclose(pd.oMf[fid].translation, d.site_xpos[sid], atol=1e-9, rtol=0)
        np.testing.assert_allclose(pd.oMf[fid].rotation, d.site_xmat[sid].reshape(3, 3), atol=1e-9, rtol=0)
        jp, jr = np.zeros((3, m.nv)), np.zeros((3, m.nv))
        mujoco.mj_jacSite(m, d, jp, jr, sid)
        J = pin.getFrameJacobian(pm, pd, fid, pin.LOCAL_WORLD_ALIGNED) @ S  # d/d(qvel_mj)
        np.testing.assert_allclose(J[:3], jp, atol=1e-9, rtol=0)
        np.testing.assert_allclose(J[3:], jr, atol=1e-9, rtol=0)


def test_state_conversion_round_trip():
    for qpos, qvel in random_states(5, seed=2):
        q = q_mj_to_pin(qpos)
        np.testing.assert_allclose(q_pin_to_mj(q), qpos, atol=1e-15)
        v = v_mj_to_pin(qpos, qvel)
        np.testing.assert_allclose(v_pin_to_mj(q, v), qvel, atol=1e-12)
        # The base's world-frame velocity is the same physical quantity in both.
        R = pin.Quaternion(q[3:7]).matrix()
        np.testing.assert_allclose(R @ v[:3], qvel[:3], atol=1e-12)


def test_nominal_keyframe_is_pinocchio_reference():
    pm = build_pinocchio_model()
    ref = pm.referenceConfigurations["nominal"]
    for hand in ("left", "right"):
        adr = robot_info().qpos_adr[hand]
        np.testing.assert_allclose(ref[adr], robot_info().nominal_q[hand], atol=1e-12)
