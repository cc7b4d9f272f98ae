"""Grasp-sequence extraction on the env, comparison metrics, and a reduced `python -m train.compare` end to end
(matching and IoU on hand-made sequences: tests/test_episodes.py)."""
from __future__ import annotations

import json
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import yaml

import eva_gym  # noqa: F401
from eva_gym.scenario import HANDS
from eva_gym.episodes import rail_arc_length_m
from train.compare.scoring import eq9_terms, effort_Nm2s, record_episode, rollout_metrics

# scripted EvaHandrail-v0 episode: per env step index, the grasp commands (left, right); both start held
RELEASE_R, REGRASP_R, RELEASE_L, REGRASP_L, PULL, N_STEPS = 5, 15, 25, 35, 40, 45


def _scripted(step: int) -> np.ndarray:
    """Hands at their box centres (where they hold at the start); open/close at the scripted steps;
    from PULL on, both held hands pull forward (rail forces, arm torques)."""
    a = np.zeros(8, np.float32)
    if step >= PULL:
        a[0] = a[4] = 0.2
    a[3] = -1.0 if RELEASE_L <= step < REGRASP_L else 1.0
    a[7] = -1.0 if RELEASE_R <= step < REGRASP_R else 1.0
    return a


@pytest.fixture(scope="module")
def scripted():
    env = gym.make("EvaHandrail-v0", max_episode_steps=N_STEPS)
    dt = env.unwrapped.dt
    k = {"i": 0}

    def policy(obs, info):
        a = _scripted(k["i"])
        k["i"] += 1
        return a

    rec = record_episode(env, policy, seed=0)
    env.close()
    return rec, dt


def test_extractor_returns_the_scripted_grasps(scripted):
    rec, dt = scripted
    seq = rec.episode.sequence
    assert seq.duration_s == pytest.approx(N_STEPS * dt)
    for hand, (rel, reg) in {"left": (RELEASE_L, REGRASP_L), "right": (RELEASE_R, REGRASP_R)}.items():
        ivs = seq.intervals[hand]
        assert len(ivs) == 2, ivs
        # the event time is the simulated time at which the step's command was applied
        assert (ivs[0].start, ivs[0].t_start_s, ivs[0].end) == ("start", 0.0, "release")
        assert ivs[0].t_end_s == pytest.approx(rel * dt, abs=1e-9)
        assert (ivs[1].start, ivs[1].end) == ("grasp", "end")
        assert ivs[1].t_start_s == pytest.approx(reg * dt, abs=1e-9)
        assert ivs[1].t_end_s == pytest.approx(N_STEPS * dt)
        # the hand stayed at its box centre: it re-grasps the same rail within the capture distance
        assert ivs[1].graspable == ivs[0].graspable
        assert np.linalg.norm(ivs[1].point_W - ivs[0].point_W) < 0.03
        # arc length is the projection of the point on the rail
        assert ivs[1].s_m == pytest.approx(rail_arc_length_m(rec.scenario, ivs[1].graspable, ivs[1].point_W), abs=1e-9)
    assert seq.n_grasps() == {"left": 1, "right": 1}
    ph = seq.phases()
    assert [p for *_, p in ph] == ["double", "left", "double", "right", "double"]
    assert ph[1][0] == pytest.approx(RELEASE_R * dt) and ph[1][1] == pytest.approx(REGRASP_R * dt)
    assert ph[3][0] == pytest.approx(RELEASE_L * dt) and ph[3][1] == pytest.approx(REGRASP_L * dt)


def test_rollout_record_signals(scripted):
    rec, dt = scripted
    n = N_STEPS + 1
    assert rec.t_s.shape == (n,) and rec.actuator_force_Nm.shape == (n, 14)
    assert rec.com_velocity_W.shape == (n, 3) and rec.f_contact_W["left"].shape == (n, 3)
    # a released hand carries no rail force
    assert np.all(rec.f_contact_W["right"][RELEASE_R + 1:REGRASP_R] == 0.0)
    m = rollout_metrics(rec, reference=rec.episode.sequence)
    assert m["iou_left"] == 1.0 and m["iou_right"] == 1.0 and m["grasp_point_distance_m"] == 0.0
    assert m["left_support_s"] == pytest.approx((REGRASP_L - RELEASE_L) * dt)
    peak = max(np.linalg.norm(rec.f_contact_W[h], axis=1).max() for h in HANDS)
    assert m["peak_contact_force_N"] == peak > 0.0
    assert m["effort_Nm2s"] > 0.0


