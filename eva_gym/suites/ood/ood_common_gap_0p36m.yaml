name: ood_common_gap_0p36m
description: >-
  Both rails are cut by a 0.36 m gap at the same place: longer than the hand's Eq. 13 box (0.30
  m), so no hand can hold both edges from one torso pose and the torso must turn to stagger the
  hands (the screen passes: its path samples land on rail ends); crawl 1.2 m.
duration: 13.0
grasps_per_hand: 5
start: {position: [-0.2, 0.1], rpy: [0.0, 0.0, 2.4], grasping: [left, right]}
goal: {position: [-1.0849, 0.9106], rpy: [0.0, 0.0, 2.4]}
surface: {height: 0.0}
handrails:
  - {start: [-0.0739, -0.3545], end: [-0.9367, 0.4358], standoff: 0.05}
  - {start: [-1.2021, 0.6789], end: [-1.7699, 1.199], standoff: 0.05}
  - {start: [0.2638, 0.0142], end: [-0.5989, 0.8045], standoff: 0.05}
  - {start: [-0.8644, 1.0476], end: [-1.4322, 1.5677], standoff: 0.05}
weights: {force: [1, 1, 0], torso_velocity: [1, 1, 1]}
