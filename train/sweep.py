"""Sweeps on Ray Tune: algorithms x seeds x levels, each trial one `python -m train` (or `train.dagger`) run.

    python -m train.sweep --env ID [--algos ppo sac dagger bc] [--seeds 0 1 2] [--levels 0 1 2 0,1,2]
                          [--timesteps N] [--hyperparams [ALGO.]KEY=VALUE ...] [--demos DATASET]
                          [--eval-episodes K] [--eval-freq N] [--suite NAME|FILE] [--tasks N] [--name NAME] [--out DIR]
                          [--runs DIR] [--address ADDR] [--cpus-per-trial C] [--overwrite] [--quiet]

The grid is the product of ``--algos``, ``--seeds`` and ``--levels``. A level is one of
:data:`eva_gym.generator.LEVELS`, or a comma-joined list of them: a curriculum's mix, drawn
uniformly per reset (``gymnasium.make("EvaCrawl-v0", level=[0, 1])``); levels exist for the crawl
family (``EvaCrawl-v0``, ``EvaCrawl-v1``) only. Each trial is an ordinary run folder, under
``--runs`` (default ``runs/sweeps/NAME/TRIAL``), trained by :func:`train.run.train` (``ppo``,
``sac``: hyperparameters from train/hyperparams/{algo}.yml, ``--demos`` for behaviour cloning or
SAC's demonstration buffer) or by :func:`train.dagger.train_dagger` (``dagger``: dagger.yml; ``bc``: its ``bc`` preset, behaviour
cloning on DART demonstrations made in the trial), and
scored by its own evaluation (the last row of its learning curve) and, with ``--suite``, on a task
suite (:func:`train.run.evaluate_run_on_suite`, per level and failure class).

``--hyperparams KEY=VALUE`` applies to every algorithm, ``ALGO.KEY=VALUE`` to that one only
(``ppo.n_steps=256 sac.learning_starts=100``). Every trial's settings are resolved and checked
before Ray starts: a bad setting is refused in one line naming it, and so is a level on a task
that has none.

Ray runs embedded by default (``ray.init()`` in this process, one trial per CPU with
``--cpus-per-trial 1``); ``--address`` joins a cluster. The results are collected into ``--out``
(default ``results/rl/sweeps/NAME``), written whole when the sweep ends: ``sweep.json`` (the
command, the grid, each trial's settings, metrics and run folder), ``table.md``, ``curves.png``
(every trial's learning curve, success and final error, per level) and ``trials/TRIAL/`` with each run's ``config.yml``,
learning curve and evaluations. A trial that fails is reported there with its error (exit status
1); the others are kept.
"""
from __future__ import annotations

import json
import os
import shlex
import shutil
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

from eva_gym import cli
from train.config import ALGORITHMS, ConfigError, parse_override
from train.dagger import PRESETS

PROG = "python -m train.sweep"
METHODS = (*ALGORITHMS, *PRESETS)
"""What a trial can train: the algorithms of ``python -m train``, and ``python -m train.dagger``'s
presets (``dagger``; ``bc``: behaviour cloning on DART demonstrations made in the trial)."""
COPIED = ("config.yml", "evaluations.json", "evaluations.csv", "eval_curve.png", "dagger.json", "bc_losses.json")
"""Files of a trial's run folder copied into the results (model.zip stays in the run folder)."""


@dataclass
class SweepSpec:
    env_id: str
    algos: list[str]
    seeds: list[int]
    levels: list[tuple[int, ...] | None] = field(default_factory=lambda: [None])
    """Each a tuple of levels (one: a level; several: a curriculum's mix), or None: the env's default."""
    timesteps: int | None = None
    overrides: dict = field(default_factory=dict)
    """{algo: {key: value}}: what each algorithm's trials change (``--hyperparams``)."""
    demos: str | None = None
    eval_episodes: int = 10
    eval_freq: int | None = None
    suite: str | None = None
    tasks: int | None = None
    name: str = "sweep"
    out: Path = Path("results/rl/sweeps/sweep")
    runs: Path = Path("runs/sweeps/sweep")
    address: str | None = None
    cpus_per_trial: float = 1.0
    overwrite: bool = False
    quiet: bool = False


