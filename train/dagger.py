"""DAgger on SB3's policies: the planner's expert relabels the states the learner visits.

    python -m train.dagger --env EvaHandrail-v0 [--preset dagger|bc] [--out DIR] [--seed S] [--workers W]
                           [--hyperparams key=value ...]

Iteration 0 rolls the expert out itself (with ``demo_action_noise``: DART) on ``demo_episodes``
kicked starts, or reads a Minari dataset (``demos``), and behaviour-clones a PPO policy on it
(``iterations=0``: behaviour cloning alone). Every later iteration rolls out a
mixture: at each step the expert's action is executed with probability ``beta`` (``beta0`` in
iteration 1, times ``beta_decay`` per iteration), the learner's deterministic action otherwise. In
every step of every episode the expert is asked what it would do in the state the robot is in, and
that label is recorded, with the episode's own plan (the expert is stateful: its plan clock,
integrators and grasp logic follow the executed state, as in DART). The aggregate of all labels is
cloned again (``bc_epochs_per_iteration`` more epochs, warm-started), and so on (Ross et al. 2011).

The run folder is an ordinary PPO run (:func:`train.run.load_run` loads it; ``python -m
train.evaluate RUN``, :mod:`train.policies` and ``python -m train --init-from`` take it):
``model.zip``, ``vecnormalize.pkl`` (observation statistics of iteration 0's data, then frozen),
``config.yml`` (the resolved settings under ``dagger``), ``dagger.json`` (per iteration: episodes,
labels, learner and takeover steps, how often the episodes reached the goal, BC loss),
``labels.npz`` (what was labelled here: ``observations`` as float32, the expert's ``labels``,
``iteration``; rows read from ``demos`` datasets stay there) and the evaluation files of
:func:`train.run.train` (``evaluations.json``, ``eval_curve.png``; x axis: env steps collected).

Settings live in ``train/hyperparams/dagger.yml`` (per env id); :class:`DaggerConfig` checks them.
``--preset bc`` is behaviour cloning alone on DART demonstrations made in the run, with
``train/hyperparams/bc.yml``'s entry on top (the settings measured for it; on EvaHandrail-v0 160
demonstrations reach the goal from 7-8 of 8 kicked starts, results/rl/bc_scaling/).
Every episode's task is planned as the expert plans it (:func:`baselines.expert.rollout.plan_for`,
cached per scenario): a fixed id's own, a ``scenario=`` of ``env_kwargs`` (any YAML file), or the
crawl family's (``EvaCrawl-v0``/``v1``) drawn task; a task the planner cannot solve is skipped
and counted.
"""
from __future__ import annotations

import dataclasses
import json
import sys
import time
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np
import yaml

from eva_gym import cli
from train.config import _BOOL, VALUE_KINDS, ConfigError, _int, _num, check_values, parse_override, policy_kwargs

PROG = "python -m train.dagger"
RETRAIN = ("warm", "scratch")
_MAPPING = ("a mapping", lambda v: isinstance(v, dict))
DAGGER_KINDS = {
    **{k: VALUE_KINDS[k] for k in ("bc_epochs", "bc_batch_size", "bc_learning_rate", "bc_lr_schedule", "bc_release_weight")},
    **{k: _int(1) for k in ("demo_episodes", "episodes_per_iteration", "bc_epochs_per_iteration")},
    **{k: _int(0) for k in ("iterations", "eval_episodes")},
    **{k: _num(0) for k in ("demo_action_noise", "takeover_drift_m")},
    **{k: _num(0, hi=1) for k in ("beta0", "beta_decay")},
    **{k: _BOOL for k in ("eval_every_iteration", "takeover_grasp")},
    "retrain": (" or ".join(RETRAIN), lambda v: v in RETRAIN),
    "env_kwargs": _MAPPING, "expert": _MAPPING,
}
"""What each DAgger setting may be (words, test), in :func:`train.config.check_values`' form."""


