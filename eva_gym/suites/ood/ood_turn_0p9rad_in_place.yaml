name: ood_turn_0p9rad_in_place
duration: 13.0
grasps_per_hand: 5
start:
  position:
  - 0.3
  - -0.3
  - 0.513
  rpy:
  - 0.0
  - 0.0
  - 0.6
  grasping:
  - left
  - right
goal:
  position:
  - 0.4327
  - -0.494
  - 0.513
  rpy:
  - 0.0
  - 0.0
  - 1.5
surface:
  height: 0.0
handrails:
- start:
  - -0.1544
  - -0.3443
  end:
  - 0.7535
  - 0.2768
- start:
  - 0.0941
  - -0.7074
  end:
  - 1.002
  - -0.0863
weights:
  force:
  - 1.0
  - 1.0
  - 0.0
  torso_velocity:
  - 1.0
  - 1.0
  - 1.0
description: Turn the torso 0.9 rad about the hands' midpoint without moving along
  the rails (the generator's yaw change stops at 0.5 rad and comes with a move).
