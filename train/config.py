"""Hyperparameters: YAML per algorithm keyed by env id (rl-baselines3-zoo format), with overrides.

One source of truth: ``train/hyperparams/{algo}.yml``. ``resolve`` returns the entry for an env id
with command-line overrides applied and every key checked, so a typo fails before training.
"""
from __future__ import annotations

import ast
import math
from importlib import resources
from pathlib import Path
from typing import Any

import yaml

ALGORITHMS = ("sac", "ppo")

# Keys this project's trainer understands beside the algorithm's own constructor arguments.
RUNNER_KEYS = {"n_timesteps", "policy", "n_envs", "normalize", "env_kwargs", "policy_kwargs",
               "vec_env", "bc_epochs", "bc_batch_size", "bc_learning_rate", "bc_freeze_obs_normalization",
               "bc_critic_warmup_steps", "bc_interleave_batches", "bc_interleave_weight", "bc_episodes", "bc_lr_schedule", "bc_release_weight", "curriculum"}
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


BC_EPISODES = ("all", "successful")
"""``bc_episodes``: clone every recorded episode, or only those that end in the env's success."""
BC_LR_SCHEDULES = ("constant", "cosine")
"""``bc_lr_schedule``: behaviour cloning's learning rate, constant or cosine-annealed to 0."""


def _is_int(v) -> bool:
    return (isinstance(v, int) and not isinstance(v, bool)) or (isinstance(v, float) and v.is_integer())


