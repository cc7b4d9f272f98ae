"""The shipped policies' stored suite evaluations (issue 22), read, not rerun.

Keys (from ``train/policies/<name>/evaluation_suite_{test,ood}.json``, written by
``python -m train.evaluate NAME --suite test|ood --out train/policies/NAME``):

- ``test_success_rate``: {policy: success on the ``test`` suite's evaluated tasks, ``.../level L``
  per generator level, ``.../tasks`` how many were evaluated}, for every shipped policy of the
  task family that has that file; ``best`` names the policy with the highest overall success.
- ``ood_success_rate``: the same on ``ood`` (its tasks have no level: ``.../all`` and ``.../tasks``).

A policy whose file is missing is left out (a suite it was not evaluated on has no number).

    python -m benchmarks --only policies
"""
from __future__ import annotations

import json


def stored_suite_rates(suite: str) -> dict:
    """{policy/all, policy/level L, policy/tasks, best} of the shipped policies' ``suite`` evaluations."""
    from train.policies import SHIPPED_DIR, names

    out, best = {}, (None, -1.0)
    for name in names():
        f = SHIPPED_DIR / name / f"evaluation_suite_{suite}.json"
        if not f.is_file():
            continue
        ev = json.loads(f.read_text())
        for level, rate in sorted(ev["success_rate"].items()):
            if level != suite:  # ood's tasks have no level: their one group repeats "all"
                out[f"{name}/{'all' if level == 'all' else f'level {level}'}"] = float(rate)
        out[f"{name}/tasks"] = len(ev["episodes"])
        if float(ev["success_rate"]["all"]) > best[1]:
            best = (name, float(ev["success_rate"]["all"]))
    if best[0] is not None:
        out["best"] = best[0]
    return out


def run(quick: bool = False) -> dict:
    return {"test_success_rate": stored_suite_rates("test"), "ood_success_rate": stored_suite_rates("ood")}
