name: ood_two_common_gaps_1p6m
description: >-
  A 1.6 m crawl over two 0.16 m gaps that cut both rails at the same places (six rail pieces):
  longer than any draw and with aligned gaps.
duration: 19.0
grasps_per_hand: 7
start: {position: [0.3, 0.3], rpy: [0.0, 0.0, 3.0], grasping: [left, right]}
goal: {position: [-1.284, 0.5258], rpy: [0.0, 0.0, 3.0]}
surface: {height: 0.0}
handrails:
  - {start: [0.6607, -0.0039], end: [-0.5075, 0.1626], standoff: 0.05}
  - {start: [-0.6659, 0.1852], end: [-1.1015, 0.2472], standoff: 0.05}
  - {start: [-1.2599, 0.2698], end: [-2.0123, 0.3771], standoff: 0.05}
  - {start: [0.7313, 0.4911], end: [-0.4369, 0.6576], standoff: 0.05}
  - {start: [-0.5953, 0.6802], end: [-1.0309, 0.7422], standoff: 0.05}
  - {start: [-1.1893, 0.7648], end: [-1.9417, 0.8721], standoff: 0.05}
weights: {force: [1, 1, 0], torso_velocity: [1, 1, 1]}
