name: ood_side_step_0p55m_turn_0p6rad
duration: 22.0
grasps_per_hand: 8
start:
  position:
  - -0.4
  - 0.3
  - 0.513
  rpy:
  - 0.0
  - 0.0
  - -0.9
  grasping:
  - left
  - right
goal:
  position:
  - 0.3416
  - 0.2502
  - 0.513
  rpy:
  - 0.0
  - 0.0
  - -0.3
surface:
  height: 0.0
handrails:
- start:
  - -0.8445
  - 0.4579
  end:
  - 0.1501
  - -0.7954
- start:
  - -0.68
  - 0.5885
  end:
  - 0.3146
  - -0.6649
- start:
  - -0.5155
  - 0.719
  end:
  - 0.4791
  - -0.5343
- start:
  - -0.351
  - 0.8495
  end:
  - 0.6436
  - -0.4038
- start:
  - -0.1865
  - 0.9801
  end:
  - 0.8081
  - -0.2732
- start:
  - -0.022
  - 1.1106
  end:
  - 0.9726
  - -0.1427
weights:
  force:
  - 1.0
  - 1.0
  - 0.0
  torso_velocity:
  - 1.0
  - 1.0
  - 1.0
description: 'A 0.55 m side step across six lanes 0.21 m apart while turning 0.6 rad
  and moving 0.5 m forward: a side step and a turn both beyond the generator''s.'
