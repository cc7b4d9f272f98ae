# Behaviour cloning alone on DART demonstrations made in the run: `python -m train.dagger --env ID
# --preset bc` (train/dagger.py reads dagger.yml's entry, then this one on top; `--hyperparams`
# overrides both). Only what differs from dagger.yml is here.
#
# EvaHandrail-v0, measured (results/rl/bc_scaling/README.md; 4 initialization seeds, 8 kicked
# evaluation starts each, 80 epochs, cosine rate, 256x256 policy): 40 demonstrations reached the
# goal from 1, 1, 8 and 1 of 8 starts, 80 from 8, 8, 1 and 4, 160 from 8, 8, 7 and 8 (with 40
# epochs, made in the run: 8 and 5 of 8 on seeds 0 and 1), all at batch 256 and rate 1e-3. Batch
# 1024 at rate 2e-3 on the same 160 (2026-12-22, results/rl/bc_scaling/handrail_dart160_b1024_s*):
# 8, 8, 8 and 8 of 8, final errors 0.8-1.2 cm; side by side in one run (seed 0, two jobs at once)
# the clone took 54 s at batch 1024 and 69 s at 256, both 8/8: the EvaHandrail-v0 entry. The
# other entries keep batch 256, as measured.
EvaMultiHandrail-v0: &handrail
  demo_episodes: 160
  iterations: 0
  bc_epochs: 80
  bc_lr_schedule: cosine
  policy_kwargs: "dict(net_arch=dict(pi=[256, 256], vf=[64, 64]), log_std_init=-0.5)"
EvaHandrail-v0:
  <<: *handrail
  bc_batch_size: 1024
  bc_learning_rate: 0.002
# The family: the settings of the shipped bc-EvaCrawl-v1 (train/policies; 400 level-0 tasks there
# came from two Minari datasets, results/rl/bc_release/): 4/10 level-0 `test` tasks, 0/10 on
# levels 1 and 2. Its release weight is what makes the family clone leave its start grips.
EvaCrawl-v1: &crawl
  <<: *handrail
  demo_episodes: 400
  bc_epochs: 40
  bc_release_weight: 10
EvaCrawl-v0:
  <<: *crawl
