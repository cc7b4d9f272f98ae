"""Expert demonstrations as Minari datasets.

    python -m baselines.expert.demos --env EvaHandrail-v0 --episodes 20 --out eva/handrail-expert-v0

rolls the env's expert out (:class:`baselines.expert.PlanExpert` on the crawls,
:class:`baselines.expert.reach.ReachExpert` on ``EvaReach-v0``) with randomized starts (:class:`baselines.expert.perturb.StartKick`,
a random torso twist per seed, recorded in the env spec so ``dataset.recover_environment()``
recreates the same env) and saves observations, actions, rewards, terminations, truncations and
a fixed-shape subset of the infos (``INFO_KEYS``). Datasets go to ``MINARI_DATASETS_PATH`` (or
``--root``). ``load_demos(dataset_id)`` loads one; ``train.from_demos.load_transitions`` reads them too.
An existing dataset of that id is refused unless ``--overwrite``, and replaced only once the new
one is complete; a bad argument is refused in one line (exit status 2) before any episode. A
progress bar counts the episodes on a terminal (``--quiet``: none).

``--action-noise SIGMA`` executes the expert's action plus N(0, SIGMA^2) on its continuous entries
(:class:`baselines.expert.perturb.ActionNoise`, also in the env spec) and records the clean one: DART
data, the expert correcting drift it did not cause, for behaviour cloning. Cloned on clean demos
only, a policy leaves the demonstrated states within a few grasps and never sees how to recover
(results/rl/table.md has the numbers).

    python -m baselines.expert.demos --env EvaHandrail-v0 --episodes 250 --action-noise 0.03 --out eva/handrail-dart-v0
"""
from __future__ import annotations

import os
import sys
import tempfile
from contextlib import contextmanager
from pathlib import Path

import gymnasium as gym
import numpy as np

import eva_gym  # noqa: F401
from eva_gym.cli import (ArgumentParser, UsageError, atomic_dir, command, existing_output, integer, number, progress,
                         refuse_existing, refuse_file)
from eva_gym.episodes import EpisodeLog
from eva_gym.registration import CRAWL_IDS, ENV_SCENARIOS
from eva_gym.scenario import HANDS
from eva_gym.tasks import SUCCESS_POSITION_M

from .perturb import START_KICK, ActionNoise, StartKick, check_number
from .rollout import expert_params, solved_plan
from .policy import PlanExpert
from .reach import ReachExpert

DEFAULT_IDS = {"EvaHandrail-v0": "eva/handrail-expert-v0", "EvaMultiHandrail-v0": "eva/multihandrail-expert-v0",
               "EvaReach-v0": "eva/reach-expert-v0", "EvaCrawl-v0": "eva/crawl-expert-v0",
               "EvaCrawl-v1": "eva/crawl-expert-v1"}
"""The envs with an expert, and their default dataset ids."""
PROG = "python -m baselines.expert.demos"


def flat_info(info: dict) -> dict:
    """The recorded infos: fixed shapes and dtypes every step (Minari stacks them)."""
    return {"is_success": np.bool_(info["is_success"]),
            "failed": np.bool_(info["failure"] is not None),
            "torso_position_W": np.asarray(info["torso_position_W"], np.float64),
            "torso_rpy": np.asarray(info["torso_rpy"], np.float64),
            "goal_distance": np.float64(info["goal_distance"]),
            "latched": np.array([info["latched"][h]["held"] for h in HANDS]),
            "wrench_W": np.stack([info["wrench_W"][h] for h in HANDS]).astype(np.float64),
            "n_slips": np.int64(sum(e["kind"] == "slip" for e in info["grasp_events"])),
            "contact_impulse": np.float64(info["contact_impulse"])}


INFO_KEYS = ("is_success", "failed", "torso_position_W", "torso_rpy", "goal_distance", "latched", "wrench_W", "n_slips",
             "contact_impulse")


def _make_callback():
    from minari import StepDataCallback

    class EvaStepData(StepDataCallback):
        def __call__(self, env, obs, info, action=None, rew=None, terminated=None, truncated=None):
            return super().__call__(env, obs, flat_info(info), action, rew, terminated, truncated)

    return EvaStepData


