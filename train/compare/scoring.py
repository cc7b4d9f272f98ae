"""Per task and seed metrics of the plan, the executed expert and the agents, on one footing.

    rec = record_episode(env, policy, seed)   # policy(obs, info) -> action; records what metrics need
    m = rollout_metrics(rec, reference=plan_sequence(plan))   # baselines.expert.rollout.plan_sequence
    p = plan_metrics(plan)

The episode itself (success, final errors, grasp sequence, grasp matching, timeline IoU) is
:mod:`eva_gym.episodes`; here the signals the comparison adds and its metric rows.

Metric keys (units in the names): success, time_to_goal_s, final_position_error_m,
final_yaw_error_rad, grasps_left / grasps_right (latches after the start), grasp_point_distance_m
(mean distance of matched grasp points to the reference's), unmatched_grasps, iou_left / iou_right
(held-timeline overlap with the reference), eq9_force_N2s and eq9_velocity_m2ps (the two terms
of the paper's Eq. 9 with the scenario's sigma weights: integral of sum_hands sigma_f . f^2 and of
sigma_v . v_CoM^2), eq9_total, peak_contact_force_N, effort_Nm2s (integral of the 14 arm
actuator torques squared).

Rollout signals are sampled once per env step (50 Hz by default): the rail-on-hand force from the
latch (``info["wrench_W"]``), the system CoM velocity (``mj_subtreeVel`` of the torso's subtree,
as the plan's r is the system CoM), ``data.actuator_force`` at the end of the step. The plan is
sampled at 1 kHz. Integrals are trapezoidal from t = 0.
"""
from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from baselines.expert.rollout import plan_sequence
from eva_gym.episodes import Episode, EpisodeLog, GraspSequence, match_grasps, sequence_iou, yaw_error_rad
from eva_gym.scenario import HANDS, Scenario


# ---------------------------------------------------------------------- cost terms
def eq9_terms(t_s: np.ndarray, f_W: dict, v_W: np.ndarray, sigma_force, sigma_velocity) -> tuple[float, float]:
    """Eq. 9's two terms by the trapezoid rule: (sum_h int sigma_f . f_h^2 dt in N^2 s, int sigma_v . v^2 dt in m^2/s).

    f_W: per hand (n, 3) force on the robot, N; v_W: (n, 3) CoM velocity, m/s.
    """
    trap = np.trapezoid if hasattr(np, "trapezoid") else np.trapz
    sf, sv = np.asarray(sigma_force, float), np.asarray(sigma_velocity, float)
    t = np.asarray(t_s, float)
    if len(t) < 2:
        return 0.0, 0.0
    force = sum(float(trap((np.asarray(f, float) ** 2) @ sf, t)) for f in f_W.values())
    vel = float(trap((np.asarray(v_W, float) ** 2) @ sv, t))
    return force, vel


def effort_Nm2s(t_s: np.ndarray, tau: np.ndarray) -> float:
    """int sum_j tau_j^2 dt of (n, n_joints) torques (N m) sampled at t_s, (N m)^2 s."""
    if len(t_s) < 2:
        return 0.0
    trap = np.trapezoid if hasattr(np, "trapezoid") else np.trapz
    return float(trap(np.sum(np.asarray(tau, float) ** 2, axis=1), np.asarray(t_s, float)))


# ---------------------------------------------------------------------- recording a rollout
@dataclass
class EpisodeRecord:
    """What one episode left behind: the :class:`eva_gym.episodes.Episode` and the signals the
    comparison integrates (arrays per env step, t = 0 row included)."""

    scenario: Scenario
    episode: Episode
    t_s: np.ndarray
    torso_position_W: np.ndarray
    torso_rpy: np.ndarray
    com_velocity_W: np.ndarray
    f_contact_W: dict
    actuator_force_Nm: np.ndarray


