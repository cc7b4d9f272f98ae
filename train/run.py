"""Train one SAC or PPO agent on an eva_gym id; everything a run produces goes in its folder.

Folder contents: ``model.zip``, ``vecnormalize.pkl`` (if normalized), ``config.yml`` (resolved
hyperparameters, arguments, versions), ``monitor/`` (per-env episode CSVs), ``tb/`` (TensorBoard),
``evaluations.csv`` / ``evaluations.json`` and ``eval_curve.png`` (success rate and return against
env steps, from deterministic episodes on seeds kept apart from training), ``bc_losses.json`` when
behaviour cloning ran.
"""
from __future__ import annotations

import csv
import json
import platform
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import yaml

import eva_gym  # noqa: F401
from eva_gym.cli import atomic_dir
from eva_gym.suites import SUITES
from train.config import ALGO_KEYS, ALGORITHMS, ConfigError, policy_kwargs, resolve
from train.policy_eval import EVAL_SEED_BASE, run_episodes, sb3_policy, summarize


@dataclass
class RunSpec:
    algo: str
    env_id: str
    timesteps: int | None = None
    seed: int = 0
    out: Path | None = None
    demos: str | None = None
    overrides: dict = field(default_factory=dict)
    eval_freq: int | None = None
    eval_episodes: int = 10
    progress_bar: bool = True
    verbose: int = 0
    overwrite: bool = False
    """Replace an existing run folder (else train refuses it)."""
    init: str | None = None
    """A finished ``python -m train.dagger`` run folder (a behaviour clone): PPO starts from its
    policy and observation statistics, and its labels are the demonstration term (:func:`init_source`)."""


def make_vec_env(env_id: str, n_envs: int, seed: int, env_kwargs: dict, monitor_dir: Path | None, vec_env: str):
    from stable_baselines3.common.monitor import Monitor
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

    def factory(rank: int):
        def _init():
            import eva_gym  # noqa: F401  (subprocesses register the ids too)

            env = gym.make(env_id, **env_kwargs)
            path = None if monitor_dir is None else str(monitor_dir / str(rank))
            return Monitor(env, filename=path, info_keywords=("is_success",))
        return _init

    fns = [factory(i) for i in range(n_envs)]
    venv = SubprocVecEnv(fns, start_method="forkserver") if vec_env == "subproc" and n_envs > 1 else DummyVecEnv(fns)
    venv.seed(seed)
    return venv


def _versions() -> dict:
    import mujoco
    import stable_baselines3
    import torch

    return {"python": platform.python_version(), "mujoco": str(mujoco.__version__), "torch": str(torch.__version__),
            "stable_baselines3": str(stable_baselines3.__version__), "eva_gym": str(eva_gym.__version__)}


def run_folder(spec: RunSpec) -> Path:
    """Where ``spec``'s run goes: ``spec.out``, else ``runs/{algo}_{env}_s{seed}``."""
    return Path(spec.out or f"runs/{spec.algo}_{spec.env_id}_s{spec.seed}")


