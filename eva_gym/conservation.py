"""Free floating, nothing touched: arm motion must not move the centre of mass or change momentum.

The robot has no thrusters: with no hand on a rail or the surface, its linear momentum and its
angular momentum about the CoM are constant whatever the arms do, and the CoM moves at constant
velocity. A numerical integrator only approximates that; this module measures how well robot.xml's
physics keeps it, on robot.xml alone (no world, nothing to touch):

- :func:`float_free`: run an arm motion (a function of time giving ``data.ctrl``, the drive
  commands of robot.xml, N m) for some seconds from rest and report the CoM displacement, the
  momentum errors and their scales (:class:`Drift`);
- motions: :func:`bang_bang` and :func:`sine` (every joint at one frequency, its own phase, a
  fraction of its drive's limit), :func:`random_steps` (uniform commands redrawn at a period);
- :func:`worst_periodic_drift`: a short random search over periodic motions (frequency 0.2-5 Hz,
  phases, bang-bang or sine, full or partial range) for the largest CoM displacement in
  ``seconds`` (the benchmark key ``swim_drift_m``).

The scales are what the arms themselves carry: ``sum_b m_b |v_b - v_com|`` for linear momentum and
``sum_b |m_b (x_b - c) x v_b + I_b w_b|`` for angular momentum about the CoM, the largest seen in the
run; a relative error is the error over that scale. Frames: world; units kg m/s, kg m^2/s, m.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import mujoco
import numpy as np

from eva_gym.robot import TORSO_BODY, robot_model

Motion = Callable[[float], np.ndarray]
"""time (s) -> drive commands (nu,), N m."""


@dataclass(frozen=True)
class Drift:
    """What a free-floating run did to the conserved quantities (world frame)."""

    com_displacement_m: float
    """|CoM(T) - CoM(0)| (the run starts at rest, so any displacement is error), m."""
    linear_momentum_error: float
    """max over samples of |P(t) - P(0)|, kg m/s."""
    angular_momentum_error: float
    """max over samples of |L(t) - L(0)|, L about the CoM, kg m^2/s."""
    linear_momentum_scale: float
    angular_momentum_scale: float
    max_joint_speed_radps: float
    joint_limit_steps: int
    """Physics steps with a joint limit active (the limits were hit)."""

    @property
    def linear_relative(self) -> float:
        return self.linear_momentum_error / max(self.linear_momentum_scale, 1e-12)

    @property
    def angular_relative(self) -> float:
        return self.angular_momentum_error / max(self.angular_momentum_scale, 1e-12)


def _momenta(m: mujoco.MjModel, d: mujoco.MjData, torso: int, bodies: np.ndarray):
    """(P, L about the CoM, linear scale, angular scale) of the torso's subtree, world frame."""
    mujoco.mj_subtreeVel(m, d)
    mass = m.body_subtreemass[torso]
    P = d.subtree_linvel[torso] * mass
    L = d.subtree_angmom[torso].copy()
    c = d.subtree_com[torso]
    # body CoM velocities from MuJoCo's com-based velocities (reference point subtree_com[root])
    w = d.cvel[bodies, :3]
    v = d.cvel[bodies, 3:] + np.cross(w, d.xipos[bodies] - d.subtree_com[m.body_rootid[bodies]])
    mb = m.body_mass[bodies][:, None]
    lin_scale = float(np.linalg.norm(mb * (v - P / mass), axis=1).sum())
    R = d.ximat[bodies].reshape(-1, 3, 3)
    w_local = np.einsum("bji,bj->bi", R, w)
    spin = np.einsum("bij,bj->bi", R, m.body_inertia[bodies] * w_local)
    ang_scale = float(np.linalg.norm(np.cross(d.xipos[bodies] - c, mb * v) + spin, axis=1).sum())
    return P.copy(), L, lin_scale, ang_scale