@dataclass
class DaggerConfig:
    """DAgger's settings: the values live in ``train/hyperparams/dagger.yml`` (per env id, every
    field; :func:`resolve` reads them), units in the names."""

    demo_episodes: int
    """Iteration 0: expert-executed episodes."""
    demo_action_noise: float
    """...executed with this much Gaussian action noise (DART; 0: clean)."""
    iterations: int
    """DAgger iterations after iteration 0."""
    episodes_per_iteration: int
    beta0: float
    """Probability that a step executes the expert's action, in iteration 1."""
    beta_decay: float
    """beta of iteration i: beta0 * beta_decay ** (i - 1)."""
    bc_epochs: int
    """Epochs of the clone on iteration 0's data."""
    bc_epochs_per_iteration: int
    """Epochs on the aggregate after each iteration (``retrain: warm``)."""
    retrain: str
    """After each iteration: "warm", continue the clone on the aggregate for
    ``bc_epochs_per_iteration`` epochs; "scratch", clone a fresh policy on it for ``bc_epochs``
    (Ross et al.'s DAgger; the observation statistics stay iteration 0's either way)."""
    bc_batch_size: int
    bc_learning_rate: float
    bc_lr_schedule: str
    """"constant" or "cosine" (annealed to 0 over each clone's epochs)."""
    bc_release_weight: float
    """Loss weight of the labels that open a held hand (:func:`train.from_demos.release_weights`; 1: none)."""
    policy_kwargs: str
    takeover_drift_m: float
    """The expert takes the step over (HG-DAgger's intervention, Kelly et al. 2019) while the torso
    is farther than this from the plan's reference (m; 0: never), so that the labels come from
    states near the plan, where the expert recovers (it keeps its grasp schedule whatever the
    torso does). Measured (results/rl/dagger/README.md): closer evaluations than without it, still no
    learner that reaches the goal on its own."""
    takeover_grasp: bool
    """The expert also takes the step over when the learner's grasp command on a held hand
    disagrees with its own (a release it would not make, or a hold past its release)."""
    eval_episodes: int
    """Kicked evaluation episodes after the last iteration (on seeds kept apart from training)."""
    eval_every_iteration: bool
    """Also evaluate after iteration 0 and every iteration (the learning curve; costs episodes)."""
    env_kwargs: dict = dataclasses.field(default_factory=dict)
    demos: str | list | None = None
    """Local Minari datasets of this env id (``python -m baselines.expert.demos``; one id or a list)
    as iteration 0's data, instead of collecting ``demo_episodes`` here (then not read)."""
    expert: dict = dataclasses.field(default_factory=dict)
    """:class:`baselines.expert.policy.ExpertParams` fields that the labelling expert changes
    (on top of :func:`baselines.expert.rollout.expert_params` of the task)."""

    def check(self) -> "DaggerConfig":
        """ConfigError naming the first value :data:`DAGGER_KINDS` cannot judge and is not allowed
        (the datasets, the expert's fields, the policy's arguments); returns self. :func:`resolve`
        checks the rest by the table first."""
        ids = self.demos if isinstance(self.demos, list) else [self.demos]
        if self.demos is not None and (not ids or not all(isinstance(d, str) and d.strip() for d in ids)):
            raise ConfigError(f"dagger demos: expected a Minari dataset id, a list of them, or null, got {self.demos!r}")
        from baselines.expert.policy import ExpertParams

        names = {f.name for f in dataclasses.fields(ExpertParams)}
        bad = sorted(set(self.expert) - names)
        if bad:
            raise ConfigError(f"dagger expert: unknown ExpertParams field(s) {bad}; allowed: {', '.join(sorted(names))}")
        try:
            ExpertParams(**self.expert).check()
        except ValueError as e:
            raise ConfigError(f"dagger expert: {e}") from None
        policy_kwargs(self.policy_kwargs)  # parses, or ConfigError
        return self

    def demo_ids(self) -> list[str]:
        """``demos`` as a list of dataset ids (empty: collect iteration 0 here)."""
        return [] if self.demos is None else [self.demos] if isinstance(self.demos, str) else list(self.demos)

    def beta(self, iteration: int) -> float:
        """Probability of the expert's action in ``iteration`` (0: the expert alone)."""
        return 1.0 if iteration == 0 else float(self.beta0 * self.beta_decay ** (iteration - 1))


