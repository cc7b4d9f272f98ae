"""Compute time of one control step of the paper's tracking controllers (issues 5 and 23).

Keys, medians of one call's wall time, Pinocchio numeric plus the compiled kernels
(baselines/control/kernels.py):

- ``controller_us_per_step``: per law, one arm tracked (the right hand, world frame), the other
  given no torque, single-arm reduced dynamics;
- ``controller_both_arms_us_per_step``: the study's call (one arm tracking, the other holding
  q_s), per law and variant (single: the paper's; combined: 14-joint);
- ``tracker_both_arms_us_per_step``: the env's call of :class:`PaperHandTracker` (both hands
  tracked in the torso frame, free), per law: what runs at every 1 ms physics step;
- ``pinocchio_terms_us``: Pinocchio's own calls in a step (CRBA, RNEA, a forward pass with the
  Jacobians), the floor under any of the above, measured in the same run;
- ``env_steps_per_s``: EvaHandrail-v0 in hand_target mode with random targets (hands holding), with
  the default servo tracker and with PaperHandTracker (eq37), side by side (not with ``--quick``).

Target (issue 23): <= 50 us for a two-arm step (1/20 of the 1 ms physics step).
"""
from __future__ import annotations

import time

import numpy as np

from baselines.control.controllers import LAWS, ControllerParams, HandReference, TrackingController
from eva_gym.robot import grasp_site
from benchmarks._timing import median_call_us
from eva_gym.scene import build_scene


def _pinocchio_floor_us(scene, d, n: int) -> float:
    import pinocchio as pin

    from baselines.control.dynamics import FreeFloatingDynamics
    from eva_gym.pin_model import q_mj_to_pin, v_mj_to_pin

    dyn = FreeFloatingDynamics(scene.robot)
    m, pd = dyn.model, dyn.data
    q, v, a = q_mj_to_pin(d.qpos), v_mj_to_pin(d.qpos, d.qvel), np.zeros(dyn.model.nv)

    def step():
        pin.crba(m, pd, q)
        pin.nonLinearEffects(m, pd, q, v)
        pin.forwardKinematics(m, pd, q, v, a)
        pin.computeJointJacobians(m, pd)
    return median_call_us(step, n)


def _tracker_us(law: str, n: int) -> float:
    from baselines.control.controllers import PaperHandTracker

    scene = build_scene("along_rail")
    d = scene.make_data()
    d.qvel[:] = np.random.default_rng(1).normal(0, 0.2, scene.model.nv)
    tr = PaperHandTracker(ControllerParams(law=law), latched_law=law)
    tr.reset(scene.model, d, scene.robot)
    P = np.array([[0.32, 0.24, 0.06], [0.31, -0.26, 0.04]])
    free = np.zeros(2, dtype=bool)
    return median_call_us(lambda: tr(scene.model, d, P, free), n)


def env_steps_per_s(steps: int = 300) -> dict:
    """EvaHandrail-v0, hand_target mode, random targets with both hands holding: env steps per
    wall second with the servo (default) and with PaperHandTracker(eq37), one run, alternating."""
    import gymnasium as gym

    import eva_gym  # noqa: F401
    from baselines.control.controllers import PaperHandTracker

    envs = {"servo": gym.make("EvaHandrail-v0"), "paper_eq37": gym.make("EvaHandrail-v0", tracker=PaperHandTracker())}
    rates = {k: [] for k in envs}
    for rep in range(3):
        for name, env in envs.items():
            env.reset(seed=rep)
            rng = np.random.default_rng(rep)
            t0, n = time.perf_counter(), 0
            while n < steps:
                a = rng.uniform(-1, 1, env.action_space.shape).astype(np.float32)
                a[[3, 7]] = 1.0  # both grasp commands 'hold': the start grasps stay
                _, _, term, trunc, _ = env.step(a)
                n += 1
                if term or trunc:
                    env.reset(seed=rep + 100 + n)
            rates[name].append(n / (time.perf_counter() - t0))
    for env in envs.values():
        env.close()
    return {k: float(np.median(v)) for k, v in rates.items()}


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
        one[law] = median_call_us(lambda: c(d.qpos, d.qvel, refs), n)
        for variant in ("single", "combined"):
            c = TrackingController(ControllerParams(law=law, variant=variant), scene.robot)
            both[f"{law}/{variant}"] = median_call_us(lambda: c(d.qpos, d.qvel, refs), n // 2)
    tracker = {law: _tracker_us(law, n // 2) for law in LAWS}
    out = {"controller_us_per_step": one, "controller_both_arms_us_per_step": both,
           "tracker_both_arms_us_per_step": tracker, "pinocchio_terms_us": _pinocchio_floor_us(scene, d, n)}
    if not quick:
        out["env_steps_per_s"] = env_steps_per_s()
    return out


if __name__ == "__main__":
    run(quick=True)
