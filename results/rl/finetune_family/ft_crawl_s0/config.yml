algo: ppo
env_id: EvaCrawl-v1
seed: 0
timesteps: 60000
demos: null
init: /work/main/train/policies/bc-EvaCrawl-v1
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
  policy_kwargs: dict(net_arch=dict(pi=[256, 256], vf=[64, 64]), log_std_init=-0.5)
  env_kwargs:
    level: 0
  bc_freeze_obs_normalization: true
  bc_interleave_batches: 10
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
wall_time_s: 447.63624422499925
steps_per_s: 137.25430143926837
versions:
  python: 3.11.7
  mujoco: 4.2.0
  torch: 2.13.0+cpu
  stable_baselines3: 2.9.2
  eva_gym: 0.1.0
