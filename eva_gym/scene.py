"""Scene building: robot.xml plus a scenario's surface and handrails, compiled once per scenario.

The scene adds, on top of the robot: the surface plane (h_w), each handrail (a round bar whose
axis is at h_w + standoff, on two stanchions), one inactive weld per hand (the grasp latch), a
``start`` keyframe (the scenario's start pose, each starting hand on its hold by inverse
kinematics, :mod:`eva_gym.reach`, the other arm nominal), lights and a
tracking camera. Geometry of the rails is documented in assets/eva_humanoid/README.md.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from eva_gym.robot import TORSO_BODY, RobotInfo, hand_body, robot_xml_path
from eva_gym.scenario import HANDS, Scenario, ScenarioError, load_scenario
from eva_gym.reach import start_qpos

RAIL_RADIUS_M = 0.0165
"""Round-bar stand-in for the ISS handrail's 1.31 in wide section (see assets README)."""
STANCHION_HALF_SIZE_M = 0.012
SURFACE_HALF_EXTENT_M = 4.0
SURFACE_BODY = "surface_body"

# Contact bits: robot links are contype 1, grippers contype 2 (robot.xml). The surface accepts
# both; rails accept only links, so a held rail is the latch's business, not the contact solver's.
_SURFACE_AFFINITY = 3
_RAIL_AFFINITY = 1


def weld_name(hand: str) -> str:
    return f"{hand}_grasp_weld"


def rail_geom_name(i: int) -> str:
    return f"handrail_{i}"


def body_name(geom_name: str) -> str:
    """The mocap body that carries a rail's or a stanchion's geom."""
    return f"{geom_name}_body"


@dataclass(frozen=True)
class Scene:
    """A compiled scenario: the MuJoCo model, its robot constants and the scenario it came from."""

    scenario: Scenario
    model: mujoco.MjModel
    robot: RobotInfo
    start_key: int

    def make_data(self) -> mujoco.MjData:
        """New MjData at the scenario's start (keyframe ``start``), forward kinematics done."""
        d = mujoco.MjData(self.model)
        mujoco.mj_resetDataKeyframe(self.model, d, self.start_key)
        mujoco.mj_forward(self.model, d)
        return d


def _quat_z_to(direction) -> np.ndarray:
    """Quaternion (w, x, y, z) that turns +z onto ``direction``."""
    q = np.zeros(4)
    mujoco.mju_quatZ2Vec(q, np.asarray(direction, dtype=float))
    return q


