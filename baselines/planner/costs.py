"""Eq. 9's cost: weighted squared contact forces and torso CoM velocity, integrated over [0, T].

Each sub-segment is integrated with 3-point Gauss-Legendre quadrature on the polynomials
themselves (exact for polynomials up to degree 5: the force squared is degree 6 and the
velocity squared degree 8, so this is a close approximation, not an exact integral).
"""
from __future__ import annotations

import numpy as np

GAUSS_S = (0.5 - 0.5 * np.sqrt(3.0 / 5.0), 0.5, 0.5 + 0.5 * np.sqrt(3.0 / 5.0))
GAUSS_W = (5.0 / 18.0, 8.0 / 18.0, 5.0 / 18.0)

def weighted_square(vec, weights):
    """sum_k w_k vec_k^2 (numpy or CasADi)."""
    return sum(float(w) * vec[k] * vec[k] for k, w in enumerate(weights) if w != 0.0)


def eq9_integrand(forces, velocity, force_weights, velocity_weights):
    """Eq. 9's integrand at one time: forces is a list of 3-vectors (one per hand), N and m/s."""
    out = weighted_square(velocity, velocity_weights)
    for f in forces:
        out = out + weighted_square(f, force_weights)
    return out


def eq9_dense(t_s: np.ndarray, forces: dict, velocity: np.ndarray, force_weights, velocity_weights) -> float:
    """Eq. 9 by the trapezoid rule on dense samples (for reporting), N^2 s + m^2/s."""
    fw, vw = np.asarray(force_weights), np.asarray(velocity_weights)
    integrand = (velocity ** 2) @ vw
    for f in forces.values():
        integrand = integrand + (f ** 2) @ fw
    return float(np.trapezoid(integrand, t_s)) if hasattr(np, "trapezoid") else float(np.trapz(integrand, t_s))
