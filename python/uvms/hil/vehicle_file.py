"""The vehicle file (config/vehicle_*.yaml) on the Python side: the one reader the HIL simulator uses.

Same keys, bounds and messages as the C++ reader (uvms/core/vehicle_spec.hpp, uvms/core/config_map.hpp;
config/README.md says where every number comes from): every key checked, duplicate keys rejected, every
number finite and within +-1e9, positions on the body frame <v> within +-100 m, the start within
+-1e5 m, angles within +-2 pi rad. Errors are ValueError "FILE: KEY: problem". Sections are optional here;
a user that needs one (the dynamics simulator: `dynamics`; the arm kinematics: `arms`) says so.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml

MAX_MAGNITUDE = 1e9
MAX_POSITION = 1e5  # m, world
MAX_VEHICLE_OFFSET = 100.0  # m, on <v>
MAX_ANGLE = 2.0 * math.pi  # rad


_DECIMAL = re.compile(r"[-+]?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?")
MAX_DEPTH = 64  # nesting of maps and lists
MAX_NODES = 1_000_000  # nodes visited, aliases expanded


def _check_document(node, file: Path, path: str = "", depth: int = 0, visited: list | None = None) -> None:
    """Duplicate keys (PyYAML, like yaml-cpp, silently keeps one of them), depth and size bounds; the
    walk of config_map.cpp's DocumentCheck."""
    visited = [0] if visited is None else visited
    visited[0] += 1
    where = path or "<document>"
    if visited[0] > MAX_NODES:
        raise ValueError(
            f"{file}: {where}: document too large (more than {MAX_NODES} nodes after alias expansion)"
        )
    if depth > MAX_DEPTH:
        raise ValueError(f"{file}: {where}: nested deeper than {MAX_DEPTH} levels")
    if isinstance(node, yaml.SequenceNode):
        for i, child in enumerate(node.value):
            _check_document(child, file, f"{path}[{i}]", depth + 1, visited)
    elif isinstance(node, yaml.MappingNode):
        seen: dict[str, int] = {}
        for key_node, value in node.value:
            key = key_node.value if isinstance(key_node, yaml.ScalarNode) else "<complex key>"
            kp = f"{path}.{key}" if path else key
            line = key_node.start_mark.line + 1
            if key in seen:
                raise ValueError(f"{file}: {kp}: duplicate key (lines {seen[key]} and {line})")
            seen[key] = line
            _check_document(value, file, kp, depth + 1, visited)


def load_yaml(path: str | Path):
    """A configuration file's YAML, checked as by the C++ reader; ValueError "FILE: KEY: problem"."""
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as e:
        raise ValueError(f"{path}: cannot open file: {e}") from None
    try:
        node = yaml.compose(text, Loader=yaml.SafeLoader)
        if node is not None:
            _check_document(node, path)
        return yaml.safe_load(text)
    except yaml.YAMLError as e:
        raise ValueError(f"{path}: YAML syntax error: {e}") from None
    except RecursionError:
        raise ValueError(f"{path}: <document>: nested too deeply") from None