def _is_num(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def _int(lo: int) -> tuple[str, Any]:
    return f"an integer >= {lo}", lambda v: _is_int(v) and v >= lo


def _num(lo: float, lo_open: bool = False, hi: float | None = None, none: bool = False) -> tuple[str, Any]:
    want = f"a number {'>' if lo_open else '>='} {lo:g}" + (f" and <= {hi:g}" if hi is not None else "") + \
        (", or null" if none else "")
    return want, lambda v: (none and v is None) or (_is_num(v) and (v > lo if lo_open else v >= lo)
                                                    and (hi is None or v <= hi))


_BOOL = ("true or false", lambda v: isinstance(v, bool))
_AUTO = lambda v: isinstance(v, str) and (v == "auto" or (v.startswith("auto_") and _is_num(_float(v[5:]))))  # noqa: E731
VALUE_KINDS: dict[str, tuple[str, Any]] = {
    **{k: _int(1) for k in ("n_timesteps", "n_envs", "n_steps", "batch_size", "n_epochs", "buffer_size",
                            "target_update_interval", "bc_epochs", "bc_batch_size")},
    **{k: _int(0) for k in ("learning_starts", "bc_critic_warmup_steps", "bc_interleave_batches")},
    "gradient_steps": ("an integer >= 1, or -1", lambda v: _is_int(v) and (v >= 1 or v == -1)),
    "sde_sample_freq": _int(-1),
    "train_freq": ("an integer >= 1, or [N, step|episode]", lambda v: (_is_int(v) and v >= 1) or (
        isinstance(v, (list, tuple)) and len(v) == 2 and _is_int(v[0]) and v[0] >= 1 and v[1] in ("step", "episode"))),
    **{k: _num(0, lo_open=True) for k in ("learning_rate", "clip_range", "max_grad_norm", "bc_learning_rate")},
    **{k: _num(0, lo_open=True, none=True) for k in ("clip_range_vf", "target_kl")},
    **{k: _num(0, hi=1) for k in ("gamma", "gae_lambda", "tau")},
    **{k: _num(0) for k in ("vf_coef", "bc_interleave_weight")},
    "bc_release_weight": _num(0, lo_open=True),
    "ent_coef": ("a number >= 0, or auto / auto_<initial value> (SAC)", lambda v: (_is_num(v) and v >= 0) or _AUTO(v)),
    "target_entropy": ("a number, or auto", lambda v: _is_num(v) or v == "auto"),
    **{k: _BOOL for k in ("normalize", "normalize_advantage", "use_sde", "optimize_memory_usage", "use_sde_at_warmup",
                          "bc_freeze_obs_normalization")},
    "policy": ("a policy name such as MlpPolicy", lambda v: isinstance(v, str) and bool(v.strip())),
    "vec_env": ("dummy or subproc", lambda v: v in ("dummy", "subproc")),
    "bc_episodes": (" or ".join(BC_EPISODES), lambda v: v in BC_EPISODES),
    "bc_lr_schedule": (" or ".join(BC_LR_SCHEDULES), lambda v: v in BC_LR_SCHEDULES),
    "env_kwargs": ("a mapping, or null", lambda v: v is None or isinstance(v, dict)),
    "policy_kwargs": ("a mapping or a \"dict(...)\" string, or null", lambda v: v is None or isinstance(v, (dict, str))),
    "action_noise": ("null (action noise objects are not configurable here)", lambda v: v is None),
    "curriculum": ("null, or a list of [env steps, level or list of levels] pairs, the first at 0 steps and the "
                   "steps increasing (levels: 0, 1, 2)", lambda v: v is None or _is_curriculum(v)),
}
"""What each hyperparameter's value may be (words, test): checked before anything is built."""


def _is_curriculum(v) -> bool:
    from eva_gym.generator import LEVELS

    def levels_ok(lv):
        lv = lv if isinstance(lv, list) else [lv]
        return bool(lv) and all(_is_int(x) and x in LEVELS for x in lv)

    if not isinstance(v, list) or not v or not all(isinstance(p, list) and len(p) == 2 for p in v):
        return False
    steps = [p[0] for p in v]
    return (all(_is_int(t) for t in steps) and steps[0] == 0 and all(b > a for a, b in zip(steps, steps[1:]))
            and all(levels_ok(p[1]) for p in v))


def _float(text: str):
    try:
        return float(text)
    except ValueError:
        return None


def check_values(cfg: dict, where: str, overrides: dict | None = None, kinds: dict | None = None) -> dict:
    """Refuse a value of the wrong kind (``n_steps=abc``) with a ConfigError naming the key;
    integral floats of integer keys (YAML's ``1e6``) become ints. Returns ``cfg``. ``kinds``: the
    table of (words, test) per key (default :data:`VALUE_KINDS`)."""
    kinds = VALUE_KINDS if kinds is None else kinds
    for k, v in cfg.items():
        want, ok = kinds.get(k, (None, None))
        if ok is None:
            continue
        if not ok(v):
            source = "--hyperparams" if overrides and k in overrides else where
            raise ConfigError(f"{source} {k}: expected {want}, got {v!r}")
        if want.startswith("an integer") and isinstance(v, float):
            cfg[k] = int(v)
    return cfg


def hyperparams_path(algo: str) -> Path:
    if algo not in ALGORITHMS:
        raise ConfigError(f"algo: expected one of {list(ALGORITHMS)}, got {algo!r}")
    return Path(str(resources.files("train") / "hyperparams" / f"{algo}.yml"))


def parse_override(item: str, flag: str = "--hyperparams") -> tuple[str, Any]:
    """``key=value`` with a YAML value (``batch_size=64``, ``normalize=false``, ``ent_coef=auto``);
    ``flag``: the command-line option a refusal names."""
    if "=" not in item:
        raise ConfigError(f"{flag} {item!r}: expected key=value")
    key, raw = item.split("=", 1)
    try:
        value = yaml.safe_load(raw)
    except yaml.YAMLError as e:
        raise ConfigError(f"{flag} {key}: cannot parse {raw!r} ({e})") from None
    if isinstance(value, str) and _float(value) is not None:  # YAML 1.1 reads 1e-3 as a string
        value = _float(value)
    return key.strip(), value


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
    unknown = sorted(set(table) - set(ALGORITHMS))
    if unknown:
        raise ConfigError(f"{path.name}: unknown algorithm(s) {unknown}; allowed: {', '.join(ALGORITHMS)}")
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
    return check_values(cfg, f"{Path(path).name} {env_id}:", overrides)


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
