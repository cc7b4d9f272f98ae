"""Grasp sequences: per hand the held intervals (grasp and release times, rail, point, arc length),
the support phases, from a rollout's per-step infos or from a planner :class:`Plan`'s schedule.

    seq = sequence_from_infos(reset_info, step_infos, t_end_s)   # any rollout (expert or agent)
    seq = sequence_from_plan(plan)                               # the optimizer's schedule
    seq.intervals["left"][k].t_start_s, .t_end_s, .graspable, .point_W, .s_m, .end
    seq.phases()  # [(t0_s, t1_s, "double" | "left" | "right" | "none"), ...]

A held interval starts at the latch's event time (``info["grasp_events"][...]["time"]``, the
simulated time at which the grasp command was applied) or at 0 for a hand latched at reset, and
ends at its release or slip event, or at the end of the episode (``end="end"``).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from eva_gym.scenario import HANDS, Scenario

SURFACE_ID = -1
"""Graspable id of the surface (eva_gym.latch.SURFACE_ID; rails are 0..)."""
PHASES = ("double", "left", "right", "none")
"""Support phases: both hands held, only the left, only the right, neither."""


@dataclass
class GraspInterval:
    """One held interval of one hand (times in s, point in m, world frame)."""

    hand: str
    t_start_s: float
    t_end_s: float
    graspable: int
    """Rail index in scenario.handrails, or SURFACE_ID."""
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
    if graspable < 0:
        return 0.0
    a, b = scenario.handrails[graspable].axis_W(scenario.surface)
    ab = b - a
    t = float(np.clip(np.dot(np.asarray(point_W, float) - a, ab) / np.dot(ab, ab), 0.0, 1.0))
    return t * float(np.linalg.norm(ab))


def sequence_from_infos(reset_info: dict, step_infos: list[dict], t_end_s: float) -> GraspSequence:
    """The grasp sequence of one episode from the env's reset info and its per-step infos.

    Uses ``info["latched"]`` (start holds; the arc length ``s`` of each new hold) and
    ``info["grasp_events"]`` (grasp, release and slip times; refusals are ignored).
    """
    seq = GraspSequence(duration_s=float(t_end_s))
    open_: dict = {h: None for h in HANDS}
    for h in HANDS:
        lat = reset_info["latched"][h]
        if lat["held"]:
            open_[h] = GraspInterval(h, 0.0, np.nan, int(lat["graspable"]), np.array(lat["point_W"], float),
                                     float(lat["s"]), start="start")
    for info in step_infos:
        for e in info.get("grasp_events", []):
            h, kind = e["hand"], e["kind"]
            if kind == "grasp":
                if open_[h] is not None:
                    raise ValueError(f"grasp event for {h} at t={e['time']} while it already holds")
                lat = info["latched"][h]
                # the step's latched record carries the arc length; a hand latched and released within
                # one step is impossible (one command per hand per step)
                s = float(lat["s"]) if lat["held"] else 0.0
                open_[h] = GraspInterval(h, float(e["time"]), np.nan, int(e["graspable"]),
                                         np.array(e["point_W"], float), s)
            elif kind in ("release", "slip"):
                iv = open_[h]
                if iv is None:
                    raise ValueError(f"{kind} event for {h} at t={e['time']} while it holds nothing")
                iv.t_end_s, iv.end = float(e["time"]), kind
                seq.intervals[h].append(iv)
                open_[h] = None
    for h in HANDS:
        if open_[h] is not None:
            open_[h].t_end_s, open_[h].end = float(t_end_s), "end"
            seq.intervals[h].append(open_[h])
    return seq


def sequence_from_plan(plan) -> GraspSequence:
    """The grasp sequence of a planner Plan (its grasp_schedule); grasp 0 of each hand is the start."""
    sc = plan.scenario
    seq = GraspSequence(duration_s=float(plan.duration_s))
    T = float(plan.duration_s)
    for h, rows in plan.grasp_schedule().items():
        for row in rows:
            gid = int(row["graspable_id"])
            start = "start" if row["index"] == 0 and row["t_start_s"] <= 1e-9 else "grasp"
            end = "end" if row["t_end_s"] >= T - 1e-9 else "release"
            seq.intervals[h].append(GraspInterval(h, float(row["t_start_s"]), float(row["t_end_s"]), gid,
                                                  np.array(row["point_W"], float),
                                                  rail_arc_length_m(sc, gid, row["point_W"]), start, end))
    return seq
