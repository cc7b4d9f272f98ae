"""The controllers' compiled kernels: each against its numpy form, the laws against the paper's
printed forms, and the controllers' torques against the numpy implementation they replaced."""
import importlib.util
from pathlib import Path

import numpy as np
import pytest

from baselines.control import kernels as K
from baselines.control.controllers import LAWS, control_law
from baselines.control.dynamics import FreeFloatingDynamics
from eva_gym.scene import build_scene

_spec = importlib.util.spec_from_file_location("controller_reference", Path(__file__).parent / "data" / "controller_reference.py")
ref = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(ref)


def _spd(rng, n):
    A = rng.normal(size=(n, n))
    return A @ A.T + n * np.eye(n)


def test_cholesky_and_solve_match_numpy():
    rng = np.random.default_rng(0)
    for n in (1, 3, 6, 14):
        A = _spd(rng, n)
        L = np.empty((n, n))
        assert K.cholesky(A, L)
        np.testing.assert_allclose(L, np.linalg.cholesky(A), atol=1e-12)
        B = rng.normal(size=(n, 4))
        X = B.copy()
        K.cho_solve(L, X)
        np.testing.assert_allclose(X, np.linalg.solve(A, B), atol=1e-10)
    assert not K.cholesky(-np.eye(3), np.empty((3, 3)))  # not positive definite: refused


def test_state_conversion_matches_pin_model():
    from eva_gym.pin_model import q_mj_to_pin, v_mj_to_pin

    rng = np.random.default_rng(1)
    qpos, qvel = rng.normal(size=21), rng.normal(size=20)
    qpos[3:7] /= np.linalg.norm(qpos[3:7])
    q, v = np.empty(21), np.empty(20)
    K.mj_to_pin(qpos, qvel, q, v)
    np.testing.assert_allclose(q, q_mj_to_pin(qpos), atol=1e-15)
    np.testing.assert_allclose(v, v_mj_to_pin(qpos, qvel), atol=1e-14)


def _paper_forms(law, M, C, J, b, y, lam):
    """Eq. 37, 41, 42 as printed (Eq. 42 with its '+'), damped pseudo-inverses, plain numpy."""
    n = M.shape[0]
    pinv = lambda X: X.T @ np.linalg.inv(X @ X.T + lam**2 * np.eye(X.shape[0]))  # noqa: E731
    Minv = np.linalg.inv(M)
    if law == "eq37":
        Jp = pinv(J)
        return M @ Jp @ b + M @ (np.eye(n) - Jp @ J) @ y + C
    v = M @ y
    if law == "eq41":
        L = np.linalg.inv(J @ Minv @ J.T + lam**2 * np.eye(J.shape[0]))
        return J.T @ L @ b + (np.eye(n) - J.T @ L @ J @ Minv) @ v + C
    B = J @ Minv
    Bp = pinv(B)
    return Bp @ (b + B @ C) + (np.eye(n) - Bp @ B) @ v


@pytest.mark.parametrize("law", LAWS)
@pytest.mark.parametrize("rows", [0, 3, 6])
def test_laws_equal_the_paper_forms(law, rows):
    rng = np.random.default_rng(2)
    for n in (7, 14):
        M, C = _spd(rng, n), rng.normal(size=n)
        J, b, y = rng.normal(size=(rows, n)), rng.normal(size=rows), rng.normal(size=n)
        for lam in (0.0, 1e-2):
            got = control_law(law, M, C, J, b, y, lam)
            want = _paper_forms(law, M, C, J, b, y, lam) if rows else M @ y + C
            np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-9)


def test_singular_task_falls_back_to_the_svd_pseudo_inverse():
    """lam = 0 and a rank-deficient J: the Cholesky fails, np.linalg.pinv takes over, finite."""
    rng = np.random.default_rng(3)
    M, C, y = _spd(rng, 7), rng.normal(size=7), rng.normal(size=7)
    J = np.vstack([rng.normal(size=7)] * 3)  # rank 1
    b = J @ rng.normal(size=7)  # consistent task
    tau = control_law("eq37", M, C, J, b, y, 0.0)
    qdd = np.linalg.solve(M, tau - C)
    np.testing.assert_allclose(J @ qdd, b, atol=1e-9)


def test_reduced_dynamics_kernel_matches_full_terms():
    scene = build_scene("grasp_reach")
    dyn = FreeFloatingDynamics(scene.robot)
    d = scene.make_data()
    d.qvel[:] = np.random.default_rng(4).normal(0, 0.5, 20)
    full = dyn.terms(d.qpos, d.qvel)
    t = dyn.arm_terms(d.qpos, d.qvel, world=True, torso=False)
    np.testing.assert_allclose(t.M_star, full.M_star, atol=1e-12)
    np.testing.assert_allclose(t.C_star, full.C_star, atol=1e-12)
    for i, h in enumerate(("left", "right")):
        np.testing.assert_allclose(t.J_W[3 * i: 3 * i + 3], full.J_g[h][:3], atol=1e-12)
        np.testing.assert_allclose(t.v_W[3 * i: 3 * i + 3], full.v_hand_W[h], atol=1e-12)


def test_controllers_reproduce_the_numpy_implementation():
    """tests/data/controller_reference.npz: torques of the numpy laws (commit 5fc4687), for every
    law, variant, frame mix and the env's tracker with each latched law."""
    z = np.load(ref.REFERENCE)
    for k, case in enumerate(ref.tracking_cases()):
        u, cmd = ref.run_tracking(*case)
        np.testing.assert_allclose(u, z["tracking_ctrl"][k], atol=1e-9, err_msg=str(case[0]))
        np.testing.assert_allclose(cmd, z["tracking_cmd"][k], atol=1e-9, err_msg=str(case[0]))
    for k, case in enumerate(ref.tracker_cases()):
        np.testing.assert_allclose(ref.run_tracker(*case), z["tracker"][k], atol=1e-9, err_msg=str(case[0]))
