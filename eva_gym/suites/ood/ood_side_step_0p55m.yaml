name: ood_side_step_0p55m
duration: 16.0
grasps_per_hand: 6
start:
  position:
  - -0.2
  - 0.0
  - 0.513
  rpy:
  - 0.0
  - 0.0
  - 0.5
  grasping:
  - left
  - right
goal:
  position:
  - -0.2882
  - 0.5786
  - 0.513
  rpy:
  - 0.0
  - 0.0
  - 0.5
surface:
  height: 0.0
handrails:
- start:
  - -0.4312
  - -0.4112
  end:
  - 0.7097
  - 0.2121
- start:
  - -0.5319
  - -0.2269
  end:
  - 0.609
  - 0.3964
- start:
  - -0.6325
  - -0.0426
  end:
  - 0.5083
  - 0.5807
- start:
  - -0.7332
  - 0.1417
  end:
  - 0.4076
  - 0.765
- start:
  - -0.8339
  - 0.326
  end:
  - 0.307
  - 0.9493
- start:
  - -0.9346
  - 0.5103
  end:
  - 0.2063
  - 1.1335
weights:
  force:
  - 1.0
  - 1.0
  - 0.0
  torso_velocity:
  - 1.0
  - 1.0
  - 1.0
description: 'A 0.55 m side step (plus 0.2 m forward) across six lanes 0.21 m apart,
  ending on a different pair of rails: the generator clips the lateral part at 0.45
  m.'
