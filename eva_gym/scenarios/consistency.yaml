name: consistency
description: >-
  Paper Sec. V.A.1 (Fig. 4): a short move of 0.3 m along x on two parallel rails, used to compare
  the planner's rigid-body model (Eq. 6) with the full free-floating dynamics (Eq. 5).
duration: 5.0
grasps_per_hand: 2
start: {position: [0.0, 0.0], rpy: [0, 0, 0], grasping: [left, right]}
goal: {position: [0.3, 0.0], rpy: [0, 0, 0]}
surface: {height: 0.0}
handrails:
  - {start: [-0.4, 0.25], end: [1.0, 0.25]}
  - {start: [-0.4, -0.25], end: [1.0, -0.25]}
weights: {force: [1, 1, 0], torso_velocity: [1, 1, 1]}