PRESETS = {"dagger": (), "bc": ("bc.yml",)}
"""``--preset``: the files read on top of ``train/hyperparams/dagger.yml``'s entry, in order.
``bc``: behaviour cloning on DART demonstrations that the run makes itself (DAgger's iteration 0
alone), with the settings measured for it (``bc.yml``: only what differs from DAgger's)."""


def _entry(path: Path, env_id: str) -> dict:
    table = yaml.safe_load(path.read_text()) or {}
    if env_id not in table:
        raise ConfigError(f"{path.name}: no entry for {env_id!r}; entries: {', '.join(table)}")
    return dict(table[env_id] or {})


def resolve(env_id: str, overrides: dict | None = None, path: Path | None = None, preset: str = "dagger") -> DaggerConfig:
    """The DAgger settings of ``env_id``: the file's entry, the ``preset``'s files' entries
    (:data:`PRESETS`), then ``overrides``, checked."""
    if preset not in PRESETS:
        raise ConfigError(f"preset: expected one of {', '.join(PRESETS)}, got {preset!r}")
    here = resources.files("train") / "hyperparams"
    path = Path(path or here / "dagger.yml")
    entry = _entry(path, env_id)
    for name in PRESETS[preset]:
        entry.update(_entry(Path(here / name), env_id))
    entry.update(overrides or {})
    fields = dataclasses.fields(DaggerConfig)
    names = {f.name for f in fields}
    unknown = sorted(set(entry) - names)
    if unknown:
        raise ConfigError(f"dagger {env_id}: unknown setting(s) {unknown}; allowed: {', '.join(sorted(names))}")
    missing = [f.name for f in fields if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING
               and f.name not in entry]
    if missing:
        raise ConfigError(f"{path.name} {env_id}: missing setting(s) {missing}")
    check_values(entry, f"{path.name} {env_id}:", overrides, DAGGER_KINDS)  # YAML's 4.0 becomes 4
    return DaggerConfig(**entry).check()


# ----------------------------------------------------------------------------- the expert per episode
class EpisodeExpert:
    """The expert of the task ``env`` was reset to: its scenario planned by
    :func:`baselines.expert.rollout.plan_for` (cached per scenario and action space; a fixed crawl
    id's own task, a ``scenario=`` given in ``env_kwargs``, or the crawl family's drawn task), with
    :func:`~baselines.expert.rollout.expert_params` of the env's action space and ``overrides``.
    ``start(info)`` returns the expert for that episode (reset), or None when the planner could
    not solve the task."""

    def __init__(self, env_id: str, env, overrides: dict | None = None):
        self.env_id, self.env, self.overrides = env_id, env, dict(overrides or {})

    def start(self, info: dict):
        from baselines.expert.policy import PlanExpert
        from baselines.expert.rollout import expert_params, plan_for

        u = self.env.unwrapped
        res = plan_for(u.scenario, u.hand_yaw)
        if not res.success:
            return None
        expert = PlanExpert(res.plan, self.env, expert_params(u.scenario, hand_yaw=u.hand_yaw, **self.overrides))
        expert.reset()
        return expert


def collect_episode(env, experts: EpisodeExpert, seed: int, beta: float, learner=None, rng=None,
                    takeover_drift_m: float = 0.0, takeover_grasp: bool = False) -> dict | None:
    """One episode from ``reset(seed=seed)``: each step executes the expert's action with
    probability ``beta``, else ``learner(obs)``, unless the expert takes over
    (:attr:`DaggerConfig.takeover_drift_m`, :attr:`DaggerConfig.takeover_grasp`); returns the
    visited observations, the expert's labels, how many steps the learner and the takeovers
    acted, and the outcome (None if the task has no plan)."""
    from eva_gym.episodes import EpisodeLog

    obs, info = env.reset(seed=int(seed))
    expert = experts.start(info)
    if expert is None:
        return None
    log = EpisodeLog(info, int(seed))
    rng = rng or np.random.default_rng(seed)
    u = env.unwrapped
    latched_at = u.observation_structure["latched"]
    obs_l, lab_l, own, taken = [], [], 0, 0
    while True:
        label = np.asarray(expert(obs, info), dtype=np.float32)
        obs_l.append(np.asarray(obs, np.float64))
        lab_l.append(label)
        if learner is None or rng.random() < beta:
            a = label
        else:
            a = np.asarray(learner(obs), dtype=np.float32)
            held = np.asarray(obs[latched_at]) > 0.5
            g = list(u.grasp_action_indices)
            off = takeover_drift_m > 0 and np.linalg.norm(
                u.data.xpos[u.torso_body_id] - expert.reference(expert.plan_time(), blend=False)[0]) > takeover_drift_m
            if off or (takeover_grasp and np.any(held & ((a[g] > 0) != (label[g] > 0)))):
                a, taken = label, taken + 1
            else:
                own += 1
        obs, r, term, trunc, info = env.step(a)
        log.add(r, info)
        if term or trunc:
            break
    ep = log.finish(env)
    return {"obs": np.asarray(obs_l), "labels": np.asarray(lab_l), "learner_steps": own, "takeover_steps": taken,
            "steps": len(lab_l),
            "success": bool(ep.success), "failure": ep.failure, "final_position_error_m": float(ep.final_position_error_m)}


