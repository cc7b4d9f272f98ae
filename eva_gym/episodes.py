"""What an episode did, read from the env's documented ``info`` and the unwrapped env: the one
episode record, its grasp sequence, grasp matching against a plan's schedule, timeline IoU and
the final errors. Every episode loop scores its episodes here: the expert's rollout
(:mod:`baselines.expert.rollout`), training's evaluation (:mod:`train.policy_eval`), the suites
(:func:`eva_gym.suites.evaluate`), the demonstrations and their labelling
(:mod:`baselines.expert.demos`, :mod:`baselines.expert.labelling`) and the comparison
(:mod:`train.compare`).

    log = EpisodeLog(reset_info)                 # after env.reset
    log.add(reward, info)                        # after every env.step
    ep = log.finish(env)                         # Episode: success, failure, time_s, final errors, grasps ...
    ref = schedule_sequence(plan.grasp_schedule(), plan.duration_s, scenario)   # a plan, as plain data
    match = match_grasps(ep.sequence, ref)       # per hand distances of matched points, missed, extra
    sequence_iou(ep.sequence, ref)               # per hand IoU of the held timelines

**Final errors** (the state when the episode ended): ``final_position_error_m`` is the env's
``position_error_m`` (torso to goal, m); ``final_angle_error_rad`` the env's ``angle_error_rad``
(the angle of R_goal^T R); ``final_yaw_error_rad`` is :func:`yaw_error_rad`, the one definition
of the yaw error: the difference of the torso's yaw (``info["torso_rpy"][2]``, Z-Y-X Euler
angles) and the goal's about the world z, wrapped to (-pi, pi], its absolute value (rad, in
[0, pi]).

**Grasp sequence** (:class:`GraspSequence`): per hand the held intervals (rail, point, arc length,
start and end times) and the support phases. A held interval starts at the latch's event time
(``info["grasp_events"][...]["time"]``, the simulated time at which the grasp command was
applied) or at 0 for a hand latched at reset, and ends at its release or slip event, or at the
end of the episode (``end="end"``). A plan's comes from its grasp schedule as plain data
(:func:`schedule_sequence`: eva_gym reads no planner object).

**Grasp matching** (:func:`match_grasps`): per hand, the k-th grasp latched during the episode
(not held from the start) is matched with the reference's k-th such grasp, among the grasps of
either that start before the shorter of the two horizons (a grasp planned after the episode
ended, e.g. on an early success, is not due); the distances of matched points, the reference's
grasps without a partner (``missed``) and the episode's (``extra``).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from eva_gym.robot import quat_wxyz_to_rpy
from eva_gym.scenario import HANDS, Scenario

PHASES = ("double", "left", "right", "none")
"""Support phases: both hands held, only the left, only the right, neither."""


# ---------------------------------------------------------------------- final errors
def yaw_error_rad(yaw_rad: float, goal_yaw_rad: float) -> float:
    """|yaw - goal yaw| wrapped about the world z: the absolute difference of two yaws, in [0, pi], rad."""
    return float(abs(np.angle(np.exp(1j * (yaw_rad - goal_yaw_rad)))))


def final_yaw_error_rad(env, info: dict) -> float:
    """:func:`yaw_error_rad` of the torso (``info["torso_rpy"]``) against the env's goal."""
    return yaw_error_rad(info["torso_rpy"][2], float(quat_wxyz_to_rpy(env.unwrapped.goal_quat_wxyz)[2]))


# ---------------------------------------------------------------------- grasp sequences
@dataclass
class GraspInterval:
    """One held interval of one hand (times in s, point in m, world frame)."""

    hand: str
    t_start_s: float
    t_end_s: float
    graspable: int
    """Rail index in scenario.handrails, or :data:`eva_gym.latch.SURFACE_ID`."""
    point_W: np.ndarray
    s_m: float
    """Arc length of the grasp point along the rail from its start, m (0 on the surface)."""
    start: str = "grasp"
    """"start" (held at t = 0) or "grasp" (latched during the episode)."""
    end: str = "end"
    """"release", "slip" or "end" (still held when the episode or plan ended)."""

    @property
    def duration_s(self) -> float:
        return self.t_end_s - self.t_start_s

    def to_dict(self) -> dict:
        return {"hand": self.hand, "t_start_s": self.t_start_s, "t_end_s": self.t_end_s, "graspable": self.graspable,
                "point_W": [float(x) for x in self.point_W], "s_m": self.s_m, "start": self.start, "end": self.end}


