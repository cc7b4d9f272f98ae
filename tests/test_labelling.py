"""Labelling on Ray (baselines.expert.labelling, baselines.expert.demos --env EvaCrawl-v0): records, resume, lost workers."""
import json
import os
import sys

import numpy as np
import pytest
import yaml

from baselines.expert import labelling
from eva_gym import Scenario
from eva_gym.generator import generate

pytest.importorskip("ray")


def fake_label(env_id, seed, action_noise=0.0, env_kwargs=None):
    """A labeller without planning: a 3-step episode whose numbers say its seed; seed 13's plan
    'fails' and seed 666 kills its worker process."""
    if seed == 666:
        os._exit(3)
    base = {"seed": int(seed), "task": f"t{seed}", "level": 0, "task_seed": int(seed), "scenario": "name: x\n",
            "plan_s": 0.0, "wall_s": 0.0}
    if seed == 13:
        return {**base, "ok": False, "success": False, "failure_class": "plan_failed", "reason": "infeasible"}
    obs = np.full((4, 2), float(seed))
    return {**base, "ok": True, "success": True, "failure_class": None, "reason": "",
            "observations": obs, "actions": np.zeros((3, 1), np.float32), "rewards": np.ones(3),
            "terminations": np.array([False, False, True]), "truncations": np.zeros(3, bool),
            "infos": {"task_seed": np.full(4, seed, np.int64)}}


def test_one_real_episode_records_its_task(tmp_path):
    # in process (workers=0): reset draws the task, the planner plans it, the expert runs it
    recs = labelling.run("EvaCrawl-v0", [0], tmp_path / "stage", workers=0, quiet=True)
    assert len(recs) == 1
    r = recs[0]
    T = len(r["actions"])
    assert r["observations"].shape[0] == T + 1 and len(r["rewards"]) == len(r["terminations"]) == T
    assert r["terminations"][-1] or r["truncations"][-1]
    sc = generate(int(r["task_seed"]), int(r["level"]))
    assert Scenario.from_dict(yaml.safe_load(r["scenario"])) == sc
    assert set(r["infos"]["task_seed"]) == {r["task_seed"]} and r["infos"]["is_success"].shape == (T + 1,)
    log = [json.loads(line) for line in (tmp_path / "stage" / "log.jsonl").read_text().splitlines()]
    assert log[0]["seed"] == 0 and log[0]["task"] == sc.name and "failure_class" in log[0]


def test_resume_runs_only_what_is_missing(tmp_path):
    stage = tmp_path / "stage"
    labelling.run("EvaCrawl-v0", [0, 1, 13], stage, workers=0, quiet=True, label_fn=fake_label)
    (stage / "episodes" / "seed_000000001.npz").unlink()  # as if interrupted before seed 1 finished
    calls = []

    def counting(env_id, seed, *a):
        calls.append(seed)
        return fake_label(env_id, seed, *a)

    recs = labelling.run("EvaCrawl-v0", [0, 1, 13, 2], stage, workers=0, quiet=True, label_fn=counting)
    assert calls == [1, 2]  # 0 was kept, 13's failed plan was logged and is not retried
    assert [r["seed"] for r in recs] == [0, 1, 2]
    assert all(r["observations"][0, 0] == r["seed"] for r in recs)


def test_ray_runs_tasks_and_a_dead_worker_loses_only_its_task(tmp_path):
    from ray import cloudpickle  # Ray's own copy pickles the tasks

    cloudpickle.register_pickle_by_value(sys.modules[__name__])  # the workers cannot import tests/
    stage = tmp_path / "stage"
    recs = labelling.run("EvaCrawl-v0", [3, 666, 4], stage, workers=2, quiet=True, label_fn=fake_label)
    assert [r["seed"] for r in recs] == [3, 4]
    log = {json.loads(line)["seed"]: json.loads(line) for line in (stage / "log.jsonl").read_text().splitlines()}
    assert log[666]["failure_class"] == "worker_died" and not log[666]["ok"]
    assert log[3]["success"] and log[4]["success"]