def record_episode(env, policy, seed: int, on_reset=None, options: dict | None = None) -> EpisodeRecord:
    """Run one episode of ``policy(obs, info) -> action`` in ``env`` from ``env.reset(seed=seed, options=options)``
    (``options``: e.g. a crawl env's ``{"scenario": task}``).

    ``on_reset()`` is called after the reset (e.g. an expert's own reset).
    """
    u = env.unwrapped
    m, d = u.model, u.data
    torso = u.torso_body_id
    arm_act = u.arm_actuator_ids
    obs, info = env.reset(seed=int(seed), options=options)
    if on_reset is not None:
        on_reset()
    log = EpisodeLog(info, int(seed))
    t, pos, rpy, vel, tau = [], [], [], [], []
    f = {h: [] for h in HANDS}

    def sample(info):
        mujoco.mj_subtreeVel(m, d)
        t.append(float(d.time))
        pos.append(np.array(info["torso_position_W"], float))
        rpy.append(np.array(info["torso_rpy"], float))
        vel.append(d.subtree_linvel[torso].copy())
        tau.append(d.actuator_force[arm_act].copy())
        for h in HANDS:
            f[h].append(np.array(info["wrench_W"][h][:3], float))

    sample(info)
    term = trunc = False
    while not (term or trunc):
        obs, r, term, trunc, info = env.step(policy(obs, info))
        log.add(r, info)
        sample(info)
    return EpisodeRecord(u.scenario, log.finish(env), np.array(t), np.array(pos), np.array(rpy), np.array(vel),
                         {h: np.array(f[h]) for h in HANDS}, np.array(tau))


# ---------------------------------------------------------------------- metric rows
def _common(seq: GraspSequence, ref: GraspSequence | None) -> dict:
    n = seq.n_grasps()
    out = {"grasps_left": n["left"], "grasps_right": n["right"]}
    if ref is not None:
        match = match_grasps(seq, ref)
        flat = [x for v in match.distances_m.values() for x in v]
        iou = sequence_iou(seq, ref)
        out.update({"grasp_point_distance_m": float(np.mean(flat)) if flat else np.nan,
                    "max_grasp_point_distance_m": float(np.max(flat)) if flat else np.nan,
                    "unmatched_grasps": match.unmatched, "iou_left": iou["left"], "iou_right": iou["right"]})
    ph = seq.phase_durations_s()
    out.update({f"{p}_support_s": ph[p] for p in ("double", "left", "right", "none")})
    return out


def rollout_metrics(rec: EpisodeRecord, reference: GraspSequence | None = None) -> dict:
    """The metric row of one recorded episode (grasp comparisons against ``reference``, e.g. the plan)."""
    sc, ep = rec.scenario, rec.episode
    force, vel = eq9_terms(rec.t_s, rec.f_contact_W, rec.com_velocity_W, sc.weights.force, sc.weights.torso_velocity)
    peak = max(float(np.max(np.linalg.norm(rec.f_contact_W[h], axis=1), initial=0.0)) for h in HANDS)
    row = {"success": ep.success, "failure": ep.failure,
           "time_to_goal_s": float(rec.t_s[-1]) if ep.success else np.nan, "episode_time_s": float(rec.t_s[-1]),
           "final_position_error_m": ep.final_position_error_m, "final_yaw_error_rad": ep.final_yaw_error_rad,
           "eq9_force_N2s": force, "eq9_velocity_m2ps": vel, "eq9_total": force + vel,
           "peak_contact_force_N": peak, "effort_Nm2s": effort_Nm2s(rec.t_s, rec.actuator_force_Nm),
           "return": ep.episode_return}
    row.update(_common(ep.sequence, reference))
    return row


def plan_metrics(plan, dt_s: float = 0.001) -> dict:
    """The metric row of a Plan (its own reference): Eq. 9 split, peak force, final errors of the
    planned CoM (against the goal pose's, :meth:`eva_gym.robot.RobotInfo.com_position_W`) and of
    the planned yaw (:func:`eva_gym.episodes.yaw_error_rad`) at T."""
    sc = plan.scenario
    S = plan.sample_rate(1.0 / dt_s)
    f = {h: S[f"f_{h}"] for h in HANDS}
    force, vel = eq9_terms(S["t"], f, S["v"], sc.weights.force, sc.weights.torso_velocity)
    seq = plan_sequence(plan)
    row = {"success": bool(plan.status.get("success", True)), "failure": None,
           "time_to_goal_s": float(plan.duration_s), "episode_time_s": float(plan.duration_s),
           "final_position_error_m": float(np.linalg.norm(S["r"][-1] - plan.robot.com_position_W(sc.goal, sc.surface))),
           "final_yaw_error_rad": yaw_error_rad(S["rpy"][-1][2], sc.goal.rpy[2]),
           "eq9_force_N2s": force, "eq9_velocity_m2ps": vel, "eq9_total": force + vel,
           "peak_contact_force_N": max(float(np.max(np.linalg.norm(f[h], axis=1))) for h in HANDS),
           "effort_Nm2s": np.nan, "return": np.nan}
    row.update(_common(seq, seq))
    return row
