algo: ppo
env_id: EvaCrawl-v0
seed: 0
timesteps: 100000
demos: null
hyperparams:
  n_timesteps: 100000
  policy: MlpPolicy
  n_envs: 2
  normalize: true
  n_steps: 1024
  batch_size: 256
  n_epochs: 10
  gamma: 0.99
  gae_lambda: 0.95
  learning_rate: 0.0003
  ent_coef: 0.0
  clip_range: 0.2
  policy_kwargs: dict(net_arch=dict(pi=[128, 128], vf=[128, 128]), log_std_init=-0.5)
  env_kwargs:
    level: &id001
    - 0
    - 1
    - 2
env_kwargs:
  level: *id001
eval_freq: 10000
eval_seeds:
- 1000000
- 1000001
- 1000002
wall_time_s: 442.25067162899995
steps_per_s: 226.91203527257585
versions:
  python: 3.11.7
  mujoco: 4.2.0
  torch: 2.13.0+cpu
  stable_baselines3: 2.9.2
  eva_gym: 0.1.0
