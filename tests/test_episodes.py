"""eva_gym.episodes: the episode record, grasp sequences, grasp matching, timeline IoU, the yaw error."""
from __future__ import annotations

import json
import math

import gymnasium as gym
import numpy as np
import pytest

import eva_gym  # noqa: F401
from eva_gym.episodes import (EpisodeLog, GraspInterval, GraspSequence, match_grasps, schedule_sequence, sequence_iou,
                              timeline_iou, yaw_error_rad)
from eva_gym.scenario import HANDS, load_scenario


# ---------------------------------------------------------------------- the yaw error
def test_yaw_error_wraps_at_pi():
    assert yaw_error_rad(0.3, -0.2) == pytest.approx(0.5, abs=1e-15)
    assert yaw_error_rad(-0.2, 0.3) == pytest.approx(0.5, abs=1e-15)
    # across +/- pi: 0.02 rad apart, not 2 pi - 0.02
    assert yaw_error_rad(math.pi - 0.01, -math.pi + 0.01) == pytest.approx(0.02, abs=1e-12)
    assert yaw_error_rad(-math.pi + 0.01, math.pi - 0.01) == pytest.approx(0.02, abs=1e-12)
    assert yaw_error_rad(3.0, -3.0) == pytest.approx(2 * math.pi - 6.0, abs=1e-12)
    # whole turns do not count; half a turn is the largest error
    assert yaw_error_rad(0.1 + 4 * math.pi, 0.1) == pytest.approx(0.0, abs=1e-12)
    assert yaw_error_rad(math.pi / 2, -math.pi / 2) == pytest.approx(math.pi, abs=1e-12)
    assert 0.0 <= yaw_error_rad(2.5, -1.7) <= math.pi


# ---------------------------------------------------------------------- timeline IoU
def test_timeline_iou_of_known_intervals():
    # A: [0,2] and [3,5]; B: [0,1] and [3,6]; horizon 6: intersection 1 + 2, union 2 + 3 -> 0.6
    assert timeline_iou([(0, 2), (3, 5)], [(0, 1), (3, 6)], 6.0) == pytest.approx(0.6)
    # clipped to a 4 s horizon: intersection 1 + 1, union 2 + 1 -> 2/3
    assert timeline_iou([(0, 2), (3, 5)], [(0, 1), (3, 6)], 4.0) == pytest.approx(2 / 3)
    assert timeline_iou([(0, 1)], [(2, 3)], 3.0) == 0.0
    assert timeline_iou([(0, 3)], [(0, 3)], 3.0) == 1.0
    assert timeline_iou([], [], 3.0) == 1.0
    # overlapping intervals of one side are merged first: [0,2] u [1,3] = [0,3] against [0,3]
    assert timeline_iou([(0, 2), (1, 3)], [(0, 3)], 3.0) == 1.0


def _seq(iv: dict, T: float) -> GraspSequence:
    s = GraspSequence(duration_s=T)
    for h, rows in iv.items():
        for t0, t1, p in rows:
            s.intervals[h].append(GraspInterval(h, t0, t1, 0, np.array(p, float), 0.0, "start" if t0 == 0 else "grasp"))
    return s


def test_matched_distances_and_iou_by_hand():
    a = _seq({"left": [(0, 2, (0, 0, 0)), (3, 5, (0.3, 0, 0)), (6, 8, (0.6, 0, 0))],
              "right": [(0, 4, (0, 1, 0)), (5, 8, (0.4, 1, 0))]}, 8.0)
    b = _seq({"left": [(0, 1, (0, 0, 0)), (3, 6, (0.3, 0.04, 0))],
              "right": [(0, 4, (0, 1, 0)), (5, 8, (0.4, 1, 0.03))]}, 7.0)
    m = match_grasps(a, b)
    assert m.distances_m["left"] == pytest.approx([0.04]) and m.distances_m["right"] == pytest.approx([0.03])
    assert (m.missed, m.extra, m.unmatched) == (0, 1, 1)  # a's third left grasp (t = 6 < 7) has no partner
    assert (match_grasps(b, a).missed, match_grasps(b, a).extra) == (1, 0)
    iou = sequence_iou(a, b)  # horizon 7
    # A: [0,2],[3,5],[6,7]; B: [0,1],[3,6]: intersection 1 + 2, union [0,2] + [3,7] = 6
    assert iou["left"] == pytest.approx(3 / 6)
    assert iou["right"] == pytest.approx(1.0)


