"""Free-floating dynamics (baselines.control.dynamics) against MuJoCo: exact and by finite differences."""
import mujoco
import numpy as np
import pinocchio as pin
import pytest

from baselines.control.dynamics import FloatingTerms, FreeFloatingDynamics
from eva_gym.pin_model import build_pinocchio_model
from eva_gym.robot import grasp_site
from eva_gym.scenario import HANDS
from eva_gym.scene import build_scene, new_model


@pytest.fixture(scope="module")
def scene():
    return build_scene("grasp_reach")


@pytest.fixture(scope="module")
def dyn(scene):
    return FreeFloatingDynamics(scene.robot)


def _random_state(scene, seed, speed=0.6):
    m = new_model(scene)
    d = scene.make_data()
    rng = np.random.default_rng(seed)
    for h in HANDS:
        d.qpos[scene.robot.qpos_adr[h]] += rng.normal(0, 0.3, 7)
    quat = rng.normal(size=4)
    d.qpos[3:7] = quat / np.linalg.norm(quat)
    d.qvel[:] = rng.normal(0, speed, m.nv)
    mujoco.mj_forward(m, d)
    return m, d, rng


def _G(d):
    """qvel_mj -> [v_O_W; omega_W; q_dot] (the documented coordinates of the Eq. 5 blocks)."""
    G = np.eye(20)
    G[3:6, 3:6] = d.xmat[1].reshape(3, 3)
    return G


def _full(t: FloatingTerms):
    M = np.zeros((20, 20))
    M[:6, :6], M[:6, 6:], M[6:, :6], M[6:, 6:] = t.M_rr, t.M_ra, t.M_ra.T, t.M_aa
    return M


def _site_vel(m, d, hand):
    v = np.zeros(6)
    mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_SITE, m.site(grasp_site(hand)).id, v, 0)
    return v[3:].copy()


def _fd_model(scene, dt=1e-7):
    """Explicit Euler with a tiny step: (qvel' - qvel) / dt is then MuJoCo's qacc to O(dt)."""
    m = new_model(scene)
    m.opt.integrator = mujoco.mjtIntegrator.mjINT_EULER
    m.opt.timestep = dt
    m.jnt_range[:] = [[-10.0, 10.0]] * m.njnt  # keep joint limits out of the way
    m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_ACTUATION)  # torques as qfrc_applied: drives off
    return m


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_eq5_blocks_match_mujoco_mass_matrix_and_bias(scene, dyn, seed):
    m, d, _ = _random_state(scene, seed)
    t = dyn.terms(d.qpos, d.qvel)
    G = _G(d)
    M_mj = np.zeros((m.nv, m.nv))
    mujoco.mj_fullM(m, d, M_mj)
    np.testing.assert_allclose(G.T @ _full(t) @ G, M_mj, atol=1e-11 * np.abs(M_mj).max())
    c = np.concatenate([t.c_r, t.c_a_bias])
    np.testing.assert_allclose(G.T @ c, d.qfrc_bias, atol=1e-11 * max(1.0, np.abs(d.qfrc_bias).max()))
    # The arms do not couple directly (Eq. 5's zero block): a tree on the torso.
    assert np.abs(t.M_aa[:7, 7:]).max() == 0.0
    # The damping part of c_a is MuJoCo's passive force.
    np.testing.assert_allclose(t.c_a - t.c_a_bias, -d.qfrc_passive[6:], atol=1e-12)


def test_pinocchio_crba_is_returned_symmetric():
    """The fast path relies on it (Pinocchio >= 3 fills both triangles)."""
    m = build_pinocchio_model()
    M = pin.crba(m, m.createData(), pin.randomConfiguration(m, -np.ones(m.nq), np.ones(m.nq)))
    assert np.abs(np.tril(M, -1)).max() > 0 and np.abs(M - M.T).max() == 0.0


def test_reduced_terms_equal_full_terms(scene, dyn):
    m, d, _ = _random_state(scene, 3)
    t = dyn.terms(d.qpos, d.qvel)
    for arms in (("left",), ("right",), ("left", "right")):
        cols = np.concatenate([np.arange(14)[FloatingTerms.arm_slice(h)] for h in arms])
        r = dyn.reduced(d.qpos, d.qvel, arms, tuple(HANDS))
        np.testing.assert_allclose(r.M_star, t.M_star[np.ix_(cols, cols)], atol=1e-13)
        np.testing.assert_allclose(r.C_star, t.C_star[cols], atol=1e-13)
        for h in HANDS:
            np.testing.assert_allclose(r.J_g[h], t.J_g[h][:3, cols], atol=1e-13)
            np.testing.assert_allclose(r.a_drift_W[h], t.a_drift_W[h], atol=1e-13)
            np.testing.assert_allclose(r.p_hand_W[h], d.site_xpos[m.site(grasp_site(h)).id], atol=1e-12)
            np.testing.assert_allclose(r.v_hand_W[h], _site_vel(m, d, h), atol=1e-12)
    with pytest.raises(ValueError, match="arms"):
        dyn.reduced(d.qpos, d.qvel, ("right", "left"), ())


