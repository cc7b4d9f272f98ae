name: ood_goal_over_short_rail
duration: 13.0
grasps_per_hand: 5
start:
  position:
  - 0.3
  - 0.0
  - 0.553
  rpy:
  - 0.0
  - 0.0
  - -0.2
  grasping:
  - left
  - right
goal:
  position:
  - 1.2801
  - -0.1987
  - 0.553
  rpy:
  - 0.0
  - 0.0
  - -0.2
surface:
  height: 0.0
handrails:
- start:
  - -0.0424
  - 0.3245
  end:
  - 2.0158
  - -0.0927
- start:
  - -0.1417
  - -0.1655
  end:
  - 1.9164
  - -0.5828
- start:
  - 1.1331
  - -0.1689
  end:
  - 1.4271
  - -0.2285
  standoff: 0.09
weights:
  force:
  - 1.0
  - 1.0
  - 0.0
  torso_velocity:
  - 1.0
  - 1.0
  - 1.0
description: A 0.3 m rail standing 0.09 m off the surface lies under the goal torso
  on the centre line, so the torso must end raised above it (3-entry start and goal
  heights); crawl 1.0 m along a parallel pair.