# ----------------------------------------------------------------------------- the grid
def level_name(levels: tuple[int, ...] | None) -> str:
    """``0``, ``0-1-2`` for a mix, ``default`` for the env's own."""
    return "default" if levels is None else "-".join(str(v) for v in levels)


def trial_name(algo: str, seed: int, levels: tuple[int, ...] | None) -> str:
    return f"{algo}_s{seed}_l{level_name(levels)}"


def parse_levels(items: list[str] | None) -> list[tuple[int, ...] | None]:
    """``--levels 0 1 0,1,2`` -> [(0,), (1,), (0, 1, 2)] (each checked against the generator's LEVELS)."""
    from eva_gym.generator import LEVELS

    if not items:
        return [None]
    out = []
    for it in items:
        parts = [p.strip() for p in str(it).split(",")]
        try:
            lv = tuple(int(p) for p in parts)
        except ValueError:
            lv = ()
        if not lv or any(v not in LEVELS for v in lv) or len(set(lv)) != len(lv):
            raise ConfigError(f"--levels: expected one of {list(LEVELS)} or a comma-joined mix of them "
                              f"(e.g. 0,1,2), got {it!r}")
        out.append(lv)
    return out


def parse_hyperparams(items: list[str], algos: list[str]) -> dict[str, dict]:
    """``KEY=VALUE`` (every algorithm) and ``ALGO.KEY=VALUE`` (that one) -> {algo: {key: value}}."""
    out: dict[str, dict] = {a: {} for a in algos}
    for it in items:
        key, value = parse_override(it)
        head, dot, rest = key.partition(".")
        if dot and head in METHODS:
            if head not in algos:
                raise ConfigError(f"--hyperparams {it!r}: {head} is not among --algos {algos}")
            out[head][rest] = value
        else:
            for a in algos:
                out[a][key] = value
    return out


def grid(spec: SweepSpec) -> list[dict]:
    """The trials in order (algo, then seed, then level): {"algo", "seed", "levels", "name"}."""
    return [{"algo": a, "seed": s, "levels": lv, "name": trial_name(a, s, lv)}
            for a in spec.algos for s in spec.seeds for lv in spec.levels]


def trial_overrides(spec: SweepSpec, algo: str, levels: tuple[int, ...] | None) -> dict:
    """The hyperparameter overrides of one trial: the sweep's for ``algo``, with the level in ``env_kwargs``."""
    ov = dict(spec.overrides.get(algo, {}))
    if levels is not None:
        base = ov.get("env_kwargs")
        if base is None:
            base = _resolved(spec, algo, ov).get("env_kwargs") or {}
        ov["env_kwargs"] = {**dict(base), "level": list(levels) if len(levels) > 1 else levels[0]}
    return ov


def _resolved(spec: SweepSpec, algo: str, overrides: dict) -> dict:
    """The settings a trial of ``algo`` runs with (checked; ConfigError names a bad one)."""
    if algo in PRESETS:
        from train.dagger import check_env, resolve as resolve_dagger

        check_env(spec.env_id)
        return asdict(resolve_dagger(spec.env_id, overrides, preset=algo))
    from train.config import resolve

    return resolve(algo, spec.env_id, overrides, demos=bool(spec.demos))


