"""Scenarios: the task as plain data (handrails, surface, start, goal, T, N, Eq. 9 weights).

A :class:`Scenario` is what the scene builder, the environment, the planner and the comparison
all take, so that they are measured on the same work. It loads from and saves to YAML::

    name: along_rail
    duration: 10.0                 # T, s
    grasps_per_hand: 4             # N
    start: {position: [0.0, 0.0], rpy: [0, 0, 0], grasping: [left, right]}
    goal:  {position: [0.6, 0.0], rpy: [0, 0, -0.25]}   # R = Rz(yaw) Ry(pitch) Rx(roll)
    surface: {height: 0.0}
    handrails:
      - {start: [-0.4, 0.25], end: [1.4, 0.25], standoff: 0.05}
      - {start: [-0.4, -0.25], end: [1.4, -0.25]}
    weights: {force: [1, 1, 0], torso_velocity: [1, 1, 1]}

Positions are the torso CoM in the world frame, m; a position with two entries puts the torso at
its nominal height above the surface (see :func:`eva_gym.robot.RobotInfo.nominal_torso_z`), raised
where a rail runs under the torso's straight path so that its lower face clears the rail
(:func:`eva_gym.scene.settle_heights`: the loaded scenario then has three entries there).
Every malformed file is refused with a :class:`ScenarioError` that names the field.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any, Iterable, Mapping, Sequence

import numpy as np
import yaml

HANDS = ("left", "right")
DEFAULT_STANDOFF_M = 0.05
"""Eq. 15's d: height of a rail axis (or a surface grasp) above h_w, m. See assets README."""


class ScenarioError(ValueError):
    """A scenario field is missing, unknown or out of range; the message names the field."""


# ----------------------------------------------------------------------------- validation helpers
def _check_keys(d: Any, where: str, required: Iterable[str], optional: Iterable[str] = ()) -> dict:
    if not isinstance(d, Mapping):
        raise ScenarioError(f"{where}: expected a mapping, got {type(d).__name__}")
    required, optional = tuple(required), tuple(optional)
    allowed = required + optional
    for k in d:
        if k not in allowed:
            raise ScenarioError(f"{where}: unknown key {k!r}; allowed: {', '.join(allowed)}")
    for k in required:
        if k not in d:
            raise ScenarioError(f"{where}.{k}: missing (required)")
    return dict(d)


def _number(v: Any, where: str, *, lo: float | None = None, lo_open: bool = False) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)):
        raise ScenarioError(f"{where}: expected a number, got {v!r}")
    x = float(v)
    if not math.isfinite(x):
        raise ScenarioError(f"{where}: must be finite, got {x}")
    if lo is not None and (x < lo or (lo_open and x == lo)):
        raise ScenarioError(f"{where}: must be {'>' if lo_open else '>='} {lo}, got {x}")
    return x


def _vector(v: Any, where: str, sizes: Sequence[int], *, lo: float | None = None) -> tuple[float, ...]:
    if not isinstance(v, (list, tuple, np.ndarray)) or len(v) not in sizes:
        want = " or ".join(str(s) for s in sizes)
        raise ScenarioError(f"{where}: expected a list of {want} numbers, got {v!r}")
    return tuple(_number(x, f"{where}[{i}]", lo=lo) for i, x in enumerate(v))


