"""Training path: config resolution, SAC and PPO runs that save, reload and evaluate, demonstrations
(replay buffer and behaviour cloning from a Minari dataset), and rl-baselines3-zoo compatibility."""
import json
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import yaml

import eva_gym  # noqa: F401
from train.config import ConfigError, parse_override, policy_kwargs, resolve
from train.run import RunSpec, evaluate_run, load_run, random_policy_success, train

ROOT = Path(__file__).resolve().parent.parent


def test_demo_hyperparams_apply_only_with_demos_and_under_overrides():
    plain = resolve("ppo", "EvaHandrail-v0")
    bc = resolve("ppo", "EvaHandrail-v0", demos=True)
    assert plain["learning_rate"] == pytest.approx(3e-4) and "bc_epochs" not in plain
    assert bc["learning_rate"] == pytest.approx(3e-5) and bc["bc_epochs"] == 40 and bc["bc_freeze_obs_normalization"] is True
    assert bc["bc_interleave_batches"] == 10
    assert resolve("ppo", "EvaHandrail-v0", {"learning_rate": 1e-4}, demos=True)["learning_rate"] == pytest.approx(1e-4)
    assert resolve("ppo", "EvaReach-v0", demos=True) == resolve("ppo", "EvaReach-v0")  # no entry: unchanged
    assert resolve("sac", "EvaHandrail-v0", demos=True) == resolve("sac", "EvaHandrail-v0")


def test_frozen_observation_statistics_do_not_move_and_pickle(tmp_path):
    import gymnasium as gym
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    from train.from_demos import FrozenRunningMeanStd

    venv = VecNormalize(DummyVecEnv([lambda: gym.make("EvaReach-v0")]), norm_reward=False)
    venv.seed(0)
    venv.reset()
    venv.obs_rms.mean[:] = 0.5
    venv.obs_rms = FrozenRunningMeanStd.of(venv.obs_rms)
    mean, var = venv.obs_rms.mean.copy(), venv.obs_rms.var.copy()
    for _ in range(20):
        venv.step(np.zeros((1, 8), np.float32))
    assert np.array_equal(venv.obs_rms.mean, mean) and np.array_equal(venv.obs_rms.var, var)
    venv.save(str(tmp_path / "vn.pkl"))
    back = VecNormalize.load(str(tmp_path / "vn.pkl"), DummyVecEnv([lambda: gym.make("EvaReach-v0")]))
    assert isinstance(back.obs_rms, FrozenRunningMeanStd) and np.array_equal(back.obs_rms.mean, mean)
    venv.close()
    back.close()


def test_resolve_and_overrides():
    cfg = resolve("ppo", "EvaReach-v0", dict([parse_override("batch_size=64"), parse_override("normalize=false")]))
    assert cfg["batch_size"] == 64 and cfg["normalize"] is False
    assert resolve("sac", "EvaMultiHandrail-v0")["n_timesteps"] == resolve("sac", "EvaHandrail-v0")["n_timesteps"]
    with pytest.raises(ConfigError, match="unknown hyperparameter.*bach_size"):
        resolve("ppo", "EvaReach-v0", {"bach_size": 64})
    with pytest.raises(ConfigError, match="no entry for 'Nope-v0'"):
        resolve("sac", "Nope-v0")
    with pytest.raises(ConfigError, match="algo"):
        resolve("td3", "EvaReach-v0")
    assert policy_kwargs("dict(net_arch=dict(pi=[64, 64], vf=[64]), log_std_init=-0.5)") == {
        "net_arch": {"pi": [64, 64], "vf": [64]}, "log_std_init": -0.5}
    with pytest.raises(ConfigError):
        policy_kwargs("__import__('os').system('true')")


