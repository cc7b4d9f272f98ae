"""Free floating, nothing touched: arm motion cannot move the centre of mass or change momentum.

Bounds (issue 19): CoM displacement <= 1 mm in 10 s, linear momentum and angular momentum about the
CoM within 1e-3 of their scale (what the arms carry, eva_gym.conservation), for any arm motion
within the drives' limits: bang-bang, random, sinusoidal sweeps 0.2-5 Hz, joint limits hit, and the
worst periodic motion a short search finds; on robot.xml alone and in every env id and both
control modes. Measured here with RK4 at 1 ms, the drives' back-EMF and armature 0.1 (robot
README, "Integrator"): robot alone <= 0.04 mm and <= 7e-5 relative (random full-range commands
the worst); with implicitfast instead of RK4 the same kind of motions drift 0.4-5.4 mm and
1.2e-3-4.5e-3 relative, and with the earlier model (implicitfast, plain motors, armature 0.01)
metres.
"""
import gymnasium as gym
import mujoco
import numpy as np
import pytest

import eva_gym  # noqa: F401  (registers the ids)
from eva_gym import conservation as C
from eva_gym.rewards import RewardWeights
from eva_gym.robot import TORSO_BODY, Drives, robot_info
from eva_gym.scenario import load_scenario

COM_BOUND_M = 1e-3
RELATIVE_BOUND = 1e-3
PHASES = 0.7 * np.arange(14)


def _check(d: C.Drift):
    assert d.com_displacement_m <= COM_BOUND_M, d
    assert d.linear_relative <= RELATIVE_BOUND and d.angular_relative <= RELATIVE_BOUND, d


@pytest.mark.parametrize("freq_hz", [0.2, 1.0, 5.0])
def test_bang_bang_full_range_robot_alone(freq_hz):
    d = C.float_free(C.bang_bang(1.0, freq_hz, PHASES))
    _check(d)
    assert d.linear_momentum_scale > 10.0  # the arms really move: tens of kg m/s between the bodies


def test_joint_limits_hit_robot_alone():
    d = C.float_free(C.bang_bang(1.0, 0.2, PHASES))  # 2.5 s of full torque drives joints into their stops
    assert d.joint_limit_steps > 1000
    _check(d)


@pytest.mark.parametrize("seed,period_s", [(0, 0.1), (1, 0.02)])
def test_random_commands_robot_alone(seed, period_s):
    _check(C.float_free(C.random_steps(1.0, period_s, seed)))


@pytest.mark.parametrize("freq_hz", [0.2, 0.7, 2.0, 5.0])
def test_sine_sweep_robot_alone(freq_hz):
    _check(C.float_free(C.sine(1.0, freq_hz, PHASES)))


def test_worst_periodic_motion_search():
    motion, d = C.worst_periodic_drift(candidates=12, keep=2, seed=1)
    assert 0.2 <= motion.freq_hz <= 5.0 and motion.shape in ("bang_bang", "sine")
    _check(d)


def test_drive_speed_envelope():
    """Full command on one joint from rest: speed settles at the no-load speed tau_max / kv (Panda's 2.175 rad/s)."""
    m = C.robot_model()
    r = robot_info()
    j = r.dof_adr["left"][3]  # elbow
    ctrl = np.zeros(m.nu)
    ctrl[r.actuator_ids["left"][3]] = r.torque_limit_Nm["left"][3]
    m.jnt_range[:] = [[-100.0, 100.0]] * m.njnt
    d = C.float_free(lambda t: ctrl, seconds=1.0, model=m)
    assert d.max_joint_speed_radps < 2.5
    drives = Drives.of(m)
    elbow = r.actuator_ids["left"][3]
    assert drives.noload_speed_radps[elbow] == pytest.approx(2.175, rel=1e-3)
    assert drives.noload_speed_radps[r.actuator_ids["left"][6]] == pytest.approx(2.61, rel=1e-3)
    # the torque interface (a current loop): full torque up to half the no-load speed, then a
    # linear fall to none at it; braking always gets the full torque
    qvel = np.zeros(m.nv)
    # (past the no-load speed the back-EMF beats the supply: the drive brakes, as robot.xml's does)
    for w, avail in ((0.0, 87.0), (1.0, 87.0), (1.6312, 43.5), (2.175, 0.0), (2.5, -26.0)):
        qvel[j] = w
        assert drives.envelope(np.full(m.nu, 1e3), qvel)[elbow] == pytest.approx(avail, abs=0.01), w
        assert drives.envelope(np.full(m.nu, -1e3), qvel)[elbow] == pytest.approx(-87.0)


