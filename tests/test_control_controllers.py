"""Tracking controllers (Eq. 37, 41, 42): task law, decay on a reach, limits, singularities, inputs."""
import mujoco
import numpy as np
import pytest

from baselines.control.controllers import (
    LAWS,
    VARIANTS,
    ControllerParams,
    HandReference,
    TrackingController,
    control_law,
)
from baselines.control.dynamics import FreeFloatingDynamics
from baselines.control.study import ReachPath, run_study, simulate_two_arm, two_arm_metrics
from eva_gym.robot import Drives, grasp_site
from eva_gym.scenario import HANDS
from eva_gym.scene import build_scene, new_model


@pytest.fixture(scope="module")
def scene():
    return build_scene("grasp_reach")


@pytest.mark.parametrize("law", LAWS)
def test_every_law_realizes_the_task_acceleration(scene, law):
    """Eq. 40's constraint: J_g M*^-1 (tau - C*) = b exactly (undamped), whatever the null term."""
    dyn = FreeFloatingDynamics(scene.robot)
    d = scene.make_data()
    rng = np.random.default_rng(0)
    d.qvel[:] = rng.normal(0, 0.5, 20)
    for arms in (("right",), ("left", "right")):
        r = dyn.reduced(d.qpos, d.qvel, arms, tuple(HANDS) if len(arms) == 2 else arms)
        J = np.vstack([r.J_g[h] for h in (HANDS if len(arms) == 2 else arms)])
        b = rng.normal(0, 1.0, J.shape[0])
        y = rng.normal(0, 1.0, J.shape[1])
        tau = control_law(law, r.M_star, r.C_star, J, b, y, 0.0)
        qdd = np.linalg.solve(r.M_star, tau - r.C_star)
        np.testing.assert_allclose(J @ qdd, b, atol=1e-9)
        # Without a task the null-space PD alone acts: q_ddot = y.
        tau0 = control_law(law, r.M_star, r.C_star, J[:0], b[:0], y, 0.0)
        np.testing.assert_allclose(np.linalg.solve(r.M_star, tau0 - r.C_star), y, atol=1e-9)


def _reach(scene, params, offset_W, seconds):
    m = new_model(scene)
    d = scene.make_data()
    site = m.site(grasp_site("right")).id
    ctrl = TrackingController(params, scene.robot)
    target = HandReference(d.site_xpos[site] + offset_W)
    errs, sat = [], 0
    drives = Drives.of(m)
    drives.torque_loop(m)
    for _ in range(int(seconds / m.opt.timestep)):
        tau = ctrl(d.qpos, d.qvel, {"right": target})
        lo, hi = scene.model.actuator_forcerange.T
        assert np.all(tau >= lo) and np.all(tau <= hi)
        d.ctrl[:] = drives.envelope(tau, d.qvel)
        sat += int(ctrl.last.saturated.any())
        errs.append(np.linalg.norm(target.p_W - d.site_xpos[site]))
        mujoco.mj_step(m, d)
    return np.array(errs), sat, d


@pytest.mark.parametrize("variant", VARIANTS)
@pytest.mark.parametrize("law", LAWS)
def test_tracking_error_decays_on_a_simple_reach(scene, law, variant):
    e, sat, _ = _reach(scene, ControllerParams(law=law, variant=variant), np.array([0.03, -0.02, -0.02]), 1.2)
    assert sat == 0
    # Critically damped at 10 rad/s: after 1.2 s the error is e^-12 (1 + 12) ~ 1e-4 of the start.
    assert e[-1] < 1e-3 * e[0]
    half = len(e) // 2
    assert e[half:].max() < 0.05 * e[0]


def test_torque_limits_respected_and_saturation_reported(scene):
    params = ControllerParams(law="eq37", kp=4e4, kd=400.0)
    e, sat, d = _reach(scene, params, np.array([0.15, -0.05, -0.10]), 0.3)
    assert sat > 0
    assert np.all(np.isfinite(d.qpos))


