# SAC hyperparameters per env id (rl-baselines3-zoo format). SAC does one gradient step per
# `train_freq` env steps by default; on 2 cores that is ~70 env steps/s, so these train every
# 4 steps with 2 gradient steps (about 2x faster per env step at similar sample efficiency).
# Budgets (n_timesteps) on the crawl tasks are equal wall time, not equal steps: one SAC
# gradient step (batch 256, 256x256 actor and twin critics) takes ~14 ms on a core of the
# project's 2-core machines, so SAC runs at ~90-135 env steps/s against PPO's ~770, and
# 200k SAC steps (~25-40 min) cost what PPO's 1M do; 1M SAC steps would be ~3 h per task.
EvaReach-v0:
  n_timesteps: !!float 5e4
  policy: MlpPolicy
  n_envs: 1
  normalize: false
  learning_rate: !!float 1e-3
  buffer_size: 100000
  batch_size: 64
  learning_starts: 300
  gamma: 0.95
  tau: 0.02
  train_freq: 1
  gradient_steps: 1
  ent_coef: auto
  policy_kwargs: "dict(net_arch=[64, 64])"

EvaHandrail-v0: &handrail
  n_timesteps: !!float 2e5
  policy: MlpPolicy
  n_envs: 1
  normalize: false
  learning_rate: !!float 3e-4
  buffer_size: 300000
  batch_size: 256
  learning_starts: 2000
  gamma: 0.99
  tau: 0.01
  train_freq: 4
  gradient_steps: 2
  ent_coef: auto
  policy_kwargs: "dict(net_arch=[256, 256])"

EvaMultiHandrail-v0:
  <<: *handrail

# The task family (see ppo.yml): EvaHandrail-v0's settings, not tuned past them.
EvaCrawl-v0: &crawl
  <<: *handrail
  env_kwargs: {level: 0}

EvaCrawl-v1:
  <<: *crawl
