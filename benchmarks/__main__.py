"""Run every benchmark of the project and print its figures; ``--json FILE`` writes them.

    python -m benchmarks [--quick] [--only MODULE ...] [--json FILE]

Each module of this package (other than this one) that defines ``run(quick: bool) -> dict``
contributes keys to one report. Speed figures are medians and ratios measured side by side in the
same run, because these machines are shared and noisy.
"""
from __future__ import annotations

import argparse
import importlib
import json
import pkgutil
import platform
import sys
import time
from pathlib import Path

import benchmarks


def discover(only=None):
    for info in sorted(pkgutil.iter_modules(benchmarks.__path__), key=lambda i: i.name):
        if info.name.startswith("_") or (only and info.name not in only):
            continue
        mod = importlib.import_module(f"benchmarks.{info.name}")
        if callable(getattr(mod, "run", None)):
            yield info.name, mod


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m benchmarks", description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true", help="shorter runs (CI smoke)")
    p.add_argument("--only", nargs="*", help="module names, e.g. physics env planner control")
    p.add_argument("--json", type=Path, help="write all figures to this JSON file")
    args = p.parse_args(argv)
    report = {"_meta": {"python": platform.python_version(), "machine": platform.machine(),
                        "processor": platform.processor(), "quick": args.quick}}
    for name, mod in discover(args.only):
        t0 = time.perf_counter()
        print(f"== {name}", flush=True)
        figures = mod.run(quick=args.quick)
        for key, value in figures.items():
            if isinstance(value, dict):
                for sub, v in value.items():
                    print(f"  {key:32s} {sub:24s} {_fmt(v)}")
            else:
                print(f"  {key:32s} {'':24s} {_fmt(value)}")
        print(f"  ({time.perf_counter() - t0:.1f} s)", flush=True)
        report.update(figures)
    if args.json:
        tmp = args.json.with_suffix(args.json.suffix + ".tmp")
        tmp.write_text(json.dumps(report, indent=2, default=float))
        tmp.replace(args.json)
        print(f"wrote {args.json}")
    return 0


def _fmt(v) -> str:
    if isinstance(v, float):
        return f"{v:,.4g}" if abs(v) < 1e4 else f"{v:,.0f}"
    return str(v)


if __name__ == "__main__":
    sys.exit(main())