def _step_fd(m, d, tau_arms):
    """FD accelerations (qacc, site linear acc per hand) of one Euler step under arm torques."""
    d.qfrc_applied[:] = 0.0
    d.qfrc_applied[6:] = tau_arms
    d.ctrl[:] = 0.0
    mujoco.mj_forward(m, d)
    v0 = d.qvel.copy()
    a0 = {h: _site_vel(m, d, h) for h in HANDS}
    mujoco.mj_step(m, d)
    mujoco.mj_forward(m, d)
    dt = m.opt.timestep
    return (d.qvel - v0) / dt, {h: (_site_vel(m, d, h) - a0[h]) / dt for h in HANDS}


@pytest.mark.parametrize("seed", [0, 1])
def test_eq5_by_finite_differences_of_the_simulation(scene, dyn, seed):
    m = _fd_model(scene)
    _, d0, rng = _random_state(scene, seed)
    d = mujoco.MjData(m)
    d.qpos[:], d.qvel[:] = d0.qpos, d0.qvel
    t = dyn.terms(d.qpos, d.qvel)
    tau = rng.normal(0, 2.0, 14)
    qacc_fd, _ = _step_fd(m, d, tau)
    G = _G(d0)
    # Eq. 5 with u = [0; tau] in the b = [v_b; q_dot] coordinates, mapped onto qvel.
    rhs = np.concatenate([np.zeros(6), tau]) - np.concatenate([t.c_r, t.c_a])
    qacc_pred = np.linalg.solve(G.T @ _full(t) @ G, G.T @ rhs)
    np.testing.assert_allclose(qacc_fd, qacc_pred, atol=2e-4 * np.abs(qacc_pred).max())


def test_reduced_dynamics_combined_and_single_arm_by_finite_differences(scene, dyn):
    m = _fd_model(scene)
    _, d0, rng = _random_state(scene, 4)
    t = dyn.terms(d0.qpos, d0.qvel)
    # Combined Eq. 21-24 over 14 joints.
    tau = rng.normal(0, 2.0, 14)
    d = mujoco.MjData(m)
    d.qpos[:], d.qvel[:] = d0.qpos, d0.qvel
    qacc_fd, _ = _step_fd(m, d, tau)
    qdd = np.linalg.solve(t.M_star, tau - t.C_star)
    np.testing.assert_allclose(qacc_fd[6:], qdd, atol=2e-4 * np.abs(qdd).max())
    # Single arm (Eq. 21-22): right arm alone, the left arm kept at zero acceleration.
    M_rr, C_r, _ = t.single_arm("right")
    tau_r = rng.normal(0, 2.0, 7)
    qdd_r = np.linalg.solve(M_rr, tau_r - C_r)
    L, R = FloatingTerms.arm_slice("left"), FloatingTerms.arm_slice("right")
    tau_l = t.M_star[L, R] @ qdd_r + t.C_star[L]
    d = mujoco.MjData(m)
    d.qpos[:], d.qvel[:] = d0.qpos, d0.qvel
    qacc_fd, _ = _step_fd(m, d, np.concatenate([tau_l, tau_r]))
    np.testing.assert_allclose(qacc_fd[6:13], 0.0, atol=2e-4 * np.abs(qdd_r).max())
    np.testing.assert_allclose(qacc_fd[13:], qdd_r, atol=2e-4 * np.abs(qdd_r).max())


@pytest.mark.parametrize("arms", [("right",), ("left",), ("left", "right")])
def test_zero_momentum_hand_velocity_is_generalized_jacobian(scene, dyn, arms):
    m, d, rng = _random_state(scene, 5)
    dq = np.zeros(14)
    for h in arms:
        dq[FloatingTerms.arm_slice(h)] = rng.normal(0, 0.8, 7)
    d.qvel[:] = dyn.zero_momentum_qvel(d.qpos, dq)
    mujoco.mj_forward(m, d)
    t = dyn.terms(d.qpos, d.qvel)
    assert np.abs(t.momentum).max() < 1e-12
    for h in HANDS:
        v = _site_vel(m, d, h)
        np.testing.assert_allclose(t.J_g[h][:3] @ dq, v, atol=1e-9)
        np.testing.assert_allclose(t.v_ge_W[h], 0.0, atol=1e-12)
        assert np.linalg.norm(v) > 1e-3 or h not in arms
    # And by finite differences of the hand position over one short simulated step.
    m2 = _fd_model(scene, dt=1e-6)
    d2 = mujoco.MjData(m2)
    d2.qpos[:], d2.qvel[:] = d.qpos, d.qvel
    mujoco.mj_forward(m2, d2)
    tau_hold = t.C_star  # zero arm accelerations: the joint rates stay what J_g was given
    d2.qfrc_applied[6:] = tau_hold
    p0 = {h: d2.site_xpos[m2.site(grasp_site(h)).id].copy() for h in HANDS}
    mujoco.mj_step(m2, d2)
    mujoco.mj_forward(m2, d2)
    for h in HANDS:
        v_fd = (d2.site_xpos[m2.site(grasp_site(h)).id] - p0[h]) / m2.opt.timestep
        np.testing.assert_allclose(v_fd, t.J_g[h][:3] @ dq, atol=1e-5)


