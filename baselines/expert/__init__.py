"""The expert: a planner's plan executed in the env, scored, perturbed, and recorded as demonstrations.

- :mod:`baselines.expert.policy`: :class:`PlanExpert` (plan -> env actions) and its
  :class:`ExpertParams`;
- :mod:`baselines.expert.rollout`: the expert on any task (planned in process, cached), its
  settings, the episode scored against the plan and failures classified;
- :mod:`baselines.expert.replanning`: the planner replanning from the executed state;
- :mod:`baselines.expert.perturb`: pushes, start kicks and action noise as Gymnasium wrappers;
- :mod:`baselines.expert.reach`: the scripted EvaReach-v0 expert;
- :mod:`baselines.expert.demos`: Minari demonstration datasets (``python -m baselines.expert.demos``);
- :mod:`baselines.expert.labelling`: EvaCrawl-v0 tasks planned and executed in parallel on Ray;
- :mod:`baselines.expert.report`: the expert's figures and video (``python -m baselines.expert.report``).
"""
from baselines.expert.policy import ExpertParams, PlanExpert

__all__ = ["ExpertParams", "PlanExpert"]