_DEMO_ENVS: dict = {}
"""This process's demo envs of :func:`demo_episode`, one per (env id, noise, env settings): a Ray
worker is long-lived, and building the env (the model, its compile) costs more than an episode."""


def demo_episode(env_id: str, seed: int, action_noise: float, env_kwargs: dict | None, expert: dict | None = None) -> dict:
    """One of iteration 0's expert episodes (a Ray task of :func:`collect_demos`), in this process's
    demo env of those settings (reset by the seed, as one env is in :func:`train_dagger`):
    :func:`collect_episode`'s record with ``seed`` and ``ok`` (False: the task has no plan)."""
    from baselines.expert.demos import make_env

    key = (env_id, float(action_noise), repr(sorted((env_kwargs or {}).items())))
    env = _DEMO_ENVS.get(key)
    if env is None:
        env = _DEMO_ENVS[key] = make_env(env_id, action_noise=action_noise, **(env_kwargs or {}))
    rec = collect_episode(env, EpisodeExpert(env_id, env, expert), seed, 1.0)
    return {"seed": int(seed), "ok": False, "success": False} if rec is None else {"seed": int(seed), "ok": True, **rec}


def collect_demos(env_id: str, cfg: "DaggerConfig", seeds: list[int], workers: int, bar=None) -> list[dict | None]:
    """Iteration 0's expert episodes (DART with ``cfg.demo_action_noise``) on ``workers`` Ray
    workers (:func:`baselines.expert.labelling.run_tasks`; embedded Ray), in seed order: the same
    records :func:`collect_episode` makes in this process (None: no plan). A worker's error is
    raised here, naming the seed."""
    import functools

    from baselines.expert.labelling import run_tasks

    got: dict[int, dict] = {}

    def finish(rec: dict) -> None:
        got[int(rec["seed"])] = rec
        if bar is not None:
            bar.update()

    run_tasks(functools.partial(demo_episode, expert=dict(cfg.expert)), env_id, list(seeds), workers, None,
              cfg.demo_action_noise, dict(cfg.env_kwargs), finish)
    bad = [r for r in got.values() if r.get("failure_class") in ("error", "worker_died")]
    if bad:
        raise RuntimeError(f"dagger {env_id}: demonstration seed {bad[0]['seed']} failed: {bad[0]['reason']}")
    return [got[s] if got[s]["ok"] else None for s in seeds]


def is_finished_run(run_dir: Path, env_id: str, seed: int, overrides: dict | None = None, preset: str = "dagger") -> bool:
    """Whether ``run_dir`` holds a finished :func:`train_dagger` run of ``env_id`` and ``seed`` with
    today's settings of ``preset`` and ``overrides`` (its ``config.yml``; as
    :func:`train.run.is_finished_run` does for ``python -m train``)."""
    cfg_path = Path(run_dir) / "config.yml"
    if not cfg_path.exists():
        return False
    done = yaml.safe_load(cfg_path.read_text()) or {}
    return (done.get("method") == "dagger" and done.get("env_id") == env_id and done.get("seed") == seed
            and done.get("dagger") == dataclasses.asdict(resolve(env_id, overrides, preset=preset)))


