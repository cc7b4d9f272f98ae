name: ood_long_crawl_turn_1p5m
duration: 25.0
grasps_per_hand: 9
start:
  position:
  - -0.2
  - 0.1
  - 0.513
  rpy:
  - 0.0
  - 0.0
  - -0.7
  grasping:
  - left
  - right
goal:
  position:
  - 1.0564
  - -0.7368
  - 0.513
  rpy:
  - 0.0
  - 0.0
  - -1.3
surface:
  height: 0.0
handrails:
- start:
  - -0.3384
  - 0.5565
  end:
  - 1.6501
  - -1.1184
- start:
  - -0.6734
  - 0.1588
  end:
  - 1.3152
  - -1.5161
weights:
  force:
  - 1.0
  - 1.0
  - 0.0
  torso_velocity:
  - 1.0
  - 1.0
  - 1.0
description: 'A 1.5 m crawl that also turns the torso by -0.6 rad (pivoting about
  the hands'' midpoint): both longer and more turned than any draw.'
