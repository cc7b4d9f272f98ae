"""Reward: a sum of named terms, each reported in ``info`` as ``reward_<term>``.

Per env step of ``dt_s`` seconds:

==================  =========================================================================
term                value
==================  =========================================================================
``progress``        ``progress_weight * (d_prev - d)``: goal distance gained this step (task's d)
``distance``        ``-distance_weight * d``: dense pull towards the goal
``contact_force``   ``-contact_force_weight * dt * sum_hands sum_k sigma_k (f_k / f_grip)^2``
                    (Eq. 9's contact-force term; f the rail's force on the hand, world axes,
                    normalised by the gripper's force rating so the term is O(1))
``torso_velocity``  ``-torso_velocity_weight * dt * sum_k sigma_{3+k} v_k^2`` (Eq. 9, m/s)
``grasp``           ``grasp_weight * (latches - releases - slips)`` this step (a grasp-release
                    cycle nets zero; letting go of a held rail costs)
``collision``       ``-collision_weight * J``: J the step's contact impulse that is not a grasp (a
                    link, palm or finger on a rail or the surface), N s
``success``         ``success_weight`` on the step the task succeeds
``failure``         ``-failure_weight`` on a failure (floated_away, surface_too_close, collision,
                    diverged)
==================  =========================================================================

The sigma weights are the scenario's ``weights.force`` and ``weights.torso_velocity``.
"""
from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

REWARD_TERMS = ("progress", "distance", "contact_force", "torso_velocity", "grasp", "collision", "success",
                "failure")


@dataclass(frozen=True)
class RewardWeights:
    """Weights of the named reward terms (the env's ``*_weight`` kwargs)."""

    progress: float = 10.0
    distance: float = 0.0
    contact_force: float = 1.0
    torso_velocity: float = 1.0
    grasp: float = 0.0
    collision: float = 5.0
    """Per N s of non-grasp contact impulse. Pushing off the station does not pay: moving the
    robot's 114.7 kg by D metres in T seconds takes an impulse >= 114.7 D / T to start (as much
    again to stop), priced 5 * 114.7 D / T, above the progress term's 10 D for any T < 57 s."""
    success: float = 10.0
    failure: float = 10.0

    def __post_init__(self):
        for f in fields(self):
            v = getattr(self, f.name)
            if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)) or not np.isfinite(v) or v < 0:
                raise ValueError(f"{f.name}_weight: expected a finite number >= 0, got {v!r}")


def reward_terms(w: RewardWeights, *, distance_prev: float, distance: float, f_contact_W,
                 sigma_force, f_grip_N: float, v_torso_W, sigma_velocity,
                 dt_s: float, grasp_balance: int, success: bool, failed: bool,
                 contact_impulse_Ns: float) -> dict[str, float]:
    """The named terms for one env step (see the module table).

    ``f_contact_W``: per hand the rail's force on it (2, 3), N; ``v_torso_W`` (3,), m/s;
    ``sigma_force``, ``sigma_velocity`` (3,). Arrays or sequences: the sums are taken in float
    arithmetic (per env step, numpy's per-call cost would dominate six products).
    ``grasp_balance`` is this step's latches minus releases and slips; ``contact_impulse_Ns`` the
    step's non-grasp contact impulse, N s.
    """
    sf = sigma_force.tolist() if isinstance(sigma_force, np.ndarray) else sigma_force
    sv = sigma_velocity.tolist() if isinstance(sigma_velocity, np.ndarray) else sigma_velocity
    force_sq = 0.0
    for row in f_contact_W:
        for s_k, f_k in zip(sf, row.tolist() if isinstance(row, np.ndarray) else row):
            x = f_k / f_grip_N
            force_sq += s_k * x * x
    v = v_torso_W.tolist() if isinstance(v_torso_W, np.ndarray) else v_torso_W
    vel_sq = sv[0] * v[0] * v[0] + sv[1] * v[1] * v[1] + sv[2] * v[2] * v[2]
    return {
        "progress": w.progress * (distance_prev - distance),
        "distance": -w.distance * distance,
        "contact_force": -w.contact_force * dt_s * force_sq,
        "torso_velocity": -w.torso_velocity * dt_s * vel_sq,
        "grasp": w.grasp * grasp_balance,
        "collision": -w.collision * contact_impulse_Ns,
        "success": w.success if success else 0.0,
        "failure": -w.failure if failed else 0.0,
    }