# ----------------------------------------------------------------------------- data classes
@dataclass(frozen=True)
class Pose:
    """Torso pose in the world frame: the torso CoM (= torso body origin; not the system CoM,
    which the arms shift by RobotInfo.com_offset_B), position (x, y[, z]) in m, rpy in rad (Eq. 3)."""

    position: tuple[float, ...]
    rpy: tuple[float, float, float] = (0.0, 0.0, 0.0)
    grasping: tuple[str, ...] = ()
    """Hands latched at this pose (start only): a subset of ("left", "right")."""

    @property
    def xy(self) -> np.ndarray:
        return np.asarray(self.position[:2], dtype=float)

    @property
    def z(self) -> float | None:
        return self.position[2] if len(self.position) == 3 else None

    @property
    def yaw(self) -> float:
        return self.rpy[2]

    @staticmethod
    def from_dict(d: Any, where: str, *, allow_grasping: bool) -> "Pose":
        opt = ("rpy", "grasping") if allow_grasping else ("rpy",)
        d = _check_keys(d, where, ("position",), opt)
        grasping = d.get("grasping", [])
        if not isinstance(grasping, (list, tuple)) or any(h not in HANDS for h in grasping):
            raise ScenarioError(f"{where}.grasping: expected a list drawn from {list(HANDS)}, got {grasping!r}")
        if len(set(grasping)) != len(grasping):
            raise ScenarioError(f"{where}.grasping: a hand is listed twice: {grasping!r}")
        return Pose(
            position=_vector(d["position"], f"{where}.position", (2, 3)),
            rpy=_vector(d.get("rpy", [0, 0, 0]), f"{where}.rpy", (3,)),
            grasping=tuple(grasping),
        )

    def to_dict(self) -> dict:
        out: dict = {"position": list(self.position), "rpy": list(self.rpy)}
        if self.grasping:
            out["grasping"] = list(self.grasping)
        return out


@dataclass(frozen=True)
class Surface:
    """Station surface as a height map h_w(x, y) = height + slope . (x, y), m, with its normal.

    ``graspable`` makes the surface itself a place a hand may hold (paper Sec. V.A.4, where no
    rails are used); ``standoff`` is then Eq. 15's d above it.
    """

    height: float = 0.0
    slope: tuple[float, float] = (0.0, 0.0)
    graspable: bool = False
    standoff: float = DEFAULT_STANDOFF_M

    def height_at(self, x, y):
        """h_w(x, y), m; works on floats, numpy arrays and CasADi expressions."""
        return self.height + self.slope[0] * x + self.slope[1] * y

    def normal_at(self, x=0.0, y=0.0) -> np.ndarray:
        """Unit outward normal n(x, y) of the surface (constant for a plane)."""
        n = np.array([-self.slope[0], -self.slope[1], 1.0])
        return n / np.linalg.norm(n)

    def grasp_plane(self) -> tuple[np.ndarray, np.ndarray]:
        """(unit normal n, a point) of the plane a hand holds when the surface is graspable: the
        surface raised by ``standoff`` along n (Eq. 15's d), m."""
        n = self.normal_at()
        return n, np.array([0.0, 0.0, self.height]) + self.standoff * n

    @staticmethod
    def from_dict(d: Any, where: str = "surface") -> "Surface":
        d = _check_keys(d, where, (), ("height", "slope", "graspable", "standoff"))
        graspable = d.get("graspable", False)
        if not isinstance(graspable, bool):
            raise ScenarioError(f"{where}.graspable: expected true or false, got {graspable!r}")
        return Surface(
            height=_number(d.get("height", 0.0), f"{where}.height"),
            slope=_vector(d.get("slope", [0.0, 0.0]), f"{where}.slope", (2,)),
            graspable=graspable,
            standoff=_number(d.get("standoff", DEFAULT_STANDOFF_M), f"{where}.standoff", lo=0.0, lo_open=True),
        )

    def to_dict(self) -> dict:
        out: dict = {"height": self.height}
        if any(self.slope):
            out["slope"] = list(self.slope)
        if self.graspable:
            out["graspable"] = True
        if self.standoff != DEFAULT_STANDOFF_M:
            out["standoff"] = self.standoff
        return out


