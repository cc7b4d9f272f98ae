"""Labelling at scale: plan and execute ``EvaCrawl-v0`` tasks in parallel as Ray tasks, into a Minari dataset.

    python -m baselines.expert.demos --env EvaCrawl-v0 --episodes 200 --workers 2 [--address ADDR] --out eva/crawl-expert-v0

Each episode is one Ray task (:func:`label_episode`): reset the demo env (StartKick, optional
ActionNoise, :func:`baselines.expert.demos.make_env`) with the episode's seed, which draws the task
(``info["task_seed"]``, ``info["task_level"]``: ``eva_gym.generator.generate(seed, level)`` is the
scenario, recorded in every step's infos and, as YAML, in the episode's ``options``), plan it
(:func:`baselines.expert.rollout.plan_for`), run :class:`baselines.expert.PlanExpert` on it and return
the recorded arrays. Ray runs embedded by default (``ray.init()`` in this process: nothing to
start); ``address`` joins a running cluster with the same call. ``workers=0`` runs in this
process without Ray (what the tests and a one-core machine use).

- **Solver reuse.** A Ray worker is a long-lived process: the planner's solver cache
  (:data:`baselines.planner.formulation._SOLVER_CACHE`, keyed by
  :meth:`~baselines.planner.formulation.Formulation.structure_key`) serves every later task of
  the same NLP structure. What forces a build: another N, another first hand or event order,
  another kind of graspable per grasp (rail or surface), other planner parameters or Eq. 9
  weights, a sloped or graspable surface of another shape. Rail geometry, start, goal, T,
  surface height and the rails under the torso are numbers (parameters and bounds): no rebuild.
- **Failures.** A task whose plan fails, or whose worker dies, is logged (``log.jsonl`` in the
  staging folder: seed, task, failure class, reason) and the run goes on; the dataset holds the
  episodes that ran (a failed *execution* is kept: it is a demonstration of what the expert did).
- **Resume.** Finished episodes are written one file each into ``<dataset folder>.partial/``;
  running the same command again skips them (``overwrite`` starts afresh). The dataset is
  created only once every episode has run, then the staging folder is removed.
"""
from __future__ import annotations

import json
import os
import shutil
import time
import traceback
from pathlib import Path

import numpy as np
import yaml

from baselines.expert.demos import flat_info, make_env  # demos imports this module only inside a function
from baselines.expert.policy import PlanExpert
from baselines.expert.rollout import expert_params, plan_for
from eva_gym.episodes import EpisodeLog

STAGING_SUFFIX = ".partial"


def label_episode(env_id: str, seed: int, action_noise: float = 0.0, env_kwargs: dict | None = None) -> dict:
    """One expert episode on the task ``reset(seed=seed)`` draws; plain data (picklable for Ray).

    Returns ``{"seed", "task", "level", "task_seed", "scenario" (YAML), "ok", "success",
    "failure_class", "reason", "wall_s", "plan_s"}`` and, when the plan succeeded, the episode's
    ``observations`` (T+1, ...), ``actions``, ``rewards``, ``terminations``, ``truncations`` (T)
    and ``infos`` (a dict of (T+1, ...) arrays, :data:`baselines.expert.demos.INFO_KEYS` plus the task)."""
    t0 = time.perf_counter()
    env = make_env(env_id, action_noise=action_noise, **(env_kwargs or {}))
    try:
        obs, info = env.reset(seed=seed)
        u = env.unwrapped
        sc = u.scenario
        out = {"seed": int(seed), "task": sc.name, "level": int(info["task_level"]), "task_seed": int(info["task_seed"]),
               "scenario": yaml.safe_dump(sc.to_dict(), sort_keys=False)}
        t1 = time.perf_counter()
        hand_yaw = u.hand_yaw  # the hand-yaw expert on an env with hand_yaw=True
        res = plan_for(sc, hand_yaw)
        out["plan_s"] = time.perf_counter() - t1
        if not res.success:
            return {**out, "ok": False, "success": False, "failure_class": "plan_failed", "reason": res.reason,
                    "wall_s": time.perf_counter() - t0}
        expert = PlanExpert(res.plan, env, expert_params(sc, hand_yaw=hand_yaw))
        expert.reset()
        log = EpisodeLog(info, int(seed))
        obs_l, act_l, rew_l, term_l, trunc_l, inf_l = [obs], [], [], [], [], [_task_info(info)]
        done = False
        while not done:
            a = np.asarray(expert(obs, info), dtype=np.float32)
            obs, r, term, trunc, info = env.step(a)
            log.add(r, info)
            obs_l.append(obs), act_l.append(a), rew_l.append(float(r)), term_l.append(bool(term))
            trunc_l.append(bool(trunc)), inf_l.append(_task_info(info))
            done = term or trunc
        ep = log.finish(env)
        return {**out, "ok": True, "success": ep.success,
                "failure_class": None if ep.success else (ep.failure or "drift"),
                "reason": "" if ep.success else f"final torso error {ep.final_position_error_m:.3f} m",
                "wall_s": time.perf_counter() - t0,
                "observations": np.asarray(obs_l), "actions": np.asarray(act_l), "rewards": np.asarray(rew_l),
                "terminations": np.asarray(term_l), "truncations": np.asarray(trunc_l),
                "infos": {k: np.asarray([d[k] for d in inf_l]) for k in inf_l[0]}}
    finally:
        env.close()


