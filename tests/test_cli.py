"""Every command line refuses a user's mistake in one line naming the argument (exit status 2),
before any solve, rollout or training, leaves nothing behind and changes nothing that exists.

One real subprocess per command (no traceback, one stderr line); the other cases call the
command's ``main(argv)`` in-process with the expensive step replaced by a tripwire, so a case that
would get as far as solving or training fails instead of taking minutes.
"""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from eva_gym import cli

REPO = Path(__file__).resolve().parent.parent


# ----------------------------------------------------------------------------- helpers
def snapshot(root: Path) -> dict:
    """Every path under ``root`` with its content and mtime (folders: mtime only)."""
    out = {}
    for p in sorted(root.rglob("*")):
        st = p.stat()
        out[str(p.relative_to(root))] = (p.read_bytes() if p.is_file() else None, st.st_mtime_ns)
    return out


def refused(capsys, main, prog: str, argv: list[str], *names: str) -> str:
    """``main(argv)`` returns 2 with one stderr line ``prog: error: ...`` naming ``names``."""
    rc = main(argv)
    err = capsys.readouterr().err
    assert rc == 2, (argv, err)
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"{prog}: error: "), (argv, err)
    for n in names:
        assert n in lines[0], (argv, n, lines[0])
    return lines[0]


def refused_subprocess(module: str, args: list[str], cwd: Path, *names: str, env: dict | None = None) -> str:
    r = subprocess.run([sys.executable, "-m", module, *args], capture_output=True, text=True, cwd=cwd, timeout=120,
                       env={**os.environ, "MUJOCO_GL": "egl", **(env or {})})
    assert r.returncode == 2, (args, r.stderr[-2000:])
    assert "Traceback" not in r.stderr, r.stderr[-2000:]
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"python -m {module}: error: "), r.stderr[-2000:]
    for n in names:
        assert n in lines[0], (n, lines[0])
    return lines[0]


def earlier_output(tmp_path: Path, folder: str, name: str, data: bytes) -> Path:
    """An earlier output, ``tmp_path/folder/name``, and a plain file ``tmp_path/afile`` where a
    folder belongs; returns the folder."""
    (tmp_path / folder).mkdir(parents=True)
    (tmp_path / folder / name).write_bytes(data)
    (tmp_path / "afile").write_text("x")
    return tmp_path / folder


def tripwire(*_a, **_k):
    raise AssertionError("a refused command got as far as its real work")


@pytest.fixture
def bad_files(tmp_path) -> dict[str, Path]:
    """Scenario files a user might pass by mistake, and what their refusal must name."""
    d = tmp_path / "bad"
    d.mkdir()
    files = {"empty.yaml": b"", "garbage.yaml": b"name: [\n  ::: {", "binary.yaml": b"\xff\xfe\x00\x81\x00garbage",
             "unknown_key.yaml": b"name: x\nduration: 5\ngrasps_per_hand: 2\nstart: {position: [0, 0]}\n"
                                 b"goal: {position: [0.1, 0]}\ncolour: red\n",
             "nan.yaml": b"name: x\nduration: .nan\ngrasps_per_hand: 2\nstart: {position: [0, 0]}\n"
                         b"goal: {position: [0.1, 0]}\n"}
    for name, data in files.items():
        (d / name).write_bytes(data)
    return {"empty.yaml": "empty.yaml", "garbage.yaml": "not valid YAML", "binary.yaml": "binary.yaml",
            "unknown_key.yaml": "colour", "nan.yaml": "duration"} | {"_dir": d}


