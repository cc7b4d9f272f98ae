"""The tracking controllers' torques as numbers, for an equality test before and after a change.

``python tests/data/controller_reference.py`` writes ``controller_reference.npz`` beside this
file: for every law x variant x hold_untracked, six random states of the grasp_reach robot and
references (one hand, the other, both in the world frame, both in the torso frame, both torso
with a q_s override, mixed frames), the inputs and the controller's output (clipped and
commanded torques); and for PaperHandTracker (laws x variants x latched laws x options), four
latch patterns on along_rail, inputs and outputs.

The file was written at commit 5fc4687, on the numpy implementation of the laws, before they
became compiled kernels (baselines/control/kernels.py); the kernels reproduce it to 2e-12 N m.
Rewrite it only for a change that means to change the controllers' torques.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

REFERENCE = Path(__file__).with_name("controller_reference.npz")
LAWS = ("eq37", "eq41", "eq42")


def tracking_cases():
    """(params kwargs, qpos, qvel, refs {hand: (p, v, a, frame)}, q_s or None) for TrackingController."""
    rng = np.random.default_rng(5)
    from eva_gym.scene import build_scene

    scene = build_scene("grasp_reach")
    for law in LAWS:
        for variant in ("single", "combined"):
            for hold in (True, False):
                for case in range(6):
                    d = scene.make_data()
                    qpos, qvel = d.qpos.copy(), d.qvel.copy()
                    qpos[7:] += rng.normal(0, 0.3, 14)
                    qpos[3:7] = rng.normal(size=4)
                    qpos[3:7] /= np.linalg.norm(qpos[3:7])
                    qvel[:] = rng.normal(0, 0.4, 20)
                    refs = {}
                    for h in ("left", "right"):
                        if (case == 0 and h == "left") or (case == 1 and h == "right"):
                            continue
                        fr = "torso" if case in (3, 4) or (case == 5 and h == "left") else "world"
                        refs[h] = (rng.normal(0, 0.3, 3), rng.normal(0, 0.1, 3), rng.normal(0, 0.1, 3), fr)
                    q_s = {"left": rng.normal(0, 0.3, 7)} if case == 4 else None
                    yield dict(law=law, variant=variant, hold_untracked=hold), qpos, qvel, refs, q_s


def tracker_cases():
    """(PaperHandTracker kwargs, [(qpos, qvel, time, p_target_B, latched)]) on along_rail."""
    rng = np.random.default_rng(3)
    from eva_gym.scene import build_scene

    scene = build_scene("along_rail")
    for law in LAWS:
        for variant in ("single", "combined"):
            for held in ("eq37", "eq41", "servo"):
                for ikp in ((False, True) if held == "servo" else (False,)):
                    for vff in (False, True):
                        steps = []
                        for k, lat in enumerate([(False, False), (True, False), (False, True), (True, True)]):
                            d = scene.make_data()
                            qpos, qvel = d.qpos.copy(), rng.normal(0, 0.3, 20)
                            qpos[7:] += rng.normal(0, 0.05, 14)
                            P = np.array([[0.3, 0.25, 0.05], [0.3, -0.25, 0.05]]) + rng.normal(0, 0.03, (2, 3))
                            steps.append((qpos, qvel, 0.01 * k, P, np.array(lat)))
                        yield dict(law=law, variant=variant, held=held, ik_posture=ikp, vff=vff), steps


def run_tracking(kwargs, qpos, qvel, refs, q_s):
    from baselines.control.controllers import ControllerParams, HandReference, TrackingController
    from eva_gym.robot import robot_info

    c = TrackingController(ControllerParams(**kwargs), robot_info())
    u = c(qpos, qvel, {h: HandReference(p, v, a, frame=f) for h, (p, v, a, f) in refs.items()}, q_s)
    return u, c.last.tau_cmd


def run_tracker(kwargs, steps):
    import mujoco

    from baselines.control.controllers import ControllerParams, PaperHandTracker
    from eva_gym.scene import build_scene

    scene = build_scene("along_rail")
    tr = PaperHandTracker(ControllerParams(law=kwargs["law"], variant=kwargs["variant"]), latched_law=kwargs["held"],
                          velocity_feedforward=kwargs["vff"], ik_posture=kwargs["ik_posture"])
    d = scene.make_data()
    tr.reset(scene.model, d, scene.robot)
    out = []
    for qpos, qvel, t, P, lat in steps:
        d.qpos[:], d.qvel[:], d.time = qpos, qvel, t
        mujoco.mj_forward(scene.model, d)
        out.append(tr(scene.model, d, P, lat))
    return np.array(out)


def main() -> None:
    u, cmd = [], []
    for case in tracking_cases():
        a, b = run_tracking(*case)
        u.append(a)
        cmd.append(b)
    tracker = [run_tracker(*case) for case in tracker_cases()]
    np.savez_compressed(REFERENCE, tracking_ctrl=np.array(u), tracking_cmd=np.array(cmd), tracker=np.array(tracker))
    print(f"wrote {REFERENCE} ({len(u)} controller calls, {len(tracker)} tracker sequences)")


if __name__ == "__main__":
    main()
