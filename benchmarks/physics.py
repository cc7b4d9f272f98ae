"""Raw physics rate of each built-in scenario's scene: mj_step per second on one core.

Key ``raw_physics_steps_per_s``: {scenario: steps/s with no grasp, scenario+"_latched": with both
hands welded (where both start on a graspable)}. Median of repeated blocks of steps, 1 ms timestep.
"""
from __future__ import annotations

import statistics
import time

import mujoco

from eva_gym.latch import GraspLatch
from eva_gym.scenario import HANDS, builtin_names
from eva_gym.scene import build_scene, new_model


def steps_per_s(m, d, steps: int, repeats: int) -> float:
    rates = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        mujoco.mj_step(m, d, nstep=steps)
        rates.append(steps / (time.perf_counter() - t0))
    return statistics.median(rates)


def raw_rate(name: str, latched: bool, steps: int = 2000, repeats: int = 7) -> float:
    """Median mj_step/s of a scenario's scene, from its start state (both hands welded if asked)."""
    scene = build_scene(name)
    m = new_model(scene)
    d = scene.make_data()
    if latched:
        latch = GraspLatch(m, d, scene.scenario, scene.robot)
        for hand in HANDS:
            if latch.grasp(hand).kind != "grasp":
                raise ValueError(f"{name}: {hand} cannot grasp at the start")
    mujoco.mj_step(m, d, nstep=200)  # warm caches
    return steps_per_s(m, d, steps, repeats)


def run(quick: bool = False) -> dict:
    steps, repeats = (1000, 3) if quick else (3000, 9)
    out = {}
    for name in builtin_names():
        out[name] = raw_rate(name, False, steps, repeats)
        if set(build_scene(name).scenario.start.grasping) == set(HANDS):
            out[f"{name}_latched"] = raw_rate(name, True, steps, repeats)
    return {"raw_physics_steps_per_s": out}
