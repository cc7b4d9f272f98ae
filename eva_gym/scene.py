"""Scene building: robot.xml plus a scenario's surface and handrails, compiled once per scenario.

The scene adds, on top of the robot: the surface plane (h_w), each handrail (a round bar whose
axis is at h_w + standoff, on two stanchions), one inactive weld per hand (the grasp latch), a
``start`` keyframe (the scenario's start pose in the nominal arm configuration), lights and a
tracking camera. Geometry of the rails is documented in assets/eva_humanoid/README.md.
"""
from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from eva_gym.robot import (
    ROOT_JOINT,
    TORSO_BODY,
    RobotInfo,
    hand_body,
    robot_xml_path,
    rpy_to_quat_wxyz,
)
from eva_gym.scenario import HANDS, Scenario, ScenarioError, load_scenario

RAIL_RADIUS_M = 0.0165
"""Round-bar stand-in for the ISS handrail's 1.31 in wide section (see assets README)."""
STANCHION_HALF_SIZE_M = 0.012
SURFACE_HALF_EXTENT_M = 4.0

# Contact bits: robot links are contype 1, grippers contype 2 (robot.xml). The surface accepts
# both; rails accept only links, so a held rail is the latch's business, not the contact solver's.
_SURFACE_AFFINITY = 3
_RAIL_AFFINITY = 1


def weld_name(hand: str) -> str:
    return f"{hand}_grasp_weld"


def rail_geom_name(i: int) -> str:
    return f"handrail_{i}"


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
    world.add_geom(name="surface", type=mujoco.mjtGeom.mjGEOM_PLANE,
                   pos=[0, 0, surf.height], quat=_quat_z_to(n),
                   size=[SURFACE_HALF_EXTENT_M, SURFACE_HALF_EXTENT_M, 0.05],
                   material="panel", contype=0, conaffinity=_SURFACE_AFFINITY)

    for i, rail in enumerate(scenario.handrails):
        a, b = rail.axis_W(surf)
        world.add_geom(name=rail_geom_name(i), type=mujoco.mjtGeom.mjGEOM_CAPSULE,
                       fromto=[*a, *b], size=[RAIL_RADIUS_M, 0, 0], material="handrail",
                       contype=0, conaffinity=_RAIL_AFFINITY)
        for end, p in (("a", a), ("b", b)):
            base = np.array([p[0], p[1], surf.height_at(p[0], p[1])])
            half = (p[2] - base[2]) / 2.0
            world.add_geom(name=f"{rail_geom_name(i)}_stanchion_{end}", type=mujoco.mjtGeom.mjGEOM_BOX,
                           pos=(base + p) / 2.0,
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


def _start_qpos(scenario: Scenario, m: mujoco.MjModel, robot: RobotInfo) -> np.ndarray:
    qpos = m.qpos0.copy()
    adr = m.jnt_qposadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, ROOT_JOINT)]
    qpos[adr : adr + 3] = robot.torso_position_W(scenario.start, scenario.surface)
    qpos[adr + 3 : adr + 7] = rpy_to_quat_wxyz(scenario.start.rpy)
    for hand in HANDS:
        qpos[robot.qpos_adr[hand]] = robot.nominal_q[hand]
    return qpos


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
    qpos = _start_qpos(scenario, m, robot)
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
    from eva_gym.latch import nearest_graspable  # the latch owns the grasp geometry

    d = scene.make_data()
    for hand in scene.scenario.start.grasping:
        p = d.site_xpos[mujoco.mj_name2id(scene.model, mujoco.mjtObj.mjOBJ_SITE, f"{hand}_grasp_site")]
        hit = nearest_graspable(scene.scenario, p)
        if hit is None or hit.distance > scene.robot.capture_distance_m:
            dist = "no graspable" if hit is None else f"{hit.distance:.3f} m"
            raise ScenarioError(
                f"{scene.scenario.name}: start.grasping lists {hand!r} but its nominal grasp site "
                f"{np.round(p, 3).tolist()} is {dist} from the nearest rail "
                f"(capture distance {scene.robot.capture_distance_m} m)")
    torso = scene.model.body(TORSO_BODY).id
    z = d.xpos[torso][2] - scene.scenario.surface.height_at(*d.xpos[torso][:2])
    if z <= scene.robot.safety_distance_m:
        raise ScenarioError(
            f"{scene.scenario.name}: start.position puts the torso {z:.3f} m above the surface, "
            f"inside the safety distance {scene.robot.safety_distance_m} m (Eq. 20)")
