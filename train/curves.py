"""Learning curves: success rate against env steps for SAC, PPO, SAC+demos and PPO+BC, per task.

    python -m train.curves [--budget small|full] [--timesteps N] [--envs ID ...] [--variants sac ppo sac_demos ppo_bc]
                           [--seeds 0 1 2] [--demos ID=DATASET ...] [--kicked N] [--runs runs/curves] [--out results/rl]

Each (env, variant, seed, budget) is one ``python -m train`` run in ``RUNS/{env}/{variant}_s{seed}``
(``..._n{steps}`` for a budget other than the small one; an existing finished run of the same
spec and today's hyperparameters, :func:`train.run.is_finished_run`, is reused, not
retrained). The script then draws ``OUT/curves_{env}.png``
(mean and min-max band over seeds) and writes ``OUT/table.md`` and ``OUT/table.json``: per cell the
budget, the seeds, the wall time, the final and best evaluation success rates. Variants with
demonstrations need a Minari dataset per env (``--demos EvaReach-v0=eva/reach-expert-v0``); a cell
without one is listed as skipped, never silently dropped.

``--kicked N`` also evaluates each cell's final model on N episodes whose start is kicked (a
seeded random torso twist, ``train.evaluate --start-kick``): the crawl tasks start alike on every
seed, so their periodic evaluation is one episode repeated and its success rate is 0 or 1.
"""
from __future__ import annotations

import json
import sys
from pathlib import Path

import yaml

from baselines.expert.perturb import START_KICK
from eva_gym import cli

PROG = "python -m train.curves"

VARIANTS = {"sac": ("sac", False), "ppo": ("ppo", False), "sac_demos": ("sac", True), "ppo_bc": ("ppo", True)}
ENVS = ("EvaReach-v0", "EvaHandrail-v0", "EvaMultiHandrail-v0")
SMALL_BUDGET = {"sac": 20_000, "ppo": 100_000}
"""--budget small: env steps per run (fits a 2-core machine in minutes per run)."""


def cell_budget(algo: str, env_id: str, budget: str) -> int:
    from train.config import resolve

    full = int(resolve(algo, env_id)["n_timesteps"])
    return min(full, SMALL_BUDGET[algo]) if budget == "small" else full


def run_dir(runs: Path, env_id: str, variant: str, seed: int, steps: int, demos: str | None = None) -> Path:
    """The run folder of a cell: ``{variant}_s{seed}``, with ``_n{steps}`` unless the small budget,
    and ``_{dataset name}`` for a demonstration dataset (``eva/handrail-dart-v0`` ->
    ``_handrail-dart-v0``; folders from before the suffix hold no dataset name)."""
    small = steps == SMALL_BUDGET[VARIANTS[variant][0]]
    name = f"{variant}_s{seed}" if small else f"{variant}_s{seed}_n{steps}"
    return runs / env_id / (name + (f"_{demos.rsplit('/', 1)[-1]}" if demos else ""))


KICK = START_KICK
"""--kicked: the start twist bound (m/s, rad/s), the demonstrations' StartKick."""


