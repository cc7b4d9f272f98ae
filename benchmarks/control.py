"""Compute time of one control step of the paper's tracking controllers (issue 5).

Key ``controller_us_per_step``: per law, the median wall time of one call for one arm (the right
hand tracked, the other arm given no torque), single-arm reduced dynamics, Pinocchio numeric.
Target <= 50 us (20x inside the 1 ms control period). Also ``controller_both_arms_us_per_step``:
the study's call (one arm tracking, the other holding q_s; and the combined 14-joint variant).
"""
from __future__ import annotations

import time

import numpy as np

from baselines.control.controllers import LAWS, ControllerParams, HandReference, TrackingController
from eva_gym.robot import grasp_site
from eva_gym.scene import build_scene


def _median_us(ctrl: TrackingController, qpos, qvel, refs, n: int) -> float:
    for _ in range(50):
        ctrl(qpos, qvel, refs)
    t = np.empty(n)
    for i in range(n):
        t0 = time.perf_counter()
        ctrl(qpos, qvel, refs)
        t[i] = time.perf_counter() - t0
    return float(1e6 * np.median(t))


def run(quick: bool = True) -> dict:
    """Median microseconds per control step, per law (and per variant for the two-arm call)."""
    scene = build_scene("grasp_reach")
    d = scene.make_data()
    d.qvel[:] = np.random.default_rng(0).normal(0, 0.2, scene.model.nv)
    p = d.site_xpos[scene.model.site(grasp_site("right")).id] + np.array([0.05, -0.02, -0.03])
    refs = {"right": HandReference(p, np.array([0.01, 0.0, 0.0]), np.zeros(3))}
    n = 2000 if quick else 20000
    one, both = {}, {}
    for law in LAWS:
        c = TrackingController(ControllerParams(law=law, hold_untracked=False), scene.robot)
        one[law] = _median_us(c, d.qpos, d.qvel, refs, n)
        for variant in ("single", "combined"):
            c = TrackingController(ControllerParams(law=law, variant=variant), scene.robot)
            both[f"{law}/{variant}"] = _median_us(c, d.qpos, d.qvel, refs, n // 2)
    out = {"controller_us_per_step": one, "controller_both_arms_us_per_step": both}
    for k, v in out.items():
        print(k, {n_: round(x, 1) for n_, x in v.items()})
    return out


if __name__ == "__main__":
    run(quick=True)
