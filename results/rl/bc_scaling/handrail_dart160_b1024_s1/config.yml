algo: ppo
method: dagger
env_id: EvaHandrail-v0
seed: 1
timesteps: 77109
demos:
- eva/handrail-dart40-v0
- eva/handrail-dart40-s40-v0
- eva/handrail-dart40-s80-v0
- eva/handrail-dart40-s120-v0
hyperparams:
  policy: MlpPolicy
  normalize: true
  policy_kwargs: dict(net_arch=dict(pi=[256, 256], vf=[64, 64]), log_std_init=-0.5)
dagger:
  demo_episodes: 160
  demo_action_noise: 0.03
  iterations: 0
  episodes_per_iteration: 16
  beta0: 0.3
  beta_decay: 0.5
  bc_epochs: 80
  bc_epochs_per_iteration: 20
  retrain: warm
  bc_batch_size: 1024
  bc_learning_rate: 0.002
  bc_lr_schedule: cosine
  bc_release_weight: 1.0
  policy_kwargs: dict(net_arch=dict(pi=[256, 256], vf=[64, 64]), log_std_init=-0.5)
  takeover_drift_m: 0.05
  takeover_grasp: true
  eval_episodes: 8
  eval_every_iteration: false
  env_kwargs: {}
  demos:
  - eva/handrail-dart40-v0
  - eva/handrail-dart40-s40-v0
  - eva/handrail-dart40-s80-v0
  - eva/handrail-dart40-s120-v0
  expert: {}
env_kwargs: {}
eval_seeds:
- 1701000
- 1701001
- 1701002
- 1701003
- 1701004
- 1701005
- 1701006
- 1701007
eval_start_kick:
- 0.01
- 0.01
wall_time_s: 96.60644323299857
versions:
  python: 3.11.7
  mujoco: 4.2.0
  torch: 2.13.0+cpu
  stable_baselines3: 2.9.2
  eva_gym: 0.1.0
