algo: sac
env_id: EvaCrawl-v0
seed: 0
timesteps: 20000
demos: null
hyperparams:
  n_timesteps: 20000
  policy: MlpPolicy
  n_envs: 1
  normalize: false
  learning_rate: 0.0003
  buffer_size: 300000
  batch_size: 256
  learning_starts: 2000
  gamma: 0.99
  tau: 0.01
  train_freq: 4
  gradient_steps: 2
  ent_coef: auto
  policy_kwargs: dict(net_arch=[256, 256])
  env_kwargs:
    level: &id001
    - 0
    - 1
    - 2
env_kwargs:
  level: *id001
eval_freq: 2000
eval_seeds:
- 1000000
- 1000001
- 1000002
wall_time_s: 385.00146994700026
steps_per_s: 51.94785360885303
versions:
  python: 3.11.7
  mujoco: 4.2.0
  torch: 2.13.0+cpu
  stable_baselines3: 2.9.2
  eva_gym: 0.1.0
