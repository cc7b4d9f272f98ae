"""Demonstrations for the agents: Minari datasets as transitions, a replay buffer that keeps them,
and behaviour cloning on SB3's own policies (the ``imitation`` package does not fit our versions).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch as th
from stable_baselines3.common.buffers import ReplayBuffer
from stable_baselines3.common.running_mean_std import RunningMeanStd

from train.config import BC_EPISODES, BC_LR_SCHEDULES, ConfigError  # noqa: F401  (BC_EPISODES: re-exported)


@dataclass
class Transitions:
    obs: np.ndarray
    actions: np.ndarray
    rewards: np.ndarray
    next_obs: np.ndarray
    dones: np.ndarray
    """1 where the episode terminated (not truncated): no bootstrapping past it."""

    def __len__(self) -> int:
        return len(self.actions)

    @classmethod
    def of_labels(cls, obs: np.ndarray, actions: np.ndarray) -> "Transitions":
        """(observation, expert label) pairs with no rewards or successors: what behaviour cloning
        and the demonstration term use (DAgger's labels, a clone's labels.npz)."""
        obs = np.asarray(obs, np.float64)
        zeros = np.zeros(len(obs), np.float32)
        return cls(obs=obs, actions=np.asarray(actions, np.float32), rewards=zeros, next_obs=obs, dones=zeros.copy())


def load_transitions(dataset_id: str, episodes: str = "all") -> Transitions:
    """The transitions of a local Minari dataset (``MINARI_DATASETS_PATH`` says where they live).

    ``episodes="successful"`` keeps the episodes whose last step's ``info["is_success"]`` is true
    (a DART dataset records the noisy executions that failed too).
    """
    import minari

    if episodes not in BC_EPISODES:
        raise ConfigError(f"bc_episodes: expected one of {list(BC_EPISODES)}, got {episodes!r}")
    try:
        ds = minari.load_dataset(dataset_id)
    except (FileNotFoundError, ValueError) as e:
        raise ConfigError(f"--demos {dataset_id!r}: no such local Minari dataset ({e}); "
                          f"local ones: {sorted(minari.list_local_datasets())}") from None
    parts = {k: [] for k in ("obs", "actions", "rewards", "next_obs", "dones")}
    for ep in ds.iterate_episodes():
        if episodes == "successful" and not bool(np.asarray(ep.infos["is_success"])[-1]):
            continue
        o = np.asarray(ep.observations, dtype=np.float64)
        parts["obs"].append(o[:-1])
        parts["next_obs"].append(o[1:])
        parts["actions"].append(np.asarray(ep.actions, dtype=np.float32))
        parts["rewards"].append(np.asarray(ep.rewards, dtype=np.float32))
        parts["dones"].append(np.asarray(ep.terminations, dtype=np.float32))
    if not parts["obs"]:
        raise ValueError(f"--demos {dataset_id!r}: the dataset has no episodes"
                         + (" that end in success" if episodes == "successful" else ""))
    return Transitions(**{k: np.concatenate(v) for k, v in parts.items()})


class FrozenRunningMeanStd(RunningMeanStd):
    """Observation statistics that no longer move: VecNormalize's ``update`` is a no-op.

    A policy cloned on normalized demonstrations is a function of the normalized observation;
    when RL then updates the running statistics with its own rollouts, the same state maps to
    another input and the clone's behaviour shifts under it even at learning rate 0 (measured on
    EvaHandrail-v0: success 1.0 after BC, 0.0 after 2048 env steps at learning rate 0).
    """

    @classmethod
    def of(cls, rms: RunningMeanStd) -> "FrozenRunningMeanStd":
        out = cls(shape=rms.mean.shape)
        out.mean, out.var, out.count = rms.mean.copy(), rms.var.copy(), rms.count
        return out

    def update(self, arr: np.ndarray) -> None:
        return None


class DemoReplayBuffer(ReplayBuffer):
    """A replay buffer whose first ``len(demos)`` slots hold demonstrations for the whole run.

    New transitions wrap around over the remaining slots only, so the expert's data is sampled
    alongside the agent's from the first gradient step to the last (as in DDPGfD / SACfD).
    """

    def __init__(self, buffer_size, observation_space, action_space, device="auto", n_envs=1,
                 optimize_memory_usage=False, handle_timeout_termination=True, demos: Transitions | None = None):
        super().__init__(buffer_size, observation_space, action_space, device, n_envs=n_envs,
                         optimize_memory_usage=False, handle_timeout_termination=handle_timeout_termination)
        self.n_demo = 0
        if demos is not None:
            self.load_demos(demos)

    def load_demos(self, demos: Transitions) -> None:
        n = len(demos)
        if n >= self.buffer_size // 2:
            raise ValueError(f"{n} demo transitions do not fit in half the replay buffer ({self.buffer_size})")
        self.observations[:n, 0] = demos.obs.reshape(n, *self.obs_shape)
        self.next_observations[:n, 0] = demos.next_obs.reshape(n, *self.obs_shape)
        self.actions[:n, 0] = demos.actions.reshape(n, self.action_dim)
        self.rewards[:n, 0] = demos.rewards
        self.dones[:n, 0] = demos.dones
        self.timeouts[:n, 0] = 0.0
        self.n_demo, self.pos, self.full = n, n, False

    def add(self, *args, **kwargs) -> None:
        super().add(*args, **kwargs)
        if self.pos == 0 and self.full:  # wrapped: skip the demo slots
            self.pos = self.n_demo


def release_rows(obs: np.ndarray, actions: np.ndarray, latched: slice, grasp: tuple[int, int]) -> np.ndarray:
    """The rows whose label opens a held hand (bool, per row): one step per release, among the many
    that hold (``latched``: the observation's latched slice; ``grasp``: the action's grasp-command
    indices, ``env.grasp_action_indices``; a command <= 0 opens)."""
    held = np.asarray(obs)[:, latched] > 0.5
    return (held & (np.asarray(actions)[:, list(grasp)] <= 0.0)).any(axis=1)


def release_weights(demos: Transitions, latched: slice, grasp: tuple[int, int], weight: float) -> np.ndarray | None:
    """Per-row loss weights for :func:`behaviour_clone`: ``weight`` on :func:`release_rows`, 1
    elsewhere (None for weight 1: the plain mean). Measured in results/rl/bc_release/:
    a clone of the expert's DART labels that never opens its first hold stays on the start
    grips for the whole episode; weighting the release rows is what moves it."""
    if float(weight) == 1.0:
        return None
    return np.where(release_rows(demos.obs, demos.actions, latched, grasp), float(weight), 1.0)


def behaviour_clone(model, demos: Transitions, epochs: int = 20, batch_size: int = 256, lr: float = 1e-3,
                    vecnormalize=None, seed: int = 0, set_statistics: bool = True,
                    lr_schedule: str = "constant", weights: np.ndarray | None = None,
                    progress: bool = False) -> list[float]:
    """Pretrain an SB3 PPO or SAC policy on (obs, action) pairs; returns the loss per epoch.

    PPO: maximize the Gaussian policy's log-likelihood of the expert actions. SAC: regress the
    actor's deterministic (tanh-squashed) action on them. With VecNormalize the demo observations
    set the running statistics first, so the policy is cloned on what it will see
    (``set_statistics=False``: normalize with the statistics as they are, e.g. DAgger's later
    iterations, whose warm-started clone must see the inputs it was trained on).
    ``lr_schedule``: "constant", or "cosine" (the learning rate annealed to 0 over the epochs).
    ``weights``: per-row loss weights (the loss is their weighted mean; :func:`release_weights`),
    None for the plain mean. ``progress``: a bar over the epochs (loss, ETA) on a terminal.
    """
    if lr_schedule not in BC_LR_SCHEDULES:
        raise ConfigError(f"bc_lr_schedule: expected one of {list(BC_LR_SCHEDULES)}, got {lr_schedule!r}")
    obs = demos.obs
    if vecnormalize is not None and set_statistics:
        vecnormalize.obs_rms.mean = obs.mean(axis=0)
        vecnormalize.obs_rms.var = obs.var(axis=0) + 1e-8
        vecnormalize.obs_rms.count = float(len(obs))
    if vecnormalize is not None:
        obs = vecnormalize.normalize_obs(obs)
    device = model.device
    obs_t = th.as_tensor(obs, dtype=th.float32, device=device)
    act_t = th.as_tensor(np.clip(demos.actions, -1 + 1e-4, 1 - 1e-4), dtype=th.float32, device=device)
    if weights is not None and (len(weights) != len(obs) or not np.all(np.isfinite(weights)) or np.any(np.asarray(weights) <= 0)):
        raise ValueError(f"weights: expected {len(obs)} finite values > 0, one per row")
    w_t = None if weights is None else th.as_tensor(weights, dtype=th.float32, device=device)
    policy = model.policy
    is_sac = hasattr(policy, "actor") and hasattr(model, "critic")
    params = policy.actor.parameters() if is_sac else policy.parameters()
    opt = th.optim.Adam(params, lr=lr)
    n_batches = (len(obs_t) + batch_size - 1) // batch_size
    sched = th.optim.lr_scheduler.CosineAnnealingLR(opt, epochs * n_batches) if lr_schedule == "cosine" else None
    gen = th.Generator().manual_seed(seed)
    losses = []
    policy.set_training_mode(True)
    from eva_gym.cli import progress as progress_bar

    bar = progress_bar(range(epochs), desc="behaviour cloning", unit="epoch", quiet=not progress)
    for _ in bar:
        perm = th.randperm(len(obs_t), generator=gen)
        total = 0.0
        for i in range(0, len(perm), batch_size):
            idx = perm[i : i + batch_size].to(device)
            if is_sac:
                per_row = ((policy.actor(obs_t[idx], deterministic=True) - act_t[idx]) ** 2).mean(dim=1)
            else:
                # the actor's likelihood alone: evaluate_actions would also run the value head and
                # the entropy, which the loss does not use (same losses, bit for bit; ~1/3 faster)
                per_row = -policy.get_distribution(obs_t[idx]).log_prob(act_t[idx])
            loss = per_row.mean() if w_t is None else (w_t[idx] * per_row).sum() / w_t[idx].sum()
            opt.zero_grad()
            loss.backward()
            opt.step()
            if sched is not None:
                sched.step()
            total += loss.item() * len(idx)
        losses.append(total / len(perm))
        bar.set_postfix_str(f"loss {losses[-1]:.3g}", refresh=False)
    bar.close()
    policy.set_training_mode(False)
    return losses


def _ppo_policy_parts(policy):
    """(actor parameters, critic parameters) of an SB3 ActorCriticPolicy (shared extractor: neither)."""
    actor = list(policy.mlp_extractor.policy_net.parameters()) + list(policy.action_net.parameters())
    if isinstance(getattr(policy, "log_std", None), th.nn.Parameter):
        actor.append(policy.log_std)
    critic = list(policy.mlp_extractor.value_net.parameters()) + list(policy.value_net.parameters())
    return actor, critic


def make_finetune_callbacks(model, demos: Transitions, vecnormalize=None, critic_warmup_steps: int = 0,
                            interleave_batches: int = 0, interleave_weight: float = 1.0,
                            batch_size: int = 256, seed: int = 0) -> list:
    """Callbacks that keep a behaviour-cloned PPO policy from being wiped out by its first updates.

    - ``critic_warmup_steps``: the actor's parameters are frozen for that many env steps, so PPO
      fits the value function to the clone's returns before any advantage moves the clone (an
      untrained critic's advantages are noise).
    - ``interleave_batches``: after every PPO update, that many minibatches of the BC loss
      (``interleave_weight`` x the demonstrations' negative log-likelihood) with PPO's own optimizer:
      the demonstrations keep pulling while RL explores (as DAPG's demonstration term does).
    """
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import BaseCallback

    if not isinstance(model, PPO):
        raise ValueError("bc_critic_warmup_steps / bc_interleave_batches: PPO only (SAC keeps its demos in the replay buffer)")
    actor, _ = _ppo_policy_parts(model.policy)
    out = []

    class CriticWarmup(BaseCallback):
        def _on_training_start(self) -> None:
            for p in actor:
                p.requires_grad_(False)

        def _on_step(self) -> bool:
            if self.num_timesteps >= critic_warmup_steps and not actor[0].requires_grad:
                for p in actor:
                    p.requires_grad_(True)
            return True

    class Interleave(BaseCallback):
        def _on_training_start(self) -> None:
            self._gen = th.Generator().manual_seed(seed + 1)
            self._act = th.as_tensor(np.clip(demos.actions, -1 + 1e-4, 1 - 1e-4), dtype=th.float32)

        def _on_rollout_start(self) -> None:
            if self.num_timesteps == 0 or not actor[0].requires_grad:
                return
            obs = demos.obs if vecnormalize is None else vecnormalize.normalize_obs(demos.obs)
            obs_t = th.as_tensor(obs, dtype=th.float32)
            policy = self.model.policy
            policy.set_training_mode(True)
            for _ in range(interleave_batches):
                idx = th.randint(len(obs_t), (batch_size,), generator=self._gen)
                log_prob = policy.get_distribution(obs_t[idx]).log_prob(self._act[idx])
                loss = -interleave_weight * log_prob.mean()
                policy.optimizer.zero_grad()
                loss.backward()
                th.nn.utils.clip_grad_norm_(policy.parameters(), self.model.max_grad_norm)
                policy.optimizer.step()
            policy.set_training_mode(False)

        def _on_step(self) -> bool:
            return True

    if critic_warmup_steps > 0:
        out.append(CriticWarmup())
    if interleave_batches > 0:
        out.append(Interleave())
    return out