def _task_info(info: dict) -> dict:
    """:func:`baselines.expert.demos.flat_info` plus the task (called every step)."""
    flat = flat_info(info)
    flat["task_seed"] = np.int64(info["task_seed"])
    flat["task_level"] = np.int64(info["task_level"])
    return flat


# ----------------------------------------------------------------------------- staging (resume)
def staging_dir(target: Path) -> Path:
    return target.with_name(target.name + STAGING_SUFFIX)


def _episode_file(stage: Path, seed: int) -> Path:
    return stage / "episodes" / f"seed_{seed:09d}.npz"


def _save_episode(stage: Path, rec: dict) -> None:
    """Write one finished episode atomically (a temporary name, then rename)."""
    path = _episode_file(stage, rec["seed"])
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp.npz")
    arrays = {k: rec[k] for k in ("observations", "actions", "rewards", "terminations", "truncations")}
    arrays.update({f"info__{k}": v for k, v in rec["infos"].items()})
    meta = {k: rec[k] for k in rec if k not in arrays and k != "infos"}
    np.savez(tmp, meta=np.array(json.dumps(meta, default=float)), **arrays)
    os.replace(tmp, path)


def _load_episode(path: Path) -> dict:
    with np.load(path, allow_pickle=False) as z:
        rec = json.loads(str(z["meta"]))
        for k in ("observations", "actions", "rewards", "terminations", "truncations"):
            rec[k] = z[k]
        rec["infos"] = {k[len("info__"):]: z[k] for k in z.files if k.startswith("info__")}
    return rec


def _log(stage: Path, rec: dict) -> None:
    stage.mkdir(parents=True, exist_ok=True)
    with open(stage / "log.jsonl", "a") as f:
        f.write(json.dumps({k: rec.get(k) for k in ("seed", "task", "level", "task_seed", "ok", "success",
                                                      "failure_class", "reason", "wall_s", "plan_s")}, default=float) + "\n")


def _done_seeds(stage: Path) -> set[int]:
    """Seeds finished in an earlier, interrupted run: an episode file, or a logged failed plan."""
    done = {int(p.stem.split("_")[1]) for p in (stage / "episodes").glob("seed_*.npz")} if stage.exists() else set()
    log = stage / "log.jsonl"
    if log.exists():
        for line in log.read_text().splitlines():
            try:
                r = json.loads(line)
            except json.JSONDecodeError:  # a line cut by the interruption
                continue
            if not r.get("ok", True):
                done.add(int(r["seed"]))
    return done


