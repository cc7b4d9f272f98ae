"""Receding-horizon replanning of the expert with the planner itself (issue 6).

``PlanExpert(plan, env, replanner=PlannerReplanner(result))`` hands the planner, when the
executed torso drifts from the plan, the *measured* state and the *executed* holds; the planner
re-solves the rest of the crawl from there (:func:`baselines.planner.solve.replan`, warm-started
on its own previous solution, same built solver) and the expert continues on the new plan.
When the planner cannot (schedule mismatch, infeasible, too late in the plan), the expert falls
back to its local blend (:meth:`PlanExpert.replan`): the outcome of every try is logged.

What is handed over, in the planner's model (constant nominal inertia, CoM = torso origin + R c):

- the replan node is the first polynomial node at or after now (t_n - t <= one segment, a few
  tenths of a second); the state imposed there is the plan's own at t_n plus the deviation
  measured now (position and velocity of the torso origin against the expert's reference, the
  yaw and yaw-rate error): the deviation is carried forward unchanged over that short gap;
- roll and pitch are not handed over: the env's tracker keeps the grippers parallel to the
  torso z, so the executed roll and pitch stay near 0 while the point-contact plan may tilt the
  torso (the expert follows the planned yaw only, ``ExpertParams.attitude``); handing over a
  0.1-0.2 rad attitude "error" would ask the planner for a correction the robot does not need;
- the holds are the latch's welded points (``env.latch.holds``), each on its graspable.

The solve is synchronous: the simulation waits for it (a 10 Hz receding horizon on hardware
would start the plan one solve time ahead; the solve times are logged).

Measured (results/expert/README.md, "Replanning"): in the benchmark's push episodes none of the
planner's tries solved. The executed torso's velocity is 3-20 cm/s and its yaw up to 0.14 rad
off the plan's, more than the warm-started NLP can absorb with the force nodes left. With
``handover=("r",)`` (position only) a replan in double support solves in 15-24 iterations.
"""
from __future__ import annotations

import time

import numpy as np

from eva_gym.robot import matrix_to_rpy
from eva_gym.scenario import HANDS


def measured_holds(env) -> dict:
    """{hand: welded point (3,), world, m} for the hands that hold now."""
    u = env.unwrapped
    return {h: np.asarray(u.latch.holds[h].point_W, float).copy() for h in HANDS if u.latch.holds[h] is not None}


def torso_twist_W(env) -> tuple[np.ndarray, np.ndarray]:
    """(origin velocity, angular velocity), both world frame, of the torso's free joint."""
    d = env.unwrapped.data
    R = d.xmat[env.unwrapped.torso_body_id].reshape(3, 3)
    # MuJoCo's free joint: qvel[0:3] is the origin's linear velocity in the world frame, qvel[3:6]
    # the angular velocity in the body frame
    return d.qvel[0:3].copy(), R @ d.qvel[3:6]


HANDOVER = ("r", "v", "yaw")
"""The measured deviations a replan can be handed (the rest follow the plan): the torso position,
its velocity, the yaw (and yaw rate)."""


def _check(owner: str, result, handover) -> tuple:
    """The replanners' shared argument checks; returns ``handover`` as a tuple."""
    if result is None or not result.success or result.warm is None:
        raise ValueError(f"{owner}: needs a successful PlanResult from plan_scenario (with its solver state)")
    bad = [k for k in handover if k not in HANDOVER]
    if bad:
        raise ValueError(f"{owner}.handover: unknown {bad}; allowed: {', '.join(HANDOVER)}")
    return tuple(handover)


def handover_state(expert, plan, t: float, handover=HANDOVER) -> tuple[dict, float, float]:
    """The measured state handed to :func:`baselines.planner.solve.replan` at plan time t (see the
    module docstring): ``plan``'s own state at the replan node plus the deviation measured now
    against the expert's reference, for the entries in ``handover``; the torso origin's drift
    from that reference (m); and the replan node's time t_n (s)."""
    env = expert.env
    nodes = plan.t_nodes
    k = int(np.searchsorted(nodes, t - 1e-9))
    t_n = float(nodes[min(max(k, 1), len(nodes) - 1)])
    d = env.data
    o = d.xpos[env.torso_body_id].copy()
    yaw = float(matrix_to_rpy(d.xmat[env.torso_body_id])[2])
    o_ref, _, rpy_ref = expert.reference(t, blend=False)
    o_ref2, _, _ = expert.reference(t + expert.dt, blend=False)
    v_o, w = torso_twist_W(env)
    dr = o - o_ref
    dv = v_o - (o_ref2 - o_ref) / expert.dt
    dyaw = float(np.angle(np.exp(1j * (yaw - rpy_ref[2]))))
    S = plan.sample(np.array([t, t_n]))
    dwz = w[2] - S["rpy_rate"][0][2]  # yaw rate error (roll and pitch rates are small)
    state = {}
    if "r" in handover:
        state["r"] = S["r"][1] + dr
    if "v" in handover:
        state["v"] = S["v"][1] + dv
    if "yaw" in handover:
        state["rpy"] = S["rpy"][1] + np.array([0.0, 0.0, dyaw])
        state["L"] = S["L"][1] + np.array([0.0, 0.0, env.robot.inertia_nominal_B[2, 2] * dwz])
    return state, float(np.linalg.norm(dr)), t_n