@pytest.mark.parametrize("law", LAWS)
def test_singular_pose_gives_finite_torques(scene, law):
    """Arm straight (all joints zero, elbow at 0: the position Jacobian loses rank)."""
    d = scene.make_data()
    d.qpos[scene.robot.qpos_adr["right"]] = 0.0
    mujoco.mj_forward(scene.model, d)
    for variant in VARIANTS:
        ctrl = TrackingController(ControllerParams(law=law, variant=variant), scene.robot)
        far = d.site_xpos[scene.model.site(grasp_site("right")).id] + np.array([0.0, 0.0, -0.5])
        u = ctrl(d.qpos, d.qvel, {"right": HandReference(far)})
        assert np.all(np.isfinite(u)) and np.all(np.isfinite(ctrl.last.tau_cmd))
        sv = np.linalg.svd(FreeFloatingDynamics(scene.robot).terms(d.qpos, d.qvel).J_g["right"][:3, 7:], compute_uv=False)
        assert sv[-1] / sv[0] < 1e-3  # nearly singular (J_g's singular set is not J's: torso recoil)
    # Exactly rank-deficient task (a repeated row), damped and undamped.
    dyn = FreeFloatingDynamics(scene.robot)
    r = dyn.reduced(d.qpos, d.qvel, ("right",), ("right",))
    J = np.vstack([r.J_g["right"], r.J_g["right"][:1]])
    for lam in (0.0, 1e-3):
        tau = control_law(law, r.M_star, r.C_star, J, np.array([1.0, 0.0, 0.0, 2.0]), np.zeros(7), lam)
        assert np.all(np.isfinite(tau))


def test_user_errors_name_the_field(scene):
    with pytest.raises(ValueError, match="law"):
        ControllerParams(law="eq38")
    with pytest.raises(ValueError, match="variant"):
        ControllerParams(variant="both")
    with pytest.raises(ValueError, match="kp"):
        ControllerParams(kp=-1.0)
    ctrl = TrackingController(robot=scene.robot)
    d = scene.make_data()
    with pytest.raises(ValueError, match="hand"):
        ctrl(d.qpos, d.qvel, {"middle": HandReference(np.zeros(3))})
    with pytest.raises(ValueError, match="p_W"):
        ctrl(d.qpos, d.qvel, {"right": HandReference(np.array([0.0, np.nan, 0.0]))})
    with pytest.raises(ValueError, match="a_W"):
        ctrl(d.qpos, d.qvel, {"right": (np.zeros(3), np.zeros(3), np.array([np.inf, 0, 0]))})
    with pytest.raises(ValueError, match="v_W"):
        HandReference(np.zeros(3), np.zeros(2))
    u = ctrl(d.qpos, d.qvel, {"right": (np.zeros(3), np.zeros(3), np.zeros(3))})
    assert u.shape == (scene.model.nu,) and np.all(np.isfinite(u))
    with pytest.raises(ValueError, match="qpos"):
        ctrl(d.qpos * np.nan, d.qvel, {})
    with pytest.raises(ValueError, match="qpos"):
        ctrl(d.qpos[:5], d.qvel, {})
    with pytest.raises(ValueError, match="q_s"):
        TrackingController(ControllerParams(q_s={"right": np.zeros(7)}), scene.robot)


def test_reference_path_derivatives_are_consistent():
    path = ReachPath(np.zeros(3), np.array([0.2, -0.1, -0.1]), np.array([0.0, 0.0, 1.0]), 0.05, 12.0)
    h = 1e-5
    for t in (0.5, 3.0, 6.0, 11.2):
        r, rp, rm = path(t), path(t + h), path(t - h)
        np.testing.assert_allclose((rp.p_W - rm.p_W) / (2 * h), r.v_W, atol=1e-8)
        np.testing.assert_allclose((rp.v_W - rm.v_W) / (2 * h), r.a_W, atol=1e-7)
    end = path(12.0)
    np.testing.assert_allclose(end.p_W, [0.2, -0.1, -0.1], atol=1e-12)
    assert np.abs(end.v_W).max() == 0.0 and np.abs(end.a_W).max() == 0.0