def test_eq9_split_and_effort_on_constant_signals():
    t = np.linspace(0.0, 2.0, 11)
    f = {"left": np.tile([3.0, 0.0, 4.0], (11, 1)), "right": np.tile([0.0, 1.0, 0.0], (11, 1))}
    v = np.tile([0.1, 0.2, 0.0], (11, 1))
    force, vel = eq9_terms(t, f, v, [1.0, 2.0, 0.5], [10.0, 1.0, 1.0])
    assert force == pytest.approx(2.0 * ((9 + 0.5 * 16) + 2.0))
    assert vel == pytest.approx(2.0 * (10 * 0.01 + 0.04))
    assert effort_Nm2s(t, np.tile([1.0, 2.0], (11, 1))) == pytest.approx(10.0)


def test_plan_sequence_matches_schedule():
    from baselines.expert.rollout import plan_sequence, solved_plan

    plan = solved_plan("along_rail")
    seq = plan_sequence(plan)
    sched = plan.grasp_schedule()
    for h in HANDS:
        assert [iv.t_start_s for iv in seq.intervals[h]] == [r["t_start_s"] for r in sched[h]]
        assert [iv.graspable for iv in seq.intervals[h]] == [r["graspable_id"] for r in sched[h]]
        assert seq.intervals[h][0].start == "start" and seq.intervals[h][-1].end == "end"
    assert sum(seq.phase_durations_s().values()) == pytest.approx(plan.duration_s)


def test_compare_end_to_end_reduced(tmp_path):
    from train.compare.job import main

    out = tmp_path / "cmp"
    args = ["--tasks", "EvaHandrail-v0", "--seeds", "0", "--algos", "bc", "sac", "ppo", "--timesteps", "bc=1", "sac=200",
            "ppo=200", "--workers", "0", "--runs", str(tmp_path / "runs"), "--out", str(out)]
    rc = main(args)
    assert rc == 0
    text = (out / "report.md").read_text()
    for section in ("## Setup", "## Headline", "## Summary", "## Per seed", "## Grasp timelines", "## Torso paths",
                    "## Definitions"):
        assert section in text
    assert "Made by `python -m train.compare --tasks EvaHandrail-v0" in text
    assert (out / "timelines_EvaHandrail-v0.png").stat().st_size > 10_000
    assert (out / "paths_EvaHandrail-v0.png").stat().st_size > 10_000
    rows = json.loads((out / "metrics.json").read_text())["rows"]
    assert sorted(r["policy"] for r in rows) == ["bc", "expert", "plan", "ppo", "sac"]
    # bc made its own demonstration (one episode's labels) and says so
    bc = json.loads((out / "metrics.json").read_text())["facts"]["EvaHandrail-v0"]["agents"]["bc"]
    assert bc["demo_episodes"] == 1 and bc["labels"] >= 400
    assert f"BC: 1 DART demonstrations made in the run ({bc['labels']:,} labelled steps" in text
    expert = next(r for r in rows if r["policy"] == "expert")
    # the executed expert follows the plan's grasp sequence (results/expert: within 2 cm of each point)
    assert expert["iou_left"] > 0.7 and expert["iou_right"] > 0.7
    assert expert["grasp_point_distance_m"] < 0.02
    # the report's table carries the run's numbers
    assert f"{1e3 * expert['final_position_error_m']:.1f}" in text
    # a second run reuses the finished agents
    assert main(args + ["--overwrite"]) == 0
    assert "reused" in (out / "report.md").read_text()
    facts = json.loads((out / "metrics.json").read_text())["facts"]["EvaHandrail-v0"]["agents"]
    assert all(facts[a]["reused"] for a in ("bc", "sac", "ppo"))
    # ... but not one trained with other hyperparameters than today's YAML
    cfg_path = tmp_path / "runs" / "small" / "EvaHandrail-v0" / "ppo_s0" / "config.yml"
    cfg = yaml.safe_load(cfg_path.read_text())
    cfg["hyperparams"]["learning_rate"] = 0.5
    cfg_path.write_text(yaml.safe_dump(cfg))
    bc_path = tmp_path / "runs" / "small" / "EvaHandrail-v0" / "bc_s0" / "config.yml"
    cfg = yaml.safe_load(bc_path.read_text())
    cfg["dagger"]["bc_epochs"] = 3
    bc_path.write_text(yaml.safe_dump(cfg))
    assert main(args + ["--overwrite"]) == 0
    facts = json.loads((out / "metrics.json").read_text())["facts"]["EvaHandrail-v0"]["agents"]
    assert facts["sac"]["reused"] and not facts["ppo"]["reused"] and not facts["bc"]["reused"]


