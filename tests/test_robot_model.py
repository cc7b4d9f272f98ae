"""The robot of robot.xml against the paper's Tables 2 and 3, in MuJoCo and in Pinocchio."""
import mujoco
import numpy as np
import pytest

from eva_gym.pin_model import build_pinocchio_model
from eva_gym.robot import robot_info, robot_xml_path

# Paper Table 2 (torso) and Table 3 (links 1-7): mass kg, Ixx Iyy Izz Ixy Ixz Iyz kg m^2.
TABLE2 = (93.0, (18.6, 15.4, 4.1, -0.008, -0.027, 0.058))
TABLE3 = [
    (2.741, (0.0124, 0.0042, 0.0136, 3.6e-05, 7.1e-05, -0.0002)),
    (2.425, (0.013, 0.0138, 0.0049, 1.2e-05, -0.0032, -0.0001)),
    (2.209, (0.007, 0.0069, 0.0039, -0.0001, 0.0007, 0.0004)),
    (0.877, (0.0025, 0.0027, 0.0012, 0.0001, -0.0003, 0.0004)),
    (1.878, (0.0035, 0.0044, 0.0023, 1.3e-05, 1.03e-05, -9.7e-05)),
    (0.409, (0.0001, 0.00014, 0.00015, -8.9e-08, -4.4e-08, 4.2e-07)),
    (0.308, (0.0003, 0.0002, 0.00017, -1.6e-06, 1.7e-06, -1.2e-05)),
]
MIRROR = np.diag([1.0, -1.0, 1.0])  # the right arm is the left one reflected in the x-z plane


def tensor(ixx, iyy, izz, ixy, ixz, iyz):
    return np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])


def expected(body: str):
    if body == "torso":
        return TABLE2[0], tensor(*TABLE2[1])
    side, link = body.split("_link")
    mass, I = TABLE3[int(link) - 1][0], tensor(*TABLE3[int(link) - 1][1])
    return mass, (I if side == "left" else MIRROR @ I @ MIRROR)


BODIES = ["torso"] + [f"{s}_link{k}" for s in ("left", "right") for k in range(1, 8)]


@pytest.fixture(scope="module")
def mj():
    return mujoco.MjModel.from_xml_path(str(robot_xml_path()))


def test_total_mass(mj):
    assert robot_info().total_mass_kg == pytest.approx(93 + 2 * 10.847, abs=1e-9)
    assert sum(mj.body_mass) == pytest.approx(114.694, abs=1e-9)
    assert sum(m for m, _ in TABLE3) == pytest.approx(10.847, abs=1e-12)


@pytest.mark.parametrize("body", BODIES)
def test_inertia_tables_mujoco(mj, body):
    b = mj.body(body).id
    mass, I_ref = expected(body)
    R = np.zeros(9)
    mujoco.mju_quat2Mat(R, mj.body_iquat[b])
    R = R.reshape(3, 3)
    I = R @ np.diag(mj.body_inertia[b]) @ R.T  # principal axes back into the body frame
    assert mj.body_mass[b] == pytest.approx(mass, abs=1e-12)
    np.testing.assert_allclose(I, I_ref, atol=1e-9 * max(1.0, np.abs(I_ref).max()), rtol=0)


@pytest.mark.parametrize("body", BODIES)
def test_inertia_tables_pinocchio(body):
    pm = build_pinocchio_model()
    mass, I_ref = expected(body)
    if body == "torso":
        jid = pm.getJointId("root")
    else:
        side, link = body.split("_link")
        jid = pm.getJointId(robot_info().joint_names[side][int(link) - 1])
    Y = pm.inertias[jid]
    assert Y.mass == pytest.approx(mass, abs=1e-12)
    np.testing.assert_allclose(Y.inertia, I_ref, atol=1e-12, rtol=0)


def test_every_element_named_and_limited(mj):
    for j in range(mj.njnt):
        assert mj.joint(j).name
    for s in range(mj.nsite):
        assert mj.site(s).name
    assert mj.nu == 14
    info = robot_info()
    for hand in ("left", "right"):
        assert len(info.joint_names[hand]) == 7
        for n in info.joint_names[hand]:
            a = mj.actuator(n)  # actuator named as its joint
            assert mj.actuator_trnid[a.id, 0] == mj.joint(n).id
            assert mj.actuator_ctrllimited[a.id] and mj.actuator_forcelimited[a.id]
            assert mj.jnt_limited[mj.joint(n).id]
            lo, hi = mj.jnt_range[mj.joint(n).id]
            assert lo < 0 < hi
    np.testing.assert_array_equal(info.torque_limit_Nm["left"], info.torque_limit_Nm["right"])
    assert mj.camera("head_depth").id >= 0
    np.testing.assert_array_equal(mj.opt.gravity, 0.0)


def test_nominal_pose_mirrored():
    info = robot_info()
    l, r = info.p_bar_B["left"], info.p_bar_B["right"]
    np.testing.assert_allclose(l, MIRROR @ r, atol=1e-12)
    np.testing.assert_allclose(l, [0.30, 0.25, -0.45], atol=1e-6)
    # M_I (Eq. 6) is symmetric positive definite and at least the torso's own inertia.
    M_I = info.inertia_nominal_B
    np.testing.assert_allclose(M_I, M_I.T, atol=1e-12)
    assert np.all(np.linalg.eigvalsh(M_I - tensor(*TABLE2[1])) > 0)