@dataclass
class GraspSequence:
    """Per hand the time-ordered held intervals over [0, duration_s]."""

    intervals: dict = field(default_factory=lambda: {h: [] for h in HANDS})
    duration_s: float = 0.0

    def new_grasps(self, hand: str) -> list[GraspInterval]:
        """The hand's intervals latched during the episode (not held from the start)."""
        return [iv for iv in self.intervals[hand] if iv.start != "start"]

    def n_grasps(self) -> dict:
        """Per hand the number of latches made during the episode (start grasps not counted)."""
        return {h: len(self.new_grasps(h)) for h in HANDS}

    def held(self, hand: str, t_s: np.ndarray) -> np.ndarray:
        """Boolean array: is the hand held at each time t_s (half-open intervals [start, end))."""
        t = np.asarray(t_s, float)
        out = np.zeros(t.shape, bool)
        for iv in self.intervals[hand]:
            out |= (t >= iv.t_start_s) & (t < iv.t_end_s)
        return out

    def phases(self) -> list[tuple[float, float, str]]:
        """Support phases as (t0_s, t1_s, phase), consecutive, covering [0, duration_s]."""
        edges = {0.0, float(self.duration_s)}
        for h in HANDS:
            for iv in self.intervals[h]:
                edges.update((iv.t_start_s, iv.t_end_s))
        ts = sorted(e for e in edges if 0.0 <= e <= self.duration_s)
        out: list[tuple[float, float, str]] = []
        for t0, t1 in zip(ts[:-1], ts[1:]):
            if t1 - t0 <= 0.0:
                continue
            mid = np.array([0.5 * (t0 + t1)])
            l, r = bool(self.held("left", mid)[0]), bool(self.held("right", mid)[0])
            ph = "double" if (l and r) else "left" if l else "right" if r else "none"
            if out and out[-1][2] == ph:
                out[-1] = (out[-1][0], t1, ph)
            else:
                out.append((t0, t1, ph))
        return out

    def phase_durations_s(self) -> dict:
        """Total time in each support phase, s."""
        tot = {p: 0.0 for p in PHASES}
        for t0, t1, ph in self.phases():
            tot[ph] += t1 - t0
        return tot

    def to_dict(self) -> dict:
        return {"duration_s": self.duration_s, "intervals": {h: [iv.to_dict() for iv in self.intervals[h]] for h in HANDS},
                "phases": [list(p) for p in self.phases()]}


def rail_arc_length_m(scenario: Scenario, graspable: int, point_W) -> float:
    """Arc length (m) of point_W projected on rail ``graspable`` from its start; 0 on the surface."""
    if graspable < 0:  # the surface (SURFACE_ID)
        return 0.0
    return scenario.handrails[graspable].project(scenario.surface, point_W)[1]


def schedule_sequence(schedule: dict, duration_s: float, scenario: Scenario) -> GraspSequence:
    """The grasp sequence of a plan from its grasp schedule as plain data (per hand a list of
    ``{index, t_start_s, t_end_s, graspable_id, point_W}``, as ``Plan.grasp_schedule()`` gives it)
    over ``[0, duration_s]``; a hand's grasp 0 starting at t = 0 is its start grasp."""
    seq = GraspSequence(duration_s=float(duration_s))
    T = float(duration_s)
    for h, rows in schedule.items():
        for row in rows:
            gid = int(row["graspable_id"])
            start = "start" if row["index"] == 0 and row["t_start_s"] <= 1e-9 else "grasp"
            end = "end" if row["t_end_s"] >= T - 1e-9 else "release"
            seq.intervals[h].append(GraspInterval(h, float(row["t_start_s"]), float(row["t_end_s"]), gid,
                                                  np.array(row["point_W"], float),
                                                  rail_arc_length_m(scenario, gid, row["point_W"]), start, end))
    return seq


