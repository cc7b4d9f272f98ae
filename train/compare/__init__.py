"""The main job: learned and planned grasp sequences on the same tasks and seeds, and its report
(``python -m train.compare``, :mod:`train.compare.job`).

- :mod:`train.compare.job`: the command, plan / expert / agents per task and seed
  (:func:`~train.compare.job.evaluate_task`), metrics.json and metrics.csv;
- :mod:`train.compare.scoring`: an episode's signals (forces, CoM velocity, torques) and the metric
  rows of an episode and of a plan (Eq. 9 terms, effort, grasp matching and IoU from
  :mod:`eva_gym.episodes`);
- :mod:`train.compare.report`: the figures, tables and report.md.

Nothing here trains (training is :mod:`train.run`); nothing reads a private name of the planner
or the env.
"""