@dataclass(frozen=True)
class Handrail:
    """A straight handrail: endpoints on the surface (x, y), m; its axis at h_w + standoff (Eq. 15)."""

    start: tuple[float, float]
    end: tuple[float, float]
    standoff: float = DEFAULT_STANDOFF_M

    @property
    def length(self) -> float:
        return float(np.hypot(self.end[0] - self.start[0], self.end[1] - self.start[1]))

    def endpoints_W(self, surface: Surface) -> tuple[np.ndarray, np.ndarray]:
        """World-frame endpoints (a, b) of the rail's axis, m."""
        pts = []
        for x, y in (self.start, self.end):
            pts.append(np.array([x, y, surface.height_at(x, y) + self.standoff]))
        return pts[0], pts[1]

    def project(self, surface: Surface, p_W) -> tuple[np.ndarray, float]:
        """The point of the rail's axis nearest to ``p_W`` (world, m) and its arc length from the
        rail's start, m (:func:`eva_gym.latch.nearest_graspable`, a grasp's arc length in
        :mod:`eva_gym.episodes`; :mod:`eva_gym.kernels` compiles the same formula)."""
        a, b = self.endpoints_W(surface)
        ab = b - a
        t = float(np.clip(np.dot(np.asarray(p_W, dtype=float) - a, ab) / np.dot(ab, ab), 0.0, 1.0))
        return a + t * ab, t * float(np.linalg.norm(ab))

    @staticmethod
    def from_dict(d: Any, where: str) -> "Handrail":
        d = _check_keys(d, where, ("start", "end"), ("standoff",))
        rail = Handrail(
            start=_vector(d["start"], f"{where}.start", (2,)),
            end=_vector(d["end"], f"{where}.end", (2,)),
            standoff=_number(d.get("standoff", DEFAULT_STANDOFF_M), f"{where}.standoff", lo=0.0, lo_open=True),
        )
        if rail.length < 1e-3:
            raise ScenarioError(f"{where}: zero-length rail (start {list(rail.start)} == end {list(rail.end)})")
        return rail

    def to_dict(self) -> dict:
        out: dict = {"start": list(self.start), "end": list(self.end)}
        if self.standoff != DEFAULT_STANDOFF_M:
            out["standoff"] = self.standoff
        return out


@dataclass(frozen=True)
class Weights:
    """Eq. 9 weights: sigma_i1..3 on each hand's contact force per axis, sigma_4..6 on torso velocity."""

    force: tuple[float, float, float] = (1.0, 1.0, 0.0)
    torso_velocity: tuple[float, float, float] = (1.0, 1.0, 1.0)

    @staticmethod
    def from_dict(d: Any, where: str = "weights") -> "Weights":
        d = _check_keys(d, where, (), ("force", "torso_velocity"))
        return Weights(
            force=_vector(d.get("force", [1, 1, 0]), f"{where}.force", (3,), lo=0.0),
            torso_velocity=_vector(d.get("torso_velocity", [1, 1, 1]), f"{where}.torso_velocity", (3,), lo=0.0),
        )

    def to_dict(self) -> dict:
        return {"force": list(self.force), "torso_velocity": list(self.torso_velocity)}


_TOP_REQUIRED = ("name", "duration", "grasps_per_hand", "start", "goal")
_TOP_OPTIONAL = ("description", "surface", "handrails", "weights")