def train(spec: RunSpec) -> Path:
    """Train, evaluate along the way, save the run folder; returns its path.

    Everything is checked before anything is built (a ConfigError names the setting). The run is
    written into a temporary folder next to the run folder and renamed onto it when complete: a
    failed or interrupted run leaves nothing, and an existing run folder is replaced only with
    ``spec.overwrite`` (else FileExistsError, before training)."""
    import torch

    if spec.algo not in ALGORITHMS:
        raise ConfigError(f"algo: expected one of {list(ALGORITHMS)}, got {spec.algo!r}")
    if spec.env_id not in gym.registry:
        ids = sorted(k for k in gym.registry if k.startswith("Eva"))
        raise ConfigError(f"env: unknown id {spec.env_id!r}; eva_gym ids: {', '.join(ids)}")
    init = init_source(spec) if spec.init else None
    cfg = resolve(spec.algo, spec.env_id, spec.overrides, demos=bool(spec.demos or init))
    if init is not None:
        cfg = init.settle(cfg, spec.overrides)
    bc_keys = sorted(k for k in cfg if k.startswith("bc_"))
    if bc_keys and not (spec.demos or init):
        raise ConfigError(f"{', '.join(bc_keys)}: behaviour-cloning settings need --demos DATASET (or --init RUN)")
    ppo_only = [k for k in ("bc_critic_warmup_steps", "bc_interleave_batches") if cfg.get(k)]
    if ppo_only and spec.algo != "ppo":
        raise ConfigError(f"{', '.join(ppo_only)}: PPO only (SAC keeps its demonstrations in the replay buffer)")
    if cfg.get("curriculum") is not None:
        from eva_gym.registration import CRAWL_IDS

        if spec.env_id not in CRAWL_IDS:
            raise ConfigError(f"curriculum: {spec.env_id} has one task; a curriculum over levels is for {', '.join(CRAWL_IDS)}")
    timesteps = int(spec.timesteps if spec.timesteps is not None else cfg["n_timesteps"])
    if timesteps < 1:
        raise ConfigError(f"timesteps: expected >= 1, got {timesteps}")
    pk = policy_kwargs(cfg.get("policy_kwargs"))
    torch.set_num_threads(1)  # determinism and no oversubscription on 2 cores

    demos = None
    if spec.demos:
        from train.from_demos import load_transitions

        demos = load_transitions(spec.demos, str(cfg.get("bc_episodes", "all")))  # fail early, before building anything
    elif init is not None:
        demos = init.transitions()

    final = run_folder(spec)
    with atomic_dir(final, spec.overwrite) as out:
        _train_into(out, final.name, spec, cfg, pk, timesteps, demos, init)
    return final


CLONE_ONLY_KEYS = ("bc_epochs", "bc_episodes", "bc_learning_rate", "bc_lr_schedule", "bc_release_weight")
"""Behaviour-cloning settings that a run started from a clone (``--init``) has no use for."""


@dataclass
class InitSource:
    """A finished ``python -m train.dagger`` run that a PPO run starts from (``--init RUN``)."""

    run: Path
    config: dict

    def settle(self, cfg: dict, overrides: dict) -> dict:
        """The run's settings with the clone's: its network (the weights must fit) and its env
        kwargs (the tasks it was cloned on) over the YAML's, an ``env_kwargs`` override on top; the
        cloning-only keys dropped, refused when asked for by name."""
        asked = sorted(k for k in CLONE_ONLY_KEYS if k in overrides)
        if asked:
            raise ConfigError(f"--init: {', '.join(asked)} do not apply: the run {self.run} is the clone "
                              "(no behaviour cloning runs here; its labels feed bc_interleave_batches)")
        mine = self.config.get("hyperparams", {}).get("policy_kwargs")
        if "policy_kwargs" in overrides and policy_kwargs(overrides["policy_kwargs"]) != policy_kwargs(mine):
            raise ConfigError(f"--init: policy_kwargs must be the clone's ({mine}); got {overrides['policy_kwargs']!r}")
        if not cfg.get("normalize"):
            raise ConfigError("--init: normalize must be true (the clone acts on normalized observations)")
        out = {k: v for k, v in cfg.items() if k not in CLONE_ONLY_KEYS}
        out["policy_kwargs"] = mine
        out["env_kwargs"] = {**(cfg.get("env_kwargs") or {}), **(self.config.get("env_kwargs") or {}),
                             **(overrides.get("env_kwargs") or {})}
        return out

    def transitions(self):
        """The clone's demonstrations: the labels made in its run (``labels.npz``) and those of the
        Minari datasets it was cloned on."""
        from train.from_demos import Transitions, load_transitions

        obs, act = [], []
        if (self.run / "labels.npz").is_file():
            z = np.load(self.run / "labels.npz")
            obs.append(z["observations"])
            act.append(z["labels"])
        for ds in self.datasets:
            tr = load_transitions(ds)
            obs.append(tr.obs)
            act.append(tr.actions)
        return Transitions.of_labels(np.concatenate(obs), np.concatenate(act))

    @property
    def datasets(self) -> list[str]:
        demos = (self.config.get("dagger") or {}).get("demos")
        return [] if demos is None else [demos] if isinstance(demos, str) else list(demos)

    def load_into(self, model, vecnorm) -> None:
        """The clone's policy weights into ``model``, its observation statistics into ``vecnorm``."""
        import pickle

        from stable_baselines3 import PPO

        src = PPO.load(self.run / "model.zip", device="cpu")
        model.policy.load_state_dict(src.policy.state_dict())
        with open(self.run / "vecnormalize.pkl", "rb") as f:
            saved = pickle.load(f)
        vecnorm.obs_rms = saved.obs_rms