@pytest.mark.parametrize("zero_momentum", [True, False])
def test_drift_acceleration_by_finite_differences(scene, dyn, zero_momentum):
    """Eq. 29: p_ddot = J_g q_ddot + (J_g_dot q_dot + v_ge_dot), with and without momentum."""
    m = _fd_model(scene)
    _, d0, rng = _random_state(scene, 6, speed=1.0)
    if zero_momentum:
        d0.qvel[:] = dyn.zero_momentum_qvel(d0.qpos, d0.qvel[6:])
    t = dyn.terms(d0.qpos, d0.qvel)
    assert (np.abs(t.momentum).max() < 1e-12) == zero_momentum
    for tau in (t.C_star, t.C_star + rng.normal(0, 1.0, 14)):
        d = mujoco.MjData(m)
        d.qpos[:], d.qvel[:] = d0.qpos, d0.qvel
        qacc_fd, acc_fd = _step_fd(m, d, tau)
        qdd = np.linalg.solve(t.M_star, tau - t.C_star)
        for h in HANDS:
            pred = t.J_g[h][:3] @ qdd + t.a_drift_W[h]
            assert np.linalg.norm(t.a_drift_W[h]) > 1e-2  # the test exercises a real drift
            np.testing.assert_allclose(acc_fd[h], pred, atol=1e-4 * max(1.0, np.abs(pred).max()))


def test_torso_frame_task_terms_by_finite_differences(scene, dyn):
    """The site's position in the torso frame: value, J_B q_dot, and J_B q_ddot + drift (FD)."""
    m = _fd_model(scene)
    _, d0, rng = _random_state(scene, 7, speed=1.0)

    def rel(d):
        R = d.xmat[1].reshape(3, 3)
        return {h: R.T @ (d.site_xpos[m.site(grasp_site(h)).id] - d.xpos[1]) for h in HANDS}

    r = dyn.reduced(d0.qpos, d0.qvel, ("left", "right"), (), tuple(HANDS))
    p0 = rel(d0)
    for h in HANDS:
        np.testing.assert_allclose(r.p_hand_B[h], p0[h], atol=1e-12)
        np.testing.assert_allclose(r.v_hand_B[h], r.J_B[h] @ r.dq_arm, atol=1e-12)
    tau = r.C_star + rng.normal(0, 1.0, 14)
    qdd = np.linalg.solve(r.M_star, tau - r.C_star)

    def rel_after(steps):
        d = mujoco.MjData(m)
        d.qpos[:], d.qvel[:] = d0.qpos, d0.qvel
        d.qfrc_applied[6:] = tau
        for _ in range(steps):
            mujoco.mj_step(m, d)
        mujoco.mj_forward(m, d)
        return rel(d)

    # Forward second difference of the relative position over 1e-5 s: error O(h) ~ 1e-3 here.
    m.opt.timestep = 1e-6
    p1, p2 = rel_after(10), rel_after(20)
    h_s = 1e-5
    for h in HANDS:
        acc_fd = (p2[h] - 2 * p1[h] + p0[h]) / h_s**2
        pred = r.J_B[h] @ qdd + r.a_drift_B[h]
        np.testing.assert_allclose(acc_fd, pred, atol=1e-3 * max(1.0, np.abs(pred).max()))


@pytest.mark.parametrize("zero_momentum", [True, False])
def test_eq29_split_jg_dot_qdot_and_v_ge_dot_by_finite_differences(scene, dyn, zero_momentum):
    """J_g_dot q_dot: FD of J_g along the simulated motion (q_ddot = 0); v_ge_dot: FD of v_ge."""
    _, d0, _ = _random_state(scene, 8, speed=1.0)
    if zero_momentum:
        d0.qvel[:] = dyn.zero_momentum_qvel(d0.qpos, d0.qvel[6:])
    t = dyn.terms(d0.qpos, d0.qvel)
    m = _fd_model(scene, dt=1e-6)
    d = mujoco.MjData(m)
    d.qpos[:], d.qvel[:] = d0.qpos, d0.qvel
    d.qfrc_applied[6:] = t.C_star  # zero arm accelerations: q_dot constant over the step
    mujoco.mj_step(m, d)
    t1 = dyn.terms(d.qpos, d.qvel)
    dt = m.opt.timestep
    for h in HANDS:
        jd_fd = (t1.J_g[h][:3] - t.J_g[h][:3]) / dt @ t.dq_arm
        np.testing.assert_allclose(t.Jg_dot_qdot_W[h], jd_fd, atol=1e-5 * max(1.0, np.abs(jd_fd).max()))
        vge_fd = (t1.v_ge_W[h] - t.v_ge_W[h]) / dt
        np.testing.assert_allclose(t.v_ge_dot_W[h], vge_fd, atol=1e-5 * max(1.0, np.abs(t.a_drift_W[h]).max()))
        if zero_momentum:
            np.testing.assert_allclose(t.v_ge_dot_W[h], 0.0, atol=1e-12)
        else:
            assert np.linalg.norm(t.v_ge_dot_W[h]) > 1e-2