# ----------------------------------------------------------------------------- the shared helpers
def test_atomic_dir_replaces_only_when_complete(tmp_path):
    target = tmp_path / "a" / "b" / "run"
    with pytest.raises(RuntimeError):
        with cli.atomic_dir(target) as tmp:
            (tmp / "half.txt").write_text("x")
            raise RuntimeError("interrupted")
    assert not (tmp_path / "a").exists()  # neither the output nor the folders made on the way
    with cli.atomic_dir(target) as tmp:
        (tmp / "model.zip").write_text("old")
    assert (target / "model.zip").read_text() == "old"
    assert target.stat().st_mode & 0o777 != 0o700  # readable like any other folder
    before = snapshot(target.parent)
    with pytest.raises(FileExistsError):
        with cli.atomic_dir(target):
            pass
    for exc in (RuntimeError, KeyboardInterrupt):
        with pytest.raises(exc):
            with cli.atomic_dir(target, overwrite=True) as tmp:
                (tmp / "model.zip").write_text("new")
                raise exc()
    assert snapshot(target.parent) == before  # the old output intact, no temporary left
    with cli.atomic_dir(target, overwrite=True) as tmp:
        (tmp / "model.zip").write_text("new")
    assert (target / "model.zip").read_text() == "new" and sorted(os.listdir(target.parent)) == ["run"]


def test_atomic_dir_with_owned_files_keeps_the_rest_of_the_folder(tmp_path):
    out = tmp_path / "compare"
    (out / "small").mkdir(parents=True)
    (out / "small" / "report.md").write_text("small report")
    (out / "notes.txt").write_text("mine")
    (out / "paths_Old-v0.png").write_text("stale")
    owned = ("report.md", "paths_*.png")
    assert cli.existing_output(out, owned) is not None
    with pytest.raises(cli.UsageError, match="--overwrite"):
        cli.refuse_existing(out, False, owned=owned)
    with cli.atomic_dir(out, overwrite=True, owned=owned) as tmp:
        (tmp / "report.md").write_text("new")
    assert sorted(os.listdir(out)) == ["notes.txt", "report.md", "small"]
    assert (out / "small" / "report.md").read_text() == "small report"


def test_refuse_existing_and_argument_types(tmp_path):
    (tmp_path / "file").write_text("x")
    (tmp_path / "empty").mkdir()
    cli.refuse_existing(tmp_path / "new", False)
    cli.refuse_existing(tmp_path / "empty", False)  # nothing in it to lose
    with pytest.raises(cli.UsageError, match="--out .*file: exists and is not a folder"):
        cli.refuse_existing(tmp_path / "file", True)
    with pytest.raises(cli.UsageError, match="pass --overwrite"):
        cli.refuse_existing(tmp_path, False)
    cli.refuse_existing(tmp_path, True)
    p = cli.ArgumentParser(prog="prog")
    p.add_argument("--n", type=cli.integer(1))
    p.add_argument("--x", type=cli.number(0, lo_open=True))
    assert p.parse_args(["--n", "3", "--x", "0.5"]).n == 3
    for argv, says in ((["--n", "0"], "argument --n: expected an integer >= 1, got '0'"),
                       (["--n", "a"], "argument --n: expected an integer >= 1"),
                       (["--x", "0"], "argument --x: expected a finite number > 0"),
                       (["--x", "inf"], "argument --x"), (["--x", "nan"], "argument --x"), (["--y"], "--y")):
        with pytest.raises(cli.UsageError, match=says):
            p.parse_args(argv)


def test_command_reports_user_errors_in_one_line_and_bugs_with_their_traceback(capsys):
    from eva_gym.scenario import ScenarioError

    @cli.command("prog")
    def main(argv=None):
        raise {"usage": cli.UsageError("--x: bad\nreally"), "scenario": ScenarioError("goal.position: NaN"),
               "bug": KeyError("oops")}[argv[0]]

    assert main(["usage"]) == 2 and capsys.readouterr().err == "prog: error: --x: bad really\n"
    assert main(["scenario"]) == 2 and capsys.readouterr().err == "prog: error: goal.position: NaN\n"
    with pytest.raises(KeyError):
        main(["bug"])


def test_progress_is_quiet_off_a_terminal_and_with_quiet(capsys):
    assert cli.progress(range(3), desc="x").disable  # pytest's stderr is not a TTY: no bar in CI logs
    assert cli.progress(range(3), desc="x", quiet=True).disable

    class Bar:
        n, postfix = 0, ""

        def set_postfix_str(self, s):
            self.postfix = s

        def update(self):
            self.n += 1

    bar = Bar()
    with cli.stage(bar, "one"):
        assert bar.postfix == "one" and bar.n == 0
    assert bar.n == 1
    with cli.stage(None, "no bar"):
        pass