def check(spec: SweepSpec) -> list[dict]:
    """Everything a trial would refuse, before Ray starts; returns :func:`grid` with each trial's
    resolved settings (``settings``) and overrides."""
    import gymnasium as gym

    import eva_gym  # noqa: F401
    from eva_gym.registration import CRAWL_IDS

    if spec.env_id not in gym.registry:
        ids = sorted(k for k in gym.registry if k.startswith("Eva"))
        raise ConfigError(f"--env: unknown id {spec.env_id!r}; eva_gym ids: {', '.join(ids)}")
    bad = [a for a in spec.algos if a not in METHODS]
    if bad or not spec.algos:
        raise ConfigError(f"--algos: expected some of {list(METHODS)}, got {spec.algos}")
    if len(set(spec.algos)) != len(spec.algos) or len(set(spec.seeds)) != len(spec.seeds) \
            or len(set(spec.levels)) != len(spec.levels):
        raise ConfigError("--algos, --seeds, --levels: each value once (a repeated one would train the same trial twice)")
    if spec.levels != [None] and spec.env_id not in CRAWL_IDS:
        raise ConfigError(f"--levels: {spec.env_id} has one task; levels are the crawl family's ({', '.join(CRAWL_IDS)})")
    if spec.demos and not any(a in ALGORITHMS for a in spec.algos):
        raise ConfigError("--demos: for ppo and sac trials (dagger takes its datasets from --hyperparams dagger.demos=...)")
    if spec.demos:
        from train.from_demos import load_transitions

        load_transitions(spec.demos)  # a missing dataset is refused here
    if spec.suite is not None:
        from eva_gym.suites import load_suite

        load_suite(spec.suite, spec.tasks)  # a bad suite name or file is refused here
    if spec.levels != [None] and any(ov.get("curriculum") is not None for ov in spec.overrides.values()):
        raise ConfigError("--levels: not with a curriculum in --hyperparams (the curriculum sets the levels)")
    trials = grid(spec)
    for t in trials:
        ov = trial_overrides(spec, t["algo"], t["levels"])
        try:
            settings = _resolved(spec, t["algo"], ov)
        except ConfigError as e:
            raise ConfigError(f"trial {t['name']}: {e}") from None
        bc = sorted(k for k in settings if k.startswith("bc_")) if t["algo"] in ALGORITHMS else []
        if bc and not spec.demos:  # as train.run.train refuses them
            raise ConfigError(f"trial {t['name']}: {', '.join(bc)}: behaviour-cloning settings need --demos DATASET")
        t["overrides"], t["settings"] = ov, settings
    return trials


# ----------------------------------------------------------------------------- one trial (a Ray worker)
def run_trial(trial: dict, fixed: dict) -> dict:
    """Train and score one trial; returns its metrics (also what it reports to Tune)."""
    from train.run import RunSpec, evaluate_run_on_suite, train

    run_dir = Path(fixed["runs"]) / trial["name"]
    t0 = time.perf_counter()
    if trial["algo"] in PRESETS:
        from train.dagger import train_dagger

        train_dagger(fixed["env_id"], run_dir, trial["seed"], trial["overrides"], overwrite=True, progress=False,
                     preset=trial["algo"])
    else:
        train(RunSpec(trial["algo"], fixed["env_id"], fixed["timesteps"], trial["seed"], run_dir, fixed["demos"],
                      trial["overrides"], eval_freq=fixed["eval_freq"], eval_episodes=fixed["eval_episodes"], progress_bar=False, overwrite=True))
    metrics: dict = {"train_wall_s": time.perf_counter() - t0}
    ev = run_dir / "evaluations.json"
    if ev.exists():
        rows = json.loads(ev.read_text())
        last = rows[-1]
        metrics.update({"timesteps": last.get("timesteps"), "success_rate": last["success_rate"],
                        "final_position_error_m": last["final_position_error_m"],
                        "return_mean": last.get("return_mean"), "best_success_rate": max(r["success_rate"] for r in rows)})
    if fixed["suite"] is not None:
        s = evaluate_run_on_suite(run_dir, fixed["suite"], fixed["tasks"], progress=False)
        metrics.update({"suite_success_rate": s["success_rate"], "suite_failures": s["failures"],
                        "suite_final_position_error_m_median": s["final_position_error_m_median"]})
    metrics["run_dir"] = str(run_dir)
    return metrics