def test_study_command_writes_table_and_figures(tmp_path):
    rows = run_study(tmp_path, duration_s=2.0, figures=True, swing_s=0.5)
    names = [f"{l}/{v}" for v in VARIANTS for l in LAWS]
    assert [r["controller"] for r in rows] == names + names
    for r in rows[: len(names)]:
        assert r["final_error_mm"] < 5.0 and r["peak_torque_Nm"] > 0 and r["grasp"] == "grasp"
    assert (tmp_path / "table.md").read_text().count("\n") == 2 + len(names)
    assert (tmp_path / "table.csv").exists() and (tmp_path / "summary.json").exists()
    assert (tmp_path / "table_two_arm.md").read_text().count("\n") == 2 + len(names)
    for f in ("fig16_hand_paths.png", "fig17_tracking_error.png", "fig18_joint_torques.png",
              "fig_two_arm_coupling.png"):
        assert (tmp_path / f).stat().st_size > 10_000


@pytest.mark.parametrize("law", LAWS)
def test_single_variant_arms_are_independent_blocks(scene, law):
    """The two-arm single-variant call equals each arm's own 7-joint law (Eq. 21 and 22 apart)."""
    d = scene.make_data()
    d.qvel[:] = np.random.default_rng(1).normal(0, 0.3, 20)
    p_r = d.site_xpos[scene.model.site(grasp_site("right")).id] + np.array([0.02, 0.0, -0.01])
    refs = {"right": HandReference(p_r, np.array([0.01, 0.0, 0.0]))}
    both = TrackingController(ControllerParams(law=law), scene.robot)(d.qpos, d.qvel, refs)
    right = TrackingController(ControllerParams(law=law, hold_untracked=False), scene.robot)(d.qpos, d.qvel, refs)
    ids_r, ids_l = scene.robot.actuator_ids["right"], scene.robot.actuator_ids["left"]
    np.testing.assert_allclose(both[ids_r], right[ids_r], atol=1e-12)
    assert np.all(right[ids_l] == 0.0)
    dyn = FreeFloatingDynamics(scene.robot)
    r = dyn.reduced(d.qpos, d.qvel, ("left",), ())
    k = ControllerParams()
    y = k.kps * (scene.robot.nominal_q["left"] - r.q_arm) - k.kds * r.dq_arm
    np.testing.assert_allclose(both[ids_l], r.M_star @ y + r.C_star, atol=1e-12)


@pytest.mark.parametrize("law", ["eq37", "eq41"])
def test_combined_variant_shields_the_holding_hand_from_the_other_arm(law):
    """Left arm swings fast, right hand holds still: the 14-joint law removes the torso coupling."""
    single = two_arm_metrics(simulate_two_arm(ControllerParams(law=law, variant="single"), 1.0, 0.2))
    combined = two_arm_metrics(simulate_two_arm(ControllerParams(law=law, variant="combined"), 1.0, 0.2))
    assert single["holding_hand_max_error_mm"] > 0.1  # the coupling is there to remove
    assert combined["holding_hand_max_error_mm"] < 0.2 * single["holding_hand_max_error_mm"]
    # The swinging hand is tracked as well by both (its own law is the same).
    assert combined["swinging_hand_max_error_mm"] < 1.2 * single["swinging_hand_max_error_mm"]


