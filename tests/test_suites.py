"""Suites as data (eva_gym.suites): train / test / ood by name, disjoint seeds, one call to score a policy."""
import numpy as np
import pytest

from eva_gym import ScenarioError, load_scenario
from eva_gym.suites import TEST_SEED0, TEST_SIZE, TRAIN_SEED_LIMIT, evaluate, load_suite


def test_test_suite_is_fixed_disjoint_and_covers_the_levels():
    tasks = load_suite("test")
    assert len(tasks) == TEST_SIZE == 200
    assert all(t.seed >= TEST_SEED0 >= TRAIN_SEED_LIMIT for t in tasks)
    assert {t.level for t in tasks} == {"0", "1", "2"}
    assert [t.scenario for t in load_suite("test", 5)] == [t.scenario for t in tasks[:5]]
    train = load_suite("train", 30)
    assert all(t.seed < TRAIN_SEED_LIMIT for t in train)
    assert not {t.scenario for t in train} & {t.scenario for t in tasks}


def test_file_and_folder_suites(tmp_path):
    load_scenario("along_rail").to_yaml(tmp_path / "a.yaml")
    load_scenario("multi_rail").to_yaml(tmp_path / "b.yaml")
    assert [t.scenario.name for t in load_suite(tmp_path)] == ["along_rail", "multi_rail"]
    assert [t.level for t in load_suite(tmp_path / "a.yaml")] == ["file"]


@pytest.mark.parametrize("bad", ["nosuch", "missing.yaml"])
def test_unknown_suite_names_the_choices(bad):
    with pytest.raises(ScenarioError, match="train"):
        load_suite(bad)


def test_bad_size():
    with pytest.raises(ValueError, match="suite size"):
        load_suite("test", 0)


class _Hold:
    """An SB3-like policy: both hands keep holding, targets at the box centres."""

    def predict(self, obs, deterministic=True):
        a = np.zeros(8, np.float32)
        a[[3, 7]] = 1.0
        return a, None


def test_evaluate_scores_every_task_per_level():
    out = evaluate(_Hold(), "test", n=3, env_kwargs={})
    eps = out["episodes"]
    assert [e["level"] for e in eps] == ["0", "1", "2"]
    # holding on reaches no goal 0.2-1.2 m away: every episode runs to T, unsuccessful
    tasks = load_suite("test", 3)
    for e, t in zip(eps, tasks):
        assert not e["success"]
        assert e["failure"] is not None or e["time_s"] == pytest.approx(t.scenario.duration, abs=0.03)
        start = np.array(t.scenario.start.position[:2])
        goal = np.array(t.scenario.goal.position[:2])
        assert e["final_position_error_m"] > 0.5 * np.linalg.norm(goal - start)  # it did not crawl there
    assert out["success_rate"] == {"0": 0.0, "1": 0.0, "2": 0.0, "all": 0.0}
    # a plain callable works too
    assert len(evaluate(lambda obs: _Hold().predict(obs)[0], "test", n=1)["episodes"]) == 1