def _trainable(config: dict, fixed: dict) -> None:
    """Tune's function trainable: one trial of the grid (``config["trial"]``), reported once."""
    from ray import tune

    os.environ.setdefault("MUJOCO_GL", "egl")
    import torch

    torch.set_num_threads(1)
    tune.report(run_trial(config["trial"], fixed))


# ----------------------------------------------------------------------------- the sweep
def run_sweep(spec: SweepSpec, argv: list[str] | None = None) -> dict:
    """Check, run every trial on Ray Tune, collect the results into ``spec.out``; returns sweep.json's content."""
    trials = check(spec)
    cli.refuse_existing(spec.out, spec.overwrite)
    cli.refuse_existing(spec.runs, spec.overwrite, flag="--runs")
    runs = spec.runs.resolve()
    if runs.exists():
        shutil.rmtree(runs)  # --overwrite: no trial of an earlier sweep is passed off as this one's
    runs.mkdir(parents=True)
    fixed = {"env_id": spec.env_id, "timesteps": spec.timesteps, "demos": spec.demos, "eval_episodes": spec.eval_episodes,
             "eval_freq": spec.eval_freq,
             "suite": spec.suite, "tasks": spec.tasks, "runs": str(runs)}
    t0 = time.perf_counter()
    results = _tune(spec, trials, fixed, runs)
    wall = time.perf_counter() - t0
    rows = []
    for t in trials:
        res = results.get(t["name"], {"error": "no result from Ray Tune"})
        rows.append({"name": t["name"], "algo": t["algo"], "seed": t["seed"], "levels": t["levels"],
                     "overrides": t["overrides"], "settings": t["settings"], **res})
    doc = {"command": " ".join(["python", "-m", "train.sweep", *map(shlex.quote, argv or [])]),
           "env_id": spec.env_id, "algos": spec.algos, "seeds": spec.seeds,
           "levels": [None if lv is None else list(lv) for lv in spec.levels], "timesteps": spec.timesteps,
           "demos": spec.demos, "suite": spec.suite, "tasks": spec.tasks, "eval_episodes": spec.eval_episodes,
           "ray_address": spec.address, "wall_time_s": wall, "trials": rows}
    with cli.atomic_dir(spec.out, spec.overwrite) as tmp:
        for r in rows:
            src = Path(r.get("run_dir") or runs / r["name"])
            dst = tmp / "trials" / r["name"]
            dst.mkdir(parents=True)
            for f in COPIED:
                if (src / f).exists():
                    shutil.copy2(src / f, dst / f)
            for f in src.glob("evaluation_suite_*.json"):
                shutil.copy2(f, dst / f.name)
        (tmp / "sweep.json").write_text(json.dumps(doc, indent=1, default=float))
        (tmp / "table.md").write_text(table_md(doc))
        _curves(tmp / "curves.png", rows, runs, spec.env_id)
    return doc


def _tune(spec: SweepSpec, trials: list[dict], fixed: dict, runs: Path) -> dict[str, dict]:
    """Run the trials on Ray Tune; {trial name: metrics, or {"error": ...}}."""
    import ray
    from ray import tune

    started = not ray.is_initialized()
    if started:
        kw = {"address": spec.address} if spec.address else {"include_dashboard": False}
        ray.init(log_to_driver=False, configure_logging=False, **kw)
    bar = cli.progress(total=len(trials), desc="sweep trials", unit="trial", quiet=spec.quiet)

    class Progress(tune.Callback):
        def on_trial_complete(self, iteration, trials, trial, **info):
            bar.update()
            bar.set_postfix_str(trial.config["trial"]["name"])

        def on_trial_error(self, iteration, trials, trial, **info):
            bar.update()
            bar.set_postfix_str(f"{trial.config['trial']['name']} failed")

    try:
        trainable = tune.with_resources(tune.with_parameters(_trainable, fixed=fixed), {"cpu": spec.cpus_per_trial})
        tuner = tune.Tuner(
            trainable,
            param_space={"trial": tune.grid_search(trials)},
            tune_config=tune.TuneConfig(trial_name_creator=lambda t: t.config["trial"]["name"],
                                        trial_dirname_creator=lambda t: t.config["trial"]["name"]),
            run_config=tune.RunConfig(name="tune", storage_path=str(runs), verbose=0, callbacks=[Progress()]))
        grid_res = tuner.fit()
        out = {}
        for r in grid_res:
            name = r.config["trial"]["name"]
            if r.error is not None:
                out[name] = {"error": cli.one_line(r.error)}
            else:
                out[name] = {k: v for k, v in r.metrics.items() if k in _METRIC_KEYS}
        return out
    finally:
        bar.close()
        if started:
            ray.shutdown()