@pytest.mark.parametrize("law", LAWS)
def test_torso_frame_reference_is_tracked(scene, law):
    """hand_target-style use: a target fixed in the torso frame is reached while the torso drifts."""
    m = new_model(scene)
    d = scene.make_data()
    site = m.site(grasp_site("right")).id
    rel = d.xmat[1].reshape(3, 3).T @ (d.site_xpos[site] - d.xpos[1])
    target = HandReference(rel + np.array([0.04, -0.02, 0.03]), frame="torso")
    ctrl = TrackingController(ControllerParams(law=law), scene.robot)
    e0 = None
    drives = Drives.of(m)
    drives.torque_loop(m)
    for _ in range(1200):
        d.ctrl[:] = drives.envelope(ctrl(d.qpos, d.qvel, {"right": target}), d.qvel)
        e0 = np.linalg.norm(ctrl.last.e_W["right"]) if e0 is None else e0
        mujoco.mj_step(m, d)
    mujoco.mj_forward(m, d)
    rel = d.xmat[1].reshape(3, 3).T @ (d.site_xpos[site] - d.xpos[1])
    assert np.linalg.norm(target.p_W - rel) < 1e-3 * e0
    assert np.linalg.norm(d.qpos[:3] - scene.model.key_qpos[scene.start_key][:3]) > 1e-4  # torso moved
    with pytest.raises(ValueError, match="frame"):
        HandReference(np.zeros(3), frame="base")


def test_paper_hand_tracker_plugs_into_the_env_protocol():
    """hand_target protocol: torso-frame targets; free reach converges, latched pull moves the torso."""
    from baselines.control.controllers import PaperHandTracker
    from eva_gym.latch import GraspLatch

    trackers = pytest.importorskip("eva_gym.trackers")
    sc = build_scene("along_rail")
    m, d = new_model(sc), sc.make_data()
    latch = GraspLatch(m, d, sc.scenario, sc.robot)
    for h in sc.scenario.start.grasping:
        assert latch.grasp(h).kind == "grasp"
    tr = PaperHandTracker()
    assert isinstance(tr, trackers.HandTracker) and tr.per_physics_step
    tr.reset(m, d, sc.robot)
    R = d.xmat[1].reshape(3, 3)
    rel = np.array([R.T @ (d.site_xpos[m.site(grasp_site(h)).id] - d.xpos[1]) for h in HANDS])
    x0 = d.qpos[0]
    drives = Drives.of(m)
    drives.torque_loop(m)
    for k in range(1500):
        target = rel + np.array([-0.05, 0.0, 0.0]) * min(k / 800, 1.0)
        u = tr(m, d, target, np.array([latch.is_latched(h) for h in HANDS]))
        assert u.shape == (14,) and np.all(np.isfinite(u))
        tau = np.zeros(m.nu)
        for i, h in enumerate(HANDS):
            tau[sc.robot.actuator_ids[h]] = u[7 * i: 7 * i + 7]
        d.ctrl[:] = drives.envelope(tau, d.qvel)
        mujoco.mj_step(m, d)
        assert not latch.update()
    assert d.qpos[0] - x0 > 0.02  # pulling the held hands back moves the torso forward
    with pytest.raises(ValueError, match="p_target_B"):
        tr(m, d, np.zeros(3), np.zeros(2, bool))