def init_source(spec: RunSpec) -> InitSource:
    """``spec.init`` (a run folder, or a shipped policy's name) checked before anything is built: a
    ConfigError names what is wrong."""
    if spec.algo != "ppo":
        raise ConfigError(f"--init: PPO only (a train.dagger run is a PPO policy), got --algo {spec.algo}")
    if spec.demos:
        raise ConfigError("--init and --demos: give one; the clone's own labels are its demonstrations")
    from train.policies import resolve_run

    try:
        run = resolve_run(spec.init)  # a run folder, else a shipped policy of that name
        cfg = yaml.safe_load((run / "config.yml").read_text())
    except ValueError:
        cfg = None
    if not isinstance(cfg, dict) or cfg.get("method") != "dagger":
        raise ConfigError(f"--init {spec.init}: not a finished `python -m train.dagger` run folder "
                          f"(its config.yml with method: dagger) nor a shipped clone")
    missing = [f for f in ("model.zip", "vecnormalize.pkl") if not (run / f).is_file()]
    src = InitSource(run, cfg)
    if not (run / "labels.npz").is_file() and not src.datasets:
        missing.append("labels.npz (and no datasets in its config)")
    if missing:
        raise ConfigError(f"--init {spec.init}: {', '.join(missing)} missing")
    if cfg.get("env_id") != spec.env_id:
        raise ConfigError(f"--init {spec.init}: cloned on {cfg.get('env_id')}, not on --env {spec.env_id}")
    return src