def test_binary_scenario_file_names_the_file(tmp_path):
    from eva_gym.scenario import ScenarioError, load_scenario

    (tmp_path / "bin.yaml").write_bytes(b"\x89PNG\r\n\x1a\n\x00\x00")
    with pytest.raises(ScenarioError, match="bin.yaml.*not a text"):
        load_scenario(tmp_path / "bin.yaml")


# ----------------------------------------------------------------------------- baselines.plan
def test_plan_cli_refuses_bad_input(tmp_path, capsys, monkeypatch, bad_files):
    import baselines.plan as plan

    d = bad_files.pop("_dir")
    refused_subprocess("baselines.plan", [str(d / "binary.yaml"), "--out", str(tmp_path / "p")], tmp_path, "binary.yaml")
    monkeypatch.setattr(plan, "plan_scenario", tripwire)
    existing = earlier_output(tmp_path, "existing", "plan.npz", b"old plan")
    before = snapshot(tmp_path)
    out = ["--out", str(tmp_path / "new")]
    for name, says in bad_files.items():
        refused(capsys, plan.main, plan.PROG, [str(d / name), *out], says)
    for argv, says in ((["nosuch_scenario"], "nosuch_scenario"), ([str(d / "missing.yaml")], "missing.yaml"),
                       ([str(d)], "cannot read"),
                       (["along_rail", "--grasps", "-1"], "--grasps"), (["along_rail", "--grasps", "two"], "--grasps"),
                       (["along_rail", "--max-cpu-time", "-3"], "--max-cpu-time"),
                       (["along_rail", "--max-cpu-time", "0"], "--max-cpu-time"),
                       (["along_rail", "--hessian", "full"], "--hessian"),
                       (["along_rail", "--linear-solver", "pardiso"], "--linear-solver"),
                       (["along_rail", "--bogus"], "--bogus"), ([], "scenario")):
        refused(capsys, plan.main, plan.PROG, [*argv, *out], says)
    refused(capsys, plan.main, plan.PROG, ["along_rail", "--out", str(existing)], "--out", "--overwrite")
    refused(capsys, plan.main, plan.PROG, ["along_rail", "--out", str(tmp_path / "afile"), "--overwrite"], "not a folder")
    assert snapshot(tmp_path) == before


def test_plan_progress_counts_the_planners_builds_and_solves():
    # plan_scenario reports each candidate's build and solve; the bar counts two steps per candidate
    from baselines.plan import planner_progress
    from baselines.planner.solve import plan_scenario
    from eva_gym import load_scenario

    seen = []
    with planner_progress(quiet=True) as report:
        def spy(stage, k, n):
            seen.append((stage, k))
            report(stage, k, n)
        # N = 1 with the goal out of the hands' boxes: refused before any candidate is built
        res = plan_scenario(load_scenario("along_rail").replace(grasps_per_hand=1), progress=spy)
    assert not res.success and seen == []