def test_paper_hand_tracker_servo_stance_is_the_envs_servo():
    """latched_law="servo": a held arm gets the env's servo torque kp (q_ref - q) - kd qdot with
    the default tracker's joint references; a free arm gets the paper's law, with the target's
    change per env step as its reference velocity when velocity_feedforward."""
    from baselines.control.controllers import PaperHandTracker
    from eva_gym.trackers import JointServoTracker

    sc = build_scene("along_rail")
    m, d = new_model(sc), sc.make_data()
    rng = np.random.default_rng(3)
    d.qpos[7:] += rng.uniform(-0.05, 0.05, m.nq - 7)
    d.qvel[:] = rng.uniform(-0.1, 0.1, m.nv)
    mujoco.mj_forward(m, d)
    tr = PaperHandTracker(latched_law="servo", velocity_feedforward=True)
    tr.reset(m, d, sc.robot)
    servo = JointServoTracker()
    servo.prepare(m, d, sc.robot)
    kp, kd = servo.servo_gains(sc.robot)
    qadr = np.concatenate([sc.robot.qpos_adr[h] for h in HANDS])
    dadr = np.concatenate([sc.robot.dof_adr[h] for h in HANDS])
    R = d.xmat[1].reshape(3, 3)
    p_B = np.array([R.T @ (d.site_xpos[m.site(grasp_site(h)).id] - d.xpos[1]) for h in HANDS])
    target = p_B + np.array([[0.02, 0.0, -0.01], [-0.03, 0.01, 0.0]])
    both = np.array([True, True])
    want = kp * (servo(m, d, target, both) - d.qpos[qadr]) - kd * d.qvel[dadr]
    assert np.allclose(tr(m, d, target, both), want, atol=1e-9)
    # right hand free: the left keeps the servo torque, the right gets the paper's law (eq37) with
    # the target's velocity: 2 cm in the 20 ms since the last target (the env step)
    left_only = np.array([True, False])
    d.time += 0.02
    t2 = target + np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.02]])
    u = tr(m, d, t2, left_only)
    want_l = kp * (servo(m, d, t2, left_only) - d.qpos[qadr]) - kd * d.qvel[dadr]
    assert np.allclose(u[:7], want_l[:7], atol=1e-9)
    ref = HandReference(t2[1], np.array([0.0, 0.0, 1.0]), frame="torso")
    paper = tr._free(d.qpos, d.qvel, {"right": ref})
    assert np.allclose(u[7:], paper[sc.robot.actuator_ids["right"]], atol=1e-9)
    # ik_posture: the free arm's null-space rest posture is the servo's joint reference
    tr2 = PaperHandTracker(latched_law="servo", velocity_feedforward=True, ik_posture=True)
    d.time -= 0.02
    tr2.reset(m, d, sc.robot)
    tr2(m, d, target, both)
    d.time += 0.02
    u2 = tr2(m, d, t2, left_only)
    q_ref = servo(m, d, t2, left_only)
    paper2 = tr2._free(d.qpos, d.qvel, {"right": ref}, {"right": q_ref[7:]})
    assert np.allclose(u2[7:], paper2[sc.robot.actuator_ids["right"]], atol=1e-9)
    assert not np.allclose(u2[7:], u[7:], atol=1e-6)  # the posture term differs from the nominal one
    assert np.allclose(u2[:7], u[:7], atol=1e-9)
    with pytest.raises(ValueError, match="latched_law"):
        PaperHandTracker(latched_law="pd")
    with pytest.raises(ValueError, match="ik_posture"):
        PaperHandTracker(ik_posture=True)
    # free_hand_tilt: the posture's servo levels free grippers (JointServoTracker's option, tested
    # in tests/test_env.py); it acts through ik_posture only, and is refused without it
    tr3 = PaperHandTracker(latched_law="servo", ik_posture=True, free_hand_tilt="surface")
    tr3.reset(m, d, sc.robot)
    assert tr3._servo.free_hand_tilt == "surface" and tr2._servo.free_hand_tilt == "torso"
    for kw in ({"latched_law": "servo", "free_hand_tilt": "surface"},
               {"latched_law": "servo", "ik_posture": True, "free_hand_tilt": "world"}):
        with pytest.raises(ValueError, match="free_hand_tilt"):
            PaperHandTracker(**kw)
    # command_yaw (the env's hand_yaw action): a held hand is the stance servo's, so the command is
    # its, and the next call runs the servo's IK step again; refused when held hands are not the servo's
    tr3(m, d, t2, left_only)
    assert tr3._q_ref is not None
    tr3.command_yaw([0.1, float("nan")])
    assert tr3._servo._yaw_cmd[0] == 0.1 and tr3._q_ref is None
    assert np.allclose(tr3.relative_yaw(d), servo.relative_yaw(d))
    with pytest.raises(ValueError, match="latched_law"):
        PaperHandTracker().command_yaw([0.0, 0.0])
