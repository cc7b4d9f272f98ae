"""Free floating, no grasp: internal torques cannot move the centre of mass or change momentum.

The shipped integrator (implicitfast, 1 ms) is first order, so momentum drifts by O(h) with the
arms' accelerations; RK4 at the same step shows that the model itself conserves to ~1e-6.
Reached over seeds 0-3 (10 s, torques uniform in +/-5 % of the limits, redrawn every 0.1 s):
implicitfast |dp| <= 0.063 kg m/s, |dL| <= 0.13 kg m^2/s, CoM drift <= 3.0 mm (asserted: 0.1, 0.2,
5 mm); RK4 |dp|, |dL| <= 3e-5, CoM drift <= 1e-6 m (asserted: 1e-4, 1e-4, 1e-5).
"""
import mujoco
import numpy as np
import pytest

from eva_gym import load_scenario
from eva_gym.scene import build_scene, new_model


def momentum(m, d):
    """Linear momentum (kg m/s), angular momentum about the CoM (kg m^2/s), CoM (m); world frame."""
    mujoco.mj_subtreeVel(m, d)
    torso = m.body("torso").id
    return (d.subtree_linvel[torso] * m.body_subtreemass[torso], d.subtree_angmom[torso].copy(),
            d.subtree_com[torso].copy())


def float_free(integrator, seed, seconds=10.0, scale=0.05):
    # 3 m above the surface: nothing to touch, no external force at all
    sc = load_scenario("grasp_reach").replace(start={"position": [0, 0, 3.0]}, goal={"position": [0, 0, 3.0]})
    scene = build_scene(sc)
    m = new_model(scene)
    m.opt.integrator = integrator
    d = scene.make_data()
    rng = np.random.default_rng(seed)
    d.qvel[6:] = rng.normal(size=14) * 0.3
    d.qvel[:6] = rng.normal(size=6) * 0.05
    mujoco.mj_forward(m, d)
    p0, L0, c0 = momentum(m, d)
    v_com = p0 / m.body_subtreemass[1]
    lim = m.actuator_ctrlrange[:, 1]
    for k in range(int(seconds / m.opt.timestep)):
        if k % 100 == 0:
            d.ctrl[:] = rng.uniform(-scale, scale, m.nu) * lim
        mujoco.mj_step(m, d)
        assert d.ncon == 0
    mujoco.mj_forward(m, d)
    p1, L1, c1 = momentum(m, d)
    t = d.time
    return np.abs(p1 - p0).max(), np.abs(L1 - L0).max(), np.abs(c1 - (c0 + v_com * t)).max()


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_momentum_conserved_shipped_integrator(seed):
    dp, dL, dc = float_free(mujoco.mjtIntegrator.mjINT_IMPLICITFAST, seed)
    assert dp < 0.1 and dL < 0.2 and dc < 5e-3, (dp, dL, dc)


def test_momentum_conserved_rk4():
    dp, dL, dc = float_free(mujoco.mjtIntegrator.mjINT_RK4, 0)
    assert dp < 1e-4 and dL < 1e-4 and dc < 1e-5, (dp, dL, dc)