class ShadowReplans:
    """Replans from every state the expert visits, without acting on them (issue 23's replan
    measure): an ``on_step`` observer for :func:`baselines.expert.rollout.rollout`. Every
    ``every_s`` of plan time it hands :func:`~baselines.planner.solve.replan` the measured state
    (:func:`handover_state`, ``handover``) and the executed holds, warm-started from ``result``
    (the plan the expert follows), and logs the outcome in ``self.log`` (success, reason, wall
    time of the whole replan call, IPOPT iterations over its attempts, whether the terminal set
    was needed). The expert is not touched: it runs as it would without the observer."""

    def __init__(self, result, every_s: float = 0.5, handover=HANDOVER):
        self.handover = _check("ShadowReplans", result, handover)
        if not every_s > 0:
            raise ValueError(f"ShadowReplans.every_s: must be > 0 s, got {every_s!r}")
        self.result, self.every_s = result, float(every_s)
        self.log: list[dict] = []
        self._next = 0.0

    def __call__(self, expert) -> None:
        from baselines.planner.solve import replan

        t = expert.plan_time()
        if t < self._next or t >= self.result.plan.duration_s - 1e-9:
            return
        self._next = t + self.every_s
        state, drift, _ = handover_state(expert, self.result.plan, t, self.handover)
        t0 = time.perf_counter()
        q = replan(self.result, t, state, holds=measured_holds(expert.env))
        self.log.append({"t_s": t, "success": bool(q.success), "reason": q.reason[:200],
                         "solve_time_s": time.perf_counter() - t0,
                         "iterations": sum(a["iterations"] for a in q.attempts),
                         "terminal_set": bool(q.attempts and q.attempts[-1].get("terminal_set")),
                         "refused": not q.attempts, "drift_m": drift})


class PlannerReplanner:
    """Calls the planner's warm-started replan from the executed state; see the module docstring."""

    HANDOVER = HANDOVER

    def __init__(self, result, min_interval_s: float = 0.5, handover=HANDOVER, fallbacks: bool = False):
        self.handover = _check("PlannerReplanner", result, handover)
        """Which measured deviations are handed to the planner (:data:`HANDOVER`)."""
        self.fallbacks = bool(fallbacks)
        """Hand the replan its terminal set and cold-barrier retry (``replan(..., fallbacks=True)``).
        Off: measured 2026-12-21 on the push study (along_rail, seeds 1000..1019, 20 N x 0.2 s), the
        8-entry expert acting on the replans those make solvable (24 of 77 tries) succeeded on 0 of
        20 seeds (15 missed grasps, 5 slips), against 20 of 20 with the exact try alone, whose
        failures leave the drift to the expert's local blend. The expert cannot yet follow a
        replanned crawl that ends off the goal or whose grasps moved."""
        self.initial = result
        self.min_interval_s = float(min_interval_s)
        self.reset()

    def reset(self) -> None:
        """Back to the initial plan (call at each episode start)."""
        self.current = self.initial
        self.log: list[dict] = []
        self._t_last = -np.inf

    def __call__(self, expert, t: float):
        """Try a replan at time t: (new Plan, its node time, the deviations handed over), or None
        (the reason in self.log)."""
        from baselines.planner.solve import replan

        if t - self._t_last < self.min_interval_s:
            return None
        self._t_last = t
        env = expert.env
        plan = self.current.plan
        nodes = plan.t_nodes
        if int(np.searchsorted(nodes, t - 1e-9)) >= len(nodes) - 1:
            self.log.append({"t_s": t, "t_node_s": float(nodes[-1]), "success": False, "reason": "too late: no segment left",
                             "solve_time_s": 0.0, "iterations": 0, "drift_m": float("nan")})
            return None
        state, dr, t_n = handover_state(expert, plan, t, self.handover)
        t0 = time.perf_counter()
        q = replan(self.current, t, state, holds=measured_holds(env), fallbacks=self.fallbacks)
        row = {"t_s": t, "t_node_s": t_n, "success": bool(q.success), "reason": q.reason[:200],
               "solve_time_s": time.perf_counter() - t0,
               "iterations": sum(a["iterations"] for a in q.attempts),
               "drift_m": dr}
        self.log.append(row)
        if not q.success:
            return None
        self.current = q
        return q.plan, t_n, self.handover