def _check_env(env_id: str) -> None:
    if env_id not in DEFAULT_IDS:
        raise ValueError(f"env: expected one of {sorted(DEFAULT_IDS)}, got {env_id!r}")


def make_env(env_id: str, kick_v_mps: float = START_KICK[0], kick_w_radps: float = START_KICK[1], action_noise: float = 0.0,
             **kw) -> gym.Env:
    """The demo env: gym.make(env_id) with a StartKick, and an ActionNoise when ``action_noise`` > 0
    (both in env.spec, so Minari can recreate them)."""
    _check_env(env_id)
    check_number("action_noise", action_noise)
    env = StartKick(gym.make(env_id, **kw), v_mps=kick_v_mps, w_radps=kick_w_radps)
    return ActionNoise(env, sigma=action_noise) if action_noise > 0 else env


def make_expert(env_id: str, env):
    """The expert of ``env_id`` for ``env``: the planner's crawl, or the scripted reach. EvaCrawl-v0 (and v1)
    has none for the env as a whole: each episode's task is planned on its own
    (:func:`baselines.expert.labelling.label_episode`)."""
    if env_id in CRAWL_IDS:
        raise ValueError(f"make_expert: {env_id} draws a task per reset; baselines.expert.labelling.label_episode plans "
                         "and executes each episode")
    if env_id in ENV_SCENARIOS:
        sc = ENV_SCENARIOS[env_id]
        return PlanExpert(solved_plan(sc), env, expert_params(sc))
    return ReachExpert(env)


def dataset_dir(dataset_id: str) -> Path:
    """Where Minari keeps ``dataset_id`` (``MINARI_DATASETS_PATH``, else ~/.minari/datasets),
    without creating anything (minari's own lookup makes the root folder)."""
    root = os.environ.get("MINARI_DATASETS_PATH") or os.path.join(os.path.expanduser("~"), ".minari", "datasets")
    return Path(root) / dataset_id


def check_dataset_id(dataset_id: str, flag: str = "--out") -> str:
    """``dataset_id`` if Minari accepts it as a dataset id, else a :class:`~eva_gym.cli.UsageError`."""
    from minari.dataset.minari_dataset import parse_dataset_id

    try:
        if not dataset_id.strip():
            raise ValueError
        parse_dataset_id(dataset_id)
    except (ValueError, TypeError):  # minari raises TypeError for a name without -vN
        raise UsageError(f"{flag} {dataset_id!r}: expected a Minari dataset id NAMESPACE/NAME-vVERSION (letters, digits, "
                         "'-' and '_'), e.g. eva/handrail-expert-v0") from None
    return dataset_id


@contextmanager
def _datasets_root(root: Path):
    """MINARI_DATASETS_PATH set to ``root`` for the block."""
    old = os.environ.get("MINARI_DATASETS_PATH")
    os.environ["MINARI_DATASETS_PATH"] = str(root)
    try:
        yield
    finally:
        if old is None:
            os.environ.pop("MINARI_DATASETS_PATH", None)
        else:
            os.environ["MINARI_DATASETS_PATH"] = old


