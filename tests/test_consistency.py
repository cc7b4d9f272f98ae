"""Dynamic consistency study (baselines.control.consistency): IK, Eq. 5 base rows against MuJoCo."""
import json

import mujoco
import numpy as np
import pytest

from baselines.control import consistency as cs
from baselines.control.dynamics import FreeFloatingDynamics
from eva_gym.robot import grasp_site, hand_body, robot_info, robot_xml_path
from eva_gym.scenario import HANDS

SLICE_S = (0.0, 0.3)  # double support, then the left hand lifts off at ~0.12 s


@pytest.fixture(scope="module")
def plan():
    return cs.solve_plan()  # results/ is an output: never read back as a plan


@pytest.fixture(scope="module")
def robot():
    return robot_info()


@pytest.fixture(scope="module")
def result(plan, robot):
    return cs.run_study(plan, rate_hz=1000.0, t_range_s=SLICE_S, robot=robot)


@pytest.fixture(scope="module")
def mj():
    m = mujoco.MjModel.from_xml_path(str(robot_xml_path()))
    # Only the smooth dynamics of Eq. 5: no contacts, no joint-limit constraints; the joint torques
    # go in as qfrc_applied, so the drives (and their back-EMF) are off.
    m.opt.disableflags |= (int(mujoco.mjtDisableBit.mjDSBL_CONTACT) | int(mujoco.mjtDisableBit.mjDSBL_CONSTRAINT)
                           | int(mujoco.mjtDisableBit.mjDSBL_ACTUATION))
    return m, mujoco.MjData(m)


def _state(result, plan, robot, i):
    S = plan.sample(result.t_s[i:i + 1])
    S = {k: v[0] for k, v in S.items()}
    torso = cs.planned_torso({k: v[None] for k, v in S.items()}, robot)
    qpos, qvel = cs._state_mj(robot, torso["o_W"][0], torso["R"][0], torso["v_O_W"][0], torso["omega_W"][0],
                              result.q_arm[i], result.dq_arm[i])
    return S, qpos, qvel, torso["R"][0]


def test_ik_puts_grasp_sites_on_the_planned_points(result, plan, robot, mj):
    assert result.ik_residual_m.max() < 1e-9
    assert result.ik_rotation_residual_rad.max() < 1e-9
    # Independently through MuJoCo: torso pose convention (O = r - R c) and quaternion included.
    m, d = mj
    for i in range(0, len(result.t_s), 37):
        S, qpos, qvel, R = _state(result, plan, robot, i)
        d.qpos[:], d.qvel[:] = qpos, qvel
        mujoco.mj_forward(m, d)
        for h in HANDS:
            sid = m.site(grasp_site(h)).id
            assert np.allclose(d.site_xpos[sid], S[f"p_{h}"], atol=1e-9)
            # The planned hand velocity (zero while grasping) from the torso twist and q_dot.
            v = np.zeros(6)
            mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_SITE, sid, v, 0)
            assert np.allclose(v[3:], S[f"pd_{h}"], atol=2e-4), (h, i, v[3:], S[f"pd_{h}"])
        # System CoM at the planned r up to the arms' shift of it (which the planner ignores).
        assert np.allclose(d.subtree_com[1], S["r"] + R @ result.com_shift_B[i], atol=1e-12)


def test_full_base_acceleration_equals_mujoco(result, plan, robot, mj):
    """Same state, the Eq. 5 arm torques, hand forces as xfrc_applied: MuJoCo's qacc = [a_b; q_ddot]."""
    m, d = mj
    dyn = FreeFloatingDynamics(robot)
    checked = 0
    for i in range(5, len(result.t_s) - 5, 29):
        S, qpos, qvel, R = _state(result, plan, robot, i)
        f = {h: S[f"f_{h}"] for h in HANDS}
        out = cs.full_dynamics_step(dyn, qpos, qvel, result.ddq_arm[i], f, robot.com_offset_B)
        d.qpos[:], d.qvel[:] = qpos, qvel
        d.qfrc_applied[:] = 0.0
        d.xfrc_applied[:] = 0.0
        for k, h in enumerate(HANDS):
            d.qfrc_applied[robot.dof_adr[h]] = out["tau_arm"][7 * k: 7 * k + 7]
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        for h in HANDS:
            b = m.body(hand_body(h)).id
            lever = d.site_xpos[m.site(grasp_site(h)).id] - d.xipos[b]
            d.xfrc_applied[b, :3] = f[h]
            d.xfrc_applied[b, 3:] = np.cross(lever, f[h])
        mujoco.mj_forward(m, d)
        a_b = out["a_b"]
        scale = 1.0 + np.abs(a_b).max()
        assert np.allclose(d.qacc[0:3], a_b[:3], atol=1e-9 * scale)
        assert np.allclose(d.qacc[3:6], R.T @ a_b[3:], atol=1e-9 * scale)
        arm = np.concatenate([robot.dof_adr[h] for h in HANDS])
        assert np.allclose(d.qacc[arm], result.ddq_arm[i], atol=1e-8 * (1 + np.abs(result.ddq_arm[i]).max()))
        checked += 1
    assert checked >= 8


