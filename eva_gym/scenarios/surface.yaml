name: surface
description: >-
  Paper Sec. V.A.4 (Fig. 14): no handrails; the hands push and pull on the surface itself to
  move the torso 0.6 m along x in T = 5.4 s. The paper varies N over 2, 4 and 6
  (load_scenario("surface").replace(grasps_per_hand=6)).
duration: 5.4
grasps_per_hand: 4
start: {position: [0.0, 0.0], rpy: [0, 0, 0], grasping: [left, right]}
goal: {position: [0.6, 0.0], rpy: [0, 0, 0]}
surface: {height: 0.0, graspable: true, standoff: 0.05}
handrails: []
weights: {force: [1, 1, 1], torso_velocity: [0.5, 0.5, 0.5]}