def collect(env_id: str, episodes: int, dataset_id: str | None = None, seed: int = 0, action_noise: float = 0.0,
            overwrite: bool = False, quiet: bool = False, workers: int = 1, address: str | None = None, **env_kw):
    """Roll the expert out for ``episodes`` seeds (seed, seed+1, ...) and create the Minari dataset.

    ``action_noise`` > 0: the env executes the expert's action plus that much Gaussian noise
    (:func:`make_env`), the dataset records the expert's own. An existing dataset of that id is
    refused (FileExistsError, before any episode) unless ``overwrite``; it is replaced only once
    the new one is complete. A progress bar counts the episodes on a terminal (not ``quiet``).
    Returns the dataset and, per episode, whether the expert succeeded (``info["is_success"]``,
    or for a crawl a final torso error within :data:`eva_gym.tasks.SUCCESS_POSITION_M`).

    ``EvaCrawl-v0`` and ``EvaCrawl-v1`` (a new task per seed; v1's the hand-yaw expert on 10-entry
    actions) are labelled by :mod:`baselines.expert.labelling`: each episode
    planned and executed as a Ray task on ``workers`` CPUs (embedded Ray, or the cluster at
    ``address``; 0: in this process), failed tasks logged, an interrupted run resumed."""
    import minari
    from minari import DataCollector

    if isinstance(episodes, bool) or not isinstance(episodes, int) or episodes < 1:
        raise ValueError(f"episodes: expected an integer >= 1, got {episodes!r}")
    _check_env(env_id)
    dataset_id = check_dataset_id(dataset_id or DEFAULT_IDS[env_id], "dataset_id")
    target = dataset_dir(dataset_id)
    if existing_output(target) is not None and not overwrite:
        raise FileExistsError(f"dataset {dataset_id}: {target} {existing_output(target)}; pass overwrite=True "
                              "(--overwrite) to replace it")
    if env_id in CRAWL_IDS:
        return _collect_crawl(env_id, episodes, dataset_id, target, seed, action_noise, overwrite, quiet, workers,
                              address, env_kw)
    env = make_env(env_id, action_noise=action_noise, **env_kw)
    col = DataCollector(env, step_data_callback=_make_callback(), record_infos=True)
    try:
        expert = make_expert(env_id, env)
        succ = []
        bar = progress(range(episodes), desc=dataset_id, unit="episode", quiet=quiet)
        for k in bar:
            obs, info = col.reset(seed=seed + k)
            log = EpisodeLog(info, seed + k)
            expert.reset()
            done = False
            while not done:
                obs, r, term, trunc, info = col.step(expert(obs, info))
                log.add(r, info)
                done = term or trunc
            ep = log.finish(env)
            succ.append(ep.success or (env_id in ENV_SCENARIOS and ep.final_position_error_m <= SUCCESS_POSITION_M))
            bar.set_postfix_str(f"expert succeeded {sum(succ)}/{len(succ)}", refresh=False)
        _ensure_namespace(dataset_id)
        name = type(expert).__name__
        with atomic_dir(target, overwrite) as tmp, tempfile.TemporaryDirectory(dir=tmp) as staging:
            with _datasets_root(Path(staging)):  # Minari writes STAGING/<id>/; moved into place complete
                col.create_dataset(dataset_id=dataset_id, algorithm_name=f"{name} ({type(expert).__module__})",
                                   author="eva-gym", code_permalink="baselines/expert/demos.py",
                                   description=f"{name} on {env_id}: {episodes} episodes, seeds {seed}..{seed + episodes - 1}, "
                                               "StartKick start perturbation"
                                               + (f", ActionNoise sigma {action_noise} on the executed actions (recorded: the "
                                                  "expert's clean ones)." if action_noise > 0 else "."))
            for part in (Path(staging) / dataset_id).iterdir():
                os.replace(part, tmp / part.name)
    finally:
        col.close()
    return minari.load_dataset(dataset_id), succ


def _ensure_namespace(dataset_id: str) -> None:
    from minari.namespace import create_namespace, list_local_namespaces

    namespace = dataset_id.rsplit("/", 1)[0] if "/" in dataset_id else None
    if namespace and namespace not in list_local_namespaces():
        create_namespace(namespace)


def _collect_crawl(env_id, episodes, dataset_id, target, seed, action_noise, overwrite, quiet, workers, address, env_kw):
    import minari

    from . import labelling

    stage = labelling.staging_dir(target)
    if overwrite:
        labelling.remove_staging(stage)
    recs = labelling.run(env_id, list(range(seed, seed + episodes)), stage, workers=workers, address=address,
                         action_noise=action_noise, env_kwargs=env_kw, quiet=quiet)
    if not recs:
        raise RuntimeError(f"{dataset_id}: no episode ran (every plan failed: {stage / 'log.jsonl'})")
    _ensure_namespace(dataset_id)
    env = make_env(env_id, action_noise=action_noise, **env_kw)
    try:
        with atomic_dir(target, overwrite) as tmp, tempfile.TemporaryDirectory(dir=tmp) as staging:
            with _datasets_root(Path(staging)):
                minari.create_dataset_from_buffers(
                    dataset_id=dataset_id, buffer=labelling.buffers(recs), env=env, algorithm_name="PlanExpert "
                    "(baselines.expert) on baselines.expert.rollout.plan_for", author="eva-gym",
                    code_permalink="baselines/expert/labelling.py",
                    description=f"PlanExpert on {env_id}: seeds {seed}..{seed + episodes - 1} ({len(recs)} planned), "
                                "a drawn task per seed (info task_seed / task_level; options.scenario), StartKick"
                                + (f", ActionNoise sigma {action_noise} (recorded: the expert's clean actions)."
                                   if action_noise > 0 else "."))
            for part in (Path(staging) / dataset_id).iterdir():
                os.replace(part, tmp / part.name)
    finally:
        env.close()
    (target / "labelling_log.jsonl").write_text((stage / "log.jsonl").read_text())
    labelling.remove_staging(stage)
    return minari.load_dataset(dataset_id), [bool(r["success"]) for r in recs]