# ----------------------------------------------------------------------------- baselines.expert.demos
def test_demos_cli_refuses_bad_input_and_never_replaces_a_dataset(tmp_path, capsys, monkeypatch):
    import baselines.expert.demos as demos

    root = tmp_path / "minari"
    earlier_output(tmp_path, "minari/eva/keep-v0/data", "main_data.hdf5", b"2 episodes")
    before = snapshot(tmp_path)
    refused_subprocess("baselines.expert.demos", ["--root", str(root), "--out", "eva/keep-v0", "--episodes", "1"], tmp_path,
                       "eva/keep-v0", "--overwrite")
    monkeypatch.setattr(demos, "make_env", tripwire)
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(root))
    for argv, says in ((["--episodes", "-1"], "--episodes"), (["--episodes", "0"], "--episodes"),
                       (["--episodes", "many"], "--episodes"), (["--out", ""], "--out ''"),
                       (["--out", "bad name"], "--out 'bad name'"), (["--out", "eva/keep-v0"], "--overwrite"),
                       (["--out", "eva/crawl-dart-v1-s200"], "--out 'eva/crawl-dart-v1-s200': expected a Minari dataset id"),
                       (["--root", str(tmp_path / "afile")], "--root"), (["--root", ""], "--root"),
                       (["--action-noise", "-0.1"], "--action-noise"), (["--action-noise", "nan"], "--action-noise"),
                       (["--env", "CartPole-v1"], "--env"), (["--seed", "-1"], "--seed"),
                       (["--workers", "2"], "--workers / --address: only for --env EvaCrawl-v0 or EvaCrawl-v1"),
                       (["--level", "1"], "--level: only for --env EvaCrawl-v0 or EvaCrawl-v1"),
                       (["--env", "EvaCrawl-v1", "--level", "3"], "--level: expected distinct levels among [0, 1, 2]"),
                       (["--env", "EvaCrawl-v1", "--level", "1", "1"], "--level: expected distinct levels")):
        refused(capsys, demos.main, demos.PROG, argv, says)  # the datasets root: MINARI_DATASETS_PATH
    assert snapshot(tmp_path) == before
    # python -m baselines.demos (issue 21's name for it) is the same command, under its own name
    r = subprocess.run([sys.executable, "-m", "baselines.demos", "--root", str(root), "--out", "eva/keep-v0",
                        "--episodes", "1"], capture_output=True, text=True, cwd=tmp_path, timeout=120,
                       env={**os.environ, "MUJOCO_GL": "egl"})
    assert r.returncode == 2 and r.stderr.startswith(f"{demos.PROG}: error: ") and "--overwrite" in r.stderr, r.stderr
    assert snapshot(tmp_path) == before


def test_collect_refuses_an_existing_dataset_and_an_interrupted_overwrite_keeps_it(tmp_path, monkeypatch):
    import minari

    import baselines.expert.demos as demos

    monkeypatch.setenv("MINARI_DATASETS_PATH", str(tmp_path))
    ds, _ = demos.collect("EvaReach-v0", 1, "eva/keep-v0", seed=0, quiet=True)
    assert ds.total_episodes == 1
    before = snapshot(tmp_path)
    with pytest.raises(FileExistsError, match="overwrite"):
        demos.collect("EvaReach-v0", 1, "eva/keep-v0", seed=0)
    real = demos.make_expert

    def interrupted_expert(env_id, env):
        ex, n = real(env_id, env), [0]

        def act(obs, info):
            n[0] += 1
            if n[0] > 3:
                raise KeyboardInterrupt
            return ex(obs, info)
        act.reset = ex.reset
        return act

    monkeypatch.setattr(demos, "make_expert", interrupted_expert)
    with pytest.raises(KeyboardInterrupt):
        demos.collect("EvaReach-v0", 2, "eva/keep-v0", seed=5, overwrite=True)
    assert snapshot(tmp_path) == before  # the old dataset intact, no temporary left
    monkeypatch.setattr(demos, "make_expert", real)
    ds, _ = demos.collect("EvaReach-v0", 2, "eva/keep-v0", seed=5, overwrite=True)
    assert ds.total_episodes == 2 and minari.load_dataset("eva/keep-v0").total_episodes == 2
    assert sorted(p.name for p in (tmp_path / "eva").iterdir()) == ["keep-v0", "namespace_metadata.json"]


# ----------------------------------------------------------------------------- train
TRAIN = ["--algo", "ppo", "--env", "EvaReach-v0", "--timesteps", "64"]