class _Map:
    """One YAML map of the file: typed, bounded reads by key; finish() rejects keys never read."""

    def __init__(self, node, file: Path, path: str):
        self.file, self.path = file, path
        if not isinstance(node, dict):
            self.fail_here(f"expected a map, got {type(node).__name__}")
        self.node, self.used = node, set()

    def key(self, k: str) -> str:
        return f"{self.path}.{k}" if self.path else k

    def fail(self, k: str, problem: str):
        raise ValueError(f"{self.file}: {self.key(k)}: {problem}")

    def fail_here(self, problem: str):
        raise ValueError(f"{self.file}: {self.path or '<document>'}: {problem}")

    def has(self, k: str) -> bool:
        return k in self.node

    def _get(self, k: str, required: bool, what: str):
        self.used.add(k)
        if k not in self.node and required:
            self.fail(k, f"missing required key ({what})")
        return self.node.get(k)

    def _number(self, k: str, v) -> float:
        # YAML 1.1 (PyYAML) reads 1e308 (no dot) as a string; yaml-cpp, like YAML 1.2, as a number.
        if isinstance(v, str) and _DECIMAL.fullmatch(v.strip()):
            v = float(v)
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            self.fail(k, f"expected a number, got {v!r}")
        v = float(v)
        if not math.isfinite(v):
            self.fail(k, f"must be finite (got {v})")
        if abs(v) > MAX_MAGNITUDE:
            self.fail(k, f"absurd value {v:g} (every number must be within +-{MAX_MAGNITUDE:g})")
        return v

    def number(
        self, k: str, default: float | None = None, lo: float = -math.inf, hi: float = math.inf
    ) -> float:
        v = self._get(k, default is None, "a number")
        v = default if v is None else self._number(k, v)
        if not lo <= v <= hi:
            self.fail(k, f"must be in [{lo:g}, {hi:g}] (got {v:g})")
        return v

    def positive(self, k: str, default: float | None = None) -> float:
        v = self.number(k, default)
        if not v > 0:
            self.fail(k, f"must be > 0 (got {v:g})")
        return v

    def numbers(self, k: str, v, n: int = -1, bound: float = math.inf) -> np.ndarray:
        """A list value of key path k (relative to this map): n numbers (any if n < 0) within +-bound."""
        if not isinstance(v, list):
            self.fail(k, f"expected a list of numbers, got {v!r}")
        if n >= 0 and len(v) != n:
            self.fail(k, f"expected {n} numbers, got {len(v)}")
        out = np.array([self._number(f"{k}[{i}]", x) for i, x in enumerate(v)])
        for i, x in enumerate(out):
            if not abs(x) <= bound:
                self.fail(f"{k}[{i}]", f"must be in [{-bound:g}, {bound:g}] (got {x:g})")
        return out

    def vector(self, k: str, n: int = -1, default=None, bound: float = math.inf) -> np.ndarray:
        v = self._get(k, default is None, f"a list of {n} numbers" if n >= 0 else "a list of numbers")
        if v is None:
            return np.asarray(default, dtype=float)
        return self.numbers(k, v, n, bound)

    def non_negative(self, k: str, default: float | None = None) -> float:
        v = self.number(k, default)
        if not v >= 0:
            self.fail(k, f"must be >= 0 (got {v:g})")
        return v

    def string(self, k: str, default: str | None = None) -> str:
        v = self._get(k, default is None, "a string")
        if v is None:
            return default
        if not isinstance(v, (str, int, float)) or isinstance(v, bool) or str(v) == "":
            self.fail(k, f"expected a non-empty string, got {v!r}")
        return str(v)

    def child(self, k: str) -> _Map:
        return _Map(self._get(k, True, "a map"), self.file, self.key(k))

    def children(self, k: str) -> list[_Map]:
        v = self._get(k, True, "a list")
        if not isinstance(v, list):
            self.fail(k, f"expected a list, got {v!r}")
        return [_Map(x, self.file, f"{self.key(k)}[{i}]") for i, x in enumerate(v)]

    def finish(self) -> None:
        for k in self.node:
            if k not in self.used:
                self.fail(str(k), "unknown key")


def rpy_to_rot(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """R = Rz(yaw) Ry(pitch) Rx(roll) (URDF convention)."""
    cr, sr, cp, sp = math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch)
    cy, sy = math.cos(yaw), math.sin(yaw)
    Rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1.0]])
    Ry = np.array([[cp, 0, sp], [0, 1.0, 0], [-sp, 0, cp]])
    Rx = np.array([[1.0, 0, 0], [0, cr, -sr], [0, sr, cr]])
    return Rz @ Ry @ Rx


def transform(xyz, rpy) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = rpy_to_rot(*[float(x) for x in rpy])
    T[:3, 3] = [float(x) for x in xyz]
    return T