def test_compare_rejects_bad_arguments(capsys):
    from train.compare.job import main

    assert main(["--tasks", "EvaReach-v0"]) == 2
    assert "--tasks" in capsys.readouterr().err
    assert main(["--timesteps", "sac:100"]) == 2
    assert "ALGO=N" in capsys.readouterr().err


def test_compare_quickstart_does_not_write_over_the_full_report():
    from train.compare.job import parse_args

    assert parse_args(["--budget", "full"]).out == Path("results/compare")
    assert parse_args([]).out == parse_args(["--budget", "small"]).out == Path("results/compare/small")
    assert parse_args(["--out", "x"]).out == Path("x")
    # the quickstart trains the agent that crawls at its budget (bc) on the task it crawls on
    assert parse_args([]).algos == ["bc"] and parse_args([]).tasks == ["EvaHandrail-v0"]
    assert parse_args(["--budget", "full"]).algos == ["sac", "ppo"]
    assert parse_args(["--budget", "full"]).tasks == ["EvaHandrail-v0", "EvaMultiHandrail-v0"]


def test_compare_ppo_bc_needs_a_dataset_and_trains_from_it(tmp_path, monkeypatch, capsys):
    from train.compare.job import main

    monkeypatch.setenv("MINARI_DATASETS_PATH", str(tmp_path / "minari"))
    assert main(["--tasks", "EvaHandrail-v0", "--algos", "ppo_bc", "--demos", "EvaHandrail-v0=eva/nothing-v0"]) == 2
    err = capsys.readouterr().err
    assert "no such local Minari dataset" in err and "--action-noise" in err
    assert main(["--tasks", "EvaMultiHandrail-v0", "--algos", "ppo_bc"]) == 2
    assert "no --demos dataset for EvaMultiHandrail-v0" in capsys.readouterr().err
    assert main(["--demos", "EvaReach-v0=eva/x-v0"]) == 2
    assert "not a task" in capsys.readouterr().err

    from baselines.expert.demos import collect

    collect("EvaHandrail-v0", 1, "eva/test-dart-v0", seed=0, action_noise=0.03)
    out = tmp_path / "cmp"
    assert main(["--tasks", "EvaHandrail-v0", "--seeds", "0", "--algos", "ppo_bc", "--timesteps", "ppo_bc=256",
                 "--demos", "EvaHandrail-v0=eva/test-dart-v0", "--runs", str(tmp_path / "runs"), "--out", str(out)]) == 0
    text = (out / "report.md").read_text()
    assert "PPO+BC" in text and "(behaviour-cloned on `eva/test-dart-v0` first; trained in this run" in text
    assert "| PPO+BC | 0 |" in text and "| ppo_bc |" not in text  # tables name the agent as the text does
    rows = json.loads((out / "metrics.json").read_text())["rows"]
    assert sorted(r["policy"] for r in rows) == ["expert", "plan", "ppo_bc"]
    cfg = (tmp_path / "runs" / "small" / "EvaHandrail-v0" / "ppo_bc_s0" / "config.yml").read_text()
    assert "demos: eva/test-dart-v0" in cfg and "bc_interleave_batches: 10" in cfg


