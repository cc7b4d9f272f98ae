algo: sac
env_id: EvaCrawl-v1
seed: 0
timesteps: 30000
demos: eva/crawl-dart-v1
hyperparams:
  n_timesteps: 200000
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
    level: 0
env_kwargs:
  level: 0
eval_freq: 10000
eval_seeds:
- 1000000
- 1000001
- 1000002
- 1000003
- 1000004
- 1000005
- 1000006
- 1000007
- 1000008
- 1000009
wall_time_s: 352.51181484799963
steps_per_s: 85.10353053821974
versions:
  python: 3.11.7
  mujoco: 4.2.0
  torch: 2.13.0+cpu
  stable_baselines3: 2.9.2
  eva_gym: 0.1.0
