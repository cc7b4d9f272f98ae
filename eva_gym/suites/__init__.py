"""Task suites as data: ``train``, ``test`` and ``ood``, loadable by name, and one call to score a policy on one.

| suite | tasks | what for |
|---|---|---|
| ``train`` | :func:`eva_gym.generator.generate` on seeds ``[0, TRAIN_SEED_LIMIT)``, levels 0-2 | what ``EvaCrawl-v0`` draws at reset (its seeds come from ``np_random`` below the limit); ``load_suite("train", n)`` lists the first ``n`` (seed k, level k mod 3) |
| ``test`` | 200 tasks, seed ``TEST_SEED0 + k``, level ``k mod 3`` | held out: seeds no training reset draws |
| ``ood`` | the YAML files of ``eva_gym/suites/ood/`` | outside the generator's distribution: longer crawls, bigger turns, layouts no level draws |

``load_suite(name_or_path)`` also takes a folder of YAML files or one YAML file (a suite of one).
:func:`evaluate` runs any policy (a callable ``obs -> action`` or an object with SB3's
``predict(obs, deterministic=True)``) on every task of a suite in ``EvaCrawl-v0`` and returns one
record per episode and the success rate per level.
"""
from __future__ import annotations

from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any, Callable, Iterable

import numpy as np

from eva_gym.episodes import EpisodeLog
from eva_gym.generator import LEVELS, generate
from eva_gym.registration import CRAWL_IDS
from eva_gym.scenario import Scenario, ScenarioError, load_scenario

TRAIN_SEED_LIMIT = 2 ** 30
"""EvaCrawl-v0 draws generator seeds below this; the test suite's seeds start here."""
TEST_SEED0 = TRAIN_SEED_LIMIT
TEST_SIZE = 200
SUITES = ("train", "test", "ood")


@dataclass(frozen=True)
class SuiteTask:
    scenario: Scenario
    level: str
    """"0", "1", "2" (generated) or "ood" / "file"."""
    seed: int | None = None
    """The generator seed (None for a file)."""


def _ood_dir() -> Path:
    return Path(str(resources.files("eva_gym.suites") / "ood"))


def load_suite(name: "str | Path", n: int | None = None) -> list[SuiteTask]:
    """The tasks of a suite (see the module table); ``n`` caps their number (the first ``n``)."""
    if n is not None and (isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1):
        raise ValueError(f"suite size n: expected an integer >= 1 or None, got {n!r}")
    s = str(name)
    if s == "train":
        count = n or TEST_SIZE
        return [SuiteTask(generate(k, LEVELS[k % len(LEVELS)]), str(LEVELS[k % len(LEVELS)]), k) for k in range(count)]
    if s == "test":
        count = min(n or TEST_SIZE, TEST_SIZE)
        return [SuiteTask(generate(TEST_SEED0 + k, LEVELS[k % len(LEVELS)]), str(LEVELS[k % len(LEVELS)]),
                          TEST_SEED0 + k) for k in range(count)]
    if s == "ood":
        files, level = sorted(_ood_dir().glob("*.yaml")), "ood"
    else:
        p = Path(s)
        if p.is_dir():
            files, level = sorted(p.glob("*.yaml")) + sorted(p.glob("*.yml")), "file"
        elif p.suffix in (".yaml", ".yml") and p.exists():
            files, level = [p], "file"
        else:
            raise ScenarioError(f"suite {s!r}: not one of {list(SUITES)}, a folder of YAML files or a YAML file")
        if not files:
            raise ScenarioError(f"suite {s!r}: the folder holds no .yaml files")
    tasks = [SuiteTask(load_scenario(f), level) for f in files]
    return tasks[:n] if n else tasks


def _act_fn(policy) -> Callable[[np.ndarray], np.ndarray]:
    if hasattr(policy, "predict"):
        return lambda obs: policy.predict(obs, deterministic=True)[0]
    if callable(policy):
        return policy
    raise TypeError("policy: expected a callable obs -> action or an object with predict(obs, deterministic=True)")


CRAWL_ID = CRAWL_IDS[0]


def evaluate(policy, suite: "str | Path | Iterable[SuiteTask]", *, n: int | None = None,
             env_kwargs: dict | None = None, wrappers=(), progress: bool = False,
             env_id: str = CRAWL_ID) -> dict[str, Any]:
    """Run ``policy`` once on every task of ``suite`` in ``env_id`` (seed = task index).

    ``EvaCrawl-v0`` (the default; ``EvaCrawl-v1`` the same) runs every task in one env (``reset(options={"scenario": ...})``);
    another id (a policy trained on ``EvaHandrail-v0``, whose observation has no rail map) gets
    one ``gym.make(env_id, scenario=task)`` per task, so its own observation sees each layout.

    Returns ``{"episodes": [...], "success_rate": {level: rate, "all": rate}}``; an episode
    record has task, level, success, failure, final_position_error_m, final_yaw_error_rad,
    time_s, return, grasps (latches after the start), slips and contact_impulse_Ns (as
    :class:`eva_gym.episodes.Episode` defines them).
    """
    import gymnasium as gym

    import eva_gym  # noqa: F401  (registers EvaCrawl-v0)

    tasks = load_suite(suite, n) if isinstance(suite, (str, Path)) else list(suite)[:n]
    act = _act_fn(policy)

    def make(scenario=None):
        kw = dict(env_kwargs or {})
        if scenario is not None:
            kw["scenario"] = scenario
        e = gym.make(env_id, **kw)
        for w in wrappers:
            e = w(e)
        return e

    one = env_id in CRAWL_IDS
    env = make() if one else None
    episodes = []
    it = tasks
    if progress:
        from tqdm import tqdm

        it = tqdm(tasks, desc="evaluate", unit="task", disable=None)
    try:
        for k, task in enumerate(it):
            if one:
                obs, info = env.reset(seed=k, options={"scenario": task.scenario})
            else:
                if env is not None:
                    env.close()
                env = make(task.scenario)
                obs, info = env.reset(seed=k)
            log, done = EpisodeLog(info, k), False
            while not done:
                obs, r, term, trunc, info = env.step(act(obs))
                log.add(r, info)
                done = term or trunc
            ep = log.finish(env)
            episodes.append({
                "task": task.scenario.name, "level": task.level, "success": ep.success, "failure": ep.failure,
                "final_position_error_m": ep.final_position_error_m, "final_yaw_error_rad": ep.final_yaw_error_rad,
                "time_s": ep.time_s, "return": ep.episode_return, "grasps": sum(ep.grasps.values()),
                "slips": ep.slips, "contact_impulse_Ns": ep.contact_impulse_Ns})
    finally:
        if env is not None:
            env.close()
    rates = {}
    for level in sorted({e["level"] for e in episodes}) + ["all"]:
        sel = [e["success"] for e in episodes if level == "all" or e["level"] == level]
        rates[level] = float(np.mean(sel)) if sel else float("nan")
    return {"episodes": episodes, "success_rate": rates}
