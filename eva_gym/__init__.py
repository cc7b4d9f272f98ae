"""eva-gym: a free-floating two-arm humanoid crawling along space-station handrails.

``import eva_gym`` registers the Gymnasium ids (see :mod:`eva_gym.registration`).
"""
from eva_gym.scenario import (  # noqa: F401
    HANDS,
    Handrail,
    Pose,
    Scenario,
    ScenarioError,
    Surface,
    Weights,
    builtin_names,
    load_scenario,
)

__version__ = "0.1.0"

from eva_gym import registration as _registration  # noqa: E402,F401  (registers the Gymnasium ids)
