# What changes when a run learns from demonstrations (`python -m train --demos DATASET`), per
# algorithm and env id, on top of {algo}.yml (and under --hyperparams). Kept apart from {algo}.yml,
# which rl-zoo3 reads too and would pass these keys to the algorithm.
#
# EvaHandrail-v0 PPO+BC, measured on seed 0 with eva/handrail-dart-v0 (the expert's labels on
# states of its own noisy execution, `python -m baselines.expert.demos --action-noise 0.03`); success on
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
# EvaMultiHandrail-v0 PPO+BC, measured on seed 0 with eva/multihandrail-dart-v0 (the clone alone,
# final error on the evaluation env): with the EvaHandrail settings (128x128 networks, 40 epochs)
# 1.08 m, 120 epochs 0.66 m, 256x256 and 40 epochs 0.33 m, 256x256 and 120 epochs 0.030 m
# (success). On the dataset's own states the 128x128 clone already matched the expert's grasp
# switches to 1-2 steps; in closed loop its grasp output sat at 0.5-0.8 where the expert releases
# (five switches per hand here, three on along_rail), so the first release came 130 steps late.
# 2026-12-18, after the physics change of issue 19 (RK4, drives, armature 0.1), with the DART
# datasets regenerated (expert success under the 0.03 noise: along_rail 210/250, multi_rail
# 156/250 by the final error; the env's own success, which also asks for rest: 108 and 124):
# the multi_rail clone on every episode ended 12.7 cm from the goal (0/10) and PPO+BC had not
# recovered by 300k steps (0/10, 7.8 cm); cloned on the 124 successful episodes only
# (bc_episodes: successful) it reached the goal (3/3 evaluation episodes, which start alike;
# 16.7 mm). along_rail's clone on every episode reached it already (23.5 mm), so it stays.
ppo:
  EvaHandrail-v0: &crawl
    bc_epochs: 40
    bc_freeze_obs_normalization: true
    learning_rate: !!float 3e-5
    bc_interleave_batches: 10
  EvaMultiHandrail-v0:
    <<: *crawl
    bc_epochs: 120
    bc_episodes: successful
    policy_kwargs: "dict(net_arch=dict(pi=[256, 256], vf=[256, 256]), log_std_init=-0.5)"
  # The family: PPO fine-tuning of a family clone (`python -m train --algo ppo --env EvaCrawl-v1
  # --init RUN`, RUN a `python -m train.dagger --env EvaCrawl-v1 --preset bc` run) at the rate and
  # with the demonstration term that kept the EvaHandrail-v0 clone.
  EvaCrawl-v1: &family
    <<: *crawl
  EvaCrawl-v0:
    <<: *family
