name: ood_turn_0p8rad_backward
duration: 19.0
grasps_per_hand: 7
start:
  position:
  - -0.3
  - 0.2
  - 0.513
  rpy:
  - 0.0
  - 0.0
  - 1.9
  grasping:
  - left
  - right
goal:
  position:
  - -0.3097
  - -0.4374
  - 0.513
  rpy:
  - 0.0
  - 0.0
  - 1.1
surface:
  height: 0.0
handrails:
- start:
  - -0.2133
  - -0.8271
  end:
  - -0.7629
  - 0.7816
- start:
  - 0.2599
  - -0.6655
  end:
  - -0.2897
  - 0.9432
weights:
  force:
  - 1.0
  - 1.0
  - 0.0
  torso_velocity:
  - 1.0
  - 1.0
  - 1.0
description: 'Crawl 0.6 m backwards while turning by -0.8 rad about the hands'' midpoint:
  a yaw change beyond the generator''s 0.5 rad, backwards.'