def _train_into(out: Path, name: str, spec: RunSpec, cfg: dict, pk: dict, timesteps: int, demos,
                init: InitSource | None = None) -> None:
    """The run of :func:`train`, written into the folder ``out`` (to be renamed ``name``)."""
    from stable_baselines3 import PPO, SAC
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.vec_env import VecNormalize

    (out / "monitor").mkdir()
    env_kwargs = dict(cfg.get("env_kwargs") or {})
    stages = [(int(t), lv) for t, lv in cfg.get("curriculum") or []]
    if stages:  # train from the first stage's levels, evaluate (and save for train.evaluate) on the last's
        env_kwargs["level"] = stages[-1][1]
    n_envs = int(cfg.get("n_envs", 1))
    venv = make_vec_env(spec.env_id, n_envs, spec.seed, {**env_kwargs, **({"level": stages[0][1]} if stages else {})},
                        out / "monitor", cfg.get("vec_env", "dummy"))
    try:
        vecnorm = None
        if cfg.get("normalize"):
            venv = vecnorm = VecNormalize(venv, norm_obs=True, norm_reward=(spec.algo == "ppo"),
                                          gamma=cfg.get("gamma", 0.99))

        algo_kwargs = {k: v for k, v in cfg.items() if k in ALGO_KEYS[spec.algo]}
        Algo = {"ppo": PPO, "sac": SAC}[spec.algo]
        if spec.algo == "sac" and demos is not None:
            from train.from_demos import DemoReplayBuffer

            algo_kwargs["replay_buffer_class"] = DemoReplayBuffer
            algo_kwargs["replay_buffer_kwargs"] = {"demos": demos}
        model = Algo(cfg["policy"], venv, seed=spec.seed, policy_kwargs=pk, tensorboard_log=str(out / "tb"),
                     verbose=spec.verbose, device="cpu", **algo_kwargs)

        if init is not None:
            init.load_into(model, vecnorm)
            if cfg.get("bc_freeze_obs_normalization", False):
                from train.from_demos import FrozenRunningMeanStd

                vecnorm.obs_rms = FrozenRunningMeanStd.of(vecnorm.obs_rms)
        elif demos is not None:
            from train.from_demos import behaviour_clone, release_weights

            weights = release_weights(demos, venv.get_attr("observation_structure", [0])[0]["latched"],
                                      venv.get_attr("grasp_action_indices", [0])[0], cfg.get("bc_release_weight", 1.0))
            bc_losses = behaviour_clone(model, demos, epochs=int(cfg.get("bc_epochs", 20)),
                                        batch_size=int(cfg.get("bc_batch_size", 256)),
                                        lr=float(cfg.get("bc_learning_rate", 1e-3)), vecnormalize=vecnorm, seed=spec.seed,
                                        lr_schedule=str(cfg.get("bc_lr_schedule", "constant")), weights=weights)
            (out / "bc_losses.json").write_text(json.dumps(bc_losses))
            if vecnorm is not None and cfg.get("bc_freeze_obs_normalization", False):
                from train.from_demos import FrozenRunningMeanStd

                vecnorm.obs_rms = FrozenRunningMeanStd.of(vecnorm.obs_rms)
        finetune = []
        if demos is not None and (cfg.get("bc_critic_warmup_steps") or cfg.get("bc_interleave_batches")):
            from train.from_demos import make_finetune_callbacks

            finetune = make_finetune_callbacks(model, demos, vecnorm, int(cfg.get("bc_critic_warmup_steps", 0)),
                                               int(cfg.get("bc_interleave_batches", 0)),
                                               float(cfg.get("bc_interleave_weight", 1.0)),
                                               int(cfg.get("bc_batch_size", 256)), spec.seed)

        eval_freq = int(spec.eval_freq or max(timesteps // 10, 1))
        seeds = [EVAL_SEED_BASE + spec.seed * 1000 + i for i in range(spec.eval_episodes)]
        rows: list[dict] = []

        stage = [0]

        def evaluate(steps: int) -> None:
            t0 = time.perf_counter()
            summary = summarize(run_episodes(sb3_policy(model, vecnorm), spec.env_id, seeds, env_kwargs))
            rows.append({"timesteps": steps, "success_rate": summary["success_rate"], "return_mean": summary["return_mean"],
                         "final_position_error_m": summary["final_position_error_m"],
                         "wall_time_s": time.perf_counter() - t_start, "eval_time_s": time.perf_counter() - t0,
                         **({"training_levels": stages[stage[0]][1]} if stages else {})})
            _write_curve(out, rows, name)

        class Curriculum(BaseCallback):
            """Moves the training envs on to the next stage's levels once its env steps are reached."""

            def _on_step(self) -> bool:
                k = max(i for i, (t, _) in enumerate(stages) if self.num_timesteps >= t)
                if k != stage[0]:
                    stage[0] = k
                    self.training_env.env_method("set_levels", stages[k][1])
                return True

        class PeriodicEval(BaseCallback):
            def _on_step(self) -> bool:
                if self.num_timesteps // eval_freq > (self.num_timesteps - self.training_env.num_envs) // eval_freq:
                    evaluate(self.num_timesteps)
                return True

        t_start = time.perf_counter()
        evaluate(0)
        model.learn(total_timesteps=timesteps, callback=[PeriodicEval(), *finetune, *([Curriculum()] if stages else [])], progress_bar=spec.progress_bar)
        if not rows or rows[-1]["timesteps"] != model.num_timesteps:
            evaluate(model.num_timesteps)
        wall = time.perf_counter() - t_start

        model.save(out / "model.zip")
        if vecnorm is not None:
            vecnorm.save(str(out / "vecnormalize.pkl"))
        resolved = {"algo": spec.algo, "env_id": spec.env_id, "seed": spec.seed, "timesteps": timesteps,
                    "demos": spec.demos, **({"init": str(init.run)} if init else {}), "hyperparams": cfg, "env_kwargs": env_kwargs, "eval_freq": eval_freq,
                    "eval_seeds": seeds, "wall_time_s": wall, "steps_per_s": model.num_timesteps / wall,
                    "versions": _versions()}
        (out / "config.yml").write_text(yaml.safe_dump(resolved, sort_keys=False))
    finally:
        venv.close()


def _write_curve(out: Path, rows: list[dict], title: str) -> None:
    with open(out / "evaluations.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    (out / "evaluations.json").write_text(json.dumps(rows, indent=1))
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    steps = [r["timesteps"] for r in rows]
    fig, ax = plt.subplots(1, 2, figsize=(9, 3.2))
    ax[0].plot(steps, [r["success_rate"] for r in rows], "o-")
    ax[0].set(xlabel="env steps", ylabel="success rate", ylim=(-0.05, 1.05))
    ax[1].plot(steps, [r["return_mean"] for r in rows], "o-")
    ax[1].set(xlabel="env steps", ylabel="mean return")
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(out / "eval_curve.png", dpi=90)
    plt.close(fig)


def is_finished_run(run_dir: Path, algo: str, env_id: str, timesteps: int, demos: str | None = None) -> bool:
    """Whether ``run_dir`` holds a finished run of this spec, to reuse instead of retraining: the
    same env steps and dataset, and the hyperparameters today's YAML resolves to (a run made
    before a change of train/hyperparams is retrained, not passed off as today's)."""
    cfg_path = Path(run_dir) / "config.yml"
    if not cfg_path.exists():
        return False
    done = yaml.safe_load(cfg_path.read_text()) or {}
    return (done.get("algo") == algo and done.get("env_id") == env_id and done.get("timesteps") == timesteps
            and done.get("demos") == demos and done.get("hyperparams") == resolve(algo, env_id, demos=bool(demos)))


def load_run(run_dir: Path) -> tuple[Any, Any, dict]:
    """(model, VecNormalize or None, config) of a saved run folder."""
    from stable_baselines3 import PPO, SAC
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    run_dir = Path(run_dir)
    cfg_path = run_dir / "config.yml"
    if not cfg_path.exists():
        raise FileNotFoundError(f"{run_dir}: no config.yml (not a finished `python -m train` run)")
    cfg = yaml.safe_load(cfg_path.read_text())
    model = {"ppo": PPO, "sac": SAC}[cfg["algo"]].load(run_dir / "model.zip", device="cpu")
    vecnorm = None
    if (run_dir / "vecnormalize.pkl").exists():
        dummy = DummyVecEnv([lambda: gym.make(cfg["env_id"], **cfg.get("env_kwargs", {}))])
        vecnorm = VecNormalize.load(str(run_dir / "vecnormalize.pkl"), dummy)
        vecnorm.training = False
        vecnorm.norm_reward = False
    return model, vecnorm, cfg


def evaluation_file(run_dir: Path, start_kick=None) -> Path:
    """Where :func:`evaluate_run` writes: ``evaluation.json``, or ``evaluation_kicked.json`` for a
    kicked-start evaluation."""
    return Path(run_dir) / ("evaluation_kicked.json" if start_kick else "evaluation.json")


def evaluate_run(run_dir: Path, episodes: int = 20, video: bool = False, seed_base: int = EVAL_SEED_BASE + 500_000,
                 start_kick: tuple[float, float] | None = None, out_dir: Path | None = None) -> dict:
    """Evaluate a saved run on fresh seeds; writes evaluation.json (evaluation_kicked.json with
    ``start_kick``, see :func:`train.policy_eval.run_episodes`) and a video on request into the run
    (into ``out_dir`` when given, e.g. for a shipped policy, :mod:`train.policies`)."""
    model, vecnorm, cfg = load_run(run_dir)
    dest = _out_dir(run_dir, out_dir)
    seeds = [seed_base + i for i in range(episodes)]
    eps = run_episodes(sb3_policy(model, vecnorm), cfg["env_id"], seeds, cfg.get("env_kwargs", {}),
                       video_path=(dest / "rollout.mp4") if video else None, start_kick=start_kick)
    summary = summarize(eps)
    summary.update({"run": str(run_dir), "algo": cfg["algo"], "env_id": cfg["env_id"], "seeds": seeds,
                    "start_kick": list(start_kick) if start_kick else None})
    _write_json(evaluation_file(dest, start_kick), summary)
    return summary


def _out_dir(run_dir: Path, out_dir: Path | None) -> Path:
    dest = Path(run_dir if out_dir is None else out_dir)
    dest.mkdir(parents=True, exist_ok=True)
    return dest


def suite_evaluation_file(run_dir: Path, suite: "str | Path") -> Path:
    """Where :func:`evaluate_run_on_suite` writes: ``evaluation_suite_{name}.json`` (a file or
    folder suite by its stem)."""
    name = str(suite) if str(suite) in SUITES else Path(suite).stem
    return Path(run_dir) / f"evaluation_suite_{name}.json"


def evaluate_run_on_suite(run_dir: Path, suite: "str | Path", n: int | None = None, progress: bool = True,
                          out_dir: Path | None = None) -> dict:
    """A saved run on a suite (``train``, ``test``, ``ood``, a folder of YAML files or one file):
    one episode per task, in EvaCrawl-v0 (or v1) for a run trained there, else in the run's own env id
    with ``scenario=`` each task (:func:`eva_gym.suites.evaluate`). Writes
    :func:`suite_evaluation_file` and returns its content: the success rate per level, per
    failure class, the median final errors, and every episode (into ``out_dir`` when given)."""
    from collections import Counter

    from eva_gym.suites import evaluate, load_suite

    tasks = load_suite(suite, n)  # a bad suite name is refused before the model loads
    model, vecnorm, cfg = load_run(run_dir)
    env_kwargs = {k: v for k, v in (cfg.get("env_kwargs") or {}).items() if k != "scenario"}
    res = evaluate(sb3_policy(model, vecnorm), tasks, env_kwargs=env_kwargs, progress=progress, env_id=cfg["env_id"])
    eps = res["episodes"]
    summary = {"run": str(run_dir), "algo": cfg["algo"], "env_id": cfg["env_id"], "suite": str(suite),
               "tasks": len(eps), "success_rate": res["success_rate"],
               "failures": dict(Counter(e["failure"] or "not reached" for e in eps if not e["success"])),
               "final_position_error_m_median": float(np.median([e["final_position_error_m"] for e in eps])),
               "final_yaw_error_rad_median": float(np.median([e["final_yaw_error_rad"] for e in eps])),
               "episodes": eps}
    _write_json(suite_evaluation_file(_out_dir(run_dir, out_dir), suite), summary)
    return summary


def _write_json(path: Path, obj) -> None:
    """An evaluation file, written whole or not at all (a temporary file, then renamed)."""
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_text(json.dumps(obj, indent=1, default=float))
    tmp.replace(path)


def random_policy_success(env_id: str, episodes: int, seed: int = 0, env_kwargs: dict | None = None) -> float:
    """Success rate of uniform random actions on the evaluation seeds (the baseline to beat)."""
    env = gym.make(env_id, **(env_kwargs or {}))
    env.action_space.seed(seed)
    sample = lambda _obs: env.action_space.sample()  # noqa: E731
    seeds = [EVAL_SEED_BASE + seed * 1000 + i for i in range(episodes)]
    return summarize(run_episodes(sample, env_id, seeds, env_kwargs))["success_rate"]
