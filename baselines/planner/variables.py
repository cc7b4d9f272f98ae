"""The planner's variables: a merged event timeline and the polynomials that live on it.

Timeline. Both hands start holding. Hand swings alternate (first hand, other hand, first, ...),
so the merged timeline is a fixed sequence of *event intervals*: double support (both hold),
swing of one hand, double support, ... (or, in the 'overlap' order, swing of one hand, flight
with both free, swing of the other). Each interval k has a variable duration dT_k, and the
paper's per-hand phase durations (Eq. 7-8) are sums of consecutive intervals: a hand's grasp
phase j is every interval between its swings j-1 and j. Interval k is split into a fixed number
n_k of equal sub-segments, so every node time is a smooth (linear) function of the durations:
nothing in the NLP has to locate a fixed time in a variable phase.

Polynomials on a segment of duration h, normalised time s in [0, 1]:
- contact force f_i: cubic Hermite (node value f, node rate df/dt), C1 across the nodes of one
  grasp phase, identically zero in a swing. Its Bezier control points are f0, f0 + h d0/3,
  f1 - h d1/3, f1: linear force limits on them hold for every s (convex hull).
- torso CoM r: Eq. 6's linear part integrated in closed form from the force polynomials
  (piecewise quintic), so m r'' = sum f_i holds exactly, not only at samples.
- angular momentum about the CoM, L' = sum (p_i - r) x f_i: integrated in closed form too
  (:func:`momentum_basis`), so Eq. 6's rotational balance holds exactly for L.
- attitude (Euler angles, Eq. 3 order): variables at every sample boundary inside a segment,
  linked by Hermite-Simpson collocation of theta' = E(theta)^-1 R M_I^-1 R^T L (this is where
  the only approximation of the dynamics sits; the Plan re-integrates it at 1 ms to check it).
- hand position: constant on its grasp point while holding (Eq. 14); in a swing
  p(s) = p_a + (p_b - p_a)(3s^2 - 2s^3) + 16 s^2 (1-s)^2 * lift, with lift a free 3-vector
  (zero velocity at both ends, so grasps begin and end at rest). A quartic, not the paper's
  three cubics: one free vector per swing is enough for Eq. 13 and costs 3 variables.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.polynomial import polynomial as P

HANDS = ("left", "right")

# Hermite basis on s in [0, 1], coefficients low -> high; order (f0, h*d0, f1, h*d1).
_HERMITE = [np.array([1.0, 0, -3, 2]), np.array([0.0, 1, -2, 1]), np.array([0.0, 0, 3, -2]), np.array([0.0, 0, -1, 1])]
_HERMITE_D = [P.polyder(c) for c in _HERMITE]
_HERMITE_I1 = [P.polyint(c) for c in _HERMITE]          # int_0^s H(u) du
_HERMITE_I2 = [P.polyint(c, 2) for c in _HERMITE]       # int_0^s (s-u) H(u) du


def hermite_weights(s: float) -> np.ndarray:
    """Weights of (f0, h d0, f1, h d1) giving f(s)."""
    return np.array([P.polyval(s, c) for c in _HERMITE])


def hermite_rate_weights(s: float) -> np.ndarray:
    """Weights giving h * df/dt(s) (divide by h for the time rate)."""
    return np.array([P.polyval(s, c) for c in _HERMITE_D])


def hermite_int1_weights(s: float) -> np.ndarray:
    """Weights giving int_0^s f(u) du (multiply by h for a time integral)."""
    return np.array([P.polyval(s, c) for c in _HERMITE_I1])


def hermite_int2_weights(s: float) -> np.ndarray:
    """Weights giving int_0^s (s-u) f(u) du (multiply by h^2 for the double time integral)."""
    return np.array([P.polyval(s, c) for c in _HERMITE_I2])


def hermite_eval(f0, d0, f1, d1, h, s):
    """Force at normalised time s of one sub-segment from its node values f (N) and rates d
    (N/s), h in s (works on numpy and CasADi)."""
    w = hermite_weights(s)
    return w[0] * f0 + w[1] * h * d0 + w[2] * f1 + w[3] * h * d1


def torso_linear_at(r0, v0, fsum0, dsum0, fsum1, dsum1, h, s, mass):
    """CoM position and velocity at s of a sub-segment, from Eq. 6 integrated exactly.

    fsum/dsum: sum over hands of the force node values (N) and rates (N/s); h in s, mass in kg.
    """
    w1, w2 = hermite_int1_weights(s), hermite_int2_weights(s)
    c = (fsum0, h * dsum0, fsum1, h * dsum1)
    i1 = sum(w1[k] * c[k] for k in range(4))
    i2 = sum(w2[k] * c[k] for k in range(4))
    return r0 + h * s * v0 + h * h * i2 / mass, v0 + h * i1 / mass


_GL5_U, _GL5_W = np.polynomial.legendre.leggauss(5)


def momentum_weights(s: float) -> tuple[np.ndarray, np.ndarray]:
    """Nodes and weights of 5-point Gauss-Legendre on [0, s]: exact to degree 9, so the
    integral of the torque (degree 8 in s within a segment) is exact."""
    return 0.5 * s * (_GL5_U + 1.0), 0.5 * s * _GL5_W


_ALPHA = [P.polyint(_HERMITE[a]) for a in range(4)]
_BETA = [P.polyint(P.polymul([0.0, 1.0], _HERMITE[a])) for a in range(4)]
_GAMMA = {(a, b): P.polysub(P.polyint(P.polymul(_HERMITE_I2[b], _HERMITE[a])), P.polyint(P.polymul(_HERMITE_I2[a], _HERMITE[b])))
          for a in range(4) for b in range(a + 1, 4)}


def momentum_basis(s):
    """Numeric weights of the exact torque integral int_0^s tau(u) du within a segment.

    With e_a the Hermite coefficient vectors (f0, h d0, f1, h d1) of each hand's force, c_a their
    sum over hands, r(u) = r0 + (h v0) u + (h^2/m) sum_b c_b I2_b(u):
    int_0^s tau = sum_a A_a alpha_a + sum_a B_a beta_a + sum_{a<b} C_ab gamma_ab with
    A_a = sum_i (p_i - r0) x e_ia, B_a = -(h v0) x c_a, C_ab = -(h^2/m) (c_b x c_a).
    s may be a float or an array; returns (alpha (4, ...), beta (4, ...), {(a, b): gamma_ab}).
    """
    alpha = np.array([P.polyval(s, c) for c in _ALPHA])
    beta = np.array([P.polyval(s, c) for c in _BETA])
    gamma = {k: P.polyval(s, c) for k, c in _GAMMA.items()}
    return alpha, beta, gamma


def swing_shape(s: float) -> tuple[float, float]:
    """(chord weight, lift weight) of the swing path at s; lift weight is 1 at s = 0.5."""
    return 3 * s * s - 2 * s ** 3, 16 * s * s * (1 - s) ** 2


def swing_shape_rate(s: float) -> tuple[float, float]:
    """d/ds of :func:`swing_shape`."""
    return 6 * s - 6 * s * s, 32 * s * (1 - s) ** 2 - 32 * s * s * (1 - s)


# ----------------------------------------------------------------------------- event timeline
@dataclass(frozen=True)
class Interval:
    """One event interval of the merged timeline."""

    kind: str
    """'double' (both hands hold) or 'swing' (at least one hand swings)."""
    swinging: tuple
    """The hands swinging in this interval (empty in double support; both in a flight)."""
    grasp_index: dict
    """Per hand, the grasp (0..N-1) it holds in this interval, or for a swinging hand the grasp
    it leaves (it arrives at grasp_index + 1)."""
    n_sub: int

    @property
    def hand(self):
        """The swinging hand when exactly one swings, else None."""
        return self.swinging[0] if len(self.swinging) == 1 else None


EVENT_ORDERS = ("alternate", "overlap")


@dataclass(frozen=True)
class Timeline:
    """The merged event timeline for N grasps per hand, a first-swinging hand and an event order.

    'alternate': DS, swing A, DS, swing B, DS, ... (a hand always holds).
    'overlap': DS, swing A, flight (both swing), swing B, DS, ... : B leaves before A lands, so
    the robot can push off, float and catch (what one step per hand over a long way needs).
    """

    intervals: tuple
    grasps_per_hand: int
    first_hand: str
    event_order: str = "alternate"

    @staticmethod
    def build(n_grasps: int, first_hand: str, segments_per_interval: int, event_order: str = "alternate") -> "Timeline":
        """The interval sequence, each interval cut into segments_per_interval polynomial pieces."""
        a = first_hand
        b = HANDS[1] if a == HANDS[0] else HANDS[0]
        held = {h: 0 for h in HANDS}
        out = []
        n = segments_per_interval
        for _ in range(n_grasps - 1):
            out.append(Interval("double", (), dict(held), n))
            if event_order == "overlap":
                out.append(Interval("swing", (a,), dict(held), n))
                out.append(Interval("swing", (a, b), dict(held), n))
                held[a] += 1
                out.append(Interval("swing", (b,), dict(held), n))
                held[b] += 1
            else:
                out.append(Interval("swing", (a,), dict(held), n))
                held[a] += 1
                out.append(Interval("double", (), dict(held), n))
                out.append(Interval("swing", (b,), dict(held), n))
                held[b] += 1
        out.append(Interval("double", (), dict(held), n))
        return Timeline(tuple(out), n_grasps, first_hand, event_order)

    def swings(self) -> list:
        """Every swing as (hand, grasp it leaves, first interval, last interval)."""
        out = []
        for h in HANDS:
            k = 0
            while k < len(self.intervals):
                if h in self.intervals[k].swinging:
                    k0 = k
                    while k + 1 < len(self.intervals) and h in self.intervals[k + 1].swinging:
                        k += 1
                    out.append((h, self.intervals[k0].grasp_index[h], k0, k))
                k += 1
        return sorted(out, key=lambda x: x[2])

    def swing_of(self, k: int, hand: str):
        """(first interval, last interval) of the hand's swing covering interval k, or None."""
        for h, _, k0, k1 in self.swings():
            if h == hand and k0 <= k <= k1:
                return k0, k1
        return None

    @property
    def n_intervals(self) -> int:
        return len(self.intervals)

    @property
    def n_segments(self) -> int:
        return sum(iv.n_sub for iv in self.intervals)

    def segments(self):
        """Yield (segment index, interval index, sub index) in time order."""
        j = 0
        for k, iv in enumerate(self.intervals):
            for m in range(iv.n_sub):
                yield j, k, m
                j += 1

    def in_contact(self, k: int, hand: str) -> bool:
        return hand not in self.intervals[k].swinging

    def node_force_free(self, hand: str, zero_at_transitions: bool) -> np.ndarray:
        """Per node (n_segments + 1), whether the hand's force node (value, rate) is free.

        A node inside a swing is fixed at zero. A node where a grasp starts or ends (and t = 0, T)
        is fixed at zero when ``zero_at_transitions``; otherwise a grasp may begin or end with a
        force step (the swing side of the node is zero by definition).
        """
        seg_contact = [self.in_contact(k, hand) for _, k, _ in self.segments()]
        n_seg = self.n_segments
        out = np.zeros(n_seg + 1, dtype=bool)
        for n in range(n_seg + 1):
            left = seg_contact[n - 1] if n > 0 else None
            right = seg_contact[n] if n < n_seg else None
            sides = [x for x in (left, right) if x is not None]
            if zero_at_transitions:
                out[n] = len(sides) == 2 and all(sides)
            else:
                out[n] = any(sides)
        return out

    def to_dict(self) -> dict:
        return {
            "grasps_per_hand": self.grasps_per_hand,
            "first_hand": self.first_hand,
            "event_order": self.event_order,
            "intervals": [{"kind": iv.kind, "swinging": list(iv.swinging), "grasp_index": iv.grasp_index, "n_sub": iv.n_sub}
                          for iv in self.intervals],
        }

    @staticmethod
    def from_dict(d: dict) -> "Timeline":
        ivs = tuple(Interval(x["kind"], tuple(x["swinging"]), {h: int(v) for h, v in x["grasp_index"].items()},
                             int(x["n_sub"])) for x in d["intervals"])
        return Timeline(ivs, int(d["grasps_per_hand"]), d["first_hand"], d.get("event_order", "alternate"))


# ----------------------------------------------------------------------------- rotations (CasADi or numpy)
def rot_matrix(th, lib):
    """R = Rz Ry Rx from th = (roll, pitch, yaw); lib is numpy or casadi."""
    cr, sr = lib.cos(th[0]), lib.sin(th[0])
    cp, sp = lib.cos(th[1]), lib.sin(th[1])
    cy, sy = lib.cos(th[2]), lib.sin(th[2])
    rows = [[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr]]
    if lib is np:
        return np.array(rows, dtype=float)
    import casadi as ca
    return ca.vertcat(*[ca.horzcat(*r) for r in rows])


def euler_rates(th, omega_W, lib):
    """Inverse of Eq. 3: Euler angle rates (rad/s) from the world angular velocity (rad/s)."""
    cp, sp = lib.cos(th[1]), lib.sin(th[1])
    cy, sy = lib.cos(th[2]), lib.sin(th[2])
    rx = (cy * omega_W[0] + sy * omega_W[1]) / cp
    ry = -sy * omega_W[0] + cy * omega_W[1]
    rz = omega_W[2] + sp * rx
    if lib is np:
        return np.array([rx, ry, rz])
    import casadi as ca
    return ca.vertcat(rx, ry, rz)