def _frame(parent: _Map, k: str) -> np.ndarray:
    """{xyz, rpy} on <v>; identity if absent."""
    if not parent.has(k):
        return np.eye(4)
    m = parent.child(k)
    xyz = m.vector("xyz", 3, [0.0, 0.0, 0.0], MAX_VEHICLE_OFFSET)
    rpy = m.vector("rpy", 3, [0.0, 0.0, 0.0], MAX_ANGLE)
    m.finish()
    return transform(xyz, rpy)


@dataclass
class ArmSpec:
    name: str
    urdf: Path  # resolved against the vehicle file's directory
    base_link: str
    tip_link: str
    mount: np.ndarray  # vTb
    tool: np.ndarray  # eTt
    q0: np.ndarray | None  # None: not given (zeros)


@dataclass
class ThrusterSpec:
    name: str
    position: np.ndarray
    direction: np.ndarray  # unit
    max_thrust_forward: float
    max_thrust_reverse: float
    curve_speed: np.ndarray
    curve_thrust: np.ndarray
    time_constant: float = 0.0


@dataclass
class DynamicsSpec:
    mass: float
    inertia: np.ndarray  # 3x3 about the centre of gravity, on <v>
    added_mass: np.ndarray
    linear_damping: np.ndarray
    quadratic_damping: np.ndarray
    weight: float
    buoyancy: float
    centre_of_gravity: np.ndarray
    centre_of_buoyancy: np.ndarray
    water_density: float = 1025.0


@dataclass
class VehicleFile:
    path: Path
    name: str = "uvms"
    arms: list[ArmSpec] = field(default_factory=list)
    start: np.ndarray = field(default_factory=lambda: np.eye(4))  # wTv
    dynamics: DynamicsSpec | None = None
    thrusters: list[ThrusterSpec] = field(default_factory=list)

    def fail(self, key: str, problem: str):
        raise ValueError(f"{self.path}: {key}: {problem}")


def _arm(a: _Map, base: Path) -> ArmSpec:
    arm = ArmSpec(
        name=a.string("name"),
        urdf=base / a.string("urdf"),
        base_link=a.string("base_link"),
        tip_link=a.string("tip_link"),
        mount=_frame(a, "mount"),
        tool=_frame(a, "tool"),
        q0=a.vector("q0", -1, bound=MAX_ANGLE) if a.has("q0") else None,
    )
    a.finish()
    return arm


def _dynamics(d: _Map) -> DynamicsSpec:
    mass = d.positive("mass")
    rows = d._get("inertia", True, "a list of 3 rows")
    if not isinstance(rows, list) or len(rows) != 3:
        d.fail("inertia", "expected a 3x3 matrix (a list of 3 rows)")
    inertia = np.array([d.numbers(f"inertia[{i}]", r, 3) for i, r in enumerate(rows)])
    if not np.allclose(inertia, inertia.T, rtol=1e-12, atol=0.0):
        d.fail("inertia", "must be symmetric")
    if not np.linalg.eigvalsh(inertia).min() > 0:
        d.fail("inertia", "must be positive definite")

    def non_negative6(k: str) -> np.ndarray:
        v = d.vector(k, 6)
        for i, x in enumerate(v):
            if not x >= 0:
                d.fail(f"{k}[{i}]", f"must be >= 0 (got {x:g})")
        return v

    out = DynamicsSpec(
        mass=mass,
        inertia=inertia,
        added_mass=non_negative6("added_mass"),
        linear_damping=non_negative6("linear_damping"),
        quadratic_damping=non_negative6("quadratic_damping"),
        weight=d.positive("weight"),
        buoyancy=d.positive("buoyancy"),
        centre_of_gravity=d.vector("centre_of_gravity", 3, bound=MAX_VEHICLE_OFFSET),
        centre_of_buoyancy=d.vector("centre_of_buoyancy", 3, bound=MAX_VEHICLE_OFFSET),
        water_density=d.positive("water_density", 1025.0),
    )
    d.finish()
    return out