def test_shipped_model_is_what_the_bounds_were_measured_on():
    m = C.robot_model()
    assert m.opt.integrator == mujoco.mjtIntegrator.mjINT_RK4 and m.opt.timestep == pytest.approx(1e-3)
    assert np.all(Drives.of(m).back_emf_Nms > 0)


def _lifted_env(env_id, mode, seed=0):
    """The env at reset, both hands released, then the torso 2.5 m up at rest: nothing in reach."""
    env = gym.make(env_id, control_mode=mode).unwrapped
    env.reset(seed=seed)
    a = np.zeros(env.action_space.shape)
    a[[3, 7] if mode == "hand_target" else [14, 15]] = -1.0  # open both hands
    env.step(a)
    qpos, qvel = env.data.qpos.copy(), np.zeros(env.model.nv)
    qpos[2] += 2.5
    env.set_state(qpos, qvel)
    return env


def _com_momentum(env):
    m, d = env.model, env.data
    mujoco.mj_subtreeVel(m, d)
    t = m.body(TORSO_BODY).id
    return d.subtree_com[t].copy(), d.subtree_linvel[t] * m.body_subtreemass[t], d.subtree_angmom[t].copy()


@pytest.mark.parametrize("env_id", ["EvaHandrail-v0", "EvaMultiHandrail-v0", "EvaReach-v0"])
@pytest.mark.parametrize("mode", ["hand_target", "joint_torque"])
def test_env_free_floating_arm_motion(env_id, mode):
    """10 s of bang-bang actions with both hands open, nothing in reach: no drift, no contact."""
    env = _lifted_env(env_id, mode)
    c0, P0, L0 = _com_momentum(env)
    assert np.abs(P0).max() < 1e-9 and not any(env.latched)
    n = env.action_space.shape[0]
    grasp_idx = [3, 7] if mode == "hand_target" else [14, 15]
    phases = 0.7 * np.arange(n)
    impulse = 0.0
    for k in range(int(round(10.0 / env.dt))):
        a = np.sign(np.sin(2 * np.pi * 1.3 * k * env.dt + phases))
        a[grasp_idx] = -1.0
        _, _, _, _, info = env.step(a)
        impulse += info["contact_impulse"]
    c1, P1, L1 = _com_momentum(env)
    assert impulse == 0.0 and env.data.ncon == 0
    assert np.linalg.norm(c1 - c0) <= COM_BOUND_M
    # scale: the arms' momenta are O(10) kg m/s under these motions (robot-alone tests)
    assert np.linalg.norm(P1) <= 10.0 * RELATIVE_BOUND and np.linalg.norm(L1 - L0) <= 10.0 * RELATIVE_BOUND


def test_pushing_off_does_not_pay_in_the_default_tasks():
    """The collision price of the impulse that moves the robot to the goal beats the progress it earns."""
    w, mass = RewardWeights(), robot_info().total_mass_kg
    for name in ("along_rail", "multi_rail", "surface", "consistency"):
        sc = load_scenario(name)
        dist = float(np.hypot(*(np.subtract(sc.goal.xy, sc.start.xy))))
        impulse = mass * dist / sc.duration  # the least push that covers the distance in T (not stopping)
        assert w.collision * impulse > w.progress * dist, name
