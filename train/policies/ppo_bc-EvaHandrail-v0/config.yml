algo: ppo
env_id: EvaHandrail-v0
seed: 0
timesteps: 150000
demos: eva/handrail-dart-v0
hyperparams:
  n_timesteps: 1000000
  policy: MlpPolicy
  n_envs: 2
  normalize: true
  n_steps: 1024
  batch_size: 256
  n_epochs: 10
  gamma: 0.99
  gae_lambda: 0.95
  learning_rate: 3.0e-05
  ent_coef: 0.0
  clip_range: 0.2
  policy_kwargs: dict(net_arch=dict(pi=[128, 128], vf=[128, 128]), log_std_init=-0.5)
  bc_epochs: 40
  bc_freeze_obs_normalization: true
  bc_interleave_batches: 10
env_kwargs: {}
eval_freq: 50000
eval_seeds:
- 1000000
- 1000001
wall_time_s: 387.06629848100056
steps_per_s: 391.5401588687759
versions:
  python: 3.11.7
  mujoco: 4.2.0
  torch: 2.13.0+cpu
  stable_baselines3: 2.9.2
  eva_gym: 0.1.0
