"""Hyperparameters: YAML per algorithm keyed by env id (rl-baselines3-zoo format), with overrides.

One source of truth: ``train/hyperparams/{algo}.yml``. ``resolve`` returns the entry for an env id
with command-line overrides applied and every key checked, so a typo fails before training.
"""
from __future__ import annotations

import ast
from importlib import resources
from pathlib import Path
from typing import Any

import yaml

ALGOS = ("sac", "ppo")

# Keys this project's trainer understands beside the algorithm's own constructor arguments.
RUNNER_KEYS = {"n_timesteps", "policy", "n_envs", "normalize", "env_kwargs", "policy_kwargs",
               "vec_env", "bc_epochs", "bc_batch_size", "bc_learning_rate", "bc_freeze_obs_normalization",
               "bc_critic_warmup_steps", "bc_interleave_batches", "bc_interleave_weight", "bc_episodes"}
ALGO_KEYS = {
    "ppo": {"learning_rate", "n_steps", "batch_size", "n_epochs", "gamma", "gae_lambda", "clip_range",
            "clip_range_vf", "normalize_advantage", "ent_coef", "vf_coef", "max_grad_norm", "use_sde",
            "sde_sample_freq", "target_kl"},
    "sac": {"learning_rate", "buffer_size", "learning_starts", "batch_size", "tau", "gamma", "train_freq",
            "gradient_steps", "action_noise", "optimize_memory_usage", "ent_coef", "target_update_interval",
            "target_entropy", "use_sde", "sde_sample_freq", "use_sde_at_warmup"},
}


class ConfigError(ValueError):
    """A hyperparameter file entry or override is missing, unknown or malformed."""


def hyperparams_path(algo: str) -> Path:
    if algo not in ALGOS:
        raise ConfigError(f"algo: expected one of {list(ALGOS)}, got {algo!r}")
    return Path(str(resources.files("train") / "hyperparams" / f"{algo}.yml"))


def parse_override(item: str) -> tuple[str, Any]:
    """``key=value`` with a YAML value (``batch_size=64``, ``normalize=false``, ``ent_coef=auto``)."""
    if "=" not in item:
        raise ConfigError(f"--hyperparams {item!r}: expected key=value")
    key, raw = item.split("=", 1)
    try:
        return key.strip(), yaml.safe_load(raw)
    except yaml.YAMLError as e:
        raise ConfigError(f"--hyperparams {key}: cannot parse {raw!r} ({e})") from None


def parse_pairs(items: list[str], flag: str, form: str, example: str, allowed, unknown) -> dict[str, str]:
    """``KEY=VALUE`` items of the command-line option ``flag`` -> {key: value string}; each key must
    be in ``allowed``, and ``unknown(key)`` words the refusal of one that is not."""
    out = {}
    for it in items:
        if "=" not in it:
            raise ConfigError(f"{flag}: expected {form} (e.g. {example}), got {it!r}")
        k, v = it.split("=", 1)
        if k not in allowed:
            raise ConfigError(f"{flag}: {unknown(k)}")
        out[k] = v
    return out


def parse_demos(items: list[str], env_ids) -> dict[str, str]:
    """``--demos ID=DATASET ...`` -> {env id: Minari dataset id}; each ID must be among ``env_ids``."""
    return parse_pairs(items, "--demos", "ID=DATASET", "EvaHandrail-v0=eva/handrail-dart-v0", env_ids,
                       lambda k: f"{k!r} is not a task; tasks: {list(env_ids)}")


def demo_hyperparams(algo: str, env_id: str, path: Path | None = None) -> dict:
    """What ``train/hyperparams/demos.yml`` changes for ``algo`` on ``env_id`` when a run learns
    from demonstrations (behaviour cloning settings, a fine-tuning learning rate), or {}.

    A file of its own: rl-zoo3 reads ``{algo}.yml`` and would pass these keys to the algorithm."""
    path = Path(path or resources.files("train") / "hyperparams" / "demos.yml")
    table = yaml.safe_load(path.read_text()) or {}
    unknown = sorted(set(table) - set(ALGOS))
    if unknown:
        raise ConfigError(f"{path.name}: unknown algorithm(s) {unknown}; allowed: {', '.join(ALGOS)}")
    return dict((table.get(algo) or {}).get(env_id) or {})


def resolve(algo: str, env_id: str, overrides: dict[str, Any] | None = None, path: Path | None = None,
            demos: bool = False) -> dict:
    """The hyperparameters of ``algo`` for ``env_id``: file entry, then (``demos``) the entry of
    :func:`demo_hyperparams`, then overrides, all keys checked."""
    path = path or hyperparams_path(algo)
    table = yaml.safe_load(Path(path).read_text()) or {}
    if env_id not in table:
        raise ConfigError(f"{path.name}: no entry for {env_id!r}; entries: {', '.join(k for k in table if k != 'default')}")
    cfg = dict(table[env_id])
    if demos:
        cfg.update(demo_hyperparams(algo, env_id))
    cfg.update(overrides or {})
    allowed = RUNNER_KEYS | ALGO_KEYS[algo]
    unknown = sorted(set(cfg) - allowed)
    if unknown:
        raise ConfigError(f"{algo} {env_id}: unknown hyperparameter(s) {unknown}; allowed: {', '.join(sorted(allowed))}")
    for k in ("n_timesteps", "policy"):
        if k not in cfg:
            raise ConfigError(f"{algo} {env_id}: {k} missing")
    return cfg


def policy_kwargs(value: Any) -> dict:
    """rl-zoo's ``"dict(net_arch=[64, 64])"`` strings (or a mapping) -> kwargs, without eval."""
    if value is None:
        return {}
    if isinstance(value, dict):
        return dict(value)
    try:
        tree = ast.parse(str(value), mode="eval").body
        return _literal(tree)
    except (SyntaxError, ValueError) as e:
        raise ConfigError(f"policy_kwargs: cannot parse {value!r} ({e})") from None


def _literal(node):
    if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id == "dict" and not node.args:
        return {kw.arg: _literal(kw.value) for kw in node.keywords}
    if isinstance(node, ast.Dict):
        return {_literal(k): _literal(v) for k, v in zip(node.keys, node.values)}
    if isinstance(node, (ast.List, ast.Tuple)):
        return [_literal(e) for e in node.elts]
    if isinstance(node, ast.UnaryOp) and isinstance(node.op, ast.USub):
        return -_literal(node.operand)
    if isinstance(node, ast.Constant):
        return node.value
    raise ValueError(f"only literals and dict(...) are allowed, got {ast.dump(node)[:60]}")
