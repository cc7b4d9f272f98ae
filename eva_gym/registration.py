"""Gymnasium ids of eva_gym (registered on ``import eva_gym``).

Released versions are never changed in place: a change of dynamics, spaces or reward is a new
version. ``max_episode_steps`` is not registered: the env truncates itself at the scenario's T,
so ``scenario=`` and ``frame_skip=`` passed to ``make`` keep the episode length right
(``env.unwrapped.max_episode_steps`` = ceil(T / dt)).
"""
from __future__ import annotations

import gymnasium as gym

ENTRY_POINT = "eva_gym.env:EvaHandrailEnv"

ENV_SCENARIOS = {"EvaHandrail-v0": "along_rail", "EvaMultiHandrail-v0": "multi_rail"}
"""The crawl ids of one built-in scenario each (the pose task), and that scenario: the one
statement of which id runs which task (the expert, the demonstrations and the comparison read it)."""

IDS = {
    **{env_id: {"scenario": sc, "task": "pose"} for env_id, sc in ENV_SCENARIOS.items()},
    "EvaReach-v0": {"task": "reach"},
    "EvaCrawl-v0": {"level": 0},
    "EvaCrawl-v1": {"level": 0, "hand_yaw": True},
}
CRAWL_IDS = ("EvaCrawl-v0", "EvaCrawl-v1")
"""The task family's ids (:mod:`eva_gym.crawl`): v1 adds the hands' relative-yaw commands to the
action (``hand_yaw=True``, 10 entries: how a policy turns the torso about a single grip; its
default tracker also keeps a free hand level, ``free_hand_tilt="surface"``), the space in which
the planner's expert reaches 199 of the 200 ``test`` tasks (0.985 / 1.00 / 1.00 per level;
results/family/README.md)."""
ENTRY_POINTS = {env_id: "eva_gym.crawl:EvaCrawlEnv" for env_id in CRAWL_IDS}
"""Ids whose entry point is not :data:`ENTRY_POINT` (the task family, :mod:`eva_gym.crawl`)."""


def register_all() -> None:
    """Register every id once (idempotent: a second import does not warn)."""
    for env_id, kwargs in IDS.items():
        if env_id in gym.registry:
            continue
        gym.register(id=env_id, entry_point=ENTRY_POINTS.get(env_id, ENTRY_POINT), kwargs=dict(kwargs))


register_all()
