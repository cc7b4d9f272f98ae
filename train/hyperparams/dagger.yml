# DAgger settings per env id (`python -m train.dagger --env ID`; train/dagger.py's DaggerConfig
# names and checks every key; `--hyperparams key=value` overrides). A crawl episode is 10-22 s of
# sim time at 50 env steps/s; on EvaHandrail-v0 one labelled step costs ~2.7 ms (env 2.1, expert
# 0.6), so this entry's 104 episodes take ~4 min on 2 cores.
#
# Measured on EvaHandrail-v0, seed 0, 8 kicked evaluation episodes (results/rl/dagger/README.md): no
# DAgger variant here reached the goal on its own (0/8 each; best mean final error 0.12 m, this
# entry's settings after iteration 2), while behaviour cloning on the same number of DART labels
# (`demo_episodes=104 iterations=0`) reached it on 3/8 (mean final error 1.5 cm).
EvaHandrail-v0: &crawl
  demo_episodes: 40
  demo_action_noise: 0.03
  iterations: 4
  episodes_per_iteration: 16
  beta0: 0.3
  beta_decay: 0.5
  bc_epochs: 40
  bc_epochs_per_iteration: 20
  retrain: warm
  takeover_drift_m: 0.05
  takeover_grasp: true
  bc_batch_size: 256
  bc_learning_rate: !!float 1e-3
  bc_lr_schedule: constant
  bc_release_weight: 1.0
  policy_kwargs: "dict(net_arch=dict(pi=[128, 128], vf=[128, 128]), log_std_init=-0.5)"
  eval_episodes: 8
  eval_every_iteration: false
EvaMultiHandrail-v0:
  <<: *crawl
EvaCrawl-v1:
  <<: *crawl
EvaCrawl-v0:
  <<: *crawl