def test_train_cli_refuses_bad_input_and_leaves_no_run_folder(tmp_path, capsys, monkeypatch):
    import train.__main__ as cmd
    import train.run as run

    out = tmp_path / "run"
    (tmp_path / "minari").mkdir()  # minari's lookup makes its root: not ours to count
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(tmp_path / "minari"))
    refused_subprocess("train", [*TRAIN, "--out", str(out), "--hyperparams", "n_steps=abc"], tmp_path, "n_steps", "'abc'",
                       env={"MINARI_DATASETS_PATH": str(tmp_path / "minari")})
    assert not out.exists()
    monkeypatch.setattr(run, "_train_into", tripwire)
    existing = earlier_output(tmp_path, "old_run", "model.zip", b"trained for a day")
    before = snapshot(tmp_path)
    for argv, says in ((["--hyperparams", "n_steps=abc"], "n_steps"), (["--hyperparams", "gamma=2"], "gamma"),
                       (["--hyperparams", "bach_size=64"], "bach_size"), (["--hyperparams", "n_steps"], "key=value"),
                       (["--hyperparams", "normalize=maybe"], "normalize"),
                       (["--hyperparams", "learning_rate=-1e-3"], "learning_rate"),
                       (["--demos", "eva/nonexistent-v0"], "eva/nonexistent-v0"),
                       (["--timesteps", "0"], "--timesteps"), (["--seed", "-1"], "--seed"),
                       (["--eval-episodes", "0"], "--eval-episodes"), (["--eval-freq", "x"], "--eval-freq"),
                       (["--env", "EvaNope-v0"], "EvaNope-v0"), (["--algo", "td3"], "--algo")):
        refused(capsys, cmd.main, cmd.PROG, [*TRAIN, "--out", str(out), *argv], says)
    refused(capsys, cmd.main, cmd.PROG, [*TRAIN, "--out", str(existing)], "--out", "--overwrite")
    refused(capsys, cmd.main, cmd.PROG, [*TRAIN, "--out", str(tmp_path / "afile"), "--overwrite"], "not a folder")
    assert snapshot(tmp_path) == before  # no OUT/monitor/ left behind, nothing changed


def test_a_failed_training_leaves_the_old_run_intact(tmp_path, monkeypatch):
    import train.run as run

    def crash(out, *a):
        (out / "monitor").mkdir()
        (out / "model.zip").write_text("half")
        raise RuntimeError("diverged")

    monkeypatch.setattr(run, "_train_into", crash)
    old = tmp_path / "run"
    old.mkdir()
    (old / "model.zip").write_text("good")
    before = snapshot(tmp_path)
    spec = run.RunSpec("ppo", "EvaReach-v0", 64, out=old, progress_bar=False)
    with pytest.raises(FileExistsError):
        run.train(spec)
    spec.overwrite = True
    with pytest.raises(RuntimeError, match="diverged"):
        run.train(spec)
    assert snapshot(tmp_path) == before


def test_override_values_are_checked_by_kind():
    from train.config import ConfigError, parse_override, resolve

    assert parse_override("learning_rate=1e-3") == ("learning_rate", 1e-3)  # YAML 1.1 would keep a string
    assert resolve("sac", "EvaReach-v0", {"ent_coef": "auto_0.1", "train_freq": [1, "episode"]})["ent_coef"] == "auto_0.1"
    assert resolve("ppo", "EvaReach-v0", {"n_steps": 64.0})["n_steps"] == 64  # an integral float is an integer
    for key, value in (("n_steps", "abc"), ("n_steps", 0), ("batch_size", 6.5), ("gamma", 1.5), ("normalize", "yes"),
                       ("clip_range", None), ("vec_env", "threads"), ("n_envs", True)):
        with pytest.raises(ConfigError, match=f"--hyperparams {key}: expected"):
            resolve("ppo", "EvaReach-v0", {key: value})


