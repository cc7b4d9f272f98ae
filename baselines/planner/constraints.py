"""Constraint pieces of Table 1, each a small function of the formulation's symbols.

Which pieces are on is data (PlannerParameters.contact_model); every piece appends named rows
to the NLP so a failed solve can say which family is violated.
"""
from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from eva_gym.latch import SURFACE_ID  # noqa: F401  (re-exported: the planner's graspable ids are the latch's)
from eva_gym.scenario import Scenario

from .variables import rot_matrix


# ----------------------------------------------------------------------------- graspables
@dataclass(frozen=True)
class Graspable:
    """A place a hand may hold: a rail axis segment (a -> b) or the whole surface plane."""

    gid: int
    a_W: np.ndarray | None = None
    b_W: np.ndarray | None = None

    @property
    def is_rail(self) -> bool:
        return self.gid != SURFACE_ID

    @property
    def length_m(self) -> float:
        return float(np.linalg.norm(self.b_W - self.a_W)) if self.is_rail else float("inf")

    @property
    def axis_W(self) -> np.ndarray:
        return (self.b_W - self.a_W) / self.length_m

    def point(self, s_m):
        """Grasp point at arc length s (m) from the rail start (numpy or CasADi)."""
        return self.a_W + s_m * self.axis_W

    def project(self, p_W: np.ndarray, margin_m: float = 0.0) -> tuple[float, float]:
        """(arc length of the closest point, clipped to the margins; distance to it), m."""
        s = float(np.dot(p_W - self.a_W, self.axis_W))
        s = float(np.clip(s, margin_m, max(margin_m, self.length_m - margin_m)))
        return s, float(np.linalg.norm(self.point(s) - p_W))


def graspables(scenario: Scenario) -> list[Graspable]:
    """Rails of the scenario (ids 0..r-1), plus the surface (id -1) when it is graspable."""
    out = [Graspable(i, *rail.endpoints_W(scenario.surface)) for i, rail in enumerate(scenario.handrails)]
    if scenario.surface.graspable:
        out.append(Graspable(SURFACE_ID))
    return out


def surface_point(scenario: Scenario, xy):
    """Eq. 15 on the surface: (x, y, h_w(x, y) + standoff)."""
    s = scenario.surface
    if isinstance(xy, np.ndarray):
        return np.array([xy[0], xy[1], s.height_at(xy[0], xy[1]) + s.standoff])
    return ca.vertcat(xy[0], xy[1], s.height_at(xy[0], xy[1]) + s.standoff)


def contact_frame(scenario: Scenario, g: Graspable) -> np.ndarray:
    """Rows n, t1, t2 of the contact frame at a graspable (constant: plane and straight rails)."""
    n = scenario.surface.normal_at()
    if g.is_rail:
        t1 = g.axis_W - np.dot(g.axis_W, n) * n
    else:
        t1 = np.array([1.0, 0.0, 0.0]) - n[0] * n
    t1 = t1 / np.linalg.norm(t1)
    return np.vstack([n, t1, np.cross(n, t1)])


# ----------------------------------------------------------------------------- force limits
def force_limit_rows(model: str, mu: float, grip_force_N: float, frame: np.ndarray):
    """Linear force limits A f <= b for one contact (Eq. 18 pyramid, the grip box, or none)."""
    if model == "none":
        return np.zeros((0, 3)), np.zeros(0)
    if model == "grip":
        lim = grip_force_N / np.sqrt(3.0)
        return np.vstack([np.eye(3), -np.eye(3)]), np.full(6, lim)
    n, t1, t2 = frame
    # |f.t_k| <= mu (f.n + F_clamp) and f.n >= -F_clamp: the clamp is what lets a gripper pull.
    # The latch's slip limit applies on top (inscribed box of |f| <= grip_force_limit).
    rows = [t1 - mu * n, -t1 - mu * n, t2 - mu * n, -t2 - mu * n, -n]
    b = [mu * grip_force_N] * 4 + [grip_force_N]
    lim = grip_force_N / np.sqrt(3.0)
    return np.vstack(rows + [np.eye(3), -np.eye(3)]), np.array(b + [lim] * 6)


def force_limit_violation(model: str, mu: float, grip_force_N: float, frame: np.ndarray, f: np.ndarray) -> np.ndarray:
    """Per sample, the largest violation (N) of :func:`force_limit_rows`; f is (n, 3)."""
    A, b = force_limit_rows(model, mu, grip_force_N, frame)
    if len(b) == 0:
        return np.zeros(len(f))
    return np.maximum(0.0, (f @ A.T - b).max(axis=1))


# ----------------------------------------------------------------------------- kinematics
def box_residual(th, r_com_W, p_hand_W, com_offset_B, p_bar_B, lib=ca):
    """Eq. 13 in the torso frame: R^T (p - o) - p_bar, with o = r - R c the torso origin, m.

    The paper writes R(theta)[p - r]; we map world to torso with R^T (R is torso -> world) and
    measure from the torso origin, which is where p_bar is defined.
    """
    R = rot_matrix(th, lib)
    if lib is np:
        return R.T @ (p_hand_W - r_com_W) + com_offset_B - p_bar_B
    return ca.mtimes(R.T, p_hand_W - r_com_W) + com_offset_B - p_bar_B


def clearance(scenario: Scenario, r_com_W, with_height: bool = True):
    """Eq. 20's left side: the CoM's height above the surface, r_z - h_w(r_x, r_y), m (numpy,
    rows of a (3, n) array, or CasADi). ``with_height=False``: above the surface plane moved to
    height 0, r_z - slope . (r_x, r_y) (the NLP puts the height in the bound)."""
    s = scenario.surface
    if with_height:
        return r_com_W[2] - s.height_at(r_com_W[0], r_com_W[1])
    return r_com_W[2] - s.slope[0] * r_com_W[0] - s.slope[1] * r_com_W[1]
