# PPO hyperparameters per env id (rl-baselines3-zoo format: `python -m rl_zoo3.train --conf-file
# train/hyperparams/ppo.yml` reads this file too). `python -m train --hyperparams key=value`
# overrides any entry. Budgets are sized for 2 CPU cores: PPO runs ~1.3k env steps/s there.
EvaReach-v0:
  n_timesteps: !!float 2e5
  policy: MlpPolicy
  n_envs: 2
  normalize: true
  n_steps: 512
  batch_size: 128
  n_epochs: 10
  gamma: 0.98
  gae_lambda: 0.95
  learning_rate: !!float 1e-3
  ent_coef: 0.0
  clip_range: 0.2
  policy_kwargs: "dict(net_arch=dict(pi=[64, 64], vf=[64, 64]), log_std_init=-0.5)"

EvaHandrail-v0: &handrail
  n_timesteps: !!float 1e6
  policy: MlpPolicy
  n_envs: 2
  normalize: true
  n_steps: 1024
  batch_size: 256
  n_epochs: 10
  gamma: 0.99
  gae_lambda: 0.95
  learning_rate: !!float 3e-4
  ent_coef: 0.0
  clip_range: 0.2
  policy_kwargs: "dict(net_arch=dict(pi=[128, 128], vf=[128, 128]), log_std_init=-0.5)"

EvaMultiHandrail-v0:
  <<: *handrail

# The task family (a new task per reset; `env_kwargs: {level: L}` or a list of levels, a
# mix drawn uniformly; `python -m train.sweep --levels 0 0,1,2`), or a curriculum, the levels by
# env steps (`curriculum: [[0, 0], [200000, [0, 1]], [400000, [0, 1, 2]]]`: trained from the first
# stage's, evaluated and saved on the last's): EvaHandrail-v0's settings, which pure PPO has not
# been tuned past (results/rl/sweeps/ has what it reaches).
EvaCrawl-v0: &crawl
  <<: *handrail
  env_kwargs: {level: 0}

EvaCrawl-v1:
  <<: *crawl
