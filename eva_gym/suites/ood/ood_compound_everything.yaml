name: ood_compound_everything
duration: 25.0
grasps_per_hand: 9
start:
  position:
  - -1.8
  - 2.5
  - 0.113
  rpy:
  - 0.0
  - 0.0
  - -4.0
  grasping:
  - left
  - right
goal:
  position:
  - -2.974
  - 3.6002
  - 0.113
  rpy:
  - 0.0
  - 0.0
  - -4.6
surface:
  height: -0.4
handrails:
- start:
  - -1.7732
  - 1.9946
  end:
  - -3.4547
  - 4.1099
- start:
  - -1.3039
  - 2.3999
  end:
  - -3.152
  - 4.3714
  standoff: 0.12
weights:
  force:
  - 1.0
  - 1.0
  - 0.0
  torso_velocity:
  - 1.0
  - 1.0
  - 1.0
description: 'Six out-of-distribution traits at once: start 3.1 m from the origin
  with the yaw unwrapped to -4.0 rad, surface at -0.4 m, a pair narrowing from 0.62
  to 0.40 m apart whose rails stand 0.05 and 0.12 m off the surface, and a 1.6 m crawl
  turning -0.6 rad.'
