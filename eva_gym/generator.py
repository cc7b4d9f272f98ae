r"""Procedural crawl tasks: a pure function of a seed and a level returning a :class:`Scenario`.

``generate(seed, level)`` draws a rail layout, a start and a goal in the start torso's frame
(x forward along the rails, y to the left), then places the whole task in the world at a random
start position and yaw. Every draw is screened (:func:`screen`) with the planner's reachability
test (:mod:`eva_gym.reach`: Eq. 13's box against the rails) and redrawn until it passes; the
redraws are counted (:func:`draw`, :func:`rejection_rate`). Levels nest, so a curriculum is data
(a list of levels).

| quantity | level 0 (along) | level 1 (+ turns, side steps) | level 2 (+ staggered, rotated, backwards) |
|---|---|---|---|
| goal distance d (torso origin) | U(0.2, 1.2) m | U(0.2, 1.2) m | U(0.2, 1.2) m |
| goal direction phi from the start torso's x | U(-0.05, 0.05) rad | U(-pi/2, pi/2), lateral part clipped to +/-0.33 m | U(-pi, pi) (backwards), lateral part clipped to +/-0.33 m |
| goal yaw change | 0 | U(-0.5, 0.5) rad | U(-0.5, 0.5) rad |
| start yaw (world) | U(-pi, pi) | U(-pi, pi) | U(-pi, pi) |
| start torso yaw against the rails | 0 | 0 | U(-0.15, 0.15) rad |
| start position (world x, y) | U(-0.5, 0.5) m each | same | same |
| rails | 2 parallel, 0.48-0.58 m apart (the torso is 0.40 m wide) | 2 under the hands, or lanes every U(0.16, 0.17) m from the right hand's start rail across a side step of more than 0.1 m (4-6 rails) | as level 1, lanes split into 1-3 staggered pieces with U(0.10, 0.20) m gaps while the total stays <= 6, each rail turned U(-0.12, 0.12) rad |
| rail standoff | U(0.05, 0.09) m, shared | U(0.05, 0.09) m, shared | U(0.05, 0.12) m per rail |
| rail ends | U(0.3, 0.5) m beyond the start and goal hand positions | same | same |
| surface height | U(-0.2, 0.2) m | same | same |
| N (grasps per hand) | 1 + ceil(\|dx\| / 0.20 + \|dy\| / 0.12 + \|dyaw\| / 0.3), at least 3 | same | same |
| T | 1 + 3 (N - 1) s | same | same |

Heights: start and goal torso at the nominal height over the surface (two-entry positions), or,
where a rail runs under the torso's path, just over :func:`eva_gym.scene.torso_floor_z` (three entries:
:func:`eva_gym.scene.settle_heights`, the rule a scenario file's omitted heights follow too).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from eva_gym.reach import BOX_MARGIN_M, goal_graspables, graspables_in_box, rails_meet_boxes, start_holds
from eva_gym.robot import RobotInfo, robot_info, rpy_to_matrix, wrap_angle
from eva_gym.scenario import Handrail, Pose, Scenario, ScenarioError, Surface, Weights
from eva_gym.scene import settle_heights

LEVELS = (0, 1, 2)
MAX_DRAWS = 200
"""Redraws before :func:`draw` gives up (never reached in the tests: every level passes in a few)."""
PATH_SAMPLES = 11
"""Torso poses along the straight start-to-goal path at which :func:`screen` asks for a hold."""
STEP_ALONG_M, STEP_LATERAL_M, STEP_YAW_RAD = 0.20, 0.12, 0.3
"""What one grasp pair covers when N is drawn from the distance: the pace the expert carries out
(along_rail's 0.2 m steps; measured on straight crawls of 1.0 m: 5 grasps per hand in 16 s ended
34 and 2 cm off on two seeds, 6 in 16 s 2.7 and 2.8 cm)."""
MIN_GRASPS = 3
"""With N = 2 each hand holds its start and its goal grasp only: a held hand cannot stay inside
its 0.3 m box over a 0.3 m move (the planner finds no plan), so every task gets at least one step."""
SECONDS_PER_STEP = 3.0
MAX_LATERAL_M = 0.33
"""The side step's largest part, m (6 lanes at most span it with the hands' 0.5 m)."""
LANE_SPACING_M = (0.16, 0.17)
"""Side steps need a lane within a hand's box (0.2 m wide in y, 0.17 m with the screen's margins)
at every torso position: lanes at most 0.17 m apart; 0.5 / 3 = 0.167 m puts one under each hand at
the start too."""


@dataclass(frozen=True)
class Draw:
    scenario: Scenario
    rejected: int
    """Draws screened out before this one."""


def _check_args(seed, level) -> tuple[int, int]:
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ScenarioError(f"generator seed: expected an integer >= 0, got {seed!r}")
    if isinstance(level, bool) or not isinstance(level, (int, np.integer)) or int(level) not in LEVELS:
        raise ScenarioError(f"generator level: expected one of {list(LEVELS)}, got {level!r}")
    return int(seed), int(level)


def generate(seed: int, level: int = 0) -> Scenario:
    """The task of ``seed`` at ``level`` (the same arguments always give the same Scenario)."""
    return draw(seed, level).scenario


def draw(seed: int, level: int = 0, robot: RobotInfo | None = None) -> Draw:
    """:func:`generate` with the number of screened-out draws."""
    seed, level = _check_args(seed, level)
    rb = robot or robot_info()
    rng = np.random.default_rng([seed, level, 0x5EED])
    for k in range(MAX_DRAWS):
        sc = _propose(rng, seed, level, rb)
        if sc is not None and not screen(sc, rb):
            return Draw(sc, k)
    raise RuntimeError(f"generator: no feasible task in {MAX_DRAWS} draws (seed {seed}, level {level}): a bug")


def rejection_rate(level: int, seeds, robot: RobotInfo | None = None) -> float:
    """Fraction of proposals screened out over ``seeds`` at ``level``."""
    rej = [draw(int(s), level, robot).rejected for s in seeds]
    return float(sum(rej) / (sum(rej) + len(rej)))


def screen(sc: Scenario, robot: RobotInfo) -> str:
    """Why a task is infeasible by the reachability test, or '': both hands hold at the start
    (:func:`eva_gym.reach.start_holds`) and at the goal (:func:`goal_graspables`), and at each of
    :data:`PATH_SAMPLES` torso poses on the straight path between (position and yaw interpolated)
    some hand's box meets a rail; every box shrunk by :data:`eva_gym.reach.BOX_MARGIN_M`."""
    try:
        start_holds(sc, robot)
    except ScenarioError as e:
        return str(e)
    bad = [h for h, g in goal_graspables(sc, robot, BOX_MARGIN_M).items() if not g]
    if bad:
        return f"at the goal no rail meets the {' and '.join(bad)} hand's box"
    o0 = robot.torso_position_W(sc.start, sc.surface)
    og = robot.torso_position_W(sc.goal, sc.surface)
    y0, yg = sc.start.yaw, sc.start.yaw + wrap_angle(sc.goal.yaw - sc.start.yaw)
    s = np.linspace(0.0, 1.0, PATH_SAMPLES)[1:-1]
    if sc.surface.graspable:  # the grasp plane too: pose by pose
        ok = [any(graspables_in_box(sc, robot, o0 + x * (og - o0), rpy_to_matrix((0.0, 0.0, y0 + x * (yg - y0))),
                                    BOX_MARGIN_M).values()) for x in s]
    else:
        yaw = y0 + s * (yg - y0)
        c, si = np.cos(yaw), np.sin(yaw)
        Rs = np.zeros((len(s), 3, 3))
        Rs[:, 0, 0], Rs[:, 0, 1], Rs[:, 1, 0], Rs[:, 1, 1], Rs[:, 2, 2] = c, -si, si, c, 1.0
        ok = rails_meet_boxes(sc, robot, o0 + s[:, None] * (og - o0), Rs, BOX_MARGIN_M)
    for x, good in zip(s, ok):
        if not good:
            return f"at {x:.0%} of the straight path no rail meets either hand's box"
    return ""