def test_buffers_make_a_minari_dataset(tmp_path, monkeypatch):
    import minari

    monkeypatch.setenv("MINARI_DATASETS_PATH", str(tmp_path))
    recs = labelling.run("EvaCrawl-v0", [5, 6], tmp_path / "stage", workers=0, quiet=True, label_fn=fake_label)
    from gymnasium import spaces

    ds = minari.create_dataset_from_buffers("eva/fake-v0", labelling.buffers(recs),
                                            observation_space=spaces.Box(-np.inf, np.inf, (2,)),
                                            action_space=spaces.Box(-1, 1, (1,)), algorithm_name="fake",
                                            author="eva-gym", code_permalink="tests", author_email="x@y.z",
                                            eval_env=None, env=None)
    eps = list(ds.iterate_episodes())
    assert [int(e.observations[0, 0]) for e in eps] == [5, 6] and ds.total_steps == 6


def test_demos_collects_a_crawl_dataset_that_records_its_tasks(tmp_path, monkeypatch):
    # baselines.expert.demos' EvaCrawl-v0 path end to end, in process (workers=0); seed 0's task was
    # planned by test_one_real_episode_records_its_task in this process (plan_for caches it)
    from baselines.expert.demos import collect

    monkeypatch.setenv("MINARI_DATASETS_PATH", str(tmp_path))
    ds, succ = collect("EvaCrawl-v0", 1, "eva/crawl-test-v0", seed=0, workers=0, quiet=True)
    assert ds.total_episodes == 1 and len(succ) == 1
    ep = next(ds.iterate_episodes())
    assert ep.observations.shape[1] == 100 and len(ep.actions) == ds.total_steps
    level, seed = int(ep.infos["task_level"][0]), int(ep.infos["task_seed"][0])
    assert ds.recover_environment().spec.id == "EvaCrawl-v0"
    assert (tmp_path / "eva" / "crawl-test-v0" / "labelling_log.jsonl").exists()
    assert not (tmp_path / "eva" / "crawl-test-v0.partial").exists()  # staging removed once complete
    assert generate(seed, level).name == json.loads(
        (tmp_path / "eva" / "crawl-test-v0" / "labelling_log.jsonl").read_text().splitlines()[0])["task"]


def test_demos_cli_draws_the_tasks_from_the_levels_asked(tmp_path, monkeypatch):
    # --level reaches the env the tasks are drawn in (the planner and the episode are stand-ins:
    # only the drawn tasks' levels are asserted)
    import gymnasium as gym

    from baselines.expert import demos, labelling

    seen = []

    def fake_label(env_id, seed, action_noise, env_kwargs):
        env = gym.make(env_id, **env_kwargs)
        _, info = env.reset(seed=int(seed))
        seen.append(int(info["task_level"]))
        env.close()
        raise RuntimeError("stand-in: no episode")

    monkeypatch.setattr(labelling, "label_episode", fake_label)
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(tmp_path))
    with pytest.raises(RuntimeError, match="no episode ran"):
        demos.collect("EvaCrawl-v0", 6, "eva/lv-v0", workers=0, quiet=True,
                      **{"level": demos.parse_args(["--env", "EvaCrawl-v0", "--level", "1", "2"]).level})
    assert len(seen) == 6 and set(seen) <= {1, 2} and len(set(seen)) == 2


def test_hand_yaw_labelling_plans_and_runs_the_hand_yaw_expert(monkeypatch):
    # EvaCrawl-v1 (hand_yaw=True): the task is planned with the hand-yaw expert's planner settings
    # (a stand-in planner here, that fails: the record says so; the expert's own 10-entry
    # actions are tested in tests/test_expert.py)
    from baselines.planner.solve import PlanResult

    calls = []
    monkeypatch.setattr(labelling, "plan_for", lambda sc, hand_yaw=False: calls.append(hand_yaw) or PlanResult(False, "stub"))
    r = labelling.label_episode("EvaCrawl-v1", 0)
    assert calls == [True] and not r["ok"] and r["failure_class"] == "plan_failed"
    labelling.label_episode("EvaCrawl-v0", 0)
    assert calls == [True, False]