# ----------------------------------------------------------------------------- the run
def run(env_id: str, seeds: list[int], stage: Path, *, workers: int = 1, address: str | None = None,
        action_noise: float = 0.0, env_kwargs: dict | None = None, quiet: bool = False,
        label_fn=None) -> list[dict]:
    """Label ``seeds`` (skipping those already in ``stage``); returns every episode's record (the
    loaded arrays included), in seed order. ``workers`` > 0 runs Ray tasks on that many CPUs
    (embedded Ray unless ``address``); 0 runs here, one after another. ``label_fn`` (default
    :func:`label_episode`, same signature and record) labels one episode; Ray workers must be able
    to import or unpickle it."""
    label_fn = label_fn or label_episode
    from eva_gym.cli import progress

    todo = [s for s in seeds if s not in _done_seeds(stage)]
    stage.mkdir(parents=True, exist_ok=True)
    bar = progress(total=len(seeds), desc=f"label {env_id}", unit="episode", quiet=quiet)
    bar.update(len(seeds) - len(todo))
    stats = {"ok": 0, "failed": 0}

    def finish(rec: dict) -> None:
        if rec.get("ok"):
            _save_episode(stage, rec)
        _log(stage, rec)
        stats["ok" if rec.get("success") else "failed"] += 1
        bar.update()
        bar.set_postfix_str(f"expert succeeded {stats['ok']}/{stats['ok'] + stats['failed']}", refresh=False)

    try:
        if workers == 0:
            for s in todo:
                finish(_guarded(label_fn, env_id, s, action_noise, env_kwargs))
        elif todo:
            run_tasks(label_fn, env_id, todo, workers, address, action_noise, env_kwargs, finish)
    finally:
        bar.close()
    recs = [_load_episode(p) for p in sorted((stage / "episodes").glob("seed_*.npz"))] if (stage / "episodes").exists() else []
    keep = set(seeds)
    return [r for r in recs if r["seed"] in keep]


def _guarded(label_fn, env_id, seed, action_noise, env_kwargs) -> dict:
    """``label_fn`` with an exception turned into a logged failure (a bug in one task must not
    end a labelling run of hours; the traceback is kept in the log)."""
    try:
        return label_fn(env_id, seed, action_noise, env_kwargs)
    except Exception as e:  # noqa: BLE001
        return {"seed": int(seed), "ok": False, "success": False, "failure_class": "error",
                "reason": f"{type(e).__name__}: {e}\n{traceback.format_exc(limit=5)}"}


def run_tasks(label_fn, env_id, seeds, workers, address, action_noise, env_kwargs, finish) -> None:
    """``label_fn(env_id, seed, action_noise, env_kwargs)`` for every seed as a Ray task on
    ``workers`` CPUs (embedded Ray unless ``address``; a Ray already started is used as it is),
    ``finish(record)`` on each as it ends; an exception or a dead worker is a failure record, never
    raised (:func:`_guarded`). Also :func:`train.dagger.train_dagger`'s parallel demonstrations."""
    import ray

    started = not ray.is_initialized()
    if started:
        kw = {"address": address} if address else {"num_cpus": workers, "include_dashboard": False}
        ray.init(log_to_driver=False, configure_logging=False, **kw)
    try:
        task = ray.remote(num_cpus=1, max_retries=0)(_guarded)
        pending = {task.remote(label_fn, env_id, s, action_noise, env_kwargs): s for s in seeds}
        while pending:
            ready, _ = ray.wait(list(pending), num_returns=1)
            for ref in ready:
                seed = pending.pop(ref)
                try:
                    rec = ray.get(ref)
                except Exception as e:  # noqa: BLE001  (the worker died: only this task is lost)
                    rec = {"seed": int(seed), "ok": False, "success": False, "failure_class": "worker_died",
                           "reason": f"{type(e).__name__}: {str(e).splitlines()[0] if str(e) else ''}"}
                finish(rec)
    finally:
        if started:
            ray.shutdown()


def buffers(records: list[dict]):
    """Minari EpisodeBuffers of the labelled episodes (``options`` holds the task as YAML)."""
    from minari.data_collector.episode_buffer import EpisodeBuffer

    out = []
    for k, r in enumerate(records):
        out.append(EpisodeBuffer(id=k, seed=int(r["seed"]), options={"scenario": r["scenario"]},
                                 observations=r["observations"], actions=r["actions"],
                                 rewards=list(r["rewards"]), terminations=list(r["terminations"]),
                                 truncations=list(r["truncations"]), infos=dict(r["infos"])))
    return out


def remove_staging(stage: Path) -> None:
    shutil.rmtree(stage, ignore_errors=True)