def float_free(motion: Motion, seconds: float = 10.0, model: mujoco.MjModel | None = None,
               sample_every: int = 10) -> Drift:
    """Run ``motion`` on robot.xml alone (or ``model``, a robot-only model) from the nominal pose at rest."""
    m = robot_model() if model is None else model
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_KEY, "nominal"))
    mujoco.mj_forward(m, d)
    torso = m.body(TORSO_BODY).id
    bodies = np.array([b for b in range(m.nbody) if m.body_rootid[b] == torso])
    P0, L0, ls, as_ = _momenta(m, d, torso, bodies)
    c0 = d.subtree_com[torso].copy()
    dP = dL = vmax = 0.0
    n_lim = 0
    lo, hi = m.actuator_ctrlrange[:, 0], m.actuator_ctrlrange[:, 1]
    steps = int(round(seconds / m.opt.timestep))
    for k in range(steps):
        d.ctrl[:] = np.clip(motion(d.time), lo, hi)
        mujoco.mj_step(m, d)
        n_lim += d.nefc > 0
        if k % sample_every == 0 or k == steps - 1:
            P, L, a, b = _momenta(m, d, torso, bodies)
            dP, dL = max(dP, float(np.linalg.norm(P - P0))), max(dL, float(np.linalg.norm(L - L0)))
            ls, as_ = max(ls, a), max(as_, b)
            vmax = max(vmax, float(np.abs(d.qvel[6:]).max()))
    mujoco.mj_forward(m, d)
    return Drift(float(np.linalg.norm(d.subtree_com[torso] - c0)), dP, dL, ls, as_, vmax, int(n_lim))


def _limits(model: mujoco.MjModel | None) -> np.ndarray:
    m = robot_model() if model is None else model
    return m.actuator_ctrlrange[:, 1].copy()


def bang_bang(amplitude: float, freq_hz: float, phases: np.ndarray, model: mujoco.MjModel | None = None) -> Motion:
    """``ctrl_j = amplitude * limit_j * sign(sin(2 pi f t + phase_j))``."""
    lim, ph = amplitude * _limits(model), np.asarray(phases, float)
    return lambda t: lim * np.sign(np.sin(2 * np.pi * freq_hz * t + ph))


def sine(amplitude: float, freq_hz: float, phases: np.ndarray, model: mujoco.MjModel | None = None) -> Motion:
    """``ctrl_j = amplitude * limit_j * sin(2 pi f t + phase_j)``."""
    lim, ph = amplitude * _limits(model), np.asarray(phases, float)
    return lambda t: lim * np.sin(2 * np.pi * freq_hz * t + ph)


def random_steps(amplitude: float, period_s: float, seed: int, model: mujoco.MjModel | None = None) -> Motion:
    """Commands uniform in ``+/- amplitude * limit``, redrawn every ``period_s`` (seeded)."""
    lim = amplitude * _limits(model)
    table = np.random.default_rng(seed).uniform(-1.0, 1.0, (100_000, lim.size)) * lim
    return lambda t: table[int(t / period_s + 1e-9) % len(table)]


@dataclass(frozen=True)
class PeriodicMotion:
    """One candidate of :func:`worst_periodic_drift`."""

    shape: str  # "bang_bang" or "sine"
    amplitude: float
    freq_hz: float
    phases: tuple[float, ...]

    def motion(self, model: mujoco.MjModel | None = None) -> Motion:
        return (bang_bang if self.shape == "bang_bang" else sine)(self.amplitude, self.freq_hz,
                                                                   np.array(self.phases), model)


def worst_periodic_drift(candidates: int = 24, keep: int = 3, screen_s: float = 2.0, seconds: float = 10.0,
                         seed: int = 0, model: mujoco.MjModel | None = None) -> tuple[PeriodicMotion, Drift]:
    """The periodic motion with the largest CoM displacement in ``seconds`` that a random search finds.

    ``candidates`` motions (bang-bang or sine, amplitude 0.3-1 of the limits, 0.2-5 Hz log-uniform,
    random phases per joint) are screened for ``screen_s`` each; the ``keep`` worst run the full
    ``seconds``, and the worst of those is returned with its :class:`Drift`.
    """
    m = robot_model() if model is None else model
    rng = np.random.default_rng(seed)
    cands = [PeriodicMotion(str(rng.choice(["bang_bang", "sine"])), float(rng.uniform(0.3, 1.0)),
                            float(np.exp(rng.uniform(np.log(0.2), np.log(5.0)))),
                            tuple(float(x) for x in rng.uniform(0, 2 * np.pi, m.nu)))
             for _ in range(candidates)]
    screened = sorted(cands, key=lambda c: -float_free(c.motion(m), screen_s, m).com_displacement_m)
    full = [(c, float_free(c.motion(m), seconds, m)) for c in screened[:keep]]
    return max(full, key=lambda cd: cd[1].com_displacement_m)
