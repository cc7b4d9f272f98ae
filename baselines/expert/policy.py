"""The expert: a planner's :class:`~baselines.planner.trajectory.Plan` executed by the env's own physics.

``expert = PlanExpert(plan, env)`` gives ``action = expert(obs, info)`` in the env's
``hand_target`` action space (per hand a grasp-site target in the torso frame on the Eq. 13 box,
then a grasp command; with the env's ``hand_yaw=True`` also the relative yaw of a hand that holds
alone, set to the planned torso yaw's). Two modes per hand, decided by the plan's grasp schedule:

- *stance* (the hand holds a rail): the hand is fixed in the world, so commanding its torso-frame
  target as ``R_des^T (p_hold_W - o_des_W)`` makes the torso move to the planned pose (the arm's
  servo pushes the torso instead of the hand). ``o_des = r(t) - R_des c`` converts the plan's
  system CoM ``r`` to the torso origin (``RobotInfo.com_offset_B`` = c). A PI term on the hand's
  torso-frame error absorbs the servo's compliance.
  Two optional stance terms: *unloading* the hand due to release (``unload_s``) and a
  *grip-load governor* on the measured hand force (``grip_governor_fraction``).
- *swing* (the hand is free): target ``R^T (p_i(t) - o)`` with the actual torso pose, the grasp
  command closes once the plan's next grasp is due and the site is within ``close_radius_m`` of
  the planned point, so that the latch (3 cm, 0.1 m/s) catches it there; it opens when the plan's
  grasp ends (held back while the other hand is not latched: never let go of both).

The expert is tracker-agnostic: with the paper's controllers as the env's tracker
(``baselines.expert.rollout.paper_tracker()``, eq37 on the free hands) it runs as it is, with the
settings of ``baselines.expert.rollout.PAPER_TRACKER_EXPERT`` (``rollout(..., paper_controllers=True)``).

Time: the plan is followed at the env's time, or, with :attr:`ExpertParams.clock`, at a plan time
of its own that waits for a due grasp and for a lagging torso (:meth:`PlanExpert.plan_time`).

Drift handling (:meth:`PlanExpert.replan`, on drift beyond ``replan_threshold_m``):

- with a ``replanner`` (:class:`baselines.expert.replanning.PlannerReplanner`), the planner re-solves the
  rest of the crawl from the measured torso state and the executed holds, warm-started, and the
  expert continues on the new plan (its reference blends from the executed pose into it by the
  replan node, a fraction of a second ahead);
- without one, or when the planner cannot (infeasible late in a plan, a schedule mismatch), the
  torso reference alone is replanned locally: the current pose blended into the plan with a
  min-jerk over ``replan_blend_s`` (grasp points and times kept), instead of a step that the
  stance servo would chase with grip forces over the limit.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from eva_gym.env import HAND_YAW_RANGE_RAD
from eva_gym.reach import box_intervals, rail_axes
from eva_gym.robot import hand_body, matrix_to_rpy, min_jerk, rpy_to_matrix
from eva_gym.trackers import relative_yaw
from eva_gym.scene import torso_floor_z
from eva_gym.scenario import HANDS


@dataclass
class ExpertParams:
    """Gains and thresholds of the expert (units in the names)."""

    lookahead_s: float = 0.02
    """Sample the plan this far ahead of the current time (the action is held one env step)."""
    stance_kp: float = 0.5
    """Proportional gain on a held hand's torso-frame error, per env step (dimensionless)."""
    stance_ki_per_s: float = 2.0
    """Integral gain on that error, 1/s."""
    stance_integral_max_m: float = 0.03
    """Anti-windup bound on the integral term, m."""
    single_support_actual_yaw: bool = False
    """With one hand held, place the torso for its actual yaw (the planned yaw is restored in double support)."""
    swing_lead_s: float = 0.08
    """A free hand's target leads the plan by this much (the servo tracker lags its target), s."""
    close_radius_m: float = 0.016
    """Close the gripper once the site's nearest graspable point is this close to the planned grasp
    point (what the latch would weld, so the grasp-point error), m."""
    close_lead_s: float = 0.15
    """...and no earlier than this before the planned grasp start, s."""
    replan_threshold_m: float = 0.03
    """Torso position drift from the plan that triggers :meth:`PlanExpert.replan`, m."""
    replan_blend_s: float = 1.5
    """Duration of the min-jerk blend from the current pose back into the plan, s."""
    replan: bool = True
    replan_on_latch: bool = False
    """Also re-anchor the torso reference whenever a hand latches (the new stance starts from the
    executed pose, not with a step the two welded hands would correct against the grip limits)."""
    attitude: str = "yaw"
    """"yaw": follow the plan's yaw only, roll = pitch = 0 (the env's servo tracker keeps the grippers
    parallel to the torso z, so held hands fix the torso's roll and pitch); "full": the plan's rpy."""
    height_margin_m: float = 0.04
    """Keep the torso origin reference this far above RobotInfo.safety_distance_m over the surface, m."""
    grip_governor_fraction: float = 0.0
    """Grip-load governor: when a held hand's measured force (``info["wrench_W"]``, from the last
    env step) exceeds this fraction of ``RobotInfo.grip_force_limit_N``, its stance correction
    (target minus the hand's position) is scaled by k = (fraction * limit / |f|)^2 and its
    integrator multiplied by k, that step. The latch lets go after the load stays over the limit
    for ``grip_slip_time_s`` (one env step), so the governor has one step to act. 0: off."""
    unload_s: float = 0.0
    """Unloading before a planned release with the other hand holding: over the last ``unload_s``
    of the grasp the releasing hand's stance correction is scaled by k = (time to release) /
    ``unload_s`` (1 -> 0) and its integrator multiplied by k each step, so that the other hand
    carries the load when it lets go (the released load otherwise kicks the torso, whose yaw
    one held hand cannot take back). 0: off, s."""
    reach_margin_m: float = -1.0
    """Reach fallback (off by default; 0.01 turns it on): a grasp still not made ``reach_after_s`` after its planned start while its
    planned point lies outside the hand's Eq. 13 box (shrunk by this margin) of the torso as it
    is (the torso lags the plan, e.g. in single support) goes to the point of the planned rail
    nearest to the planned point inside that box, and closes there (a grasp-point error instead of
    a hand waiting at the box's edge while the plan runs on without it); the stance that follows
    holds where the hand latched. Negative: off, m. Measured: on multi_rail seed 0 it ends 7.5 cm
    off (1.8 cm without: waiting for the torso is right where the hands change rails); on 13 test
    tasks of the family it reached 5 goals where 2-3 were reached without it (a generator
    revision apart: not a controlled comparison)."""
    reach_after_s: float = 0.3
    """How late a grasp may be before the reach fallback takes over, s (a torso a little behind
    catches up within a few tenths of a second; the built-in crawls' grasps keep their points)."""
    clock: bool = False
    """The plan's clock waits for the robot (time scaling): the expert follows the plan at its own
    time tau, not the env's. tau stops while a planned grasp is due and its hand has not latched
    (the torso holds the pose planned for that grasp, so the point stays in the swinging hand's
    box), slows while the torso lags its reference (:attr:`clock_slow_m` to :attr:`clock_stop_m`),
    and otherwise runs up to :attr:`clock_catchup` times the env's rate while it is behind
    (tau <= the env's time always). Without it a late grasp is missed for good: the plan runs on,
    the torso follows it in single support, and the point leaves the hand's box.

    Off by default: measured 2026-12-21 (StartKick, seed 1000 + k), with replan off, the grip
    governor at 0.8, catch-up 1.6 and slowing from 5 to 12 cm (``python -m benchmarks.family
    --per-level 10 --servo --expert clock=true replan=false grip_governor_fraction=0.8 clock_catchup=1.6
    clock_slow_m=0.05 clock_stop_m=0.12 [--yaw-hold]``), the first 30 test tasks reach the goal on
    12/30 (the default expert: 12/30), and with the servo tracker's single-support yaw hold
    (``--yaw-hold``) on 17/30; but multi_rail falls from 0.90 (seeds 1000..1019) to 3/10 (clock
    alone, seeds 1000..1009) and 2/20 (with the hold, 1000..1019), along_rail 19/20 with the hold. What the clock cannot mend
    is the torso's yaw in single support: one held point leaves it free, it drifts 0.1-0.2 rad
    while the clock waits, and that turns the planned point (on the box's edge) out of the box.
    results/family/README.md has the measured tries. On an env with ``hand_yaw=True`` the expert
    commands the planned yaw in single support, and the clock is on in its settings
    (:data:`baselines.expert.rollout.HAND_YAW_EXPERT`)."""
    clock_slow_m: float = 0.03
    """Torso lag (position, against the reference at tau) at which the clock starts to slow, m."""
    clock_stop_m: float = 0.08
    """...and at which it stops, m (linear in between)."""
    clock_catchup: float = 1.25
    """Rate of the plan clock while it is behind the env's and nothing holds it back (x real time)."""
    clock_max_wait_s: float = 2.0
    """The clock waits at most this long for one grasp (then the plan runs on, as without the clock), s."""

    def check(self) -> "ExpertParams":
        """Raise ValueError naming the first field whose value is not allowed (called by
        :class:`PlanExpert`, before any physics runs); returns self."""
        import dataclasses

        for f in dataclasses.fields(self):
            v, d = getattr(self, f.name), f.default
            if isinstance(d, bool):
                if not isinstance(v, (bool, np.bool_)):
                    raise ValueError(f"ExpertParams.{f.name}: expected true or false, got {v!r}")
            elif isinstance(d, (int, float)):
                if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)) or not np.isfinite(v):
                    raise ValueError(f"ExpertParams.{f.name}: expected a finite number, got {v!r}")
        if self.attitude not in ("yaw", "full"):
            raise ValueError(f"ExpertParams.attitude: expected 'yaw' or 'full', got {self.attitude!r}")
        for name in ("unload_s", "clock_slow_m", "clock_max_wait_s"):
            if getattr(self, name) < 0:
                raise ValueError(f"ExpertParams.{name}: expected a finite number >= 0, got {getattr(self, name)!r}")
        if not (0.0 <= self.grip_governor_fraction <= 1.0):
            raise ValueError("ExpertParams.grip_governor_fraction: expected a fraction in [0, 1] (0: off), "
                             f"got {self.grip_governor_fraction!r}")
        if not self.clock_stop_m > self.clock_slow_m:
            raise ValueError(f"ExpertParams.clock_stop_m: expected a finite number > clock_slow_m "
                             f"({self.clock_slow_m}), got {self.clock_stop_m!r}")
        if not self.clock_catchup >= 1.0:
            raise ValueError(f"ExpertParams.clock_catchup: expected a finite number >= 1, got {self.clock_catchup!r}")
        return self


