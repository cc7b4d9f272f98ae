"""DAgger (train/dagger.py): its settings are checked before anything runs, the expert's takeover
keeps the learner's mistakes out of the executed actions, and a run folder is an ordinary PPO run."""
import json
from importlib import resources
import subprocess
import sys

import numpy as np
import pytest
import yaml

from train.config import ConfigError
from eva_gym.env import GRASP_ACTION_INDICES
from train.dagger import DaggerConfig, EpisodeExpert, collect_episode, resolve, train_dagger


def test_settings_are_checked_by_name():
    cfg = resolve("EvaHandrail-v0")
    assert isinstance(cfg, DaggerConfig) and cfg.demo_episodes >= 1
    assert resolve("EvaHandrail-v0", {"iterations": 2.0}).iterations == 2  # YAML's 2.0 is an integer
    with pytest.raises(ConfigError, match="unknown setting.*beta_0"):
        resolve("EvaHandrail-v0", {"beta_0": 0.5})
    with pytest.raises(ConfigError, match=r"beta0: expected a number >= 0 and <= 1, got 2"):
        resolve("EvaHandrail-v0", {"beta0": 2})
    with pytest.raises(ConfigError, match="episodes_per_iteration: expected an integer >= 1"):
        resolve("EvaHandrail-v0", {"episodes_per_iteration": 0})
    with pytest.raises(ConfigError, match="expert: unknown ExpertParams field.*stance_gain"):
        resolve("EvaHandrail-v0", {"expert": {"stance_gain": 1.0}})
    with pytest.raises(ConfigError, match="expert: ExpertParams.replan"):
        resolve("EvaHandrail-v0", {"expert": {"replan": "no"}})
    with pytest.raises(ConfigError, match="no entry for 'EvaReach-v0'"):
        resolve("EvaReach-v0")
    with pytest.raises(ConfigError, match="DAgger needs the planner's expert"):
        train_dagger("EvaReach-v0", "/nonexistent/run")


def test_the_bc_preset_is_dagger_yml_with_bc_yml_on_top():
    base, bc = resolve("EvaHandrail-v0"), resolve("EvaHandrail-v0", preset="bc")
    table = yaml.safe_load((resources.files("train") / "hyperparams" / "bc.yml").read_text())["EvaHandrail-v0"]
    assert bc.iterations == 0 and bc.demo_episodes == table["demo_episodes"] and bc.bc_epochs == table["bc_epochs"]
    assert bc.demo_action_noise == base.demo_action_noise > 0  # DART, as dagger.yml says
    assert resolve("EvaHandrail-v0", {"demo_episodes": 3}, preset="bc").demo_episodes == 3  # overrides last
    assert resolve("EvaCrawl-v1", preset="bc").bc_release_weight == 10
    with pytest.raises(ConfigError, match="preset: expected one of dagger, bc, got 'nope'"):
        resolve("EvaHandrail-v0", preset="nope")
    with pytest.raises(ConfigError, match="workers: expected an integer >= 0"):
        train_dagger("EvaHandrail-v0", "/nonexistent/run", workers=-1)


def test_parallel_demonstrations_are_the_episodes_made_here():
    # iteration 0's episodes on a Ray worker are the ones this process makes, seed by seed
    from baselines.expert.demos import make_env
    from train.dagger import collect_demos

    cfg = resolve("EvaHandrail-v0", preset="bc")
    (par,) = collect_demos("EvaHandrail-v0", cfg, [5], 1)
    env = make_env("EvaHandrail-v0", action_noise=cfg.demo_action_noise)
    try:
        here = collect_episode(env, EpisodeExpert("EvaHandrail-v0", env), 5, 1.0)
    finally:
        env.close()
    assert par["steps"] == here["steps"] and par["success"] == here["success"]
    assert np.array_equal(par["obs"], here["obs"]) and np.array_equal(par["labels"], here["labels"])


def test_beta_schedule():
    cfg = resolve("EvaHandrail-v0", {"beta0": 0.4, "beta_decay": 0.5})
    assert [cfg.beta(i) for i in range(4)] == pytest.approx([1.0, 0.4, 0.2, 0.1])


def _env():
    from baselines.expert.demos import make_env

    return make_env("EvaHandrail-v0")


def test_the_expert_alone_reaches_the_goal_and_its_labels_are_what_ran():
    env = _env()
    try:
        rec = collect_episode(env, EpisodeExpert("EvaHandrail-v0", env), seed=3, beta=1.0)
    finally:
        env.close()
    assert rec["success"] and rec["final_position_error_m"] <= 0.03
    assert rec["learner_steps"] == 0 and rec["takeover_steps"] == 0
    assert rec["labels"].shape == (rec["steps"], 8) and rec["obs"].shape == (rec["steps"], 67)
    assert set(np.unique(rec["labels"][:, list(GRASP_ACTION_INDICES["hand_target"])])) <= {-1.0, 1.0}


