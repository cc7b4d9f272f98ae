# What changes when a run learns from demonstrations (`python -m train --demos DATASET`), per
# algorithm and env id, on top of {algo}.yml (and under --hyperparams). Kept apart from {algo}.yml,
# which rl-zoo3 reads too and would pass these keys to the algorithm.
#
# EvaHandrail-v0 PPO+BC, measured on seed 0 with eva/handrail-dart-v0 (the expert's labels on
# states of its own noisy execution, `python -m baselines.demos --action-noise 0.03`); success on
# the evaluation env (every seed starts alike) and, last, on 20 kicked starts
# (`python -m train.evaluate RUN --start-kick`):
# - bc_epochs 40: the clone reaches the goal (final error 15 mm).
# - bc_freeze_obs_normalization: without it the clone fails after 2048 env steps even at
#   learning rate 0, the running observation statistics moving under it.
# - learning_rate 3e-5: at the PPO default 3e-4 the first update (4096 steps) wiped the clone out
#   (final error 0.58 m). At 3e-5 alone it alternated between success and 2-28 cm misses and
#   drifted to 0.5-0.7 m by 600k steps.
# - bc_interleave_batches 10 (10 demonstration minibatches after every PPO update): success at
#   every evaluation to 150k steps, and 20/20 kicked starts at 150k (the clone alone: 3/20;
#   a 50k-step critic warm-up instead: 8/20; both: success at every evaluation too).
#
# EvaMultiHandrail-v0 takes the same settings (eva/multihandrail-dart-v0: results/rl/table.md).
ppo:
  EvaHandrail-v0: &crawl
    bc_epochs: 40
    bc_freeze_obs_normalization: true
    learning_rate: !!float 3e-5
    bc_interleave_batches: 10
  EvaMultiHandrail-v0: *crawl