# ---------------------------------------------------------------------- events vs a schedule
def _latched(held: dict) -> dict:
    return {h: ({"held": True, "graspable": held[h][0], "point_W": np.array(held[h][1], float), "s": held[h][2]}
                if h in held else {"held": False, "graspable": -2, "point_W": np.zeros(3), "s": 0.0}) for h in HANDS}


def _info(events=(), held=None, impulse=0.0) -> dict:
    return {"is_success": False, "failure": None, "grasp_events": list(events), "latched": _latched(held or {}),
            "contact_impulse": impulse, "torso_rpy": np.zeros(3)}


def _ev(hand, kind, t, gid=None, p=None) -> dict:
    return {"hand": hand, "kind": kind, "time": t, "graspable": gid, "point_W": None if p is None else np.array(p, float),
            "reason": ""}


def _schedule() -> dict:
    """Both hands start held on rails 0 / 1; the left re-grasps at 1 s and 3 s, the right at 2 s and 9 s."""
    row = lambda k, t0, t1, gid, p: {"index": k, "t_start_s": t0, "t_end_s": t1, "graspable_id": gid,  # noqa: E731
                                     "kind": "rail", "point_W": list(p)}
    return {"left": [row(0, 0.0, 0.5, 0, (0.0, 0.25, 0.1)), row(1, 1.0, 2.5, 0, (0.2, 0.25, 0.1)),
                     row(2, 3.0, 10.0, 0, (0.4, 0.25, 0.1))],
            "right": [row(0, 0.0, 1.5, 1, (0.0, -0.25, 0.1)), row(1, 2.0, 8.5, 1, (0.3, -0.25, 0.1)),
                      row(2, 9.0, 10.0, 1, (0.6, -0.25, 0.1))]}


