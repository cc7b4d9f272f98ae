"""The grasp latch: capture rules, a hold without creep, release, slip, and the wrench readout."""
import mujoco
import numpy as np
import pytest

from eva_gym.latch import SURFACE_ID, GraspLatch, nearest_graspable
from eva_gym.robot import Drives, robot_model
from eva_gym.scene import build_scene, new_model


DRIVES = Drives.of(robot_model())  # robot.xml's own (scenes add no actuator)


def setup(name="along_rail"):
    scene = build_scene(name)
    m = new_model(scene)
    DRIVES.torque_loop(m)  # ctrl is joint torque (the drives' current loop, the envelope per step)
    d = scene.make_data()
    return scene, m, d, GraspLatch(m, d, scene.scenario, scene.robot)


def hold_pose_torques(m, d, q_ref, kp=300.0, kd=40.0):
    """Joint PD about q_ref, within the drives' torque-speed envelope (N m)."""
    return DRIVES.envelope(kp * (q_ref - d.qpos[7:]) - kd * d.qvel[6:], d.qvel)


def step(m, d, latch, n, ctrl=None):
    events = []
    for _ in range(n):
        if ctrl is not None:
            d.ctrl[:] = ctrl()
        mujoco.mj_step(m, d)
        events += latch.update()
    return events


def test_hold_creeps_less_than_1mm_under_arm_torques():
    scene, m, d, latch = setup()
    assert latch.grasp("left").kind == "grasp"
    p0 = latch.site_W("left").copy()
    q0 = d.qpos[7:].copy()
    arm = np.arange(m.nu) < 7
    worst, peak_tau = 0.0, 0.0
    for k in range(5000):
        # the holding arm swings the torso about the grip: +/-0.25 rad joint waves, PD-tracked
        phi = np.arange(m.nu)
        q_ref = q0 + arm * 0.25 * (np.sin(2 * np.pi * 0.4 * d.time + phi) - np.sin(phi))
        d.ctrl[:] = arm * hold_pose_torques(m, d, q_ref, kp=150.0, kd=20.0)
        peak_tau = max(peak_tau, float(np.abs(d.ctrl[:4]).max()))
        mujoco.mj_step(m, d)
        assert latch.update() == []
        worst = max(worst, float(np.linalg.norm(latch.site_W("left") - p0)))
    assert worst <= 1e-3, worst
    assert latch.is_latched("left")
    assert peak_tau > 10.0  # real torques, not a token load
    assert np.linalg.norm(d.qpos[:3] - m.key_qpos[scene.start_key][:3]) > 0.02  # the torso moved


def test_grasp_outside_capture_is_refused_with_reason():
    scene, m, d, latch = setup("grasp_reach")  # the hands float 10 cm above the rail height
    ev = latch.grasp("right")
    assert ev.kind == "refused" and "capture" in ev.reason
    assert not latch.is_latched("right") and d.eq_active.sum() == 0


def test_fast_hand_is_refused():
    scene, m, d, latch = setup()
    d.qvel[:3] = [0.5, 0.0, 0.0]  # whole robot drifting at 0.5 m/s
    mujoco.mj_forward(m, d)
    ev = latch.grasp("left")
    assert ev.kind == "refused" and "moving" in ev.reason


def test_grasp_records_rail_and_point_and_has_no_snap():
    scene, m, d, latch = setup("multi_rail")
    ev = latch.grasp("right")
    assert ev.kind == "grasp" and ev.graspable == 2  # the first right-hand rail
    hit = nearest_graspable(scene.scenario, latch.site_W("right"))
    np.testing.assert_allclose(ev.point_W, hit.point_W)
    mujoco.mj_forward(m, d)
    rows = d.efc_type[: d.nefc] == mujoco.mjtConstraint.mjCNSTR_EQUALITY
    assert rows.sum() == 6 and np.abs(d.efc_pos[: d.nefc][rows]).max() < 1e-9


def test_surface_is_graspable_only_where_the_scenario_says():
    _, _, _, latch = setup("surface")
    assert latch.grasp("left").graspable == SURFACE_ID


def test_release_frees_the_hand():
    scene, m, d, latch = setup()
    latch.grasp("left")
    p0 = latch.site_W("left").copy()
    assert latch.release("left").kind == "release"
    assert latch.release("left") is None
    lim = m.actuator_ctrlrange[:, 1]
    d.ctrl[:7] = 0.2 * lim[:7]
    step(m, d, latch, 500)
    assert np.linalg.norm(latch.site_W("left") - p0) > 0.01
    assert not latch.is_latched("left")


def test_over_rated_pull_slips_and_is_reported():
    scene, m, d, latch = setup()
    latch.grasp("left")
    q_ref = d.qpos[7:].copy()
    torso = m.body("torso").id
    d.xfrc_applied[torso, :3] = [0.0, 0.0, 900.0]  # far above the 300 N grip rating
    events = step(m, d, latch, 300, lambda: hold_pose_torques(m, d, q_ref))
    slips = [e for e in events if e.kind == "slip"]
    assert len(slips) == 1 and slips[0].hand == "left" and "grip rating" in slips[0].reason
    assert not latch.is_latched("left") and d.eq_active[m.equality("left_grasp_weld").id] == 0


def test_external_load_reads_back_from_hand_wrenches():
    scene, m, d, latch = setup()
    latch.grasp("left")
    latch.grasp("right")
    q_ref = d.qpos[7:].copy()
    torso = m.body("torso").id
    f_ext = np.array([12.0, -7.0, 5.0])
    tau_ext = np.array([0.5, 1.0, -2.0])
    d.xfrc_applied[torso] = np.r_[f_ext, tau_ext]
    assert step(m, d, latch, 8000, lambda: hold_pose_torques(m, d, q_ref)) == []
    f = latch.wrench_W["left"][:3] + latch.wrench_W["right"][:3]
    np.testing.assert_allclose(f, -f_ext, atol=0.01 * np.linalg.norm(f_ext))
    # Moments about the torso CoM balance too.
    c = d.xipos[torso]
    moment = tau_ext.copy()
    for hand in ("left", "right"):
        w = latch.wrench_W[hand]
        moment += w[3:] + np.cross(latch.site_W(hand) - c, w[:3])
    assert np.linalg.norm(moment) <= 0.01 * (np.linalg.norm(tau_ext) + np.linalg.norm(f_ext))