@dataclass(frozen=True)
class Scenario:
    """One task: where the robot starts, where its torso must be after ``duration`` seconds."""

    name: str
    duration: float
    """T, s."""
    grasps_per_hand: int
    """N: grasp phases per hand (Eq. 7)."""
    start: Pose
    goal: Pose
    surface: Surface = field(default_factory=Surface)
    handrails: tuple[Handrail, ...] = ()
    weights: Weights = field(default_factory=Weights)
    description: str = ""

    # ------------------------------------------------------------------ construction
    @staticmethod
    def from_dict(d: Any, where: str = "scenario") -> "Scenario":
        d = _check_keys(d, where, _TOP_REQUIRED, _TOP_OPTIONAL)
        name = d["name"]
        if not isinstance(name, str) or not name.strip():
            raise ScenarioError(f"{where}.name: expected a non-empty string, got {name!r}")
        n = d["grasps_per_hand"]
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
            raise ScenarioError(f"{where}.grasps_per_hand: expected an integer >= 1, got {n!r}")
        rails = d.get("handrails", []) or []
        if not isinstance(rails, (list, tuple)):
            raise ScenarioError(f"{where}.handrails: expected a list, got {type(rails).__name__}")
        desc = d.get("description", "")
        if not isinstance(desc, str):
            raise ScenarioError(f"{where}.description: expected a string, got {desc!r}")
        sc = Scenario(
            name=name,
            duration=_number(d["duration"], f"{where}.duration", lo=0.0, lo_open=True),
            grasps_per_hand=int(n),
            start=Pose.from_dict(d["start"], f"{where}.start", allow_grasping=True),
            goal=Pose.from_dict(d["goal"], f"{where}.goal", allow_grasping=False),
            surface=Surface.from_dict(d.get("surface", {}), f"{where}.surface"),
            handrails=tuple(Handrail.from_dict(r, f"{where}.handrails[{i}]") for i, r in enumerate(rails)),
            weights=Weights.from_dict(d.get("weights", {}), f"{where}.weights"),
            description=desc,
        )
        if sc.start.z is None or sc.goal.z is None:  # an omitted height clears a rail under the path
            from eva_gym.robot import robot_info
            from eva_gym.scene import settle_heights

            sc = settle_heights(sc, robot_info())
        return sc

    def to_dict(self) -> dict:
        out: dict = {
            "name": self.name,
            "duration": self.duration,
            "grasps_per_hand": self.grasps_per_hand,
            "start": self.start.to_dict(),
            "goal": self.goal.to_dict(),
            "surface": self.surface.to_dict(),
            "handrails": [r.to_dict() for r in self.handrails],
            "weights": self.weights.to_dict(),
        }
        if self.description:
            out["description"] = self.description
        return out

    @staticmethod
    def from_yaml(path: str | Path) -> "Scenario":
        path = Path(path)
        try:
            text = path.read_text()
        except OSError as e:
            raise ScenarioError(f"scenario file {str(path)!r}: cannot read ({e.strerror})") from None
        except UnicodeDecodeError as e:
            raise ScenarioError(f"scenario file {str(path)!r}: not a text (UTF-8) YAML file (byte {e.start}: "
                                f"{e.reason})") from None
        try:
            data = yaml.safe_load(text)
        except yaml.YAMLError as e:
            raise ScenarioError(f"scenario file {str(path)!r}: not valid YAML ({e})") from None
        return Scenario.from_dict(data, where=path.name)

    def to_yaml(self, path: str | Path) -> Path:
        """Write atomically (a temporary file then rename), so a failure leaves no half file."""
        path = Path(path)
        tmp = path.with_suffix(path.suffix + ".tmp")
        tmp.write_text(yaml.safe_dump(self.to_dict(), sort_keys=False))
        tmp.replace(path)
        return path

    def replace(self, **changes) -> "Scenario":
        """A copy with fields changed, validated again (e.g. ``replace(grasps_per_hand=6)``)."""
        return Scenario.from_dict({**self.to_dict(), **_to_plain(changes)})

    # ------------------------------------------------------------------ queries
    @property
    def n_graspables(self) -> int:
        """How many graspables the task has: its rails, plus the surface when it is graspable."""
        return len(self.handrails) + (1 if self.surface.graspable else 0)


def _to_plain(changes: Mapping[str, Any]) -> dict:
    out = {}
    for k, v in changes.items():
        out[k] = v.to_dict() if dataclasses.is_dataclass(v) else v
    return out


# ----------------------------------------------------------------------------- built-ins
def builtin_names() -> list[str]:
    """Names of the scenarios shipped with eva_gym (files in eva_gym/scenarios/)."""
    files = resources.files("eva_gym") / "scenarios"
    return sorted(p.name[:-5] for p in files.iterdir() if p.name.endswith(".yaml"))


def load_scenario(spec: "str | Path | Scenario | Mapping") -> Scenario:
    """A built-in name, a YAML path, a mapping or a Scenario -> a validated Scenario."""
    if isinstance(spec, Scenario):
        return spec
    if isinstance(spec, Mapping):
        return Scenario.from_dict(spec)
    if isinstance(spec, (str, Path)):
        s = str(spec)
        if s in builtin_names():
            with resources.as_file(resources.files("eva_gym") / "scenarios" / f"{s}.yaml") as p:
                return Scenario.from_yaml(p)
        if s.endswith((".yaml", ".yml")) or Path(s).exists():
            return Scenario.from_yaml(s)
        raise ScenarioError(f"scenario {s!r}: not a built-in name and no such file; built-ins: {', '.join(builtin_names())}")
    raise ScenarioError(f"scenario: expected a name, a YAML path or a Scenario, got {type(spec).__name__}")
