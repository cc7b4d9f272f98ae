"""Trained policies that ship with eva-gym: watch and compare agents without training first.

Each shipped policy is a finished ``python -m train`` run folder (``model.zip``, the observation
statistics ``vecnormalize.pkl``, ``config.yml`` with its env id, hyperparameters and versions,
its learning curve and evaluations), under ``train/policies/<name>/``. Load one by name::

    from train.policies import load_policy, names
    act = load_policy("ppo_bc-EvaHandrail-v0")      # obs -> action, deterministic
    python -m train.evaluate ppo_bc-EvaHandrail-v0 --start-kick --out eval/   # any train.evaluate option

The table (what each is, the command that made it and what it measured) is
``train/policies/README.md``.
"""
from __future__ import annotations

from pathlib import Path
from typing import Callable

import numpy as np

SHIPPED_DIR = Path(__file__).resolve().parent


def names() -> list[str]:
    """The shipped policies' names (their folders), sorted."""
    return sorted(p.name for p in SHIPPED_DIR.iterdir() if (p / "config.yml").is_file() and (p / "model.zip").is_file())


def path(name: str) -> Path:
    """The run folder of shipped policy ``name``; a ValueError listing the names otherwise."""
    if isinstance(name, str) and name in names():
        return SHIPPED_DIR / name
    raise ValueError(f"shipped policy {name!r}: expected one of {names()} (train/policies/README.md)")


def resolve_run(run: "str | Path") -> Path:
    """A run folder (with its config.yml) as given, else the shipped policy of that name."""
    p = Path(run)
    if (p / "config.yml").is_file():
        return p
    if isinstance(run, str) and run in names():
        return path(run)
    raise ValueError(f"run {str(run)!r}: neither a finished `python -m train` run folder (no config.yml there) "
                     f"nor a shipped policy ({', '.join(names()) or 'none'})")


def load(name: str):
    """(SB3 model, VecNormalize or None, config dict) of shipped policy ``name``."""
    from train.run import load_run

    return load_run(path(name))


def load_policy(name: str) -> Callable[[np.ndarray], np.ndarray]:
    """Shipped policy ``name`` as a deterministic ``obs -> action`` callable (its observation
    normalization applied), for ``gymnasium.make(config["env_id"])``."""
    from train.policy_eval import sb3_policy

    model, vecnorm, _ = load(name)
    return sb3_policy(model, vecnorm)