# ----------------------------------------------------------------------------- the loop
def check_env(env_id: str) -> None:
    """ConfigError unless ``env_id`` is a task the planner's expert can label (a crawl id)."""
    from baselines.expert.demos import DEFAULT_IDS

    if env_id not in DEFAULT_IDS or env_id == "EvaReach-v0":
        crawl = sorted(k for k in DEFAULT_IDS if k != "EvaReach-v0")
        raise ConfigError(f"env: DAgger needs the planner's expert; expected one of {crawl}, got {env_id!r}")


def train_dagger(env_id: str, out: Path, seed: int = 0, overrides: dict | None = None, overwrite: bool = False,
                 progress: bool = True, preset: str = "dagger", workers: int = 0) -> Path:
    """Run DAgger (module docstring) into the run folder ``out``; returns it. Settings (``preset``, then
    ``overrides``: :func:`resolve`) are checked before anything is built; the folder is written whole
    or not at all (:func:`eva_gym.cli.atomic_dir`). ``workers`` > 0: iteration 0's own expert
    episodes run on that many Ray workers (:func:`collect_demos`; the same episodes, seed by seed),
    0: in this process."""
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 0:
        raise ConfigError(f"workers: expected an integer >= 0, got {workers!r}")
    import gymnasium as gym

    import eva_gym  # noqa: F401
    from eva_gym.cli import atomic_dir
    from eva_gym.registration import CRAWL_IDS

    check_env(env_id)
    cfg = resolve(env_id, overrides, preset=preset)
    from train.from_demos import load_transitions

    probe = gym.make(env_id, **cfg.env_kwargs)
    want, u = probe.observation_space.shape[0], probe.unwrapped
    probe.close()
    if env_id not in CRAWL_IDS:  # one task for the whole run: an unsolvable one is refused before any episode
        from baselines.expert.rollout import plan_for

        res = plan_for(u.scenario, u.hand_yaw)  # cached: the episodes reuse this solve
        if not res.success:
            raise ConfigError(f"dagger {env_id}: the planner cannot solve the task {u.scenario.name!r}, so there is "
                              f"no expert to label it: {res.reason}")
    datasets = []
    for ds in cfg.demo_ids():
        datasets.append(load_transitions(ds))  # a missing dataset is refused here, before anything is built
        if datasets[-1].obs.shape[1] != want:
            raise ConfigError(f"dagger demos {ds!r}: observations of size {datasets[-1].obs.shape[1]}, {env_id} has {want}")
    out = Path(out)
    with atomic_dir(out, overwrite) as tmp:
        _dagger_into(tmp, out.name, env_id, cfg, seed, progress, datasets, workers)
    return out


