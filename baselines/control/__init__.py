"""Free-floating dynamics (Pinocchio) and the paper's hand-tracking controllers (Eq. 37, 41, 42).

- :mod:`baselines.control.dynamics`: Eq. 5 blocks, Eq. 23-24 reduced arm dynamics, Eq. 28
  generalized Jacobian, Eq. 29 drift, at a MuJoCo state.
- :mod:`baselines.control.controllers`: :class:`TrackingController`, a callable
  ``(qpos, qvel, {hand: HandReference}) -> actuator torques`` (world- or torso-frame references).
- :mod:`baselines.control.study`: ``python -m baselines.control.study`` (results/controllers/).
"""
from baselines.control.controllers import (  # noqa: F401
    FRAMES,
    LAWS,
    VARIANTS,
    ControlInfo,
    ControllerParams,
    HandReference,
    TrackingController,
    control_law,
)
from baselines.control.dynamics import FloatingTerms, FreeFloatingDynamics, ReducedTerms  # noqa: F401