# ---------------------------------------------------------------------- matching and overlap
@dataclass(frozen=True)
class GraspMatch:
    """:func:`match_grasps`' result."""

    distances_m: dict
    """Per hand the distances of the k-th matched grasp points, m."""
    missed: int
    """The reference's grasps (due before the shorter horizon) the episode did not make."""
    extra: int
    """The episode's grasps the reference does not have."""

    @property
    def unmatched(self) -> int:
        """Grasps one side has and the other lacks."""
        return self.missed + self.extra


def match_grasps(seq: GraspSequence, ref: GraspSequence, ref_points: dict | None = None) -> GraspMatch:
    """Match the episode's new grasps with the reference's, per hand in order (module docstring).

    ``ref_points`` (per hand, the reference point of each latch, None where the reference's own
    stands) overrides the reference's k-th point: for a plan changed on the way (the expert's
    ``latch_plan_points``: the point planned when the hand latched)."""
    horizon = min(seq.duration_s, ref.duration_s)
    out, missed, extra = {}, 0, 0
    for h in HANDS:
        a = [g.point_W for g in seq.new_grasps(h) if g.t_start_s < horizon]
        b = [g.point_W for g in ref.new_grasps(h) if g.t_start_s < horizon]
        if ref_points is not None:
            own = ref_points[h]
            b = [q if k >= len(own) or own[k] is None else own[k] for k, q in enumerate(b)]
        out[h] = [float(np.linalg.norm(x - y)) for x, y in zip(a, b)]
        missed += max(0, len(b) - len(a))
        extra += max(0, len(a) - len(b))
    return GraspMatch(out, missed, extra)


def _merge(iv: list[tuple[float, float]]) -> list[tuple[float, float]]:
    out: list[list[float]] = []
    for a, b in sorted(iv):
        if b <= a:
            continue
        if out and a <= out[-1][1]:
            out[-1][1] = max(out[-1][1], b)
        else:
            out.append([a, b])
    return [(a, b) for a, b in out]


def _length(iv) -> float:
    return float(sum(b - a for a, b in iv))


def timeline_iou(a: list[tuple[float, float]], b: list[tuple[float, float]], horizon_s: float) -> float:
    """|A and B| / |A or B| of two sets of held intervals (s) clipped to [0, horizon_s]; 1 when both empty."""
    clip = lambda iv: _merge([(max(0.0, x), min(horizon_s, y)) for x, y in iv])  # noqa: E731
    A, B = clip(a), clip(b)
    inter = 0.0
    for x0, x1 in A:
        for y0, y1 in B:
            inter += max(0.0, min(x1, y1) - max(x0, y0))
    union = _length(A) + _length(B) - inter
    return 1.0 if union <= 0.0 else inter / union


def sequence_iou(seq: GraspSequence, ref: GraspSequence) -> dict:
    """Per hand the IoU of the held timelines over the shorter of the two horizons."""
    horizon = min(seq.duration_s, ref.duration_s)
    return {h: timeline_iou([(i.t_start_s, i.t_end_s) for i in seq.intervals[h]],
                            [(i.t_start_s, i.t_end_s) for i in ref.intervals[h]], horizon) for h in HANDS}


# ---------------------------------------------------------------------- the episode record
@dataclass
class Episode:
    """What one episode did (see the module docstring for the final errors)."""

    success: bool
    """``info["is_success"]`` when it ended (the env's own success)."""
    failure: str | None
    """``info["failure"]`` when it ended."""
    time_s: float
    """Simulated time at the end, s."""
    steps: int
    episode_return: float
    contact_impulse_Ns: float
    """Sum of ``info["contact_impulse"]`` (contact that is not a grasp), N s."""
    final_position_error_m: float
    final_angle_error_rad: float
    final_yaw_error_rad: float
    grasp_events: list
    """Every step's ``info["grasp_events"]`` (dicts), in order."""
    sequence: GraspSequence
    seed: int | None = None
    """The reset seed, where the loop says it."""

    @property
    def grasps(self) -> dict:
        """Per hand the number of latches during the episode (start grasps not counted)."""
        return {h: sum(e["hand"] == h and e["kind"] == "grasp" for e in self.grasp_events) for h in HANDS}

    @property
    def slips(self) -> int:
        return sum(e["kind"] == "slip" for e in self.grasp_events)

    def to_dict(self) -> dict:
        """Plain data (JSON): the scalars, ``grasps`` per hand, ``slips`` and the events as
        ``{t, hand, kind, graspable}``."""
        return {"seed": self.seed, "success": self.success, "failure": self.failure, "episode_return": self.episode_return,
                "steps": self.steps, "time_s": self.time_s, "contact_impulse_Ns": self.contact_impulse_Ns,
                "final_position_error_m": self.final_position_error_m, "final_angle_error_rad": self.final_angle_error_rad,
                "final_yaw_error_rad": self.final_yaw_error_rad, "grasps": self.grasps, "slips": self.slips,
                "grasp_events": [{"t": float(e["time"]), "hand": e["hand"], "kind": e["kind"],
                                  "graspable": None if e["graspable"] is None else int(e["graspable"])}
                                 for e in self.grasp_events]}