def load_demos(dataset_id: str):
    """The Minari dataset (MINARI_DATASETS_PATH); ``.recover_environment()`` gives the env back."""
    import minari

    return minari.load_dataset(dataset_id)


def parse_args(argv=None):
    """The command line (every option here; checks that need no episode included)."""
    ap = ArgumentParser(prog=PROG, description=__doc__.splitlines()[0])
    ap.add_argument("--env", default="EvaHandrail-v0", choices=sorted(DEFAULT_IDS))
    ap.add_argument("--episodes", type=integer(1), default=10, help="episodes to record (>= 1)")
    ap.add_argument("--out", default=None, help="Minari dataset id (default per env, e.g. eva/handrail-expert-v0)")
    ap.add_argument("--overwrite", action="store_true", help="replace an existing dataset of that id")
    ap.add_argument("--seed", type=integer(0), default=0, help="first reset seed (>= 0)")
    ap.add_argument("--root", default=None, help="datasets folder (sets MINARI_DATASETS_PATH)")
    ap.add_argument("--action-noise", type=number(0), default=0.0, metavar="SIGMA",
                    help="execute the expert's action + N(0, SIGMA^2) on its continuous entries, record the clean one (DART)")
    ap.add_argument("--workers", type=integer(0), default=1,
                    help="EvaCrawl-v0/v1: Ray workers, one CPU each (embedded Ray; 0: no Ray, in this process)")
    ap.add_argument("--address", default=None, help="EvaCrawl-v0/v1: join the Ray cluster at this address (ray.init(address))")
    ap.add_argument("--level", nargs="+", type=integer(0), default=None, metavar="L",
                    help="EvaCrawl-v0/v1: the generator level(s) the tasks are drawn from (a list: uniformly per task; default 0)")
    ap.add_argument("--quiet", action="store_true", help="no progress bar")
    a = ap.parse_args(argv)
    if a.level is not None:
        from eva_gym.generator import LEVELS

        if a.env not in CRAWL_IDS:
            raise UsageError(f"--level: only for --env {' or '.join(CRAWL_IDS)} (the task family), not {a.env}")
        bad = [lv for lv in a.level if lv not in LEVELS]
        if bad or len(set(a.level)) != len(a.level):
            raise UsageError(f"--level: expected distinct levels among {list(LEVELS)}, got {a.level}")
    if a.env not in CRAWL_IDS and (a.workers != 1 or a.address):
        raise UsageError(f"--workers / --address: only for --env {' or '.join(CRAWL_IDS)} (its tasks are planned in "
                         f"parallel), not {a.env}")
    a.out = check_dataset_id(DEFAULT_IDS[a.env] if a.out is None else a.out)
    if a.root is not None:
        if not a.root.strip():
            raise UsageError("--root '': expected a folder path")
        refuse_file(a.root, "--root")
    return a


@command(PROG)
def main(argv=None) -> int:
    a = parse_args(argv)
    if a.root:
        os.environ["MINARI_DATASETS_PATH"] = a.root
    target = dataset_dir(a.out)
    refuse_existing(target, a.overwrite, shown=f"{a.out} (dataset folder {target})")
    level = {} if a.level is None else {"level": a.level[0] if len(a.level) == 1 else list(a.level)}
    ds, succ = collect(a.env, a.episodes, a.out, a.seed, action_noise=a.action_noise, overwrite=a.overwrite, quiet=a.quiet,
                       workers=a.workers, address=a.address, **level)
    print(f"{ds.spec.dataset_id}: {ds.total_episodes} episodes, {ds.total_steps} steps, "
          f"expert succeeded in {sum(succ)}/{len(succ)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