def run_cell(env_id: str, variant: str, seed: int, steps: int, runs: Path, demos: str | None, kicked: int = 0) -> dict:
    from train.run import RunSpec, evaluate_run, evaluation_file, is_finished_run, train

    algo, _ = VARIANTS[variant]
    out = run_dir(runs, env_id, variant, seed, steps, demos)
    cfg_path = out / "config.yml"
    if is_finished_run(out, algo, env_id, steps, demos):
        print(f"reusing {out}")
    else:
        train(RunSpec(algo, env_id, steps, seed, out, demos, eval_freq=max(steps // 20, 1), eval_episodes=10,
                      overwrite=True))  # not a finished run of this spec: retrained
    cfg = yaml.safe_load(cfg_path.read_text())
    rows = json.loads((out / "evaluations.json").read_text())
    kicked_success = None
    if kicked:
        kicked_json = evaluation_file(out, KICK)
        prev = json.loads(kicked_json.read_text()) if kicked_json.exists() else {}
        if prev.get("episodes") != kicked or prev.get("start_kick") != list(KICK):
            prev = evaluate_run(out, kicked, start_kick=KICK)
        kicked_success = prev["success_rate"]
    return {"env": env_id, "variant": variant, "seed": seed, "timesteps": steps, "demos": demos,
            "wall_time_s": cfg["wall_time_s"],
            "final_success": rows[-1]["success_rate"], "best_success": max(r["success_rate"] for r in rows),
            "kicked_episodes": kicked or None, "kicked_success": kicked_success,
            "curve": [(r["timesteps"], r["success_rate"]) for r in rows], "run": str(out)}


def draw(env_id: str, cells: list[dict], out: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    fig, ax = plt.subplots(figsize=(6, 3.6))
    for variant, demos, budget in sorted({(c["variant"], c.get("demos") or "", c["timesteps"]) for c in cells}):
        mine = [c for c in cells if c["variant"] == variant and (c.get("demos") or "") == demos and c["timesteps"] == budget]
        steps = np.array([s for s, _ in mine[0]["curve"]])
        ys = np.array([[v for _, v in c["curve"]][: len(steps)] for c in mine if len(c["curve"]) >= len(steps)])
        label = f"{variant}{f' ({demos})' if demos else ''}, {budget:,} steps ({len(ys)} seed{'s' if len(ys) > 1 else ''})"
        ax.plot(steps, ys.mean(0), label=label)
        ax.fill_between(steps, ys.min(0), ys.max(0), alpha=0.2)
    ax.set(xlabel="env steps", ylabel="evaluation success rate", ylim=(-0.05, 1.05), title=env_id)
    ax.legend(fontsize=8)
    fig.tight_layout()
    path = out / f"curves_{env_id}.png"
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def write_table(cells: list[dict], skipped: list[str], out: Path, commands: list[str]) -> None:
    made = " then ".join(f"`{c}`" for c in commands)
    lines = [f"Made by {made}.", "", "| env | variant | demos | budget (steps) | seeds | wall time per run (s) | "
             "final success (mean) | best success (mean) | final success, kicked starts (mean) |",
             "|---|---|---|---|---|---|---|---|---|"]
    groups: dict = {}
    for c in sorted(cells, key=lambda c: (c["env"], c["variant"], c.get("demos") or "", c["timesteps"], c["seed"])):
        groups.setdefault((c["env"], c["variant"], c.get("demos"), c["timesteps"]), []).append(c)
    for (env, variant, demos, _), cs in groups.items():
        mean = lambda k: sum(c[k] for c in cs) / len(cs)  # noqa: E731
        kicked = [c for c in cs if c.get("kicked_success") is not None]
        kick = (f"{sum(c['kicked_success'] for c in kicked) / len(kicked):.2f} ({kicked[0]['kicked_episodes']} episodes"
                f"{'' if len(kicked) == len(cs) else f', {len(kicked)} of the seeds'})") if kicked else "-"
        lines.append(f"| {env} | {variant} | {demos or '-'} | {cs[0]['timesteps']:,} | {', '.join(str(c['seed']) for c in cs)} | "
                     f"{mean('wall_time_s'):.0f} | {mean('final_success'):.2f} | {mean('best_success'):.2f} | {kick} |")
    if skipped:
        lines += ["", "Skipped: " + "; ".join(skipped)]
    lines += ["", "Success: 10 deterministic evaluation episodes on seeds kept apart from training, "
              "every 1/20 of the budget; final = at the end of the budget, best = best evaluation. On the crawl "
              "tasks every seed starts alike, so those 10 episodes are one episode repeated; kicked starts: the final "
              f"model on episodes that start with a seeded random torso twist (up to {KICK[0]} m/s, {KICK[1]} rad/s "
              "per axis, `--kicked N`)."]
    (out / "table.md").write_text("\n".join(lines) + "\n")
    (out / "table.json").write_text(json.dumps({"cells": cells, "skipped": skipped, "commands": commands}, indent=1))


def parse_args(argv=None):
    p = cli.ArgumentParser(prog=PROG, description=__doc__.splitlines()[0])
    p.add_argument("--budget", choices=("small", "full"), default="small")
    p.add_argument("--timesteps", type=cli.integer(1), default=None,
                   help="env steps per run instead of the budget's (a cell of its own in the table)")
    p.add_argument("--envs", nargs="*", default=list(ENVS), choices=ENVS)
    p.add_argument("--variants", nargs="*", default=list(VARIANTS), choices=list(VARIANTS))
    p.add_argument("--seeds", nargs="*", type=cli.integer(0), default=[0, 1, 2])
    p.add_argument("--demos", nargs="*", default=[], metavar="ENV_ID=DATASET")
    p.add_argument("--kicked", type=cli.integer(0), default=0, metavar="N",
                   help="also evaluate each final model on N kicked-start episodes (a table column)")
    p.add_argument("--runs", type=Path, default=Path("runs/curves"))
    p.add_argument("--out", type=Path, default=Path("results/rl"), help="table and figures (merged with an earlier table there)")
    args = p.parse_args(argv)
    from train.config import ConfigError, parse_demos

    try:
        args.demos = parse_demos(args.demos, ENVS)
    except ConfigError as e:
        p.error(str(e))
    cli.refuse_file(args.runs, "--runs")
    cli.refuse_file(args.out, "--out")
    return args


@cli.command(PROG)
def main(argv=None) -> int:
    args = parse_args(argv)
    demos = args.demos
    args.out.mkdir(parents=True, exist_ok=True)
    cells, skipped = [], []
    for env_id in args.envs:
        for variant in args.variants:
            algo, needs_demos = VARIANTS[variant]
            if needs_demos and env_id not in demos:
                skipped.append(f"{env_id} {variant} (no --demos dataset for {env_id})")
                continue
            steps = args.timesteps or cell_budget(algo, env_id, args.budget)
            for seed in args.seeds:
                cells.append(run_cell(env_id, variant, seed, steps, args.runs, demos.get(env_id) if needs_demos else None,
                                      args.kicked))
    # Merge with the cells of earlier invocations (same out folder), newest wins per (env, variant, seed, budget).
    previous = args.out / "table.json"
    commands = []
    if previous.exists():
        old = json.loads(previous.read_text())
        for c in old["cells"]:
            if "demos" not in c:  # a cell from before the table named its dataset: its run folder's config does
                cfg = Path(c["run"]) / "config.yml"
                c["demos"] = yaml.safe_load(cfg.read_text()).get("demos") if cfg.exists() else None
        key = lambda c: (c["env"], c["variant"], c.get("demos"), c["seed"], c["timesteps"])  # noqa: E731
        fresh = {key(c) for c in cells}
        cells = [c for c in old["cells"] if key(c) not in fresh] + cells
        skipped = [s for s in old.get("skipped", []) if not any(s.startswith(f"{c['env']} {c['variant']} ") for c in cells)] + \
            [s for s in skipped if s not in old.get("skipped", [])]
        commands = old.get("commands", [old["command"]] if "command" in old else [])
    for env_id in sorted({c["env"] for c in cells}):
        draw(env_id, [c for c in cells if c["env"] == env_id], args.out)
    command = ("python -m train.curves " + " ".join(argv if argv is not None else sys.argv[1:])).strip()
    write_table(cells, skipped, args.out, commands + [command])
    print((args.out / "table.md").read_text())
    return 0


if __name__ == "__main__":
    sys.exit(main())