def test_newton_and_rms(result):
    # The whole robot's CoM obeys m a = sum f in the full model too: the planner's linear law is exact
    # for the system CoM; what differs is the torso point it is attached to.
    assert np.abs(result.a_com_full_W - result.a_plan_W).max() < 1e-9
    parts = sum(result.parts_W.values())
    assert np.allclose(parts, result.a_full_W, atol=1e-12)
    rms = result.rms()
    d = np.array(list(rms["linear"]["rms_difference"].values()))
    assert np.all(np.isfinite(d)) and d.max() > 0.0
    direct = np.sqrt(np.mean((result.a_full_W - result.a_plan_W) ** 2, axis=0))
    assert np.allclose(d, direct)


def test_locked_arms_reduce_to_the_planner_model(robot):
    """At the nominal pose, at rest, with q_ddot = 0, Eq. 5 gives exactly Eq. 6 (the planner's body)."""
    dyn = FreeFloatingDynamics(robot)
    rng = np.random.default_rng(3)
    rpy = rng.normal(0, 0.4, 3)
    R = cs.rpy_to_matrix(rpy)
    r = np.array([0.1, -0.2, 0.5])
    q_arm = np.concatenate([robot.nominal_q[h] for h in HANDS])
    qpos, qvel = cs._state_mj(robot, r - R @ robot.com_offset_B, R, np.zeros(3), np.zeros(3), q_arm, np.zeros(14))
    f = {h: rng.normal(0, 30, 3) for h in HANDS}
    out = cs.full_dynamics_step(dyn, qpos, qvel, np.zeros(14), f, robot.com_offset_B)
    t = out["terms"]
    m_kg = robot.total_mass_kg
    assert np.allclose(out["a_P_W"], (f["left"] + f["right"]) / m_kg, atol=1e-12)
    torque = sum(np.cross(t.p_hand_W[h] - r, f[h]) for h in HANDS)
    M_I_W = R @ robot.inertia_nominal_B @ R.T
    assert np.allclose(out["a_b"][3:], np.linalg.solve(M_I_W, torque), atol=1e-10)


def test_user_errors(plan, tmp_path):
    with pytest.raises(ValueError, match="rate_hz"):
        cs.run_study(plan, rate_hz=0.0)
    with pytest.raises(ValueError, match="t_range_s"):
        cs.run_study(plan, t_range_s=(0.2, 0.1))
    with pytest.raises(FileNotFoundError, match="plan"):
        cs.read_plan(tmp_path / "missing.npz")


def test_slice_warm_start_matches_full_walk(plan, robot, result):
    """A slice that starts later walks the IK from t = 0, so it lands on the same branch."""
    later = cs.run_study(plan, rate_hz=1000.0, t_range_s=(0.2, 0.25), robot=robot)
    i0 = int(round(0.2 * 1000))
    assert np.allclose(later.q_arm[2:-2], result.q_arm[i0 + 2:i0 + len(later.t_s) - 2], atol=1e-9)


def test_cli_writes_outputs(tmp_path):
    cs.main(["--out", str(tmp_path), "--rate", "100"])
    s = json.loads((tmp_path / "summary.json").read_text())
    for f in s["figures"]:
        assert (tmp_path / f).stat().st_size > 10_000
    assert all(np.isfinite(list(s["linear"]["rms_difference"].values())))
    assert "RMS over the plan" in (tmp_path / "README.md").read_text()
    assert s["plan"] == cs.SOLVED_HERE  # solved in process: results/ is not read


def test_a_saved_plan_is_read_back(plan, tmp_path):
    plan.save(tmp_path / "plan")
    back = cs.read_plan(tmp_path / "plan.npz")
    assert back.scenario.name == cs.SCENARIO
    np.testing.assert_array_equal(back.X, plan.X)
    with pytest.raises(ValueError, match="scenario"):
        from baselines.planner.solve import plan_scenario

        other = plan_scenario("along_rail")
        other.plan.save(tmp_path / "other")
        cs.read_plan(tmp_path / "other.npz")
