name: ood_surface_high_0p4m
description: >-
  The station surface is at +0.4 m (the generator draws -0.2 to 0.2 m); crawl 0.9 m along a
  parallel pair.
duration: 10.0
grasps_per_hand: 4
start: {position: [0.2, -0.2], rpy: [0.0, 0.0, 0.9], grasping: [left, right]}
goal: {position: [0.7594, 0.505], rpy: [0.0, 0.0, 0.9]}
surface: {height: 0.4}
handrails:
  - {start: [-0.2445, -0.3579], end: [0.9987, 1.2087], standoff: 0.05}
  - {start: [0.1472, -0.6687], end: [1.3904, 0.8979], standoff: 0.05}
weights: {force: [1, 1, 0], torso_velocity: [1, 1, 1]}
