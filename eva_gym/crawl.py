"""``EvaCrawl-v0``: the crawl task family, a new task from :mod:`eva_gym.generator` at every reset.
``EvaCrawl-v1`` is the same with ``hand_yaw=True``: the hands' relative-yaw commands as action
entries 8 and 9 (:class:`eva_gym.env.EvaHandrailEnv`), which the planner's expert needs to turn
the torso about a single grip (results/family/README.md).

The model is compiled once, with a pool of :data:`POOL_RAILS` rails; a reset places the drawn
task's rails (each capsule and stanchion the one geom of a mocap body: its pose, and the capsule's
length with its bounding volumes, written into the env's private model) and parks the others far
away, moves the surface to the task's height, and puts the arms on the start holds by inverse
kinematics (:class:`eva_gym.reach.HandPlacer`). Nothing is recompiled. The pool's 18 bodies cost
the physics about 15 % over EvaHandrail-v0's two rails (55 against 48 us per RK4 step here).
"""
from __future__ import annotations

import mujoco
import numpy as np
from gymnasium import spaces

from eva_gym import kernels
from eva_gym.env import OBSERVATION_STRUCTURE, EvaHandrailEnv, observation_slices
from eva_gym.generator import LEVELS, generate
from eva_gym.reach import HandPlacer, start_qpos
from eva_gym.scenario import Handrail, Scenario, ScenarioError, load_scenario
from eva_gym.suites import TRAIN_SEED_LIMIT
from eva_gym.scene import RAIL_RADIUS_M, STANCHION_HALF_SIZE_M, SURFACE_BODY, rail_geom_name

POOL_RAILS = 6
"""Rails the model holds; a task (drawn or passed in ``options``) may use up to this many."""
RAIL_MAP_K = 4
"""Rail segments in the observation's rail map (the nearest ones to the torso)."""
_PARK_A_M = (100.0, 0.0, -5.0)
_PARK_STEP_M = (3.0, 0.0, 0.0)
"""Where an unused pool rail is parked: rail i from _PARK_A_M + i * _PARK_STEP_M, 1 m along x,
under the surface and far from any task. Measured 2026-12-21 (raw mj_step, along_rail, EvaCrawl-v0
over EvaHandrail-v0 speed): 0.885-0.899 parked 50 m down, 0.965-1.0 at 5 m (MuJoCo's broadphase
cost more with the far park)."""
_STANCHION_HALF_HEIGHT_M = 0.1
"""Stanchions are boxes of a fixed height whose top meets the rail axis; the part below the
surface plane is hidden by it and no robot geom reaches there (their size never changes: only
the rails' capsules are resized)."""

CRAWL_OBSERVATION_STRUCTURE = {
    **OBSERVATION_STRUCTURE,
    "goal_position_B": 3,
    "goal_yaw_B": 2,
    "rail_map_B": 6 * RAIL_MAP_K,
    "rail_map_mask": RAIL_MAP_K,
}
CRAWL_OBS_DIM = sum(CRAWL_OBSERVATION_STRUCTURE.values())


def _pool_scenario() -> Scenario:
    """The compiled scene's scenario: POOL_RAILS parked rails (placed per reset)."""
    rails = [Handrail((100.0 + 3 * i, 0.0), (101.0 + 3 * i, 0.0)) for i in range(POOL_RAILS)]
    return Scenario.from_dict({
        "name": "crawl_pool", "duration": 1.0, "grasps_per_hand": 2,
        "start": {"position": [0.0, 0.0], "grasping": []}, "goal": {"position": [0.0, 0.0]},
        "handrails": [r.to_dict() for r in rails]})