def _dagger_into(out: Path, name: str, env_id: str, cfg: DaggerConfig, seed: int, show: bool, datasets: list,
                 workers: int = 0) -> None:
    """The run of :func:`train_dagger` into ``out``; ``datasets``: the Transitions of ``cfg.demos``."""
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    import gymnasium as gym

    from baselines.expert.demos import make_env
    from baselines.expert.perturb import START_KICK
    from eva_gym.cli import progress
    from train.from_demos import FrozenRunningMeanStd, Transitions, behaviour_clone, release_weights
    from train.policy_eval import EVAL_SEED_BASE, run_episodes, sb3_policy, summarize
    from train.run import _versions, _write_curve

    torch.set_num_threads(1)
    env = make_env(env_id, action_noise=0.0, **cfg.env_kwargs)
    noisy = make_env(env_id, action_noise=cfg.demo_action_noise, **cfg.env_kwargs) if cfg.demo_action_noise > 0 else env
    envs = [env] if noisy is env else [env, noisy]
    venv = VecNormalize(DummyVecEnv([lambda: gym.make(env_id, **cfg.env_kwargs)]), norm_obs=True, norm_reward=False)
    u = env.unwrapped
    weights = lambda d: release_weights(d, u.observation_structure["latched"], u.grasp_action_indices,  # noqa: E731
                                        cfg.bc_release_weight)
    def new_model(k: int):
        return PPO("MlpPolicy", venv, seed=seed + k, policy_kwargs=policy_kwargs(cfg.policy_kwargs), device="cpu")

    model = new_model(0)
    learner = lambda o: sb3_policy(model, venv)(o)  # noqa: E731  (the current model, after a scratch retrain too)
    rng = np.random.default_rng(seed)
    eval_seeds = [EVAL_SEED_BASE + 700_000 + seed * 1000 + i for i in range(cfg.eval_episodes)]
    total = (0 if cfg.demos else cfg.demo_episodes) + cfg.iterations * cfg.episodes_per_iteration
    bar = progress(total=total, desc=f"dagger {env_id}", unit="episode", quiet=not show)
    obs_all, lab_all, it_all, log, curve = [], [], [], [], []
    steps = 0
    next_seed = seed * 100_000
    t_start = time.perf_counter()

    def evaluate(it: int) -> None:
        if not cfg.eval_episodes:
            return
        s = summarize(run_episodes(learner, env_id, eval_seeds, cfg.env_kwargs, start_kick=START_KICK))
        curve.append({"timesteps": steps, "iteration": it, "success_rate": s["success_rate"],
                      "return_mean": s["return_mean"], "final_position_error_m": s["final_position_error_m"],
                      "wall_time_s": time.perf_counter() - t_start})
        _write_curve(out, curve, name)

    try:
        for it in range(cfg.iterations + 1):
            beta = cfg.beta(it)
            n = cfg.demo_episodes if it == 0 else cfg.episodes_per_iteration
            e = noisy if it == 0 else env
            row = {"iteration": it, "beta": beta, "episodes": 0, "skipped": 0, "learner_steps": 0, "takeover_steps": 0,
                   "labels": 0, "success": 0}
            if it == 0 and datasets:
                for tr in datasets:
                    obs_all.append(np.asarray(tr.obs, np.float64))
                    lab_all.append(np.asarray(tr.actions, np.float32))
                    it_all.append(np.zeros(len(tr), np.int16))
                    steps += len(tr)
                    row["labels"] += len(tr)
                row["datasets"] = cfg.demo_ids()
                n = 0
            parallel = it == 0 and workers > 0 and n > 0
            if parallel:  # the expert alone: the same episodes, seed by seed, on Ray workers
                done = collect_demos(env_id, cfg, list(range(next_seed, next_seed + n)), workers, bar)
            for k in range(n):
                if parallel:
                    rec = done[k]
                else:
                    rec = collect_episode(e, EpisodeExpert(env_id, e, cfg.expert), next_seed, beta,
                                          None if it == 0 else learner, rng, cfg.takeover_drift_m, cfg.takeover_grasp)
                    bar.update()
                next_seed += 1
                if rec is None:
                    row["skipped"] += 1
                    continue
                obs_all.append(rec["obs"])
                lab_all.append(rec["labels"])
                it_all.append(np.full(len(rec["obs"]), it, np.int16))
                steps += rec["steps"]
                row["episodes"] += 1
                row["learner_steps"] += rec["learner_steps"]
                row["takeover_steps"] += rec["takeover_steps"]
                row["labels"] += rec["steps"]
                row["success"] += int(rec["success"])
                bar.set_postfix_str(f"it {it} beta {beta:.2f} reached {row['success']}/{row['episodes']}", refresh=False)
            if not obs_all:
                raise RuntimeError(f"dagger {env_id}: no episode had a plan in iteration 0 ({row['skipped']} skipped)")
            demos = Transitions.of_labels(np.concatenate(obs_all), np.concatenate(lab_all))
            if it == 0:  # iteration 0's statistics, then frozen: later data must not move the clone's inputs
                losses = behaviour_clone(model, demos, cfg.bc_epochs, cfg.bc_batch_size, cfg.bc_learning_rate,
                                         vecnormalize=venv, seed=seed, lr_schedule=cfg.bc_lr_schedule,
                                         weights=weights(demos), progress=show)
                venv.obs_rms = FrozenRunningMeanStd.of(venv.obs_rms)
            else:
                if cfg.retrain == "scratch":
                    model = new_model(it)
                epochs = cfg.bc_epochs if cfg.retrain == "scratch" else cfg.bc_epochs_per_iteration
                losses = behaviour_clone(model, demos, epochs, cfg.bc_batch_size, cfg.bc_learning_rate,
                                         vecnormalize=venv, seed=seed + it, set_statistics=False,
                                         lr_schedule=cfg.bc_lr_schedule, weights=weights(demos), progress=show)
            row["bc_loss"] = float(losses[-1])
            row["wall_time_s"] = time.perf_counter() - t_start
            log.append(row)
            (out / "dagger.json").write_text(json.dumps(log, indent=1))
            if cfg.eval_every_iteration or it == cfg.iterations:
                evaluate(it)
    finally:
        bar.close()
        for e in envs:
            e.close()
    wall = time.perf_counter() - t_start
    here = np.concatenate(it_all) >= (1 if cfg.demos else 0)  # a dataset's rows stay in the dataset
    np.savez_compressed(out / "labels.npz", observations=np.concatenate(obs_all)[here].astype(np.float32),
                        labels=np.concatenate(lab_all)[here], iteration=np.concatenate(it_all)[here])
    venv.training = False
    model.save(out / "model.zip")
    venv.save(str(out / "vecnormalize.pkl"))
    venv.close()
    resolved = {"algo": "ppo", "method": "dagger", "env_id": env_id, "seed": seed, "timesteps": steps, "demos": cfg.demos,
                "hyperparams": {"policy": "MlpPolicy", "normalize": True, "policy_kwargs": cfg.policy_kwargs},
                "dagger": dataclasses.asdict(cfg), "env_kwargs": dict(cfg.env_kwargs), "eval_seeds": eval_seeds,
                "eval_start_kick": list(START_KICK), "wall_time_s": wall, "versions": _versions()}
    (out / "config.yml").write_text(yaml.safe_dump(resolved, sort_keys=False))


