"""Raw physics rate of each built-in scenario's scene: mj_step per second on one core.

Keys:

- ``raw_physics_steps_per_s``: {scenario: steps/s with no grasp, scenario+"_latched": with both
  hands welded (where both start on a graspable)}. Median of repeated blocks of steps, 1 ms timestep.
- ``integrator_cost_ratio``: robot.xml's integrator (RK4) against implicitfast, time per physics
  step of the along_rail scene, interleaved blocks (what conserving momentum costs).
- ``swim_drift_m``: the largest CoM displacement in 10 s (nothing held, robot.xml alone) that
  :func:`eva_gym.conservation.worst_periodic_drift` finds over periodic arm motions at the drive
  limits (target <= 1e-3); ``swim_momentum_relative``: that run's linear and angular momentum
  errors over their scales (target <= 1e-3).
"""
from __future__ import annotations

import statistics
import time

import mujoco

from eva_gym import conservation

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


def integrator_cost_ratio(steps: int, repeats: int) -> float:
    """Median over interleaved blocks of (shipped integrator s/step) / (implicitfast s/step), along_rail."""
    scene = build_scene("along_rail")
    runs = []
    for integ in (None, mujoco.mjtIntegrator.mjINT_IMPLICITFAST):
        m = new_model(scene)
        if integ is not None:
            m.opt.integrator = integ
        d = scene.make_data()
        mujoco.mj_step(m, d, nstep=200)
        runs.append((m, d))
    ratios = []
    for _ in range(repeats):
        shipped, fast = (1.0 / steps_per_s(m, d, steps, 1) for m, d in runs)
        ratios.append(shipped / fast)
    return statistics.median(ratios)


def run(quick: bool = False) -> dict:
    steps, repeats = (1000, 3) if quick else (3000, 9)
    out = {}
    for name in builtin_names():
        out[name] = raw_rate(name, False, steps, repeats)
        if set(build_scene(name).scenario.start.grasping) == set(HANDS):
            out[f"{name}_latched"] = raw_rate(name, True, steps, repeats)
    motion, drift = conservation.worst_periodic_drift(*((12, 2) if quick else (48, 4)))
    return {"raw_physics_steps_per_s": out, "integrator_cost_ratio": integrator_cost_ratio(steps, repeats),
            "swim_drift_m": drift.com_displacement_m,
            "swim_momentum_relative": {"linear": drift.linear_relative, "angular": drift.angular_relative},
            "swim_worst_motion": {"shape": motion.shape, "amplitude": round(motion.amplitude, 3),
                                  "freq_hz": round(motion.freq_hz, 3)}}