class EvaCrawlEnv(EvaHandrailEnv):
    r"""The handrail crawl over procedurally drawn tasks (``gymnasium.make("EvaCrawl-v0", level=0)``).

    Everything of :class:`eva_gym.env.EvaHandrailEnv` holds (actions, rewards, episode end, info)
    with these differences:

    - **Tasks.** Each ``reset`` draws ``generate(seed, level)`` with ``seed`` from the env's
      ``np_random`` below ``eva_gym.suites.TRAIN_SEED_LIMIT`` (so ``reset(seed=s)`` is
      reproducible, and no reset draws a ``test`` suite task; ``info["task_seed"]`` and
      ``info["task_level"]`` say which task, -1 for one passed in options), ``level`` in ``LEVELS`` (0, 1, 2: see
      the table in :mod:`eva_gym.generator`), or a list of levels to draw uniformly from (a
      curriculum is a list). ``reset(options={"scenario": S})`` runs a given task instead: a
      built-in name, a YAML path, a mapping or a :class:`Scenario` with at most ``POOL_RAILS``
      (6) rails, a flat surface and both hands starting on a rail. ``env.unwrapped.scenario`` is
      the episode's task; T (and so the episode length) changes with it.
    - **Observation** ``Box(-inf, inf, (100,))``: the 67 entries of EvaHandrail-v0, then

      | slice | part | frame / unit |
      |---|---|---|
      | 67-69 | goal_position_B | goal minus torso position, torso frame, m |
      | 70-71 | goal_yaw_B | cos and sin of the goal's yaw relative to the torso's |
      | 72-95 | rail_map_B | the ``RAIL_MAP_K`` (4) rail axes nearest to the torso origin, by distance: each (a, b) endpoints in the torso frame, m, a the one with the smaller torso-frame x; zeros where masked |
      | 96-99 | rail_map_mask | 1 for a present rail, 0 past the task's last |

    ``level`` is the only new argument; ``scenario=`` is not taken (tasks come per reset).
    """

    def __init__(self, level=0, **kwargs):
        if "scenario" in kwargs:
            raise TypeError("EvaCrawl (v0, v1) draws its task at every reset: pass reset(options={'scenario': ...}), not scenario=")
        if kwargs.get("task", "pose") != "pose":
            raise ValueError(f"task: EvaCrawl (v0, v1) runs the pose task only, got {kwargs['task']!r}")
        self.levels = self._check_levels(level)
        self._placer = None
        self.task_seed, self.task_level = 0, self.levels[0]
        """The episode's task as ``generate(task_seed, task_level)``; -1, -1 for a task passed in ``options``."""
        super().__init__(scenario=generate(0, self.levels[0]), **kwargs)
        m = self.model
        # each rail and stanchion is the one geom of its mocap body (eva_gym.scene.build_spec):
        # placed through body_pos / body_quat, resized with its bounding volume (_resize)
        self._rail_geom = [m.geom(rail_geom_name(i)).id for i in range(POOL_RAILS)]
        self._stanchion_geom = [[m.geom(f"{rail_geom_name(i)}_stanchion_{e}").id for e in "ab"] for i in range(POOL_RAILS)]
        for ids in self._stanchion_geom:
            for g in ids:
                self._resize(g, [STANCHION_HALF_SIZE_M, STANCHION_HALF_SIZE_M, _STANCHION_HALF_HEIGHT_M])
        self._surface_body = m.body(SURFACE_BODY).id
        self._placer = HandPlacer(m, self.robot)
        self.observation_space = spaces.Box(-np.inf, np.inf, (CRAWL_OBS_DIM,), np.float64)
        self.observation_structure = observation_slices(CRAWL_OBSERVATION_STRUCTURE)
        self._crawl_at = kernels.part_offsets(self.observation_structure, kernels.CRAWL_PARTS)
        self._obs = np.zeros(CRAWL_OBS_DIM)
        self._place(self.scenario)

    def set_levels(self, level) -> None:
        """Draw the next resets' tasks from ``level`` (one of ``LEVELS`` or a list of them; ValueError
        otherwise): a curriculum moves the env on this way mid-training (``VecEnv.env_method``)."""
        self.levels = self._check_levels(level)

    @staticmethod
    def _check_levels(level) -> tuple[int, ...]:
        levels = list(level) if isinstance(level, (list, tuple)) else [level]
        for lv in levels:
            if isinstance(lv, bool) or not isinstance(lv, (int, np.integer)) or int(lv) not in LEVELS:
                raise ValueError(f"level: expected one of {list(LEVELS)} or a list of them, got {level!r}")
        if not levels:
            raise ValueError(f"level: expected one of {list(LEVELS)} or a non-empty list of them, got []")
        return tuple(int(lv) for lv in levels)

    def _scene_scenario(self, scenario: Scenario) -> Scenario:
        return _pool_scenario()

    def _check_task(self, scenario: Scenario) -> Scenario:
        scenario = super()._check_task(scenario)
        if len(scenario.handrails) > POOL_RAILS:
            raise ScenarioError(f"{scenario.name}.handrails: EvaCrawl-v0 holds at most {POOL_RAILS} rails, "
                                f"got {len(scenario.handrails)}")
        if any(scenario.surface.slope):
            raise ScenarioError(f"{scenario.name}.surface.slope: EvaCrawl-v0 places flat surfaces only, "
                                f"got {list(scenario.surface.slope)}")
        if set(scenario.start.grasping) != {"left", "right"}:
            raise ScenarioError(f"{scenario.name}.start.grasping: EvaCrawl-v0 starts with both hands holding, "
                                f"got {list(scenario.start.grasping)}")
        return scenario

    # ------------------------------------------------------------------ per reset
    def _start_state(self, options) -> None:
        options = dict(options or {})
        spec = options.pop("scenario", None)
        if options:
            raise ValueError(f"reset: unknown option(s) {sorted(options)}; allowed: 'scenario'")
        if spec is None:
            level = self.levels[int(self.np_random.integers(len(self.levels)))]
            seed = int(self.np_random.integers(TRAIN_SEED_LIMIT))  # the train suite's seeds
            sc = generate(seed, level)
        else:
            sc = self._check_task(load_scenario(spec))
            seed = level = -1
        self._place(sc)
        self.task_seed, self.task_level = seed, level
        m, d = self.model, self.data
        mujoco.mj_resetData(m, d)
        qpos, _ = start_qpos(m, self.robot, sc, self._placer)
        d.qpos[:] = qpos
        mujoco.mj_forward(m, d)
        torso_h = d.xpos[self._torso][2] - sc.surface.height
        if torso_h <= self.robot.safety_distance_m:
            raise ScenarioError(f"{sc.name}: start.position puts the torso {torso_h:.3f} m above the surface, "
                                f"inside the safety distance {self.robot.safety_distance_m} m (Eq. 20)")

    def _resize(self, g: int, size) -> None:
        """Resize geom g (a capsule or a box, the one geom of its body) with its bounding volumes:
        the geom's AABB and bounding sphere, and its body's bounding-volume node (the broad phase's)."""
        m = self.model
        m.geom_size[g] = size
        r, h = float(size[0]), float(size[1])
        half = (r, r, h + r) if m.geom_type[g] == mujoco.mjtGeom.mjGEOM_CAPSULE else tuple(float(x) for x in size)
        m.geom_aabb[g] = [0.0, 0.0, 0.0, *half]
        m.geom_rbound[g] = h + r if m.geom_type[g] == mujoco.mjtGeom.mjGEOM_CAPSULE else float(np.linalg.norm(size))
        b = m.geom_bodyid[g]
        m.bvh_aabb[m.body_bvhadr[b]] = m.geom_aabb[g]

    def _place(self, sc: Scenario) -> None:
        """Write the task's rails and surface into the private model and load it."""
        m = self.model
        for i in range(POOL_RAILS):
            g, (ga, gb) = self._rail_geom[i], self._stanchion_geom[i]
            if i < len(sc.handrails):
                a, b = sc.handrails[i].endpoints_W(sc.surface)
            else:
                a = np.asarray(_PARK_A_M) + i * np.asarray(_PARK_STEP_M)
                b = a + np.array([1.0, 0.0, 0.0])
            half = 0.5 * float(np.linalg.norm(b - a))
            body = m.geom_bodyid[g]
            m.body_pos[body] = 0.5 * (a + b)
            mujoco.mju_quatZ2Vec(m.body_quat[body], (b - a) / (2 * half))
            self._resize(g, [RAIL_RADIUS_M, half, 0.0])
            for sg, p in ((ga, a), (gb, b)):
                m.body_pos[m.geom_bodyid[sg]] = [p[0], p[1], p[2] - _STANCHION_HALF_HEIGHT_M]
        m.body_pos[self._surface_body] = [0.0, 0.0, sc.surface.height]  # mj_resetData: into mocap_pos
        self._load_task(sc)

    def _info(self, events, failure, success, terms) -> dict:
        info = super()._info(events, failure, success, terms)
        info["task_seed"], info["task_level"] = self.task_seed, self.task_level
        return info

    # ------------------------------------------------------------------ observation
    def _observe(self) -> None:
        super()._observe()
        kernels.crawl_extras(self._obs, self._crawl_at, self.p_torso_W, self.data.xmat[self._torso].reshape(3, 3),
                             self._goal_pos, self._goal_quat, float(self._rpy_now[2]), self._rails, RAIL_MAP_K)