# ----------------------------------------------------------------------------- command line
def parse_args(argv=None):
    p = cli.ArgumentParser(prog=PROG, description=__doc__.splitlines()[0])
    p.add_argument("--env", required=True, help="EvaHandrail-v0, EvaMultiHandrail-v0, EvaCrawl-v0, EvaCrawl-v1")
    p.add_argument("--seed", type=cli.integer(0), default=0)
    p.add_argument("--out", default=None, help="run folder (default: runs/{preset}_{env}_s{seed})")
    p.add_argument("--overwrite", action="store_true", help="replace an existing run folder")
    p.add_argument("--preset", choices=list(PRESETS), default="dagger",
                   help="dagger: train/hyperparams/dagger.yml; bc: behaviour cloning alone on DART demonstrations "
                        "made in the run, dagger.yml's entry with train/hyperparams/bc.yml's on top")
    p.add_argument("--hyperparams", nargs="*", default=[], metavar="KEY=VALUE",
                   help="override the preset's settings (e.g. iterations=6 beta0=0.3)")
    p.add_argument("--workers", type=cli.integer(0), default=0,
                   help="iteration 0's own expert episodes on this many Ray workers (embedded Ray; 0: in this process)")
    p.add_argument("--no-progress", "--quiet", action="store_true", help="no progress bar")
    return p.parse_args(argv)


@cli.command(PROG, user_errors=(ConfigError,))
def main(argv=None) -> int:
    a = parse_args(argv)
    overrides = dict(parse_override(h) for h in a.hyperparams)
    resolve(a.env, overrides, preset=a.preset)  # refuse a bad setting before anything is built
    out = Path(a.out or f"runs/{a.preset}_{a.env}_s{a.seed}")
    cli.refuse_existing(out, a.overwrite)
    train_dagger(a.env, out, a.seed, overrides, a.overwrite, progress=not a.no_progress, preset=a.preset,
                 workers=a.workers)
    rows = json.loads((out / "dagger.json").read_text())
    ev = out / "evaluations.json"
    last = json.loads(ev.read_text())[-1] if ev.exists() else None
    print(f"run saved to {out}/: {len(rows) - 1} DAgger iterations, {sum(r['labels'] for r in rows)} labels"
          + (f"; kicked evaluation: success {last['success_rate']:.2f}, final error {last['final_position_error_m']:.3f} m"
             if last else ""))
    return 0


if __name__ == "__main__":
    sys.exit(main())