def _seq(spec: dict, T: float = 10.0):
    """A GraspSequence from {hand: [(t_start, rail), ...]} (each held 0.5 s; the start grasp on rail 0)."""
    from eva_gym.episodes import GraspInterval, GraspSequence

    seq = GraspSequence(duration_s=T)
    for h in HANDS:
        seq.intervals[h].append(GraspInterval(h, 0.0, 0.4, 0, np.zeros(3), 0.0, start="start", end="release"))
        for t, rail in spec.get(h, []):
            seq.intervals[h].append(GraspInterval(h, t, t + 0.5, rail, np.zeros(3), 0.0))
    return seq


def test_family_departures_name_another_rail_and_grasp_counts_up_to_the_episode_end():
    from train.compare.family import departure, rails

    plan = _seq({"left": [(1, 1), (3, 1), (9.5, 1)], "right": [(2, 0), (4, 2)]})
    assert rails(plan, "left") == [1] and rails(plan, "right") == [0, 2] and rails(plan, "left", before_s=2) == [1]
    same = _seq({"left": [(1.1, 1), (3.2, 1)], "right": [(2, 0), (4.1, 2)]})
    assert departure(same, plan, end_s=9.0) == []  # the plan's latch at 9.5 s comes after a success at 9 s
    assert departure(same, plan, end_s=10.0) == ["fewer grasps"]
    other = _seq({"left": [(1, 3), (3, 1)], "right": [(2, 0), (4, 2), (6, 2)]})
    assert departure(other, plan, end_s=9.0) == ["another rail", "more grasps"]


def test_family_compare_refuses_mixed_or_bad_arguments(capsys, tmp_path):
    from train.compare.job import main

    reach = tmp_path / "reach_run"
    reach.mkdir()
    (reach / "config.yml").write_text("algo: ppo\nenv_id: EvaReach-v0\n")
    assert main(["--suite", "test", "--agents", str(reach)]) == 2
    assert "trained on EvaReach-v0, which takes no crawl task" in capsys.readouterr().err

    assert main(["--suite", "test", "--algos", "bc"]) == 2
    assert "--algos belong to the built-in crawls" in capsys.readouterr().err
    assert main(["--agents", "bc-EvaCrawl-v1"]) == 2
    assert "give --suite too" in capsys.readouterr().err
    assert main(["--suite", "nope"]) == 2
    assert "suite 'nope'" in capsys.readouterr().err
    assert main(["--suite", "test", "--agents", "no-such-policy"]) == 2
    assert "no-such-policy" in capsys.readouterr().err


def test_family_compare_on_a_test_task(tmp_path):
    # One level-0 `test` task: the plan, its expert (which reaches it) and the shipped family clone,
    # each with its metric row, rails and departure, and the report's tables and figures.
    from train.compare.job import main

    out = tmp_path / "fam"
    assert main(["--suite", "test", "--suite-tasks", "1", "--out", str(out), "--quiet"]) == 0
    m = json.loads((out / "metrics.json").read_text())
    rows = {r["policy"]: r for r in m["rows"]}
    assert set(rows) == {"plan", "expert", "bc-EvaCrawl-v1"} and m["agents"] == ["bc-EvaCrawl-v1"]
    assert rows["plan"]["success"] and rows["expert"]["success"]
    assert rows["expert"]["final_position_error_m"] <= 0.03 and rows["expert"]["level"] == "0"
    assert rows["expert"]["rails_left"] == rows["plan"]["rails_left"] and isinstance(rows["expert"]["departure"], list)
    assert 0.2 <= rows["plan"]["goal_distance_m"] <= 1.2  # the generator's level-0 range
    assert rows["expert"]["iou_left"] > 0.8
    text = (out / "report.md").read_text()
    assert "| 0 | expert | 1 | 1.00 |" in text and "## Where the grasp sequence departs from the plan" in text
    assert f"| {rows['plan']['task']} | 0 | " in text.split("## Per task")[1]  # one row per task
    assert (out / "paths.png").stat().st_size > 10_000 and (out / "success_vs_distance.png").stat().st_size > 5_000
    assert main(["--suite", "test", "--suite-tasks", "1", "--out", str(out), "--quiet"]) == 2  # not over it