# ----------------------------------------------------------------------------- train.compare
def test_compare_cli_refuses_bad_input_and_keeps_an_earlier_report(tmp_path, capsys, monkeypatch):
    import train.compare.job as compare

    out = tmp_path / "cmp"
    earlier_output(tmp_path, "cmp/small", "report.md", b"the small one")
    (out / "report.md").write_text("the full report")
    (tmp_path / "minari").mkdir()  # minari's lookup makes its root: not ours to count
    before = snapshot(tmp_path)
    refused_subprocess("train.compare", ["--out", str(out), "--runs", str(tmp_path / "runs")], tmp_path, "--out",
                       "--overwrite")
    monkeypatch.setattr(compare, "evaluate_task", tripwire)
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(tmp_path / "minari"))
    new = ["--out", str(tmp_path / "new"), "--runs", str(tmp_path / "runs")]
    for argv, says in ((["--tasks", "EvaReach-v0"], "--tasks"), (["--tasks"], "--tasks"), (["--seeds"], "--seeds"),
                       (["--seeds", "-1"], "--seeds"), (["--algos", "dqn"], "--algos"), (["--algos"], "--algos"),
                       (["--timesteps", "sac:100"], "ALGO=N"), (["--timesteps", "bc=abc"], "bc=abc"),
                       (["--timesteps", "bc=0"], ">= 1"), (["--timesteps", "td3=10"], "td3"),
                       (["--timesteps", "sac=100"], "not among --algos ['bc']"), (["--workers", "-1"], "--workers"),
                       (["--budget", "huge"], "--budget"), (["--train-seed", "-2"], "--train-seed"),
                       (["--demos", "EvaReach-v0=eva/x-v0"], "not a task"),
                       (["--algos", "ppo_bc", "--tasks", "EvaHandrail-v0", "--demos", "EvaHandrail-v0=eva/nothing-v0"],
                        "no such local Minari dataset")):
        refused(capsys, compare.main, compare.PROG, [*argv, *new], says)
    refused(capsys, compare.main, compare.PROG, ["--out", str(out)], "--out", "report.md", "--overwrite")
    refused(capsys, compare.main, compare.PROG, ["--out", str(tmp_path / "afile"), "--overwrite"], "not a folder")
    refused(capsys, compare.main, compare.PROG, ["--runs", str(tmp_path / "afile"), *new[:2]], "--runs")
    assert snapshot(tmp_path) == before


# ----------------------------------------------------------------------------- train.evaluate, train.curves
def test_evaluate_cli_refuses_bad_input(tmp_path, capsys, monkeypatch):
    import train.evaluate as evaluate
    import train.run as run

    refused_subprocess("train.evaluate", [str(tmp_path / "nosuch")], tmp_path, "nosuch", "config.yml")
    monkeypatch.setattr(run, "evaluate_run", tripwire)
    (tmp_path / "run").mkdir()
    (tmp_path / "run" / "config.yml").write_text("algo: ppo\n")
    before = snapshot(tmp_path)
    run_dir = str(tmp_path / "run")
    for argv, says in (([str(tmp_path)], "config.yml"), ([run_dir, "--episodes", "0"], "--episodes"),
                       ([run_dir, "--start-kick", "0.1"], "--start-kick"),
                       ([run_dir, "--start-kick", "-1", "1"], "--start-kick"),
                       ([run_dir, "--start-kick", "nan", "1"], "--start-kick"), ([], "RUN_DIR"),
                       ([run_dir, "--out", str(tmp_path / "run" / "config.yml")], "--out"),
                       (["ppo_bc-NoSuchEnv-v0"], "shipped policy")):
        refused(capsys, evaluate.main, evaluate.PROG, argv, says)
    assert snapshot(tmp_path) == before


def test_curves_cli_refuses_bad_input(tmp_path, capsys, monkeypatch):
    import train.curves as curves

    refused_subprocess("train.curves", ["--kicked", "-1", "--out", str(tmp_path / "rl")], tmp_path, "--kicked")
    monkeypatch.setattr(curves, "run_cell", tripwire)
    (tmp_path / "afile").write_text("x")
    before = snapshot(tmp_path)
    new = ["--out", str(tmp_path / "rl"), "--runs", str(tmp_path / "runs")]
    for argv, says in ((["--seeds", "-1"], "--seeds"), (["--timesteps", "0"], "--timesteps"),
                       (["--envs", "EvaNope-v0"], "--envs"), (["--variants", "dqn"], "--variants"),
                       (["--demos", "x"], "ID=DATASET"), (["--budget", "huge"], "--budget")):
        refused(capsys, curves.main, curves.PROG, [*argv, *new], says)
    refused(capsys, curves.main, curves.PROG, ["--runs", str(tmp_path / "afile"), *new[:2]], "--runs")
    refused(capsys, curves.main, curves.PROG, ["--out", str(tmp_path / "afile")], "--out")
    assert snapshot(tmp_path) == before


# ----------------------------------------------------------------------------- extras
def test_rl_zoo3_enjoy_imports_from_our_extras():
    """``python -m rl_zoo3.enjoy ... --gym-packages eva_gym`` imports requests (rl_zoo3.load_from_hub),
    which rl-zoo3 does not declare: the [train] extra must bring it."""
    pytest.importorskip("rl_zoo3")
    import importlib

    importlib.import_module("rl_zoo3.enjoy")