def test_events_against_a_schedule_give_known_errors_and_missed_grasps():
    sc = load_scenario("along_rail")
    start = {"left": (0, (0.0, 0.25, 0.1), 0.4), "right": (1, (0.0, -0.25, 0.1), 0.4)}
    log = EpisodeLog(_info(held=start))
    # left: release at 0.5, latch 1 cm off its grasp 1 at 1.02, release 2.5, latch 3 cm off grasp 2 at 3.0;
    # right: release 1.5, latch exactly on grasp 1 at 2.0, then the episode ends at 6 s (its grasp 2 at 9 s is not due)
    steps = [
        (_ev("left", "release", 0.5, 0, (0.0, 0.25, 0.1)), {"right": start["right"]}),
        (_ev("left", "grasp", 1.02, 0, (0.21, 0.25, 0.1)), {"right": start["right"], "left": (0, (0.21, 0.25, 0.1), 0.61)}),
        (_ev("right", "release", 1.5, 1, (0.0, -0.25, 0.1)), {"left": (0, (0.21, 0.25, 0.1), 0.61)}),
        (_ev("right", "refused", 1.9, 1, (0.3, -0.2, 0.1)), {"left": (0, (0.21, 0.25, 0.1), 0.61)}),
        (_ev("right", "grasp", 2.0, 1, (0.3, -0.25, 0.1)),
         {"left": (0, (0.21, 0.25, 0.1), 0.61), "right": (1, (0.3, -0.25, 0.1), 0.7)}),
        (_ev("left", "release", 2.5, 0, (0.21, 0.25, 0.1)), {"right": (1, (0.3, -0.25, 0.1), 0.7)}),
        (_ev("left", "grasp", 3.0, 0, (0.4, 0.25, 0.13)),
         {"left": (0, (0.4, 0.25, 0.13), 0.8), "right": (1, (0.3, -0.25, 0.1), 0.7)}),
    ]
    for e, held in steps:
        log.add(0.5, _info([e], held, impulse=0.25))
    assert log.steps == len(steps) and log.episode_return == 3.5 and log.contact_impulse_Ns == 1.75
    seq = log.sequence(6.0)
    assert seq.n_grasps() == {"left": 2, "right": 1}
    assert [(iv.start, iv.t_start_s, iv.t_end_s, iv.end) for iv in seq.intervals["left"]] == [
        ("start", 0.0, 0.5, "release"), ("grasp", 1.02, 2.5, "release"), ("grasp", 3.0, 6.0, "end")]
    assert [iv.s_m for iv in seq.intervals["left"]] == [0.4, 0.61, 0.8]
    assert [(iv.t_start_s, iv.end) for iv in seq.intervals["right"]] == [(0.0, "release"), (2.0, "end")]

    ref = schedule_sequence(_schedule(), 10.0, sc)
    assert [iv.start for iv in ref.intervals["left"]] == ["start", "grasp", "grasp"]
    assert ref.intervals["left"][1].s_m == pytest.approx(0.6)  # along_rail's rails start at x = -0.4
    m = match_grasps(seq, ref)
    assert m.distances_m["left"] == pytest.approx([0.01, 0.03]) and m.distances_m["right"] == pytest.approx([0.0])
    assert (m.missed, m.extra) == (0, 0)  # the right's grasp 2 (9 s) starts after the episode's end (6 s)
    # ended at 2.8 s: the left's grasp 2 (3 s) is not due, the right's grasp 1 (2 s) made
    early = match_grasps(log.sequence(2.8), ref)
    assert early.distances_m["left"] == pytest.approx([0.01]) and early.distances_m["right"] == pytest.approx([0.0])
    assert early.unmatched == 0
    # a planned point changed on the way (the point planned when the hand latched) replaces the schedule's
    moved = match_grasps(seq, ref, {"left": [None, (0.4, 0.25, 0.12)], "right": []})
    assert moved.distances_m["left"] == pytest.approx([0.01, 0.01])
    # the episode that made only its start grasps missed every due grasp
    none = EpisodeLog(_info(held=start)).sequence(6.0)
    assert match_grasps(none, ref).missed == 3 and match_grasps(none, ref).distances_m == {"left": [], "right": []}


def test_inconsistent_events_are_refused():
    log = EpisodeLog(_info())
    with pytest.raises(ValueError, match="holds nothing"):
        log.add(0.0, _info([_ev("left", "release", 0.1, 0, (0, 0, 0))]))


# ---------------------------------------------------------------------- on the env
def test_episode_reads_the_env():
    env = gym.make("EvaHandrail-v0", max_episode_steps=30)
    u = env.unwrapped
    obs, info = env.reset(seed=0)
    log = EpisodeLog(info, seed=0)
    rng = np.random.default_rng(0)
    done, ret = False, 0.0
    while not done:
        a = np.zeros(8, np.float32)
        a[[0, 1, 2, 4, 5, 6]] = rng.uniform(-0.3, 0.3, 6)
        a[3] = a[7] = 1.0 if rng.uniform() < 0.8 else -1.0
        obs, r, term, trunc, info = env.step(a)
        ret += float(r)
        log.add(r, info)
        done = term or trunc
    ep = log.finish(env)
    env.close()
    assert ep.steps == 30 and ep.time_s == pytest.approx(30 * u.dt) and ep.episode_return == ret
    assert ep.final_position_error_m == u.position_error_m
    assert ep.final_position_error_m == pytest.approx(np.linalg.norm(obs[u.observation_structure["torso_position_error_W"]]))
    assert ep.final_angle_error_rad == pytest.approx(np.linalg.norm(obs[u.observation_structure["torso_rotation_error"]]))
    goal_yaw = load_scenario("along_rail").goal.rpy[2]
    assert ep.final_yaw_error_rad == pytest.approx(abs(info["torso_rpy"][2] - goal_yaw), abs=1e-9)
    assert ep.grasps == ep.sequence.n_grasps()
    row = json.loads(json.dumps(ep.to_dict()))
    assert row["seed"] == 0 and row["grasps"] == ep.grasps and len(row["grasp_events"]) == len(ep.grasp_events)