def _thruster(t: _Map) -> ThrusterSpec:
    name = t.string("name")
    position = t.vector("position", 3, bound=MAX_VEHICLE_OFFSET)
    direction = t.vector("direction", 3)
    if not np.linalg.norm(direction) > 1e-9:
        t.fail("direction", "must be non-zero")
    fwd, rev = t.positive("max_thrust_forward"), t.positive("max_thrust_reverse")
    tc = t.non_negative("time_constant", 0.0)
    c = t.child("curve")
    speed = c.vector("speed")
    thrust = c.vector("thrust", len(speed))
    c.finish()
    # The curve checks of thrustCurveProblem (vehicle_spec.cpp).
    if len(speed) < 2:
        t.fail("curve.speed", "needs at least 2 points")
    if np.any(np.diff(speed) <= 0):
        t.fail("curve.speed", "must be strictly increasing")
    if np.any(np.diff(thrust) < 0):
        t.fail("curve.thrust", "must be non-decreasing")
    zero = np.flatnonzero(speed == 0.0)
    if zero.size == 0:
        t.fail("curve.speed", "must contain the point speed 0 (thrust 0)")
    if thrust[zero[0]] != 0.0:
        t.fail("curve.thrust", "thrust at speed 0 must be 0")
    if thrust[-1] < fwd * (1 - 1e-9):
        t.fail("curve.thrust", "does not reach max_thrust_forward")
    if -thrust[0] < rev * (1 - 1e-9):
        t.fail("curve.thrust", "does not reach -max_thrust_reverse")
    t.finish()
    return ThrusterSpec(name, position, direction / np.linalg.norm(direction), fwd, rev, speed, thrust, tc)


def _skip_cameras(root: _Map) -> None:
    """Cameras are not used by the HIL simulator; their keys are still checked."""
    for c in root.children("cameras"):
        c.string("name")
        _frame(c, "pose")
        if not c.positive("half_fov") < math.pi / 2:
            c.fail("half_fov", "must be < pi/2 rad")
        c.finish()


def _skip_velocity_controller(root: _Map) -> None:
    """Used by the C++ vehicle layer only; keys and sizes checked here too."""
    v = root.child("velocity_controller")
    for k in ("kp", "ki", "integral_limit"):
        if v.has(k):
            v.vector(k, 6)
    for k in ("bandwidth", "max_dt"):
        if v.has(k):
            v.number(k)
    v.finish()


def read_vehicle_file(path: str | Path) -> VehicleFile:
    """Read and validate a vehicle file (schema: cpp/include/uvms/core/vehicle_spec.hpp)."""
    path = Path(path)
    root = _Map(load_yaml(path), path, "")
    vf = VehicleFile(path=path, name=root.string("name", "uvms"))
    if root.has("arms"):
        arms = root.children("arms")
        if not 1 <= len(arms) <= 2:
            root.fail("arms", f"expected 1 or 2 arms, got {len(arms)}")
        vf.arms = [_arm(a, path.parent) for a in arms]
    if root.has("cameras"):
        _skip_cameras(root)
    if root.has("start"):
        s = root.child("start")
        p = s.vector("position", 3, [0.0, 0.0, 0.0], MAX_POSITION)
        rpy = s.vector("rpy", 3, [0.0, 0.0, 0.0], MAX_ANGLE)
        s.finish()
        vf.start = transform(p, rpy)
    if root.has("dynamics"):
        vf.dynamics = _dynamics(root.child("dynamics"))
    if root.has("thrusters"):
        ts = root.children("thrusters")
        if not ts:
            root.fail("thrusters", "must not be empty (omit the section for a vehicle without thrusters)")
        names = set()
        for t in ts:
            vf.thrusters.append(_thruster(t))
            if vf.thrusters[-1].name in names:
                t.fail("name", f"duplicate thruster name '{vf.thrusters[-1].name}'")
            names.add(vf.thrusters[-1].name)
    if root.has("velocity_controller"):
        _skip_velocity_controller(root)
    root.finish()
    return vf