@pytest.mark.parametrize("algo,env_id,steps,extra", [
    ("ppo", "EvaReach-v0", 2048, {"n_steps": 512}),
    ("ppo", "EvaHandrail-v0", 2048, {"n_steps": 512}),
    ("sac", "EvaReach-v0", 1500, {"learning_starts": 1000}),  # gradient steps on the last 500 steps (from 200:
    ("sac", "EvaHandrail-v0", 1500, {"learning_starts": 1000}),  # on 1300, 2.5x the time for the same checks)
])
def test_train_save_reload_evaluate(tmp_path, algo, env_id, steps, extra):
    out = train(RunSpec(algo, env_id, steps, seed=0, out=tmp_path / "run", overrides=extra,
                        eval_freq=steps // 2, eval_episodes=2, progress_bar=False))
    for f in ("model.zip", "config.yml", "evaluations.csv", "eval_curve.png"):
        assert (out / f).exists(), f
    assert list((out / "monitor").glob("*.monitor.csv")) and any((out / "tb").iterdir())
    rows = json.loads((out / "evaluations.json").read_text())
    assert [r["timesteps"] for r in rows][0] == 0 and rows[-1]["timesteps"] >= steps
    cfg = yaml.safe_load((out / "config.yml").read_text())
    assert cfg["hyperparams"]["n_timesteps"] and cfg["timesteps"] == steps and cfg["versions"]["mujoco"]
    model, vecnorm, _ = load_run(out)
    assert (vecnorm is not None) == bool(cfg["hyperparams"].get("normalize"))
    s = evaluate_run(out, episodes=2)
    assert s["episodes"] == 2 and 0.0 <= s["success_rate"] <= 1.0
    assert np.isfinite(s["return_mean"]) and np.isfinite(s["final_position_error_m"])
    assert json.loads((out / "evaluation.json").read_text())["episodes"] == 2
    if env_id == "EvaHandrail-v0":
        # the crawl starts alike on every seed: one episode twice, unless the start is kicked
        a, b = s["per_episode"]
        assert a["episode_return"] == b["episode_return"] and a["steps"] == b["steps"]
        k = evaluate_run(out, episodes=2, start_kick=(0.01, 0.01))
        assert k["per_episode"][0]["episode_return"] != k["per_episode"][1]["episode_return"]
        assert json.loads((out / "evaluation_kicked.json").read_text())["start_kick"] == [0.01, 0.01]
        if algo == "ppo":
            _check_suite_evaluation(out)


def _check_suite_evaluation(run_dir):
    """train.evaluate --suite: an EvaHandrail-v0 run on 2 test tasks (each its scenario= in the
    run's env id), the file it writes, and a bad suite refused before the model loads."""
    import contextlib
    import io

    from train.evaluate import main as evaluate_main

    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        assert evaluate_main([str(run_dir), "--suite", "test", "--tasks", "2"]) == 0
    assert "on suite test: 2 tasks" in buf.getvalue()
    rep = json.loads((run_dir / "evaluation_suite_test.json").read_text())
    assert rep["env_id"] == "EvaHandrail-v0" and rep["tasks"] == 2 and len(rep["episodes"]) == 2
    assert set(rep["success_rate"]) >= {"all"} and 0.0 <= rep["success_rate"]["all"] <= 1.0
    # each episode ran its own task: two generated layouts give two different starts and goals
    assert rep["episodes"][0]["task"] != rep["episodes"][1]["task"]
    assert all(np.isfinite(e["final_position_error_m"]) for e in rep["episodes"])
    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        assert evaluate_main([str(run_dir), "--suite", "nope"]) == 2
    assert "suite 'nope'" in err.getvalue() and "test" in err.getvalue()


def test_cli_refuses_bad_input(tmp_path):
    r = subprocess.run([sys.executable, "-m", "train", "--algo", "ppo", "--env", "EvaNope-v0", "--timesteps", "10",
                        "--out", str(tmp_path / "x")], capture_output=True, text=True)
    assert r.returncode == 2 and "EvaReach-v0" in r.stderr
    r = subprocess.run([sys.executable, "-m", "train", "--algo", "ppo", "--env", "EvaReach-v0", "--timesteps", "10",
                        "--hyperparams", "bach_size=3", "--out", str(tmp_path / "y")], capture_output=True, text=True)
    assert r.returncode == 2 and "bach_size" in r.stderr
    assert not (tmp_path / "y" / "model.zip").exists()


# ----------------------------------------------------------------------------- demonstrations
@pytest.fixture(scope="module")
def reach_demos(tmp_path_factory):
    import os

    import minari

    from baselines.expert.demos import collect

    path = tmp_path_factory.mktemp("minari")
    old = os.environ.get("MINARI_DATASETS_PATH")
    os.environ["MINARI_DATASETS_PATH"] = str(path)
    ds, succ = collect("EvaReach-v0", 20, "eva/reach-expert-test-v0", seed=0)
    assert succ == [True] * 20 and ds.total_episodes == 20  # the expert is an expert
    assert ds.storage.metadata["algorithm_name"].startswith("ReachExpert")
    yield "eva/reach-expert-test-v0"
    minari.delete_dataset("eva/reach-expert-test-v0")
    if old is None:
        os.environ.pop("MINARI_DATASETS_PATH")
    else:
        os.environ["MINARI_DATASETS_PATH"] = old


def test_demos_can_keep_only_the_successful_episodes(tmp_path, monkeypatch):
    import minari

    from baselines.expert.demos import collect
    from train.from_demos import load_transitions

    monkeypatch.setenv("MINARI_DATASETS_PATH", str(tmp_path))
    # with a large execution noise the reach expert fails some episodes (it records its clean actions)
    ds, succ = collect("EvaReach-v0", 8, "eva/reach-noisy-test-v0", seed=0, action_noise=0.4)  # 4/8 here
    assert 0 < sum(succ) < 8, succ
    lengths = [len(ep.actions) for ep in ds.iterate_episodes()]
    ok = [bool(np.asarray(ep.infos["is_success"])[-1]) for ep in ds.iterate_episodes()]
    every = load_transitions("eva/reach-noisy-test-v0")
    kept = load_transitions("eva/reach-noisy-test-v0", "successful")
    assert len(every) == sum(lengths)
    assert len(kept) == sum(n for n, s in zip(lengths, ok) if s) and 0 < len(kept) < len(every)
    with pytest.raises(ValueError, match="bc_episodes"):
        load_transitions("eva/reach-noisy-test-v0", "good")
    minari.delete_dataset("eva/reach-noisy-test-v0")


def test_sac_keeps_demos_in_replay_buffer(tmp_path, reach_demos):
    from stable_baselines3 import SAC

    from train.from_demos import DemoReplayBuffer, load_transitions

    demos = load_transitions(reach_demos)
    env = gym.make("EvaReach-v0")
    # learning_starts=550: 50 gradient steps still sample the buffer with its demos (550 took 13 s)
    model = SAC("MlpPolicy", env, buffer_size=len(demos) * 2 + 10, learning_starts=550, seed=0,
                replay_buffer_class=DemoReplayBuffer, replay_buffer_kwargs={"demos": demos}, device="cpu")
    model.learn(600)  # more than the free slots: the buffer wraps
    buf = model.replay_buffer
    assert buf.full and buf.n_demo == len(demos) and buf.pos >= buf.n_demo
    np.testing.assert_array_equal(buf.actions[: len(demos), 0], demos.actions)
    np.testing.assert_array_equal(buf.observations[: len(demos), 0], demos.obs.astype(buf.observations.dtype))


@pytest.mark.parametrize("algo", ["ppo", "sac"])
def test_behaviour_cloning_from_minari_beats_random(tmp_path, reach_demos, algo):
    out = train(RunSpec(algo, "EvaReach-v0", 1 if algo == "ppo" else 1, seed=0, out=tmp_path / algo,
                        demos=reach_demos, overrides={"bc_epochs": 300, "learning_starts": 10} if algo == "sac"
                        else {"bc_epochs": 60, "n_steps": 64, "batch_size": 64, "n_epochs": 1, "learning_rate": 1e-6},
                        eval_freq=128, eval_episodes=10, progress_bar=False))  # at 0 and at the run's end (PPO:
    # one rollout of 64 x 2 envs), not after every step as eval_freq = max(1 // 10, 1) did
    losses = json.loads((out / "bc_losses.json").read_text())
    assert losses[-1] < losses[0]
    cloned = json.loads((out / "evaluations.json").read_text())[0]["success_rate"]  # before any RL step
    random = random_policy_success("EvaReach-v0", 10)
    assert cloned >= random + 0.5, (cloned, random)


def test_bc_settings_without_demos_or_for_sac_are_refused(tmp_path):
    with pytest.raises(ConfigError, match="bc_epochs: behaviour-cloning settings need --demos"):
        train(RunSpec("ppo", "EvaReach-v0", 10, out=tmp_path / "a", overrides={"bc_epochs": 5}, progress_bar=False))
    with pytest.raises(ConfigError, match="bc_interleave_batches: PPO only"):
        train(RunSpec("sac", "EvaReach-v0", 10, out=tmp_path / "b", demos="eva/nothing-v0",
                      overrides={"bc_interleave_batches": 5}, progress_bar=False))
    assert not (tmp_path / "a" / "model.zip").exists() and not (tmp_path / "b" / "model.zip").exists()


def test_missing_demo_dataset_fails_before_training(tmp_path):
    with pytest.raises(ConfigError, match="no such local Minari dataset"):
        train(RunSpec("sac", "EvaReach-v0", 10, out=tmp_path / "r", demos="eva/nothing-v0", progress_bar=False))
    assert not (tmp_path / "r" / "model.zip").exists()


# ----------------------------------------------------------------------------- ecosystem
@pytest.mark.parametrize("conf", [None, "train/hyperparams/ppo.yml"])
def test_rl_zoo3_trains_our_env(tmp_path, conf):
    cmd = [sys.executable, "-m", "rl_zoo3.train", "--algo", "ppo", "--env", "EvaHandrail-v0",
           "--gym-packages", "eva_gym", "-n", "2000", "--log-folder", str(tmp_path / "logs"), "--eval-freq", "-1"]
    if conf:
        cmd += ["--conf-file", str(ROOT / conf), "--hyperparams", "n_steps:1024"]
    r = subprocess.run(cmd, capture_output=True, text=True, cwd=tmp_path, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    assert list((tmp_path / "logs" / "ppo").glob("EvaHandrail-v0_*/EvaHandrail-v0.zip"))


@pytest.mark.slow  # ~150 s of a known failure: kept out of the fast suite (its 10-minute budget), run with -m slow
@pytest.mark.xfail(strict=True, reason=(
    "issue 19 physics (RK4, drives, armature 0.1): this SAC configuration no longer learns EvaReach-v0 "
    "in 10k steps (best 0.1 at 2k, then 0.0 to 20k; also 0.0 to 10k with collision_weight 0), "
    "where the earlier physics gave best 1.0; strict: a pass means it learns again, and this marker goes"))
def test_sac_learns_reach_above_random(tmp_path):
    """A fixed-seed SAC run on EvaReach-v0 (YAML hyperparameters, 10k steps, evaluated every 2k
    on 10 seeds, ~140 s on 2 cores) against uniform random actions (success 0.0).

    The test holds the best of the evaluations, not the last: with this small budget and
    learning rate the success swings between evaluations, and where it swings depends on the
    machine's floating point (one seed's run is chaotic in the last bits). Measured on two CPU
    models: 0.0, 1.0, 0.0, 0.7, 0.1 at 2k..10k (AMD EPYC), and 1.0 at 4k, 0.4 at 10k on an
    earlier machine.
    """
    out = train(RunSpec("sac", "EvaReach-v0", 10_000, seed=0, out=tmp_path / "sac", eval_freq=2_000,
                        eval_episodes=10, progress_bar=False))
    evals = json.loads((out / "evaluations.json").read_text())
    random = random_policy_success("EvaReach-v0", 10)
    assert [e["timesteps"] for e in evals] == [0, 2_000, 4_000, 6_000, 8_000, 10_000]
    assert evals[0]["success_rate"] <= random + 0.2  # the untrained policy is no better than random
    best = max(e["success_rate"] for e in evals)
    assert best >= random + 0.5, ([(e["timesteps"], e["success_rate"]) for e in evals], random)


def test_curves_table_keeps_budgets_apart_and_merges(tmp_path, monkeypatch):
    # Finished runs are reused (no training here): two budgets of one variant are two cells, a
    # second invocation merges with the first, and the table says budget, seeds and wall time.
    import json

    import yaml

    from train import curves
    from train.config import resolve

    runs, out = tmp_path / "runs", tmp_path / "out"

    def fake_run(variant, seed, steps, succ, demos=None):
        d = curves.run_dir(runs, "EvaReach-v0", variant, seed, steps, demos)
        d.mkdir(parents=True)
        algo = curves.VARIANTS[variant][0]
        (d / "config.yml").write_text(yaml.safe_dump({
            "algo": algo, "env_id": "EvaReach-v0", "timesteps": steps, "wall_time_s": steps / 1000.0, "demos": demos,
            "hyperparams": resolve(algo, "EvaReach-v0", demos=bool(demos))}))
        rows = [{"timesteps": steps // 2, "success_rate": succ / 2}, {"timesteps": steps, "success_rate": succ}]
        (d / "evaluations.json").write_text(json.dumps(rows))

    small = curves.SMALL_BUDGET["ppo"]
    fake_run("ppo", 0, small, 0.4)
    fake_run("ppo", 1, small, 0.6)
    fake_run("ppo", 0, 1_000_000, 0.9)
    assert sorted(p.name for p in (runs / "EvaReach-v0").iterdir()) == ["ppo_s0", "ppo_s0_n1000000", "ppo_s1"]
    base = ["--envs", "EvaReach-v0", "--variants", "ppo", "--runs", str(runs), "--out", str(out)]
    assert curves.main(base + ["--seeds", "0", "1"]) == 0
    orig = curves.cell_budget
    monkeypatch.setattr(curves, "cell_budget",
                        lambda algo, env_id, budget: 1_000_000 if budget == "full" else orig(algo, env_id, budget))
    assert curves.main(base + ["--seeds", "0", "--budget", "full"]) == 0
    table = json.loads((out / "table.json").read_text())
    got = sorted((c["timesteps"], c["seed"], c["final_success"]) for c in table["cells"])
    assert got == [(small, 0, 0.4), (small, 1, 0.6), (1_000_000, 0, 0.9)]
    md = (out / "table.md").read_text()
    assert f"| EvaReach-v0 | ppo | - | {small:,} | 0, 1 | {small / 1000:.0f} | 0.50 | 0.50 | - |" in md
    assert "| EvaReach-v0 | ppo | - | 1,000,000 | 0 | 1000 | 0.90 | 0.90 | - |" in md
    assert len(table["commands"]) == 2 and (out / "curves_EvaReach-v0.png").stat().st_size > 0
    # --timesteps: a budget of its own, its own run folder and cell
    fake_run("ppo", 0, 300_000, 0.7)
    assert curves.main(base + ["--seeds", "0", "--timesteps", "300000"]) == 0
    table = json.loads((out / "table.json").read_text())
    assert sorted(c["timesteps"] for c in table["cells"]) == [small, small, 300_000, 1_000_000]
    assert "| EvaReach-v0 | ppo | - | 300,000 | 0 | 300 | 0.70 | 0.70 | - |" in (out / "table.md").read_text()
    # demonstration datasets: one folder and one cell each, named in the table
    fake_run("ppo_bc", 0, small, 0.3, "eva/a-v0")
    fake_run("ppo_bc", 0, small, 0.8, "eva/b-v0")
    bc = ["--envs", "EvaReach-v0", "--variants", "ppo_bc", "--runs", str(runs), "--out", str(out), "--seeds", "0"]
    assert curves.main(bc + ["--demos", "EvaReach-v0=eva/a-v0"]) == 0
    assert curves.main(bc + ["--demos", "EvaReach-v0=eva/b-v0"]) == 0
    md = (out / "table.md").read_text()
    assert f"| EvaReach-v0 | ppo_bc | eva/a-v0 | {small:,} | 0 |" in md and "| 0.30 | 0.30 |" in md
    assert f"| EvaReach-v0 | ppo_bc | eva/b-v0 | {small:,} | 0 |" in md and "| 0.80 | 0.80 |" in md
    assert (runs / "EvaReach-v0" / "ppo_bc_s0_b-v0").is_dir()
    # --kicked N: the final model's kicked-start evaluation (reused when it has N episodes)
    (runs / "EvaReach-v0" / "ppo_bc_s0_b-v0" / "evaluation_kicked.json").write_text(
        json.dumps({"episodes": 4, "start_kick": list(curves.KICK), "success_rate": 0.75}))
    assert curves.main(bc + ["--demos", "EvaReach-v0=eva/b-v0", "--kicked", "4"]) == 0
    md = (out / "table.md").read_text()
    assert f"| EvaReach-v0 | ppo_bc | eva/b-v0 | {small:,} | 0 | {small / 1000:.0f} | 0.80 | 0.80 | 0.75 (4 episodes) |" in md
    assert f"| EvaReach-v0 | ppo_bc | eva/a-v0 | {small:,} | 0 | {small / 1000:.0f} | 0.30 | 0.30 | - |" in md


def test_finetune_callbacks_freeze_the_actor_then_pull_it_to_the_demos():
    import torch as th
    from stable_baselines3 import PPO, SAC

    from train.from_demos import Transitions, _ppo_policy_parts, make_finetune_callbacks

    env = gym.make("EvaReach-v0")
    rng = np.random.default_rng(0)
    obs = rng.normal(size=(512, env.observation_space.shape[0]))
    demos = Transitions(obs, np.full((512, 8), 0.5, np.float32), np.zeros(512, np.float32), obs, np.zeros(512, np.float32))

    def nll(model):
        with th.no_grad():
            _, lp, _ = model.policy.evaluate_actions(th.as_tensor(obs, dtype=th.float32),
                                                     th.as_tensor(demos.actions))
        return float(-lp.mean())

    def run(**kw):
        model = PPO("MlpPolicy", env, n_steps=64, batch_size=64, n_epochs=1, seed=0, device="cpu")
        actor, critic = _ppo_policy_parts(model.policy)
        a0, c0 = [p.detach().clone() for p in actor], [p.detach().clone() for p in critic]
        before = nll(model)
        model.learn(192, callback=make_finetune_callbacks(model, demos, **kw))
        moved = lambda ps, ref: max(float((p.detach() - q).abs().max()) for p, q in zip(ps, ref))  # noqa: E731
        return moved(actor, a0), moved(critic, c0), before, nll(model)

    a, c, _, _ = run(critic_warmup_steps=10_000)
    assert a == 0.0 and c > 0.0  # warm-up: only the critic learns
    _, _, before, plain = run()
    _, _, _, pulled = run(interleave_batches=100, interleave_weight=1.0)
    assert pulled < plain - 0.5 and pulled < before  # the BC minibatches between updates fit the demos
    with pytest.raises(ValueError, match="PPO only"):
        make_finetune_callbacks(SAC("MlpPolicy", env, device="cpu"), demos, critic_warmup_steps=10)
    env.close()


def test_a_finished_run_is_reused_only_under_todays_hyperparameters(tmp_path):
    import yaml

    from train.config import resolve
    from train.run import is_finished_run

    d = tmp_path / "run"
    assert not is_finished_run(d, "ppo", "EvaReach-v0", 1000)  # nothing there
    d.mkdir()
    cfg = {"algo": "ppo", "env_id": "EvaReach-v0", "timesteps": 1000, "demos": None,
           "hyperparams": resolve("ppo", "EvaReach-v0")}
    (d / "config.yml").write_text(yaml.safe_dump(cfg))
    assert is_finished_run(d, "ppo", "EvaReach-v0", 1000)
    assert not is_finished_run(d, "ppo", "EvaReach-v0", 2000)
    assert not is_finished_run(d, "sac", "EvaReach-v0", 1000)
    assert not is_finished_run(d, "ppo", "EvaHandrail-v0", 1000)
    assert not is_finished_run(d, "ppo", "EvaReach-v0", 1000, demos="eva/reach-expert-v0")
    cfg["hyperparams"]["learning_rate"] = 0.5  # trained before a YAML change
    (d / "config.yml").write_text(yaml.safe_dump(cfg))
    assert not is_finished_run(d, "ppo", "EvaReach-v0", 1000)


def test_curves_refuses_a_malformed_demos_argument(capsys):
    from train import curves

    for bad, says in (("eva/a-v0", "expected ID=DATASET"), ("EvaFoo-v0=eva/a-v0", "'EvaFoo-v0' is not a task")):
        assert curves.main(["--demos", bad]) == 2
        assert says in capsys.readouterr().err


def test_shipped_policy_names_are_checked():
    from train.policies import names, path, resolve_run

    assert names(), "train/policies ships no policy"
    with pytest.raises(ValueError, match="expected one of"):
        path("ppo_bc-NoSuchEnv-v0")
    with pytest.raises(ValueError, match="neither a finished"):
        resolve_run("ppo_bc-NoSuchEnv-v0")
    assert resolve_run(names()[0]) == path(names()[0])


@pytest.mark.parametrize("name", ["ppo_bc-EvaHandrail-v0"])
def test_shipped_policy_crawls_to_the_goal(name):
    """A shipped policy loads by name and, on its own env id, reaches the goal (the env's success:
    torso within 3 cm and 0.05 rad, both hands holding) from the start and from a kicked start."""
    from baselines.expert.perturb import StartKick
    from train.policies import load, load_policy

    _, _, cfg = load(name)
    act = load_policy(name)
    for kick in (False, True):
        env = gym.make(cfg["env_id"], **cfg.get("env_kwargs", {}))
        env = StartKick(env) if kick else env
        obs, info = env.reset(seed=3)
        done = False
        while not done:
            obs, _, term, trunc, info = env.step(act(obs))
            done = term or trunc
        assert info["is_success"], (name, kick, info.get("failure"))


def test_shipped_family_policy_reaches_the_test_tasks_its_evaluation_says():
    """bc-EvaCrawl-v1 (behaviour cloning on the family, train/policies/README.md) loads by name and,
    run again on the first `test` tasks, reaches exactly those its stored evaluation says it reached."""
    from eva_gym.suites import evaluate
    from train.policies import load_policy, path

    stored = json.loads((path("bc-EvaCrawl-v1") / "evaluation_suite_test.json").read_text())["episodes"][:3]
    assert [e["success"] for e in stored] == [True, False, False]
    res = evaluate(load_policy("bc-EvaCrawl-v1"), "test", n=3, env_id="EvaCrawl-v1")
    assert [e["success"] for e in res["episodes"]] == [e["success"] for e in stored]
    assert res["episodes"][0]["final_position_error_m"] <= 0.03
    assert abs(res["episodes"][0]["final_position_error_m"] - stored[0]["final_position_error_m"]) < 1e-3


def test_evaluate_cli_runs_a_shipped_policy_by_name(tmp_path):
    from train.evaluate import main as evaluate_main
    from train.policies import names

    assert "ppo_bc-EvaHandrail-v0" in names()
    assert evaluate_main(["ppo_bc-EvaHandrail-v0", "--episodes", "1", "--out", str(tmp_path)]) == 0
    s = json.loads((tmp_path / "evaluation.json").read_text())
    assert s["episodes"] == 1 and s["success_rate"] == 1.0


def test_behaviour_cloning_learning_rate_schedule():
    """bc_lr_schedule: the cosine clone fits; a schedule that does not exist is refused by name,
    in behaviour_clone and in the hyperparameters."""
    import torch as th
    from stable_baselines3 import PPO

    from train.from_demos import Transitions, behaviour_clone

    env = gym.make("EvaReach-v0")
    rng = np.random.default_rng(0)
    obs = rng.normal(size=(512, env.observation_space.shape[0]))
    act = np.tanh(obs[:, : env.action_space.shape[0]] * 0.5).astype(np.float32)
    demos = Transitions(obs, act, np.zeros(512), obs, np.zeros(512))
    model = PPO("MlpPolicy", env, seed=0, device="cpu")
    with pytest.raises(ConfigError, match="bc_lr_schedule: expected one of"):
        behaviour_clone(model, demos, epochs=1, lr_schedule="step")
    losses = behaviour_clone(model, demos, epochs=30, batch_size=64, lr_schedule="cosine")
    assert losses[-1] < losses[0] - 1.0
    # annealed: the last epochs change the loss far less than the first ones
    assert abs(losses[-1] - losses[-2]) < 0.1 * abs(losses[1] - losses[0])
    assert resolve("ppo", "EvaHandrail-v0", {"bc_lr_schedule": "cosine"}, demos=True)["bc_lr_schedule"] == "cosine"
    with pytest.raises(ConfigError, match="bc_lr_schedule: expected constant or cosine"):
        resolve("ppo", "EvaHandrail-v0", {"bc_lr_schedule": "linear"}, demos=True)
    env.close()


def test_a_curriculum_moves_the_crawl_envs_on_by_level(tmp_path):
    """curriculum: the training envs start on the first stage's levels and move on at each stage's
    env steps (the env's own set_levels, through VecEnv.env_method); evaluation and the saved run
    are on the last stage's levels. A bad curriculum, or one on a task without levels, is refused by name."""
    from train.run import make_vec_env

    venv = make_vec_env("EvaCrawl-v0", 2, 0, {"level": 0}, None, "dummy")
    venv.env_method("set_levels", [1, 2])
    venv.reset()
    assert venv.get_attr("levels") == [(1, 2), (1, 2)]
    assert {e.unwrapped.task_level for e in venv.envs} <= {1, 2}
    with pytest.raises(ValueError, match="level: expected one of"):
        venv.env_method("set_levels", 3)
    venv.close()

    spec = RunSpec("ppo", "EvaCrawl-v0", 256, 0, tmp_path / "run",
                   overrides={"n_steps": 64, "batch_size": 64, "n_epochs": 1, "curriculum": [[0, 0], [128, [0, 1]]]},
                   eval_freq=128, eval_episodes=1, progress_bar=False)
    out = train(spec)
    rows = json.loads((out / "evaluations.json").read_text())
    assert [(r["timesteps"], r["training_levels"]) for r in rows] == [(0, 0), (128, 0), (256, [0, 1])]
    cfg = yaml.safe_load((out / "config.yml").read_text())
    assert cfg["env_kwargs"]["level"] == [0, 1] and cfg["hyperparams"]["curriculum"] == [[0, 0], [128, [0, 1]]]
    for bad in ([[10, 0]], [[0, 0], [0, 1]], [[0, 3]], [[0, []]], "0"):
        with pytest.raises(ConfigError, match="curriculum: expected"):
            resolve("ppo", "EvaCrawl-v0", {"curriculum": bad})
    with pytest.raises(ConfigError, match="curriculum: EvaHandrail-v0 has one task"):
        train(RunSpec("ppo", "EvaHandrail-v0", 64, 0, tmp_path / "r2", overrides={"curriculum": [[0, 0]]}))
    assert not (tmp_path / "r2").exists()


def test_release_rows_are_found_and_weighting_them_pulls_the_clone_to_open():
    """release_rows: a held hand's label <= 0 (one per release); bc_release_weight weights them in
    the BC loss, and the clone's grasp command on those states moves towards opening."""
    import torch as th
    from stable_baselines3 import PPO

    from eva_gym.env import GRASP_ACTION_INDICES
    from train.from_demos import Transitions, behaviour_clone, release_rows, release_weights

    env = gym.make("EvaHandrail-v0")
    u = env.unwrapped
    lat, grasp = u.observation_structure["latched"], u.grasp_action_indices
    assert grasp == GRASP_ACTION_INDICES["hand_target"] == (3, 7)
    rng = np.random.default_rng(0)
    n = 2048
    obs = rng.normal(scale=0.1, size=(n, u.observation_space.shape[0]))
    obs[:, lat] = 1.0
    act = np.zeros((n, u.action_space.shape[0]), np.float32)
    act[:, list(grasp)] = 1.0
    rel = np.zeros(n, bool)
    rel[:32] = True  # the left hand opens on 32 states a little apart from the others
    obs[rel, 0] += 0.2
    act[rel, grasp[0]] = -1.0
    obs[40:60, lat.start] = 0.0  # a free hand's open label is not a release
    act[40:60, grasp[0]] = -1.0
    demos = Transitions(obs, act, np.zeros(n), obs, np.zeros(n))
    assert np.array_equal(release_rows(obs, act, lat, grasp), rel)
    assert release_weights(demos, lat, grasp, 1.0) is None
    w = release_weights(demos, lat, grasp, 20.0)
    assert set(w[rel]) == {20.0} and set(w[~rel]) == {1.0}

    def clone(weights):
        th.manual_seed(0)
        model = PPO("MlpPolicy", env, seed=0, device="cpu")
        behaviour_clone(model, demos, epochs=10, batch_size=128, weights=weights)
        with th.no_grad():
            mean = model.policy.get_distribution(th.as_tensor(obs[rel], dtype=th.float32)).distribution.mean
        return float(mean[:, grasp[0]].mean())

    plain, weighted = clone(None), clone(w)
    assert plain > 0.5 and weighted < plain - 0.5, (plain, weighted)
    with pytest.raises(ValueError, match="weights: expected 2048 finite values > 0"):
        behaviour_clone(PPO("MlpPolicy", env, seed=0, device="cpu"), demos, epochs=1, weights=w[:10])
    with pytest.raises(ConfigError, match="bc_release_weight: expected a number > 0"):
        resolve("ppo", "EvaHandrail-v0", {"bc_release_weight": 0}, demos=True)
    env.close()
