"""Pinocchio model of robot.xml, and the one place that converts states between MuJoCo and it.

Conventions (both for the torso's free joint; the 14 arm joints are identical in both):

============  =========================================  ==========================================
quantity      MuJoCo (qpos / qvel)                       Pinocchio (q / v)
============  =========================================  ==========================================
position      torso origin, world frame                  same
orientation   quaternion (w, x, y, z)                    quaternion (x, y, z, w)
lin. velocity torso origin velocity, **world** frame     torso origin velocity, **torso** frame
ang. velocity torso frame                                torso frame
============  =========================================  ==========================================

So v_pin = S v_mj with S = blockdiag(R^T, I_3, I_14): generalized forces map as tau_mj = S^T tau_pin,
the mass matrix as M_mj = S^T M_pin S, and the bias as c_mj = S^T (c_pin + M_pin S_dot v_mj),
where (S_dot v_mj) is -omega x v_lin_torso on the linear block and zero elsewhere.
"""
from __future__ import annotations

from functools import lru_cache

import numpy as np
import pinocchio as pin

from eva_gym.robot import robot_xml_path


@lru_cache(maxsize=1)
def _model() -> pin.Model:
    m = pin.buildModelFromMJCF(str(robot_xml_path()))
    m.gravity.linear[:] = 0.0  # space: robot.xml has gravity 0, the parser's default is Earth's
    return m


def build_pinocchio_model() -> pin.Model:
    """A fresh copy of the Pinocchio model of robot.xml, gravity zero (space)."""
    return pin.Model(_model())


def _R(qpos_mj: np.ndarray) -> np.ndarray:
    w, x, y, z = qpos_mj[3:7]
    return pin.Quaternion(w, x, y, z).normalized().matrix()


def q_mj_to_pin(qpos_mj) -> np.ndarray:
    """MuJoCo qpos (21) -> Pinocchio q (21): quaternion (w,x,y,z) -> (x,y,z,w)."""
    qpos_mj = np.asarray(qpos_mj, dtype=float)
    q = qpos_mj.copy()
    q[3:7] = qpos_mj[[4, 5, 6, 3]]
    return q


def q_pin_to_mj(q_pin) -> np.ndarray:
    """Pinocchio q (21) -> MuJoCo qpos (21)."""
    q_pin = np.asarray(q_pin, dtype=float)
    q = q_pin.copy()
    q[3:7] = q_pin[[6, 3, 4, 5]]
    return q


def velocity_map(qpos_mj) -> np.ndarray:
    """S (20 x 20) with v_pin = S v_mj at this configuration."""
    qpos_mj = np.asarray(qpos_mj, dtype=float)
    S = np.eye(qpos_mj.size - 1)
    S[0:3, 0:3] = _R(qpos_mj).T
    return S


def v_mj_to_pin(qpos_mj, qvel_mj) -> np.ndarray:
    """MuJoCo qvel (20) -> Pinocchio v (20): base linear velocity world -> torso frame."""
    qvel_mj = np.asarray(qvel_mj, dtype=float)
    v = qvel_mj.copy()
    v[0:3] = _R(qpos_mj).T @ qvel_mj[0:3]
    return v


def v_pin_to_mj(q_pin, v_pin) -> np.ndarray:
    """Pinocchio v (20) -> MuJoCo qvel (20)."""
    v_pin = np.asarray(v_pin, dtype=float)
    v = v_pin.copy()
    v[0:3] = pin.Quaternion(np.asarray(q_pin)[3:7]).normalized().matrix() @ v_pin[0:3]
    return v


def mass_matrix_mj(model: pin.Model, data: pin.Data, qpos_mj) -> np.ndarray:
    """Joint-space inertia in MuJoCo's coordinates (qvel), from Pinocchio's CRBA."""
    q = q_mj_to_pin(qpos_mj)
    M = pin.crba(model, data, q)
    M = np.triu(M) + np.triu(M, 1).T
    S = velocity_map(qpos_mj)
    return S.T @ M @ S


def bias_mj(model: pin.Model, data: pin.Data, qpos_mj, qvel_mj) -> np.ndarray:
    """Coriolis/centrifugal forces in MuJoCo's coordinates (MuJoCo's qfrc_bias, no gravity)."""
    q = q_mj_to_pin(qpos_mj)
    v = v_mj_to_pin(qpos_mj, qvel_mj)
    c = pin.rnea(model, data, q, v, np.zeros(model.nv))
    sdot_v = np.zeros(model.nv)
    sdot_v[0:3] = -np.cross(v[3:6], v[0:3])
    M = pin.crba(model, data, q)
    M = np.triu(M) + np.triu(M, 1).T
    return velocity_map(qpos_mj).T @ (c + M @ sdot_v)