def test_the_expert_takes_over_a_release_it_would_not_make():
    """A learner that opens both grippers at once lets go of the rail for good; with the grasp
    takeover the expert keeps its held hands closed, and the crawl is the expert's."""
    release_all = lambda obs: np.array([0, 0, 0, -1, 0, 0, 0, -1], np.float32)  # noqa: E731
    env = _env()
    try:
        ex = EpisodeExpert("EvaHandrail-v0", env)
        free = collect_episode(env, ex, seed=3, beta=0.0, learner=release_all)
        shielded = collect_episode(env, ex, seed=3, beta=0.0, learner=release_all, takeover_grasp=True)
    finally:
        env.close()
    latched = slice(52, 54)
    assert free["takeover_steps"] == 0 and free["learner_steps"] == free["steps"]
    assert not free["obs"][-1, latched].any() and free["final_position_error_m"] > 0.3 and not free["success"]
    assert shielded["takeover_steps"] == shielded["steps"] and shielded["learner_steps"] == 0
    assert shielded["success"] and shielded["final_position_error_m"] <= 0.03


def test_a_small_run_is_an_ordinary_ppo_run(tmp_path):
    from train.run import load_run

    out = train_dagger("EvaHandrail-v0", tmp_path / "run", seed=1, progress=False,
                       overrides={"demo_episodes": 1, "iterations": 1, "episodes_per_iteration": 1, "bc_epochs": 2,
                                  "bc_epochs_per_iteration": 1, "eval_episodes": 1})
    rows = json.loads((out / "dagger.json").read_text())
    assert [r["iteration"] for r in rows] == [0, 1] and rows[1]["beta"] == pytest.approx(resolve("EvaHandrail-v0").beta0)
    z = np.load(out / "labels.npz")
    assert len(z["labels"]) == sum(r["labels"] for r in rows) == len(z["observations"])
    assert list(np.unique(z["iteration"])) == [0, 1]
    cfg = yaml.safe_load((out / "config.yml").read_text())
    assert cfg["method"] == "dagger" and cfg["dagger"]["iterations"] == 1 and cfg["timesteps"] == len(z["labels"])
    model, vecnorm, _ = load_run(out)
    assert vecnorm is not None and model.predict(vecnorm.normalize_obs(z["observations"][0]), deterministic=True)[0].shape == (8,)
    assert len(json.loads((out / "evaluations.json").read_text())) == 1


