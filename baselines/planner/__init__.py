"""The paper's phase-based NLP planner (CasADi + IPOPT): ``plan_scenario(scenario) -> PlanResult``.

Pieces as in TOWR: parameters (every knob), variables (timeline, polynomials), constraints,
costs, formulation (one NLP per discrete choice), solve (grasp-sequence search), plan (the
result: sampling, dense checks, save/load), figures. CLI: ``python -m baselines.plan``.
"""
from .parameters import PlannerParameterError, PlannerParameters
from .plan import Plan
from .solve import PlanResult, plan_scenario

__all__ = ["Plan", "PlanResult", "PlannerParameterError", "PlannerParameters", "plan_scenario"]
