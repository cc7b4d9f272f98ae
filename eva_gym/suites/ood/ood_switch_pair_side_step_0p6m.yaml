name: ood_switch_pair_side_step_0p6m
duration: 22.0
grasps_per_hand: 8
start:
  position:
  - 0.1
  - 0.1
  - 0.513
  rpy:
  - 0.0
  - 0.0
  - -0.3
  grasping:
  - left
  - right
goal:
  position:
  - 1.1371
  - 0.4072
  - 0.513
  rpy:
  - 0.0
  - 0.0
  - -0.3
surface:
  height: 0.0
handrails:
- start:
  - -0.356
  - -0.0206
  end:
  - 0.8859
  - -0.4048
- start:
  - -0.291
  - 0.1895
  end:
  - 1.2375
  - -0.2833
- start:
  - -0.226
  - 0.3997
  end:
  - 1.1115
  - -0.014
- start:
  - 0.5078
  - 0.403
  end:
  - 1.7497
  - 0.0189
- start:
  - 0.3817
  - 0.6723
  end:
  - 1.8147
  - 0.229
- start:
  - 0.7333
  - 0.7938
  end:
  - 1.8797
  - 0.4392
weights:
  force:
  - 1.0
  - 1.0
  - 0.0
  torso_velocity:
  - 1.0
  - 1.0
  - 1.0
description: 'Crawl 0.9 m while side-stepping 0.6 m off the start pair (its rails
  end at 0.9-1.0 m) onto a goal pair that starts ahead: six staggered lanes 0.22 m
  apart; the generator''s side steps stop at 0.45 m.'
