"""Render every built-in scenario: an RGB overview and the head range camera's depth image.

    MUJOCO_GL=egl python -m eva_gym.render [--out results/scenes] [--scenarios NAME ...]

Writes ``{name}_rgb.png`` and ``{name}_depth.png`` (metres, colour-mapped, with a scale bar) per
scenario, in the scenario's start state with its starting grasps latched.
"""
from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

import numpy as np

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco  # noqa: E402

from eva_gym.latch import GraspLatch  # noqa: E402
from eva_gym.scenario import builtin_names, load_scenario  # noqa: E402
from eva_gym.scene import build_scene, new_model  # noqa: E402


def render_scenario(name: str, width: int = 640, height: int = 480):
    """(rgb uint8 HxWx3 from the overview camera, depth float32 HxW in m from head_depth)."""
    scene = build_scene(load_scenario(name))
    m = new_model(scene)
    d = scene.make_data()
    latch = GraspLatch(m, d, scene.scenario, scene.robot)
    for hand in scene.scenario.start.grasping:
        latch.grasp(hand)
    mujoco.mj_forward(m, d)
    with mujoco.Renderer(m, height=height, width=width) as r:
        cam = mujoco.MjvCamera()
        cam.type = mujoco.mjtCamera.mjCAMERA_FREE
        cam.lookat[:] = [0.5 * (scene.scenario.start.xy[0] + scene.scenario.goal.xy[0]), 0.0, 0.3]
        cam.distance, cam.azimuth, cam.elevation = 2.8, -130.0, -24.0
        r.update_scene(d, camera=cam)
        rgb = r.render().copy()
        r.enable_depth_rendering()
        r.update_scene(d, camera="head_depth")
        depth = r.render().copy()
    return rgb, depth


def save_depth_png(depth: np.ndarray, path: Path, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 4.8), dpi=100)
    im = ax.imshow(depth, cmap="viridis", vmin=float(depth.min()), vmax=float(np.percentile(depth, 99)))
    ax.set_axis_off()
    ax.set_title(title)
    fig.colorbar(im, ax=ax, label="range (m)", shrink=0.8)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m eva_gym.render", description=__doc__.splitlines()[0])
    p.add_argument("--out", default="results/scenes", help="output folder (default: %(default)s)")
    p.add_argument("--scenarios", nargs="*", default=None, help="built-in names or YAML paths (default: all built-ins)")
    p.add_argument("--width", type=int, default=640)
    p.add_argument("--height", type=int, default=480)
    args = p.parse_args(argv)
    import imageio.v3 as iio

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    names = args.scenarios or builtin_names()
    for name in names:
        rgb, depth = render_scenario(name, args.width, args.height)
        stem = Path(name).stem
        iio.imwrite(out / f"{stem}_rgb.png", rgb)
        save_depth_png(depth, out / f"{stem}_depth.png", f"{stem}: head range camera")
        print(f"{stem:12s} rgb + depth -> {out}/ (depth {depth.min():.2f}-{depth.max():.2f} m)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