def build_spec(scenario: Scenario) -> mujoco.MjSpec:
    """MjSpec of robot.xml with the scenario's world added (not compiled)."""
    spec = mujoco.MjSpec.from_file(str(robot_xml_path()))
    spec.modelname = f"eva_{scenario.name}"
    world = spec.worldbody
    surf = scenario.surface

    spec.visual.headlight.ambient = [0.35, 0.35, 0.35]
    spec.visual.headlight.diffuse = [0.5, 0.5, 0.5]
    spec.visual.global_.offwidth = 1280
    spec.visual.global_.offheight = 960
    world.add_light(name="sun", pos=[0.5, -1.0, 4.0], dir=[0.0, 0.25, -1.0], diffuse=[0.6, 0.6, 0.6])
    grid = spec.add_texture(name="panel", type=mujoco.mjtTexture.mjTEXTURE_2D,
                            builtin=mujoco.mjtBuiltin.mjBUILTIN_CHECKER,
                            rgb1=[0.55, 0.57, 0.6], rgb2=[0.48, 0.5, 0.53], width=256, height=256)
    spec.add_material(name="panel", texrepeat=[8, 8], reflectance=0.05,
                      textures=["", "panel"] + [""] * 8)
    del grid
    spec.add_material(name="handrail", rgba=[0.95, 0.78, 0.1, 1.0])

    n = surf.normal_at()
    # the plane sits in a mocap body: a static world plane's pose is fixed at compile time (MuJoCo
    # does not recompute it from geom_pos), and EvaCrawl-v0 moves the surface per task
    # (body_pos, which mj_resetData copies into mocap_pos)
    body = world.add_body(name=SURFACE_BODY, mocap=True, pos=[0, 0, surf.height])
    body.add_geom(name="surface", type=mujoco.mjtGeom.mjGEOM_PLANE, quat=_quat_z_to(n),
                  size=[SURFACE_HALF_EXTENT_M, SURFACE_HALF_EXTENT_M, 0.05],
                  material="panel", contype=0, conaffinity=_SURFACE_AFFINITY)

    # each rail and stanchion is the one geom of its own mocap body: EvaCrawl-v0 moves them per task
    # (body_pos / body_quat, copied into mocap_pos / mocap_quat by mj_resetData) and a one-geom
    # body's bounding volume is the geom's own, which it can update (a static world body's
    # bounding-volume tree is built at compile time)
    for i, rail in enumerate(scenario.handrails):
        a, b = rail.endpoints_W(surf)
        body = world.add_body(name=body_name(rail_geom_name(i)), mocap=True, pos=(a + b) / 2.0, quat=_quat_z_to(b - a))
        body.add_geom(name=rail_geom_name(i), type=mujoco.mjtGeom.mjGEOM_CAPSULE,
                      size=[RAIL_RADIUS_M, float(np.linalg.norm(b - a)) / 2.0, 0], material="handrail",
                      contype=0, conaffinity=_RAIL_AFFINITY)
        for end, p in (("a", a), ("b", b)):
            base = np.array([p[0], p[1], surf.height_at(p[0], p[1])])
            half = (p[2] - base[2]) / 2.0
            name = f"{rail_geom_name(i)}_stanchion_{end}"
            body = world.add_body(name=body_name(name), mocap=True, pos=(base + p) / 2.0)
            body.add_geom(name=name, type=mujoco.mjtGeom.mjGEOM_BOX,
                          size=[STANCHION_HALF_SIZE_M, STANCHION_HALF_SIZE_M, half],
                          material="handrail", contype=0, conaffinity=_RAIL_AFFINITY)

    world.add_camera(name="track", mode=mujoco.mjtCamLight.mjCAMLIGHT_TRACKCOM,
                     pos=[-1.6, -2.2, 1.7], xyaxes=[0.81, -0.59, 0, 0.3, 0.41, 0.86])
    world.add_camera(name="top", pos=[0.5, 0.0, 3.2], xyaxes=[1, 0, 0, 0, 1, 0])

    for hand in HANDS:
        eq = spec.add_equality(name=weld_name(hand), type=mujoco.mjtEq.mjEQ_WELD,
                               objtype=mujoco.mjtObj.mjOBJ_BODY, name1=hand_body(hand), name2="world")
        eq.active = False
        # Stiff, nearly hard weld: the hand may not creep more than ~1 mm under full arm torque.
        eq.solref = [0.004, 1.0]
        eq.solimp = [0.99, 0.999, 0.001, 0.5, 2.0]
    return spec


_CACHE: dict[Scenario, Scene] = {}


def build_scene(scenario: "Scenario | str") -> Scene:
    """Compile the scene of a scenario (a Scenario, a built-in name or a YAML path), cached."""
    scenario = load_scenario(scenario)
    cached = _CACHE.get(scenario)
    if cached is not None:
        return cached
    spec = build_spec(scenario)
    m = spec.compile()
    robot = RobotInfo.from_model(m)
    qpos, _ = start_qpos(m, robot, scenario)  # refuses a start hold no arm reaches
    spec.add_key(name="start", qpos=qpos.tolist())
    m = spec.compile()
    key = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_KEY, "start")
    scene = Scene(scenario=scenario, model=m, robot=robot, start_key=key)
    _check_start(scene)
    _CACHE[scenario] = scene
    return scene


def new_model(scene: Scene) -> mujoco.MjModel:
    """A private copy of the scene's model (the latch writes weld poses into ``eq_data``)."""
    return scene.model.__copy__()


def _check_start(scene: Scene) -> None:
    torso = scene.model.body(TORSO_BODY).id
    d = scene.make_data()
    z = d.xpos[torso][2] - scene.scenario.surface.height_at(*d.xpos[torso][:2])
    if z <= scene.robot.safety_distance_m:
        raise ScenarioError(
            f"{scene.scenario.name}: start.position puts the torso {z:.3f} m above the surface, "
            f"inside the safety distance {scene.robot.safety_distance_m} m (Eq. 20)")


RAIL_CLEARANCE_M = 0.02
"""The torso's lower face stays this far above the top of a rail that runs under it, m (the
executed torso dips and rolls by a centimetre or so against the plan in single support)."""