def _propose(rng: np.random.Generator, seed: int, level: int, rb: RobotInfo) -> Scenario | None:
    """One unscreened task (None when the layout cannot be drawn, e.g. too many rails)."""
    # goal displacement in the start torso's frame
    d = rng.uniform(0.2, 1.2)
    phi = rng.uniform(-0.05, 0.05) if level == 0 else rng.uniform(-math.pi / 2, math.pi / 2) if level == 1 \
        else rng.uniform(-math.pi, math.pi)
    dx, dy = d * math.cos(phi), float(np.clip(d * math.sin(phi), -MAX_LATERAL_M, MAX_LATERAL_M))
    dyaw = 0.0 if level == 0 else rng.uniform(-0.5, 0.5)
    skew = rng.uniform(-0.15, 0.15) if level == 2 else 0.0  # torso yaw against the rails at the start

    hx = float(rb.p_bar_B["left"][0])  # hands sit this far ahead of the torso origin
    x_lo = min(0.0, dx) + hx - rng.uniform(0.3, 0.5) - 0.3
    x_hi = max(0.0, dx) + hx + rng.uniform(0.3, 0.5)
    if level == 0:
        w = rng.uniform(0.48, 0.58)
        c = rng.uniform(-0.03, 0.03)
        lanes = [c - w / 2, c + w / 2]
    elif abs(dy) < 0.1:  # no side step: the two rails under the hands
        lanes = [-0.25 + rng.uniform(-0.05, 0.01), 0.25 + rng.uniform(-0.01, 0.05)]  # |y| >= 0.24
    else:
        # lanes every s from the right hand's start rail (y = -0.25), so that the left hand's
        # (0.5 m across, 3 lanes up) is one too, over the side step's width
        s = rng.uniform(*LANE_SPACING_M)
        reach = 0.08  # a hand holds a lane up to this far across from its nominal site
        j_lo = math.floor((min(0.0, dy) + reach) / s)
        j_hi = math.ceil((max(0.0, dy) + 0.5 - reach) / s)
        lanes = [-0.25 + j * s for j in range(j_lo, j_hi + 1)]
    standoff_shared = rng.uniform(0.05, 0.09)
    rails: list[tuple[tuple[float, float], tuple[float, float], float]] = []
    spare = 6 - len(lanes)  # rails left for splitting lanes into staggered pieces (level 2)
    for y in lanes:
        if level < 2:
            rails.append(((x_lo, y), (x_hi, y), standoff_shared))
            continue
        pieces = min(int(rng.integers(1, 4)), 1 + spare)
        spare -= pieces - 1
        cuts = np.sort(rng.uniform(x_lo + 0.35, x_hi - 0.35, pieces - 1)) if pieces > 1 else np.array([])
        edges = [x_lo, *cuts.tolist(), x_hi]
        for a, b in zip(edges[:-1], edges[1:]):
            gap = rng.uniform(0.10, 0.20)
            a2 = a if a == x_lo else a + gap / 2
            b2 = b if b == x_hi else b - gap / 2
            if b2 - a2 < 0.15:
                continue
            turn = rng.uniform(-0.12, 0.12)
            cx, half = 0.5 * (a2 + b2), 0.5 * (b2 - a2)
            ca_, sa = math.cos(turn), math.sin(turn)
            rails.append(((cx - half * ca_, y - half * sa), (cx + half * ca_, y + half * sa), rng.uniform(0.05, 0.12)))
    if not 2 <= len(rails) <= 6:
        return None

    # place in the world: start torso at (x0, y0) with yaw psi0; the rails' frame is turned by -skew
    x0, y0 = rng.uniform(-0.5, 0.5, 2)
    psi0 = rng.uniform(-math.pi, math.pi)
    psi_rails = psi0 - skew
    c, s_ = math.cos(psi_rails), math.sin(psi_rails)

    def world(p):
        return (round(float(x0 + c * p[0] - s_ * p[1]), 4), round(float(y0 + s_ * p[0] + c * p[1]), 4))

    surface = Surface(height=round(float(rng.uniform(-0.2, 0.2)), 4))
    handrails = tuple(Handrail(world(a), world(b), round(float(so), 4)) for a, b, so in rails)
    goal_xy = world((dx, dy))
    n = 1 + math.ceil(abs(dx) / STEP_ALONG_M + abs(dy) / STEP_LATERAL_M + abs(dyaw) / STEP_YAW_RAD)
    n = max(MIN_GRASPS, n)
    start = Pose((round(float(x0), 4), round(float(y0), 4)), (0.0, 0.0, round(wrap_angle(psi0), 4)), ("left", "right"))
    goal = Pose(goal_xy, (0.0, 0.0, round(wrap_angle(psi_rails + dyaw), 4)))
    sc = Scenario(name=f"crawl-l{level}-s{seed}", duration=float(1.0 + SECONDS_PER_STEP * (n - 1)),
                  grasps_per_hand=n, start=start, goal=goal, surface=surface, handrails=handrails,
                  weights=Weights(),
                  description=f"eva_gym.generator.generate(seed={seed}, level={level})")
    # built like the rest of the task (the constructor, as above; Scenario.replace would validate
    # it all again through from_dict, a third of a draw's time)
    return settle_heights(sc, rb)
