"""The paper's phase-based NLP planner (CasADi + IPOPT): ``plan_scenario(scenario) -> PlanResult``.

Pieces as in TOWR: parameters (every knob, and the lists of families that make the NLP),
variables (timeline, polynomials), constraints and costs (their formulas), families (one object
per constraint or cost family), formulation (one NLP per discrete choice, composed of the
listed families), solve (grasp-sequence search), plan (the result: sampling, dense checks,
save/load), figures. CLI: ``python -m baselines.plan``.
"""
from .parameters import PlannerParameterError, PlannerParameters
from .trajectory import Plan
from .solve import PlanResult, plan_scenario

__all__ = ["Plan", "PlanResult", "PlannerParameterError", "PlannerParameters", "plan_scenario"]
