name: ood_common_gap_0p34m
description: >-
  Both rails are cut by a 0.34 m gap at the same place: longer than the hand's Eq. 13 box (0.30
  m), so no hand can hold both edges from one torso pose and the torso must turn to stagger the
  hands (the screen passes: its path samples land on rail ends); crawl 1.2 m.
duration: 13.0
grasps_per_hand: 5
start: {position: [0.2, 0.2], rpy: [0.0, 0.0, -1.0], grasping: [left, right]}
goal: {position: [0.8484, -0.8098], rpy: [0.0, 0.0, -1.0]}
surface: {height: 0.0}
handrails:
  - {start: [0.1942, 0.6717], end: [0.8318, -0.3213], standoff: 0.05}
  - {start: [1.0155, -0.6074], end: [1.4369, -1.2637], standoff: 0.05}
  - {start: [-0.2265, 0.4015], end: [0.4111, -0.5914], standoff: 0.05}
  - {start: [0.5948, -0.8775], end: [1.0162, -1.5339], standoff: 0.05}
weights: {force: [1, 1, 0], torso_velocity: [1, 1, 1]}