@pytest.mark.parametrize("args,match", [
    (["--env", "EvaReach-v0"], "no entry for 'EvaReach-v0'"),
    (["--env", "EvaHandrail-v0", "--hyperparams", "beta0=2"], "beta0: expected a number"),
    (["--env", "EvaHandrail-v0", "--hyperparams", "nope=1"], "unknown setting"),
    (["--env", "EvaHandrail-v0", "--preset", "nope"], "--preset: invalid choice"),
    (["--env", "EvaHandrail-v0", "--workers", "-1"], "--workers"),
])
def test_cli_refuses_bad_input(tmp_path, args, match):
    r = subprocess.run([sys.executable, "-m", "train.dagger", *args, "--out", str(tmp_path / "r")],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and match in r.stderr, r.stderr
    assert not (tmp_path / "r").exists()


def test_the_expert_takes_over_once_the_torso_drifts_off_the_plan():
    """A learner that holds both rails and pushes both hand targets forward drags the torso off
    the plan; with ``takeover_drift_m`` the expert acts from the step the drift passes it on."""
    push = lambda obs: np.array([0.5, 0, 0, 1, 0.5, 0, 0, 1], np.float32)  # noqa: E731
    env = _env()
    try:
        ex = EpisodeExpert("EvaHandrail-v0", env)
        free = collect_episode(env, ex, seed=3, beta=0.0, learner=push)
        gated = collect_episode(env, ex, seed=3, beta=0.0, learner=push, takeover_drift_m=0.05)
    finally:
        env.close()
    assert free["takeover_steps"] == 0 and free["learner_steps"] == free["steps"]
    assert 0 < gated["learner_steps"] < 0.2 * gated["steps"] and gated["takeover_steps"] > 0
    assert gated["learner_steps"] + gated["takeover_steps"] == gated["steps"]


def test_a_settings_file_missing_a_key_is_refused(tmp_path):
    f = tmp_path / "dagger.yml"
    f.write_text("EvaHandrail-v0: {demo_episodes: 2}\n")
    with pytest.raises(ConfigError, match=r"dagger.yml EvaHandrail-v0: missing setting\(s\) \['demo_action_noise'"):
        resolve("EvaHandrail-v0", path=f)


def test_iteration_zero_can_read_a_dataset(tmp_path, monkeypatch):
    """``demos``: iteration 0 clones a Minari dataset instead of collecting; a missing one is refused
    before anything is built."""
    from baselines.expert.demos import collect

    monkeypatch.setenv("MINARI_DATASETS_PATH", str(tmp_path / "ds"))
    with pytest.raises(ConfigError, match="no such local Minari dataset"):
        train_dagger("EvaHandrail-v0", tmp_path / "none", overrides={"demos": "eva/nope-v0"}, progress=False)
    assert not (tmp_path / "none").exists()
    ds, _ = collect("EvaHandrail-v0", 1, "eva/tiny-v0", seed=5, quiet=True)
    out = train_dagger("EvaHandrail-v0", tmp_path / "run", progress=False,
                       overrides={"demos": "eva/tiny-v0", "iterations": 0, "bc_epochs": 2, "eval_episodes": 0,
                                  "bc_lr_schedule": "cosine"})
    rows = json.loads((out / "dagger.json").read_text())
    assert rows[0]["datasets"] == ["eva/tiny-v0"] and rows[0]["labels"] == ds.total_steps and rows[0]["episodes"] == 0
    assert len(np.load(out / "labels.npz")["labels"]) == 0  # the dataset's rows stay in the dataset
    two = train_dagger("EvaHandrail-v0", tmp_path / "run2", progress=False,
                       overrides={"demos": ["eva/tiny-v0", "eva/tiny-v0"], "iterations": 0, "bc_epochs": 1,
                                  "eval_episodes": 0})
    assert json.loads((two / "dagger.json").read_text())[0]["labels"] == 2 * ds.total_steps
    with pytest.raises(ConfigError, match="demos: expected a Minari dataset id, a list of them, or null"):
        resolve("EvaHandrail-v0", {"demos": []})


def test_the_expert_plans_the_scenario_the_env_was_given(tmp_path):
    """A ``scenario=`` in the env's arguments is the task the expert plans and labels, not the id's
    built-in one: a goal moved 5 cm back along the rail is where the expert's episode ends."""
    from baselines.expert.demos import make_env
    from eva_gym.scenario import load_scenario

    sc = load_scenario("along_rail").to_dict()
    sc["name"] = "along_rail_shorter"
    sc["goal"]["position"][0] -= 0.05
    f = tmp_path / "shorter.yaml"
    f.write_text(yaml.safe_dump(sc, sort_keys=False))
    env = make_env("EvaHandrail-v0", scenario=str(f))
    try:
        rec = collect_episode(env, EpisodeExpert("EvaHandrail-v0", env), seed=3, beta=1.0)
        torso = env.unwrapped.data.xpos[env.unwrapped.torso_body_id].copy()
    finally:
        env.close()
    assert rec["success"] and rec["final_position_error_m"] <= 0.03  # measured against the moved goal
    assert np.linalg.norm(torso[:2] - np.asarray(sc["goal"]["position"][:2])) < 0.06


def test_a_task_the_planner_cannot_solve_is_refused_before_any_episode(tmp_path):
    from eva_gym.scenario import load_scenario

    sc = load_scenario("along_rail").to_dict()
    sc["name"] = "rails_under_the_torso"
    for rail, y in zip(sc["handrails"], (0.2, -0.2)):
        rail["start"][1] = rail["end"][1] = y
    sc["start"]["position"] = [0.0, 0.0, 0.5]  # given: kept, below the floor over those rails (an omitted one is raised)
    f = tmp_path / "under.yaml"
    f.write_text(yaml.safe_dump(sc, sort_keys=False))
    with pytest.raises(ConfigError, match="planner cannot solve the task 'rails_under_the_torso'.*start.position"):
        train_dagger("EvaHandrail-v0", tmp_path / "run", progress=False, overrides={"env_kwargs": {"scenario": str(f)}})
    assert not (tmp_path / "run").exists()


def test_behaviour_cloning_learns_to_crawl_within_a_ci_budget(tmp_path):
    # Issue 22's CI-sized learning test on a crawl: 80 DART demonstrations made in the run (two Ray
    # workers), cloned for 40 epochs (the bc preset otherwise: ~2 min on 2 cores), reach the goal
    # of EvaHandrail-v0 (3 cm, 0.05 rad, at rest) from kicked starts the demonstrations never saw.
    # Measured with these settings: 7/8 (seed 0) and 5/8 (seed 1); with 80 epochs 8, 5 and 4 of 8
    # on seeds 0-2 (results/rl/bc_scaling/). A broken clone, or the 40 demonstrations of
    # results/rl/bc_release/, gives 0-1 of 8.
    # (batch 256 at rate 1e-3, the settings measured for it; the preset's entry has batch 1024 for 160)
    out = train_dagger("EvaHandrail-v0", tmp_path / "bc", seed=0, progress=False, preset="bc", workers=2,
                       overrides={"demo_episodes": 80, "bc_epochs": 40, "eval_episodes": 8, "bc_batch_size": 256,
                                  "bc_learning_rate": 1e-3})
    rows = json.loads((out / "dagger.json").read_text())
    assert rows[0]["episodes"] == 80 and rows[0]["labels"] > 30_000
    ev = json.loads((out / "evaluations.json").read_text())[-1]
    assert ev["success_rate"] >= 2 / 8, ev
    assert ev["final_position_error_m"] <= 0.05, ev


@pytest.fixture(scope="module")
def tiny_clone(tmp_path_factory):
    """A finished train.dagger run: one expert demonstration, cloned for 2 epochs (no evaluation)."""
    return train_dagger("EvaHandrail-v0", tmp_path_factory.mktemp("clone") / "bc", seed=0, progress=False, preset="bc",
                        overrides={"demo_episodes": 1, "bc_epochs": 2, "eval_episodes": 0})


def test_ppo_starts_from_a_clone_and_keeps_its_labels_as_the_demonstration_term(tmp_path, tiny_clone):
    # `python -m train --init RUN`: the clone's weights and observation statistics, no cloning of
    # its own, the clone's labels interleaved after every PPO update at demos.yml's fine-tuning rate.
    from train.run import RunSpec, init_source, load_run, train

    clone, clone_norm, _ = load_run(tiny_clone)
    z = np.load(tiny_clone / "labels.npz")
    obs = z["observations"][::25].astype(np.float64)

    def actions(model, norm):
        return model.predict(norm.normalize_obs(obs), deterministic=True)[0]

    spec = RunSpec("ppo", "EvaHandrail-v0", 64, seed=3, out=tmp_path / "ft", init=str(tiny_clone), eval_episodes=1,
                   eval_freq=10_000, progress_bar=False, overrides={"n_steps": 32, "batch_size": 32, "n_epochs": 1})
    src = init_source(spec)
    demos = src.transitions()
    assert len(demos) == len(z["labels"]) and np.array_equal(demos.actions, z["labels"])
    out = train(spec)
    cfg = yaml.safe_load((out / "config.yml").read_text())
    assert cfg["init"] == str(tiny_clone) and cfg["demos"] is None
    hp = cfg["hyperparams"]
    assert hp["policy_kwargs"] == yaml.safe_load((tiny_clone / "config.yml").read_text())["hyperparams"]["policy_kwargs"]
    assert not any(k in hp for k in ("bc_epochs", "bc_episodes", "bc_lr_schedule", "bc_release_weight"))
    assert hp["learning_rate"] == pytest.approx(3e-5) and hp["bc_interleave_batches"] == 10
    assert not (out / "bc_losses.json").exists()  # nothing was cloned here
    tuned, tuned_norm, _ = load_run(out)
    # the frozen statistics are the clone's, and 2 updates at 3e-5 (plus the interleaved labels)
    # leave the clone's actions nearly where they were; a fresh policy's are far from them
    assert np.array_equal(tuned_norm.obs_rms.mean, clone_norm.obs_rms.mean)
    a0, a1 = actions(clone, clone_norm), actions(tuned, tuned_norm)
    import gymnasium as gym
    from stable_baselines3 import PPO

    fresh = PPO("MlpPolicy", gym.make("EvaHandrail-v0"), seed=3, policy_kwargs=tuned.policy_kwargs, device="cpu")
    assert np.abs(a1 - a0).max() < 0.05
    assert np.abs(actions(fresh, tuned_norm) - a0).mean() > 5 * np.abs(a1 - a0).mean()


@pytest.mark.parametrize("change,match", [
    ({"algo": "sac"}, "--init: PPO only"),
    ({"demos": "eva/handrail-dart40-v0"}, "give one"),
    ({"env_id": "EvaMultiHandrail-v0"}, "cloned on EvaHandrail-v0, not on --env EvaMultiHandrail-v0"),
    ({"overrides": {"bc_epochs": 5}}, "bc_epochs do not apply"),
    ({"overrides": {"policy_kwargs": "dict(net_arch=[8])"}}, "policy_kwargs must be the clone's"),
    ({"overrides": {"normalize": False}}, "normalize must be true"),
    ({"init": "tests"}, "not a finished `python -m train.dagger` run folder"),
])
def test_a_bad_init_is_refused_before_anything_is_built(tmp_path, tiny_clone, change, match):
    from train.run import RunSpec, train

    spec = RunSpec("ppo", "EvaHandrail-v0", 64, out=tmp_path / "r", init=str(tiny_clone), progress_bar=False)
    for k, v in change.items():
        setattr(spec, k, v)
    with pytest.raises(ConfigError, match=match):
        train(spec)
    assert not (tmp_path / "r").exists()
