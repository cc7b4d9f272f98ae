"""train.sweep: the grid, its checks before Ray starts, and a small sweep on embedded Ray Tune."""
import json
from importlib import resources
import subprocess
import sys

import gymnasium as gym
import pytest
import yaml

import eva_gym  # noqa: F401
from train.config import ConfigError
from train.sweep import SweepSpec, check, parse_hyperparams, parse_levels, trial_overrides

pytest.importorskip("ray.tune")


def test_levels_and_mixes_parse_and_bad_ones_are_refused():
    assert parse_levels(None) == [None]
    assert parse_levels(["0", "2", "0,1,2"]) == [(0,), (2,), (0, 1, 2)]
    for bad in ("3", "a", "0,0", "0,", ""):
        with pytest.raises(ConfigError, match="--levels"):
            parse_levels([bad])


def test_hyperparams_apply_to_every_algorithm_or_to_the_one_named():
    ov = parse_hyperparams(["gamma=0.9", "ppo.n_steps=64", "sac.learning_starts=10"], ["ppo", "sac"])
    assert ov == {"ppo": {"gamma": 0.9, "n_steps": 64}, "sac": {"gamma": 0.9, "learning_starts": 10}}
    with pytest.raises(ConfigError, match="not among --algos"):
        parse_hyperparams(["sac.tau=0.1"], ["ppo"])


def test_a_level_reaches_the_env_of_its_trial():
    spec = SweepSpec("EvaCrawl-v0", ["ppo", "dagger"], [0], parse_levels(["1", "0,2"]))
    trials = check(spec)
    assert [t["name"] for t in trials] == ["ppo_s0_l1", "ppo_s0_l0-2", "dagger_s0_l1", "dagger_s0_l0-2"]
    for t, want in zip(trials, [1, [0, 2], 1, [0, 2]]):
        assert t["settings"]["env_kwargs"]["level"] == want
        env = gym.make("EvaCrawl-v0", **t["settings"]["env_kwargs"])
        try:
            _, info = env.reset(seed=4)
            assert info["task_level"] in (want if isinstance(want, list) else [want])
        finally:
            env.close()
    # the YAML's other env settings are kept beside the level
    assert trial_overrides(spec, "ppo", (1,))["env_kwargs"].items() >= {"level": 1}.items()
    # a bc trial runs train.dagger's bc preset (bc.yml on top of dagger.yml)
    (bc,) = check(SweepSpec("EvaHandrail-v0", ["bc"], [0], [None]))
    assert bc["name"].startswith("bc_s0") and bc["settings"]["iterations"] == 0
    assert bc["settings"]["demo_episodes"] == yaml.safe_load((resources.files("train") / "hyperparams" / "bc.yml").read_text())["EvaHandrail-v0"]["demo_episodes"]


@pytest.mark.parametrize("args, match", [
    (["--env", "EvaReach-v0", "--levels", "0"], "--levels: EvaReach-v0 has one task"),
    (["--env", "EvaCrawl-v0", "--levels", "5"], "--levels: expected one of [0, 1, 2]"),
    (["--env", "EvaReach-v0", "--algos", "ppo", "a2c"], "--algos: expected some of"),
    (["--env", "EvaReach-v0", "--algos", "ppo", "--hyperparams", "n_stepz=3"], "trial ppo_s0_ldefault: ppo EvaReach-v0: unknown hyperparameter(s) ['n_stepz']"),
    (["--env", "EvaReach-v0", "--algos", "sac", "--hyperparams", "sac.gamma=2"], "gamma"),
    (["--env", "EvaReach-v0", "--algos", "ppo", "--hyperparams", "bc_epochs=3"], "need --demos"),
    (["--env", "EvaReach-v0", "--tasks", "3"], "--tasks: needs --suite"),
    (["--env", "EvaCrawl-v0", "--algos", "ppo", "--levels", "1", "--hyperparams", "curriculum=[[0, 0]]"], "not with a curriculum"),
    (["--env", "EvaCrawl-v0", "--suite", "nope"], "nope"),
    (["--env", "EvaReach-v0", "--seeds", "0", "0"], "each value once"),
    (["--env", "EvaReach-v0", "--algos", "dagger"], "DAgger needs the planner's expert"),
    (["--env", "EvaNope-v0"], "--env: unknown id"),
])
def test_cli_refuses_bad_input_before_ray_starts(tmp_path, args, match):
    r = subprocess.run([sys.executable, "-m", "train.sweep", *args, "--out", str(tmp_path / "o"), "--runs", str(tmp_path / "r")],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and match in r.stderr, r.stderr
    assert not (tmp_path / "o").exists() and not (tmp_path / "r").exists()


def test_a_small_sweep_on_embedded_ray_collects_every_trial(tmp_path):
    out, runs = tmp_path / "out", tmp_path / "runs"
    args = ["--env", "EvaReach-v0", "--algos", "ppo", "sac", "--seeds", "0", "--timesteps", "256", "--eval-freq", "128",
            "--eval-episodes", "1", "--hyperparams", "ppo.n_steps=128", "ppo.batch_size=64", "sac.learning_starts=64",
            "--out", str(out), "--runs", str(runs), "--quiet"]
    r = subprocess.run([sys.executable, "-m", "train.sweep", *args], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-3000:]
    doc = json.loads((out / "sweep.json").read_text())
    assert [t["name"] for t in doc["trials"]] == ["ppo_s0_ldefault", "sac_s0_ldefault"]
    assert doc["command"].startswith("python -m train.sweep --env EvaReach-v0")
    for t in doc["trials"]:
        assert "error" not in t, t
        assert 0.0 <= t["success_rate"] <= t["best_success_rate"] <= 1.0 and t["final_position_error_m"] >= 0.0
        cfg = yaml.safe_load((out / "trials" / t["name"] / "config.yml").read_text())
        assert cfg["algo"] == t["algo"] and cfg["seed"] == 0 and cfg["env_id"] == "EvaReach-v0"
        curve = json.loads((out / "trials" / t["name"] / "evaluations.json").read_text())
        assert [p["timesteps"] for p in curve][:2] == [0, 128]
        assert (runs / t["name"] / "model.zip").exists()  # the run folder stays, loadable by train.evaluate
    assert doc["trials"][0]["settings"]["n_steps"] == 128 and doc["trials"][1]["settings"]["learning_starts"] == 64
    assert (out / "curves.png").stat().st_size > 1000
    table = (out / "table.md").read_text()
    assert "| ppo_s0_ldefault | ppo | 0 | default |" in table and "| sac_s0_ldefault | sac |" in table
    # an existing sweep is refused without --overwrite, and left as it was
    r2 = subprocess.run([sys.executable, "-m", "train.sweep", *args], capture_output=True, text=True, timeout=120)
    assert r2.returncode == 2 and "overwrite" in r2.stderr, r2.stderr
    assert json.loads((out / "sweep.json").read_text()) == doc