class EpisodeLog:
    """Collects an episode from the env's infos as it runs: ``EpisodeLog(reset_info)`` after the
    reset, :meth:`add` after every step, :meth:`finish` at the end.

    The grasp sequence uses ``info["latched"]`` (the start holds; the arc length ``s`` of each new
    hold) and ``info["grasp_events"]`` (grasp, release and slip times; refusals are ignored)."""

    def __init__(self, reset_info: dict, seed: int | None = None):
        self.seed = seed
        self.info = reset_info
        self.steps = 0
        self.episode_return = 0.0
        self.contact_impulse_Ns = 0.0
        self.grasp_events: list = []
        self._closed = {h: [] for h in HANDS}
        self._open: dict = {h: None for h in HANDS}
        for h in HANDS:
            lat = reset_info["latched"][h]
            if lat["held"]:
                self._open[h] = GraspInterval(h, 0.0, np.nan, int(lat["graspable"]), np.array(lat["point_W"], float),
                                              float(lat["s"]), start="start")

    def add(self, reward, info: dict) -> None:
        """One env step's reward and info."""
        self.steps += 1
        self.episode_return += float(reward)
        self.contact_impulse_Ns += info["contact_impulse"]
        self.info = info
        for e in info["grasp_events"]:
            self.grasp_events.append(e)
            h, kind = e["hand"], e["kind"]
            if kind == "grasp":
                if self._open[h] is not None:
                    raise ValueError(f"grasp event for {h} at t={e['time']} while it already holds")
                lat = info["latched"][h]
                # the step's latched record carries the arc length; a hand latched and released within
                # one step is impossible (one command per hand per step)
                s = float(lat["s"]) if lat["held"] else 0.0
                self._open[h] = GraspInterval(h, float(e["time"]), np.nan, int(e["graspable"]),
                                              np.array(e["point_W"], float), s)
            elif kind in ("release", "slip"):
                iv = self._open[h]
                if iv is None:
                    raise ValueError(f"{kind} event for {h} at t={e['time']} while it holds nothing")
                iv.t_end_s, iv.end = float(e["time"]), kind
                self._closed[h].append(iv)
                self._open[h] = None

    def sequence(self, t_end_s: float) -> GraspSequence:
        """The grasp sequence so far, the hands still held closed at ``t_end_s``."""
        seq = GraspSequence({h: list(self._closed[h]) for h in HANDS}, float(t_end_s))
        for h in HANDS:
            iv = self._open[h]
            if iv is not None:
                seq.intervals[h].append(GraspInterval(iv.hand, iv.t_start_s, float(t_end_s), iv.graspable, iv.point_W,
                                                      iv.s_m, iv.start, "end"))
        return seq

    def finish(self, env) -> Episode:
        """The :class:`Episode` as the env stands now (its last info and state)."""
        u = env.unwrapped
        t_end = float(u.data.time)
        info = self.info
        return Episode(bool(info.get("is_success", False)), info.get("failure"), t_end, self.steps,
                       float(self.episode_return), float(self.contact_impulse_Ns), float(u.position_error_m),
                       float(u.angle_error_rad), final_yaw_error_rad(u, info), self.grasp_events,
                       self.sequence(t_end), self.seed)
