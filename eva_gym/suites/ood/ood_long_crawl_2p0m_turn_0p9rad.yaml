name: ood_long_crawl_2p0m_turn_0p9rad
duration: 34.0
grasps_per_hand: 12
start:
  position:
  - 0.0
  - 0.0
  - 0.513
  rpy:
  - 0.0
  - 0.0
  - 1.4
  grasping:
  - left
  - right
goal:
  position:
  - 0.1084
  - 2.0108
  - 0.513
  rpy:
  - 0.0
  - 0.0
  - 0.5
surface:
  height: 0.0
handrails:
- start:
  - -0.2946
  - -0.3551
  end:
  - 0.2323
  - 2.6998
- start:
  - 0.1587
  - -0.4333
  end:
  - 0.6856
  - 2.6216
weights:
  force:
  - 1.0
  - 1.0
  - 0.0
  torso_velocity:
  - 1.0
  - 1.0
  - 1.0
description: 'The two extremes at once: a 2.0 m crawl that also turns the torso by
  -0.9 rad (N = 12, T = 34 s: the largest NLP of the suite).'