TORSO_CORRIDOR_SLACK_M = 0.01
"""A rail runs under the torso when its axis passes within the torso's half width plus the rail's
radius plus this (lateral sway and yaw) of the straight start-to-goal path, m."""


def _segment_distance_2d(p0, p1, q0, q1) -> float:
    """Shortest distance between the segments p0-p1 and q0-q1 in the plane, m (scalar arithmetic:
    the generator calls it for every rail of every draw)."""
    (p0x, p0y), (p1x, p1y), (q0x, q0y), (q1x, q1y) = ((float(v[0]), float(v[1])) for v in (p0, p1, q0, q1))

    def point_seg(x, y, ax, ay, bx, by):
        abx, aby = bx - ax, by - ay
        n2 = abx * abx + aby * aby
        t = 0.0 if n2 < 1e-18 else min(max(((x - ax) * abx + (y - ay) * aby) / n2, 0.0), 1.0)
        return math.hypot(x - ax - t * abx, y - ay - t * aby)

    d1x, d1y, d2x, d2y = p1x - p0x, p1y - p0y, q1x - q0x, q1y - q0y
    cross = d1x * d2y - d1y * d2x
    if abs(cross) > 1e-12:  # proper crossing?
        wx, wy = q0x - p0x, q0y - p0y
        t = (wx * d2y - wy * d2x) / cross
        u = (wx * d1y - wy * d1x) / cross
        if 0.0 <= t <= 1.0 and 0.0 <= u <= 1.0:
            return 0.0
    return min(point_seg(p0x, p0y, q0x, q0y, q1x, q1y), point_seg(p1x, p1y, q0x, q0y, q1x, q1y),
               point_seg(q0x, q0y, p0x, p0y, p1x, p1y), point_seg(q1x, q1y, p0x, p0y, p1x, p1y))


def rails_under_torso(scenario: Scenario, robot: RobotInfo) -> list[int]:
    """Rails whose axis passes under the torso's straight path from start to goal (within its half
    width + the rail radius + :data:`TORSO_CORRIDOR_SLACK_M`)."""
    a = robot.torso_position_W(scenario.start, scenario.surface)
    b = robot.torso_position_W(scenario.goal, scenario.surface)
    reach = float(robot.torso_half_extent_B[1]) + RAIL_RADIUS_M + TORSO_CORRIDOR_SLACK_M
    return [i for i, r in enumerate(scenario.handrails) if _segment_distance_2d(a, b, *r.endpoints_W(scenario.surface)) < reach]


FLOOR_MARGIN_M = 0.005
"""An omitted height raised over a rail goes this far above :func:`torso_floor_z`, m."""


def settle_heights(scenario: Scenario, robot: RobotInfo) -> Scenario:
    """The scenario with its omitted start and goal heights (two-entry positions: the nominal
    height over the surface) raised where a rail runs under the torso's path, to
    :func:`torso_floor_z` + :data:`FLOOR_MARGIN_M` (three entries then); unchanged when no rail
    does, or when both heights are given (a height given below the floor is the planner's to
    refuse, naming it). The generator's tasks and every scenario file go through this rule."""
    floor = torso_floor_z(scenario, robot)
    if not np.isfinite(floor) or (scenario.start.z is not None and scenario.goal.z is not None):
        return scenario
    import dataclasses

    def lift(p):
        if p.z is not None:
            return p
        z = round(max(robot.nominal_torso_z(scenario.surface, *p.xy), floor + FLOOR_MARGIN_M), 4)
        return dataclasses.replace(p, position=(*p.position, z))

    return dataclasses.replace(scenario, start=lift(scenario.start), goal=lift(scenario.goal))


def torso_floor_z(scenario: Scenario, robot: RobotInfo) -> float:
    """Lowest torso-origin height (world z, m) at which the torso's lower face clears, by
    :data:`RAIL_CLEARANCE_M`, every rail under its path (:func:`rails_under_torso`); -inf when none.

    A global bound, not a local one: the planner's Eq. 20 family bounds the height over the
    surface only, and a torso that dips over a rail strikes it (the env's ``collision``)."""
    tops = [max(p[2] for p in scenario.handrails[i].endpoints_W(scenario.surface)) + RAIL_RADIUS_M
            for i in rails_under_torso(scenario, robot)]
    if not tops:
        return -np.inf
    return float(max(tops) + robot.torso_half_extent_B[2] + RAIL_CLEARANCE_M)
