"""Evaluate a saved run: success rate, return, final position and yaw errors, grasp counts.

    python -m train.evaluate RUN_DIR [--episodes 20] [--video]
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m train.evaluate", description=__doc__.splitlines()[0])
    p.add_argument("run_dir", type=Path)
    p.add_argument("--episodes", type=int, default=20)
    p.add_argument("--video", action="store_true", help="also write RUN_DIR/rollout.mp4 (gif without ffmpeg)")
    args = p.parse_args(argv)
    from train.run import evaluate_run

    try:
        s = evaluate_run(args.run_dir, args.episodes, args.video)
    except FileNotFoundError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    print(f"{s['algo']} on {s['env_id']}: {s['episodes']} episodes, success {s['success_rate']:.0%}, "
          f"return {s['return_mean']:.2f} +/- {s['return_std']:.2f}, final position error "
          f"{s['final_position_error_m']:.3f} m, yaw error {s['final_yaw_error_rad']:.3f} rad, "
          f"grasps L/R {s['grasps_left']:.1f}/{s['grasps_right']:.1f}, failures {s['failures'] or 'none'}")
    print(f"wrote {args.run_dir}/evaluation.json")
    return 0


if __name__ == "__main__":
    sys.exit(main())