_METRIC_KEYS = {"train_wall_s", "timesteps", "success_rate", "final_position_error_m", "return_mean", "best_success_rate",
                "suite_success_rate", "suite_failures", "suite_final_position_error_m_median", "run_dir"}


def _fmt(v, spec: str = ".2f") -> str:
    return "-" if v is None else format(v, spec)


def table_md(doc: dict) -> str:
    """The sweep's trials as a Markdown table (per trial: its evaluation and, with a suite, per level)."""
    suite = doc.get("suite")
    head = ["trial", "algo", "seed", "level", "env steps", "success", "best success", "final error (m)", "train (s)"]
    if suite:
        head += [f"{suite}: success (per level)", f"{suite}: median final error (m)", "failures"]
    lines = [f"# Sweep on {doc['env_id']}", "", f"Made by `{doc['command']}` ({doc['wall_time_s']:.0f} s in all).", "",
             "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in doc["trials"]:
        lv = "default" if r["levels"] is None else ",".join(map(str, r["levels"]))
        if "error" in r:
            cells = [r["name"], r["algo"], str(r["seed"]), lv, "failed: " + r["error"].replace("|", "/")] + [""] * (len(head) - 5)
        else:
            cells = [r["name"], r["algo"], str(r["seed"]), lv, str(r.get("timesteps", "-")), _fmt(r.get("success_rate")),
                     _fmt(r.get("best_success_rate")), _fmt(r.get("final_position_error_m"), ".3f"), _fmt(r.get("train_wall_s"), ".0f")]
            if suite:
                sr = r.get("suite_success_rate") or {}
                per = ", ".join(f"{k}: {v:.2f}" for k, v in sr.items())
                fails = ", ".join(f"{k} {v}" for k, v in (r.get("suite_failures") or {}).items()) or "none"
                cells += [per, _fmt(r.get("suite_final_position_error_m_median"), ".3f"), fails]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def _curves(path: Path, rows: list[dict], runs: Path, env_id: str) -> None:
    """Every trial's learning curve, one column per level, a colour per algorithm: success (top)
    and mean final position error (bottom, which still moves where success stays at 0)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    levels = list(dict.fromkeys(level_name(None if r["levels"] is None else tuple(r["levels"])) for r in rows))
    fig, axes = plt.subplots(2, len(levels), figsize=(4.2 * len(levels), 5.6), squeeze=False, sharex="col")
    colours = {a: f"C{i}" for i, a in enumerate(dict.fromkeys(r["algo"] for r in rows))}
    for r in rows:
        ev = Path(r.get("run_dir") or runs / r["name"]) / "evaluations.json"
        if not ev.exists():
            continue
        pts = json.loads(ev.read_text())
        col = levels.index(level_name(None if r["levels"] is None else tuple(r["levels"])))
        steps = [p["timesteps"] for p in pts]
        for row, key in enumerate(("success_rate", "final_position_error_m")):
            axes[row][col].plot(steps, [p[key] for p in pts], "o-", ms=3, color=colours[r["algo"]], alpha=0.8,
                                label=f"{r['algo']} s{r['seed']}")
    for lv, top, bottom in zip(levels, axes[0], axes[1]):
        top.set(title=f"{env_id}, level {lv}", ylabel="success rate", ylim=(-0.05, 1.05))
        bottom.set(xlabel="env steps", ylabel="final position error (m)", ylim=(0, None))
        top.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


# ----------------------------------------------------------------------------- command line
def parse_args(argv=None):
    p = cli.ArgumentParser(prog=PROG, description=__doc__.splitlines()[0])
    p.add_argument("--env", required=True, help="an eva_gym id, e.g. EvaCrawl-v0, EvaHandrail-v0, EvaReach-v0")
    p.add_argument("--algos", nargs="+", default=list(ALGORITHMS), metavar="ALGO", help=f"some of {', '.join(METHODS)}")
    p.add_argument("--seeds", nargs="+", type=cli.integer(0), default=[0], metavar="S")
    p.add_argument("--levels", nargs="+", default=None, metavar="L",
                   help="crawl family only: levels, or comma-joined mixes (0 1 2 0,1,2); default: the env's own")
    p.add_argument("--timesteps", type=cli.integer(1), default=None, help="ppo, sac: env steps (default: the YAML's)")
    p.add_argument("--hyperparams", nargs="*", default=[], metavar="[ALGO.]KEY=VALUE")
    p.add_argument("--demos", default=None, help="ppo, sac: a local Minari dataset id (behaviour cloning; SAC's buffer)")
    p.add_argument("--eval-episodes", type=cli.integer(1), default=10, help="ppo, sac: episodes per evaluation")
    p.add_argument("--eval-freq", type=cli.integer(1), default=None,
                   help="ppo, sac: env steps between evaluations (default: 1/10 of the run)")
    p.add_argument("--suite", default=None, metavar="NAME|FILE", help="also score every trial on a suite (test, ood, YAML)")
    p.add_argument("--tasks", type=cli.integer(1), default=None, metavar="N", help="with --suite: its first N tasks")
    p.add_argument("--name", default=None, help="the sweep's name (default: {env}_{algos})")
    p.add_argument("--out", type=Path, default=None, help="results folder (default: results/rl/sweeps/NAME)")
    p.add_argument("--runs", type=Path, default=None, help="the trials' run folders (default: runs/sweeps/NAME)")
    p.add_argument("--address", default=None, help="join the Ray cluster at this address (default: embedded Ray)")
    p.add_argument("--cpus-per-trial", type=cli.number(0, lo_open=True), default=1.0)
    p.add_argument("--overwrite", action="store_true", help="replace an existing --out and --runs")
    p.add_argument("--quiet", "--no-progress", action="store_true", help="no progress bar")
    return p.parse_args(argv)


@cli.command(PROG, user_errors=(ConfigError,))
def main(argv=None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    a = parse_args(argv)
    if a.tasks is not None and a.suite is None:
        raise ConfigError("--tasks: needs --suite")
    name = a.name or f"{a.env}_{'-'.join(a.algos)}"
    spec = SweepSpec(a.env, list(a.algos), list(a.seeds), parse_levels(a.levels), a.timesteps,
                     parse_hyperparams(a.hyperparams, list(a.algos)), a.demos, a.eval_episodes, a.eval_freq, a.suite, a.tasks, name,
                     a.out or Path("results/rl/sweeps") / name, a.runs or Path("runs/sweeps") / name, a.address,
                     a.cpus_per_trial, a.overwrite, a.quiet)
    doc = run_sweep(spec, argv)
    failed = [r["name"] for r in doc["trials"] if "error" in r]
    print(f"sweep saved to {spec.out}/ (sweep.json, table.md, curves.png, trials/): {len(doc['trials'])} trials "
          f"in {doc['wall_time_s']:.0f} s" + (f"; failed: {', '.join(failed)}" if failed else ""))
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
