# What changes when a run learns from demonstrations (`python -m train --demos DATASET`), per
# algorithm and env id, on top of {algo}.yml (and under --hyperparams). Kept apart from {algo}.yml,
# which rl-zoo3 reads too and would pass these keys to the algorithm.
#
# EvaHandrail-v0 PPO+BC, measured with eva/handrail-dart-v0 (the expert's labels on states of
# its own noisy execution, `python -m baselines.demos --action-noise 0.03`):
# - bc_epochs 40: the cloned policy reaches the goal (final error 15 mm); with 20 it did not.
# - bc_freeze_obs_normalization: without it the clone fails after 2048 env steps even at
#   learning rate 0, the running observation statistics moving under it.
# - learning_rate 3e-5: at the PPO default 3e-4 the first update (4096 steps) wiped the clone
#   out (final error 0.58 m); at 3e-5 it stays within 25 mm of the goal.
ppo:
  EvaHandrail-v0: &crawl
    bc_epochs: 40
    bc_freeze_obs_normalization: true
    learning_rate: !!float 3e-5
  EvaMultiHandrail-v0: *crawl