class PlanExpert:
    """``action = expert(obs, info)`` carrying out ``plan`` in ``env`` (an EvaHandrailEnv, unwrapped or not)."""

    def __init__(self, plan, env, params: ExpertParams | None = None, replanner=None):
        self.plan = self.initial_plan = plan
        self.replanner = replanner
        self.env = env.unwrapped
        if getattr(self.env, "control_mode", None) != "hand_target":
            raise ValueError("PlanExpert: env.control_mode must be 'hand_target'")
        self.p = params or ExpertParams()
        rb = self.env.robot
        self.c_B = np.asarray(rb.com_offset_B, float)
        self.p_bar = np.stack([rb.p_bar_B[h] for h in HANDS])
        self.eps = np.asarray(rb.workspace_half_extent_m, float)
        self.T = float(self.env.scenario.duration)
        self._hand_body = [self.env.model.body(hand_body(h)).id for h in HANDS]
        self.dt = float(self.env.dt)
        self.p.check()
        self._load(plan)
        self.reset()

    def _load(self, plan) -> None:
        """Sample ``plan`` at the control rate (the expert indexes samples, no polynomial work per step)."""
        rb = self.env.robot
        self.plan = plan
        self.schedule = plan.grasp_schedule()
        S = plan.sample_rate(1.0 / self.dt)
        self._S = S
        self._t = S["t"]
        self._rpy = S["rpy"].copy()
        if self.p.attitude == "yaw":
            self._rpy[:, :2] = 0.0
        self._R = np.stack([rpy_to_matrix(x) for x in self._rpy])
        self._o = S["r"] - np.einsum("nij,j->ni", self._R, self.c_B)
        surf = self.env.scenario.surface
        z_min = np.asarray(surf.height_at(self._o[:, 0], self._o[:, 1]), float) + rb.safety_distance_m + self.p.height_margin_m
        # and clear of the rails under the torso's path (the planner's rail_clearance bound)
        z_min = np.maximum(z_min, torso_floor_z(self.env.scenario, rb))
        self._o[:, 2] = np.maximum(self._o[:, 2], z_min)

    # ------------------------------------------------------------------ state
    def reset(self) -> None:
        """Back to the initial plan; clear the integrators, the replan offset and the logs (call after env.reset)."""
        if self.plan is not self.initial_plan:
            self._load(self.initial_plan)
        if self.replanner is not None:
            self.replanner.reset()
        self._integ = np.zeros((2, 3))
        self._offset0 = np.zeros(3)
        self._yaw_offset0 = 0.0
        # (start, duration) of the position and the yaw offsets' min-jerk fade, s
        self._blend_t0 = self._yaw_blend_t0 = -np.inf
        self._blend_s = self._yaw_blend_s = self.p.replan_blend_s
        self.n_replans = 0
        self.n_planner_replans = 0
        self._tau = 0.0  # the plan's time (ExpertParams.clock); the env's time without the clock
        self._tau_real = None
        self._wait_s = 0.0
        self.clock_wait_s = 0.0
        """Time the plan clock stood still waiting for grasps over the episode, s."""
        self.latch_plan_points = {h: [] for h in HANDS}
        """Per hand, for each latch after the start, the planned point of that grasp in the plan
        in force when it latched (a planner replan may move grasps not yet begun)."""
        self._latched_prev = np.array([h in self.env.scenario.start.grasping for h in HANDS])
        self.log = {"t": [], "tau": [], "o_des_W": [], "rpy_des": [], "o_W": [], "rpy": [], "cmd": [], "latched": [],
                    "wrench_W": []}

    def plan_time(self) -> float:
        """The plan time the expert follows (s): the env's time, or tau with :attr:`ExpertParams.clock`."""
        return self._tau if self.p.clock else float(self.env.data.time)

    def _advance_clock(self, latched: np.ndarray, o: np.ndarray) -> None:
        """Move tau on by one env step (:attr:`ExpertParams.clock`), from the state now."""
        p, t_real = self.p, float(self.env.data.time)
        if self._tau_real is None or t_real < self._tau_real:  # first call of an episode
            self._tau, self._tau_real = t_real, t_real
            return
        h = t_real - self._tau_real
        self._tau_real = t_real
        tau, ta = self._tau, self._tau + p.lookahead_s
        waiting = False
        for i, hand in enumerate(HANDS):
            cur, _ = self._grasp_rows(hand, ta)
            if not latched[i] and cur is not None and cur["t_start_s"] > 1e-9:
                waiting = True
        if waiting and self._wait_s < p.clock_max_wait_s:
            self._wait_s += h
            self.clock_wait_s += h
            return
        if not waiting:
            self._wait_s = 0.0
        lag = float(np.linalg.norm(o - self.reference(tau)[0]))
        rate = float(np.clip((p.clock_stop_m - lag) / (p.clock_stop_m - p.clock_slow_m), 0.0, 1.0))
        if rate >= 1.0 and tau < t_real:
            rate = p.clock_catchup
        self._tau = min(tau + rate * h, t_real)

    def reference(self, t_s: float, blend: bool = True):
        """Planned torso origin (m, world), rotation and rpy (rad) at t_s, with any replan blend
        applied (``blend=False``: the plan's own, as the expert follows it)."""
        i = int(np.clip(round(t_s / self.dt), 0, len(self._t) - 1))
        o, R = self._o[i].copy(), self._R[i]
        rpy = self._rpy[i].copy()
        if blend and np.isfinite(self._blend_t0):
            o += (1.0 - min_jerk(t_s - self._blend_t0, self._blend_s)[0]) * self._offset0
            rpy[2] += (1.0 - min_jerk(t_s - self._yaw_blend_t0, self._yaw_blend_s)[0]) * self._yaw_offset0
            R = rpy_to_matrix(rpy)
            o[2] = max(o[2], self._o[i, 2])  # a replan never lowers the torso below the clamped plan
        return o, R, rpy

    def replan(self, t_s: float | None = None) -> None:
        """Replan from the current state: with the planner when a replanner is set and it succeeds
        (blend into the new plan by its replan node), else the torso reference alone (blend into
        the plan over ``replan_blend_s``)."""
        t = self.plan_time() if t_s is None else t_s
        blend = {"r": (t, self.p.replan_blend_s), "yaw": (t, self.p.replan_blend_s)}
        if self.replanner is not None:
            out = self.replanner(self, t)
            if out is not None:
                new_plan, t_node, handed = out
                self._load(new_plan)
                # the new plan equals the old one before its node and carries the deviations handed
                # over from the node on: keep those as the reference's offset until the node, then
                # hand over to the new plan; the others fade as in a local replan
                for k in handed:
                    if k in blend:
                        blend[k] = (t_node, 2 * self.dt)
                self.n_planner_replans += 1
        d = self.env.data
        o = d.xpos[self.env.torso_body_id].copy()
        rpy = matrix_to_rpy(d.xmat[self.env.torso_body_id])
        i = int(np.clip(round(t / self.dt), 0, len(self._t) - 1))
        self._offset0 = o - self._o[i]
        self._yaw_offset0 = float(np.angle(np.exp(1j * (rpy[2] - self._rpy[i][2]))))
        (self._blend_t0, self._blend_s), (self._yaw_blend_t0, self._yaw_blend_s) = blend["r"], blend["yaw"]
        self.n_replans += 1

    def _grasp_rows(self, hand: str, t: float):
        """(current row or None, next row or None) of the hand's schedule at t."""
        cur, nxt = None, None
        for row in self.schedule[hand]:
            if row["t_start_s"] <= t < row["t_end_s"] or (row["t_end_s"] >= self.T - 1e-9 and t >= row["t_start_s"]):
                cur = row
            elif row["t_start_s"] > t and nxt is None:
                nxt = row
        return cur, nxt

    def _reachable(self, i: int, row: dict, o: np.ndarray, R: np.ndarray) -> np.ndarray:
        """The grasp point of ``row`` (a schedule row of hand i), or where its rail meets the
        hand's box of the torso at (o, R) nearest to it (:attr:`ExpertParams.reach_margin_m`)."""
        p_goal = np.asarray(row["point_W"], float)
        m = self.p.reach_margin_m
        gid = int(row["graspable_id"])
        if m < 0 or gid < 0:
            return p_goal
        eps = self.eps - m
        if np.all(np.abs(R.T @ (p_goal - o) - self.p_bar[i]) <= eps):
            return p_goal
        A, B = rail_axes(self.env.scenario)
        lo, hi = box_intervals(A[gid:gid + 1], B[gid:gid + 1], o, R, self.p_bar[i], eps)
        if lo[0] > hi[0]:
            return p_goal  # the rail is out of reach altogether: keep the plan's point
        a, ab = A[gid], B[gid] - A[gid]
        t = float(np.clip((p_goal - a) @ ab / (ab @ ab), lo[0], hi[0]))
        return a + t * ab

    def _scale_stance(self, i: int, target: np.ndarray, h_B: np.ndarray, k: float) -> None:
        """Scale held hand i's stance correction (target minus where the hand is) and its integrator by k."""
        target[i] = h_B[i] + k * (target[i] - h_B[i])
        self._integ[i] *= k

    # ------------------------------------------------------------------ policy
    def __call__(self, obs, info) -> np.ndarray:
        """The action (8,), float32, for the env's current state."""
        env, d, p = self.env, self.env.data, self.p
        o = d.xpos[env.torso_body_id].copy()
        R = d.xmat[env.torso_body_id].reshape(3, 3).copy()
        sl = env.observation_structure
        latched_now = np.asarray(obs[sl["latched"]], float) > 0.5
        if p.clock:
            self._advance_clock(latched_now, o)
        t = self.plan_time()
        ta = t + p.lookahead_s
        o_des, R_des, rpy_des = self.reference(ta)

        rising = latched_now & ~self._latched_prev
        new_latch = bool(rising.any())
        for i in np.flatnonzero(rising):
            pts = self.latch_plan_points[HANDS[i]]
            rows = self.schedule[HANDS[i]]
            k = len(pts) + 1  # the hand's k-th latch is its grasp k (grasp 0 is the start)
            pts.append(np.asarray(rows[k]["point_W"], float) if k < len(rows) else None)
        self._latched_prev = latched_now
        drift = np.linalg.norm(o - self.reference(t)[0]) > p.replan_threshold_m
        if p.replan and (drift or (p.replan_on_latch and new_latch)):
            self.replan(t)
            o_des, R_des, rpy_des = self.reference(ta)

        h_B = np.asarray(obs[sl["hand_positions_B"]], float).reshape(2, 3)
        latched = np.asarray(obs[sl["latched"]], float) > 0.5
        sites = d.site_xpos[list(env.grasp_site_ids)]
        q_near_W, dist_near = env.nearest_points_W(sites)
        cap = env.robot.capture_distance_m
        f_gov, f_hand = None, (0.0, 0.0)
        if p.grip_governor_fraction > 0 and info and "wrench_W" in info:
            f_gov = p.grip_governor_fraction * env.robot.grip_force_limit_N
            f_hand = [float(np.linalg.norm(info["wrench_W"][h][:3])) for h in HANDS]
        target = self.p_bar.copy()
        cmd = np.zeros(2)
        for i, hand in enumerate(HANDS):
            cur, nxt = self._grasp_rows(hand, ta)
            if latched[i]:
                p_hold = sites[i].copy()  # the weld holds the site where it latched
                R_use = R_des
                if p.single_support_actual_yaw and not latched[1 - i]:
                    # one held hand cannot turn the torso about the gripper axis (the servo tracker
                    # leaves that rotation free): place the torso for the yaw it has, not the planned one
                    yaw = float(np.arctan2(R[1, 0], R[0, 0]))
                    R_use = rpy_to_matrix((rpy_des[0], rpy_des[1], yaw))
                d_des = R_use.T @ (p_hold - o_des)
                e = d_des - h_B[i]
                self._integ[i] = np.clip(self._integ[i] + p.stance_ki_per_s * self.dt * e,
                                         -p.stance_integral_max_m, p.stance_integral_max_m)
                target[i] = d_des + p.stance_kp * e + self._integ[i]
                if f_gov is not None and f_hand[i] > f_gov:
                    self._scale_stance(i, target, h_B, (f_gov / f_hand[i]) ** 2)
                if p.unload_s > 0 and cur is not None and latched[1 - i] and cur["t_end_s"] < self.T - 1e-9:
                    self._scale_stance(i, target, h_B, float(np.clip((cur["t_end_s"] - ta) / p.unload_s, 0.0, 1.0)))
                other = 1 - i
                # an early latch (within close_lead_s of the planned start, at that grasp's point) is
                # the next grasp, not a release; a hold still on the previous point is released
                early = (nxt is not None and ta >= nxt["t_start_s"] - p.close_lead_s - 2 * self.dt
                         and np.linalg.norm(p_hold - np.asarray(nxt["point_W"], float)) <= 2 * p.close_radius_m)
                release = cur is None and not early and bool(latched[other])
                cmd[i] = -1.0 if release else 1.0
            else:
                self._integ[i] = 0.0
                row = cur if cur is not None else nxt
                j = int(np.clip(round((ta + p.swing_lead_s) / self.dt), 0, len(self._t) - 1))
                if cur is not None:  # due to hold: go to (and close on) the planned point
                    late = ta >= cur["t_start_s"] + p.reach_after_s
                    p_goal = self._reachable(i, cur, o, R) if late else np.asarray(cur["point_W"], float)
                    p_ref = p_goal if ta >= cur["t_start_s"] else self._S[f"p_{hand}"][j]
                else:
                    p_ref = self._S[f"p_{hand}"][j]
                    p_goal = None if row is None else np.asarray(row["point_W"], float)
                target[i] = R.T @ (p_ref - o)
                near = (p_goal is not None and dist_near[i] < cap
                        and np.linalg.norm(q_near_W[i] - p_goal) < p.close_radius_m)
                due = row is not None and ta >= row["t_start_s"] - p.close_lead_s
                cmd[i] = 1.0 if (near and due) else -1.0
        a = np.zeros(10 if env.hand_yaw else 8, np.float32)
        a_t = np.clip((target - self.p_bar) / self.eps, -1.0, 1.0)
        a[0:3], a[3], a[4:7], a[7] = a_t[0], cmd[0], a_t[1], cmd[1]
        if env.hand_yaw:
            # one held hand: the torso's yaw about it is the relative yaw's (entries 8, 9); command
            # the planned yaw's (ignored by the env for a hand not in single support)
            for i in range(2):
                if latched[i] and not latched[1 - i]:
                    R_hand = d.xmat[self._hand_body[i]].reshape(3, 3)
                    a[8 + i] = np.clip(relative_yaw(R_des, R_hand) / HAND_YAW_RANGE_RAD, -1.0, 1.0)
        lg = self.log
        lg["t"].append(float(d.time))
        lg["tau"].append(t)
        o_log, _, rpy_log = self.reference(t)
        lg["o_des_W"].append(o_log)
        lg["rpy_des"].append(rpy_log)
        lg["o_W"].append(o)
        lg["rpy"].append(matrix_to_rpy(R))
        lg["cmd"].append(cmd.copy())
        lg.setdefault("action", []).append(a.copy())
        lg["latched"].append(latched.copy())
        lg["wrench_W"].append(np.stack([info["wrench_W"][h] for h in HANDS]) if info and "wrench_W" in info
                              else np.zeros((2, 6)))
        return a