def test_family_benchmark_cli_refuses_bad_input(capsys):
    import benchmarks.family as fam

    for argv, says in ((["--per-level", "0"], "--per-level"), (["--costs", "nope"], "--costs"),
                       (["--final-hold", "-1"], "final_hold_min_s"), (["--per-level", "x"], "--per-level"),
                       (["--expert", "nope=1"], "NAME one of ExpertParams' fields"),
                       (["--expert", "clock"], "--expert: expected NAME=VALUE (e.g. clock=true), got 'clock'"),
                       (["--expert", "clock_slow_m=x", "clock=true"], "--expert"),
                       (["--yaw-hold"], "--yaw-hold: a variant of the 8-entry action's expert; add --servo"),
                       (["--workers", "0"], "--workers: expected an integer >= 1"),
                       (["--free-hand-tilt", "world"], "--free-hand-tilt"),
                       (["--servo", "--free-hand-tilt", "torso"], "--free-hand-tilt: a variant of the hand-yaw env's tracker"),
                       (["--law", "eq41"], "--law: the paper's law on the free hands; add --paper"),
                       (["--paper", "--law", "eq99"], "--law: invalid choice: 'eq99'"),
                       (["--paper", "--free-hand-tilt", "torso"], "--paper: replaces the env's servo tracker")):
        refused(capsys, fam.main, fam.PROG, argv, says)


def test_expert_benchmark_cli_refuses_bad_seeds(capsys):
    import benchmarks.expert as be

    for argv, says in ((["--seeds", "0"], "--seeds: expected an integer >= 1"),
                       (["--seed0", "-1"], "--seed0: expected an integer >= 0"),
                       (["--paper", "--law", "eq99"], "--law: invalid choice: 'eq99'")):
        with pytest.raises(SystemExit) as e:
            be.main(argv)
        assert e.value.code == 2 and says in capsys.readouterr().err


def test_family_figures_count_per_level_and_failure_class(monkeypatch):
    # the aggregation over tasks (a stand-in for the per-task plan and rollout): task k of the
    # test suite is level k % 3; tasks 1 and 5 (level 1, 2) fail, 5 because its plan failed
    import benchmarks.family as fam

    def fake(k, scenario, planner_params, expert_overrides, yaw_hold, hand_yaw, free_hand_tilt, paper):
        assert hand_yaw and not yaw_hold and free_hand_tilt is None and paper is None
        bad = {1: "drift", 5: "plan_failed"}
        return {"k": k, "plan_ok": k != 5, "plan_s": float(k), "reached": k not in bad,
                "failure_class": bad.get(k), "final_error_m": 0.01 * k}
    monkeypatch.setattr(fam, "_task_figures", fake)
    seen = []
    out = fam.family_figures(2, progress=lambda k, n, line: seen.append((k, n, line)))
    assert out["family_expert_success_rate"] == {"0": 1.0, "1": 0.5, "2": 0.5, "all": pytest.approx(4 / 6)}
    assert out["family_planner_success_rate"]["2"] == 0.5 and out["family_planner_success_rate"]["0"] == 1.0
    assert out["family_expert_failures"]["drift"] == 1 and out["family_expert_failures"]["plan_failed"] == 1
    assert out["family_tasks_per_level"] == {"0": 2, "1": 2, "2": 2}
    assert [t["k"] for t in out["family_expert_tasks"]] == list(range(6))
    assert out["family_planner_solve_s"] == 2.5 and len(seen) == 6 and seen[1][2] == "level 1: drift"
    with pytest.raises(ValueError, match="workers"):
        fam.family_figures(1, workers=0)
    with pytest.raises(ValueError, match="free_hand_tilt"):
        fam.family_figures(1, hand_yaw=False, free_hand_tilt="torso")
    with pytest.raises(ValueError, match="paper: expected one of eq37, eq41, eq42"):
        fam.family_figures(1, paper="eq99")
    with pytest.raises(ValueError, match="paper replaces the servo tracker"):
        fam.family_figures(1, paper="eq37", free_hand_tilt="torso")
