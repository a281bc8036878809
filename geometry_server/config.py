"""The cell config (configs/cell.toml + catalog.toml): TOML read with tomllib into frozen, validated dataclasses."""

from __future__ import annotations

import logging
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from bus.errors import ConfigError, GeobdiError
from bus.tomlreader import Reader, read_toml
from bus.tomlreader import show as _show
from geometry_server.shapes import Shape
from geometry_server.transforms import from_xyz_rpy_deg

__all__ = [
    "TypeSpec",
    "Catalog",
    "ArmConfig",
    "BodyConfig",
    "GoalSpec",
    "PredicateConfig",
    "PlannerSettings",
    "ReasoningSettings",
    "MotionSettings",
    "CellConfig",
    "load_cell_config",
    "load_catalog",
    "parse_cell_config",
    "parse_catalog",
    "pose_from_list",
    "RESERVED_CONSTANTS",
]

log = logging.getLogger(__name__)

RESERVED_CONSTANTS = ("curr", "null")
"""`curr` is the current pose (paper §3), `null` fills unused parameters; neither may name a body."""

_CLASSES_MOVABLE = ("gripper", "part", "carrier")
_ANCHORS = ("top", "center")
_GOAL_FRAMES = ("tool0", "tcp", "held")


# ---- the dataclasses --------------------------------------------------------------------------------
@dataclass(frozen=True, slots=True)
class TypeSpec:
    """One object type of the catalog: its class, its collision shape and (grippers) mount and TCP."""

    name: str
    cls: str
    shape: Shape
    mount_pose: np.ndarray | None = None  # body centre in tool0 when locked on a flange
    tcp_pose: np.ndarray | None = None  # tool centre point in tool0
    volume_m3: float | None = None


@dataclass(frozen=True, slots=True)
class Catalog:
    """Object types and the EPC -> type table (the paper's web look-up of an RFID tag, §5)."""

    path: str
    types: Mapping[str, TypeSpec]
    epc: Mapping[str, str]

    def type_of_epc(self, epc: str) -> TypeSpec | None:
        name = self.epc.get(epc)
        return None if name is None else self.types[name]


@dataclass(frozen=True, slots=True)
class ArmConfig:
    """One arm: URDF, base pose in the world, named joint poses (rad) and the start pose."""

    name: str
    urdf_path: Path
    base_pose: np.ndarray
    poses_rad: Mapping[str, np.ndarray]
    start_q_rad: np.ndarray


@dataclass(frozen=True, slots=True)
class BodyConfig:
    """One body of the world. `pose` is world, or relative to `parent`; None = derived (slot seat, mount)."""

    name: str
    shape: Shape
    cls: str
    movable: bool
    pose: np.ndarray | None = None
    parent: str | None = None
    symbol: str | None = None
    type_name: str | None = None
    epc: str | None = None
    volume_m3: float | None = None


@dataclass(frozen=True, slots=True)
class GoalSpec:
    """One SMP entry: which targets it applies to and the goal poses relative to the target's anchor."""

    targets: tuple[str, ...]
    target_types: tuple[str, ...]
    target_classes: tuple[str, ...]
    anchor: str
    frame: str  # "tool0" | "tcp" | "held"
    poses: tuple[np.ndarray, ...]
    yaws_rad: tuple[float, ...]
    key_path: str

    def specificity(self, symbol: str, type_name: str | None, cls: str | None) -> int:
        """3 if it names the target, 2 its type, 1 its class, 0 if it does not apply."""
        if symbol in self.targets:
            return 3
        if type_name is not None and type_name in self.target_types:
            return 2
        if cls is not None and cls in self.target_classes:
            return 1
        return 0


@dataclass(frozen=True, slots=True)
class PredicateConfig:
    """A geometric predicate: parameters, their roles, SMP goals and the Φ⊤ / Φ⊥ literals (paper §4)."""

    name: str
    params: tuple[str, ...]
    arm_index: int
    target_index: int
    curr_index: int | None
    gripper_index: int | None
    held_index: int | None
    goals: tuple[GoalSpec, ...]
    phi_true: tuple[str, ...]
    phi_false: tuple[str, ...]

    @property
    def arity(self) -> int:
        return len(self.params)

    @property
    def signature(self) -> str:
        return f"{self.name}/{self.arity}"


@dataclass(frozen=True, slots=True)
class PlannerSettings:
    """The [planner] table; turned into geometry_server.planner.PlannerOptions where it is used."""

    planner: str = "RRTConnect"
    max_planning_time_s: float = 0.5
    max_simplify_time_s: float = 0.05
    resolution_rad: float = 0.02
    seed: int = 0


@dataclass(frozen=True, slots=True)
class ReasoningSettings:
    """Budgets of SMP (IK) and of the explanations (obsSome/obsAll, coll)."""

    ik_solutions_per_goal: int = 2
    ik_restarts: int = 6
    obs_plan_time_s: float = 0.3
    coll_samples: int = 400


@dataclass(frozen=True, slots=True)
class MotionSettings:
    """exec() in simulated time: callback rate, swept-volume margin, tool lock distance, attach distance."""

    publish_hz: float = 25.0
    swept_margin_m: float = 0.02
    lock_distance_m: float = 0.40
    """attach to a flange or into a rack slot: the tool must be this close to its mount point / seat (the lock-in motion)."""
    attach_distance_m: float = 0.05
    """attach to any other body (grip, put on a fixture or part): at most this gap between the two shapes."""


@dataclass(frozen=True, slots=True)
class LimitsSettings:
    """Bounds on one request (geometry_server.budget): how long it may compute, and the largest budgets it may ask for."""

    request_time_s: float = 10.0
    """Every request's time budget: INT (IK, planning, explanations), coll sampling; waits are bounded by wait_s."""
    max_samples: int = 5000
    """The largest `samples` a coll request may ask for."""
    max_wait_s: float = 600.0
    """The largest `wait_s` an act request may ask for."""


# Upper (and some lower) bounds of the settings, so that no budget in the config can stall the server either.
_SETTING_BOUNDS: dict[str, tuple[float, float]] = {
    "planner.max_planning_time_s": (0.0, 60.0),
    "planner.max_simplify_time_s": (0.0, 10.0),
    "planner.resolution_rad": (1e-4, 0.5),
    "reasoning.ik_solutions_per_goal": (1, 64),
    "reasoning.ik_restarts": (0, 1000),
    "reasoning.obs_plan_time_s": (0.0, 60.0),
    "reasoning.coll_samples": (0, 1_000_000),
    "motion.publish_hz": (20.0, 1000.0),
    "motion.swept_margin_m": (0.002, 0.5),
    "limits.request_time_s": (0.1, 3600.0),
    "limits.max_samples": (1, 1_000_000),
    "limits.max_wait_s": (0.0, 86400.0),
}

DEFAULT_WORKSPACE_M = ((-2.0, -2.0, -0.5), (2.0, 2.0, 2.5))
"""The box every body's position must stay in (cell.workspace_min_m / workspace_max_m), metres."""


@dataclass(frozen=True, slots=True)
class CellConfig:
    """The whole cell: arms, bodies (in file order), catalog, predicates and the settings."""

    path: str
    cell_id: str
    near_distance_m: float
    slot_gap_m: float
    arms: Mapping[str, ArmConfig]
    bodies: tuple[BodyConfig, ...]
    catalog: Catalog
    predicates: Mapping[str, PredicateConfig]
    planner: PlannerSettings = field(default_factory=PlannerSettings)
    reasoning: ReasoningSettings = field(default_factory=ReasoningSettings)
    motion: MotionSettings = field(default_factory=MotionSettings)
    limits: LimitsSettings = field(default_factory=LimitsSettings)
    workspace_min_m: tuple[float, float, float] = DEFAULT_WORKSPACE_M[0]
    workspace_max_m: tuple[float, float, float] = DEFAULT_WORKSPACE_M[1]

    def in_workspace(self, xyz: Sequence[float]) -> bool:
        """Is a position (m) inside the cell's workspace box?"""
        return all(lo <= float(v) <= hi for v, lo, hi in zip(xyz, self.workspace_min_m, self.workspace_max_m))

    def body(self, name: str) -> BodyConfig:
        for b in self.bodies:
            if b.name == name:
                return b
        raise KeyError(name)


# ---- loading ----------------------------------------------------------------------------------------
def load_cell_config(path: str | Path) -> CellConfig:
    """Read and validate a cell config (and the catalog it names); every problem is a ConfigError."""
    path = Path(path)
    data = read_toml(path)
    catalog_ref = data.get("catalog")
    if catalog_ref is None:
        raise ConfigError(str(path), "catalog", "missing (the file name of the object catalog)")
    if not isinstance(catalog_ref, str):
        raise ConfigError(str(path), "catalog", f"expected a file name, got {catalog_ref!r}")
    catalog = load_catalog(path.parent / catalog_ref)
    return parse_cell_config(data, str(path), catalog, base_dir=path.parent)


def load_catalog(path: str | Path) -> Catalog:
    path = Path(path)
    return parse_catalog(read_toml(path), str(path))


class _Reader(Reader):
    """The shared TOML reader (bus.tomlreader) plus the geometry values: integers, vectors, poses, shapes."""

    def strings(self, value: Any, key: str, allow_single: bool = False) -> tuple[str, ...]:
        if allow_single and isinstance(value, str):
            value = [value]
        if not isinstance(value, list) or not all(isinstance(v, str) and v for v in value):
            raise self.fail(key, f"expected a list of strings, got {_show(value)}")
        return tuple(value)

    def number(self, value: Any, key: str, *, positive: bool = False, minimum: float | None = None) -> float:
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise self.fail(key, f"expected a number, got {_show(value)}")
        if positive and not value > 0:
            raise self.fail(key, f"must be positive, got {value}")
        if minimum is not None and value < minimum:
            raise self.fail(key, f"must be at least {minimum}, got {value}")
        return float(value)

    def integer(self, value: Any, key: str, minimum: int = 0) -> int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise self.fail(key, f"expected an integer, got {_show(value)}")
        if value < minimum:
            raise self.fail(key, f"must be at least {minimum}, got {value}")
        return value

    def numbers(self, value: Any, key: str, n: int) -> tuple[float, ...]:
        if (
            not isinstance(value, list)
            or len(value) != n
            or not all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in value)
        ):
            raise self.fail(key, f"expected {n} numbers, got {_show(value)}")
        return tuple(float(v) for v in value)

    def pose(self, value: Any, key: str) -> np.ndarray:
        return pose_from_list(self.numbers(value, key, 6))

    def shape(self, kind: Any, size: Any, key: str) -> Shape:
        kind = self.string(kind, f"{key}.shape")
        arity = {"box": 3, "cylinder": 2, "sphere": 1}.get(kind)
        if arity is None:
            raise self.fail(f"{key}.shape", f"unknown shape {kind!r} (expected box, cylinder or sphere)")
        dims = self.numbers(size, f"{key}.size", arity)
        if any(d <= 0 for d in dims):
            raise self.fail(f"{key}.size", f"dimensions must be positive, got {list(dims)}")
        return Shape(kind, dims)


def pose_from_list(xyz_rpy_deg: Sequence[float]) -> np.ndarray:
    """[x, y, z (m), roll, pitch, yaw (deg)] -> 4x4."""
    v = [float(x) for x in xyz_rpy_deg]
    return from_xyz_rpy_deg(v[:3], v[3:])


def parse_catalog(data: dict[str, Any], path: str) -> Catalog:
    r = _Reader(path)
    r.table(data, "", ["schema", "types", "epc"])
    types: dict[str, TypeSpec] = {}
    for name, t in r.table(data.get("types", {}), "types").items():
        key = f"types.{name}"
        t = r.table(t, key, ["class", "shape", "size", "mount", "tcp", "volume_m3"])
        cls = r.string(t.get("class"), f"{key}.class")
        shape = r.shape(t.get("shape"), t.get("size"), key)
        mount = r.pose(t["mount"], f"{key}.mount") if "mount" in t else None
        tcp = r.pose(t["tcp"], f"{key}.tcp") if "tcp" in t else None
        if cls == "gripper" and (mount is None or tcp is None):
            raise r.fail(key, "a gripper type needs `mount` and `tcp` poses")
        vol = r.number(t["volume_m3"], f"{key}.volume_m3", positive=True) if "volume_m3" in t else None
        types[name] = TypeSpec(name, cls, shape, mount, tcp, vol)
    epc: dict[str, str] = {}
    for tag, type_name in r.table(data.get("epc", {}), "epc").items():
        type_name = r.string(type_name, f"epc.{tag}")
        if type_name not in types:
            raise r.fail(f'epc."{tag}"', f"unknown type {type_name!r} (known: {', '.join(sorted(types))})")
        epc[tag] = type_name
    return Catalog(path, types, epc)


def parse_cell_config(data: dict[str, Any], path: str, catalog: Catalog, base_dir: Path | None = None) -> CellConfig:
    """Validate the parsed TOML of a cell config; `base_dir` resolves the URDF paths."""
    r = _Reader(path)
    base_dir = Path(path).parent if base_dir is None else base_dir
    r.table(data, "", ["schema", "catalog", "cell", "planner", "reasoning", "motion", "limits", "arms", "bodies",
                       "predicates", "stations"])  # stations: read by stations.config
    if "schema" in data and data["schema"] != 1:
        raise r.fail("schema", f"unsupported schema {data['schema']!r} (this version reads 1)")
    cell = r.table(data.get("cell", {}), "cell", ["id", "near_distance_m", "slot_gap_m", "workspace_min_m", "workspace_max_m"])
    cell_id = r.string(cell.get("id", "default"), "cell.id")
    near = r.number(cell.get("near_distance_m", 0.2), "cell.near_distance_m", positive=True)
    gap = r.number(cell.get("slot_gap_m", 0.002), "cell.slot_gap_m", minimum=0.0)
    ws_min = r.numbers(cell.get("workspace_min_m", list(DEFAULT_WORKSPACE_M[0])), "cell.workspace_min_m", 3)
    ws_max = r.numbers(cell.get("workspace_max_m", list(DEFAULT_WORKSPACE_M[1])), "cell.workspace_max_m", 3)
    if not all(lo < hi for lo, hi in zip(ws_min, ws_max)):
        raise r.fail("cell.workspace_max_m", f"must exceed workspace_min_m on every axis, got {list(ws_min)} .. {list(ws_max)}")

    planner = _parse_settings(r, data.get("planner", {}), "planner", PlannerSettings)
    reasoning = _parse_settings(r, data.get("reasoning", {}), "reasoning", ReasoningSettings)
    motion = _parse_settings(r, data.get("motion", {}), "motion", MotionSettings)
    limits = _parse_settings(r, data.get("limits", {}), "limits", LimitsSettings)
    if reasoning.coll_samples > limits.max_samples:
        raise r.fail("reasoning.coll_samples", f"must be at most limits.max_samples ({limits.max_samples}), got {reasoning.coll_samples}")

    arms = _parse_arms(r, data.get("arms"), base_dir)
    bodies = _parse_bodies(r, data.get("bodies", {}), catalog, arms)
    predicates = _parse_predicates(r, data.get("predicates", {}), catalog)
    config = CellConfig(path, cell_id, near, gap, arms, bodies, catalog, predicates, planner, reasoning, motion,
                        limits, ws_min, ws_max)
    for name, a in arms.items():
        if not config.in_workspace(a.base_pose[:3, 3]):
            raise r.fail(f"arms.{name}.base", f"outside the workspace {list(ws_min)} .. {list(ws_max)} m (cell.workspace_min_m/max_m)")
    for b in bodies:
        if b.parent is None and b.pose is not None and not config.in_workspace(b.pose[:3, 3]):
            raise r.fail(f"bodies.{_quote(b.name)}.pose",
                         f"outside the workspace {list(ws_min)} .. {list(ws_max)} m (cell.workspace_min_m/max_m)")
    return config


def _parse_settings(r: _Reader, value: Any, key: str, cls: type) -> Any:
    fields = cls.__dataclass_fields__
    t = r.table(value, key, list(fields))
    kwargs: dict[str, Any] = {}
    for name, f in fields.items():
        if name not in t:
            continue
        default = f.default
        if isinstance(default, bool):
            kwargs[name] = r.boolean(t[name], f"{key}.{name}")
        elif isinstance(default, int):
            kwargs[name] = r.integer(t[name], f"{key}.{name}")
        elif isinstance(default, float):
            kwargs[name] = r.number(t[name], f"{key}.{name}", positive=True)
        else:
            kwargs[name] = r.string(t[name], f"{key}.{name}")
        bounds = _SETTING_BOUNDS.get(f"{key}.{name}")
        if bounds is not None and kwargs[name] < bounds[0]:
            raise r.fail(f"{key}.{name}", f"must be at least {bounds[0]:g}, got {kwargs[name]:g}")
        if bounds is not None and kwargs[name] > bounds[1]:
            raise r.fail(f"{key}.{name}", f"must be at most {bounds[1]:g}, got {kwargs[name]:g}")
    return cls(**kwargs)


def _parse_arms(r: _Reader, value: Any, base_dir: Path) -> dict[str, ArmConfig]:
    if value is None:
        raise r.fail("arms", "missing: the cell needs at least one arm")
    arms: dict[str, ArmConfig] = {}
    for name, a in r.table(value, "arms").items():
        key = f"arms.{name}"
        _check_symbol(r, name, key)
        a = r.table(a, key, ["urdf", "base", "poses", "start"])
        urdf = base_dir / r.string(a.get("urdf"), f"{key}.urdf")
        if not urdf.is_file():
            raise r.fail(f"{key}.urdf", f"no such file: {urdf}")
        base = r.pose(a.get("base", [0, 0, 0, 0, 0, 0]), f"{key}.base")
        poses: dict[str, np.ndarray] = {}
        for pname, q in r.table(a.get("poses", {}), f"{key}.poses").items():
            _check_symbol(r, pname, f"{key}.poses.{pname}")
            poses[pname] = np.radians(np.array(r.numbers(q, f"{key}.poses.{pname}", 6)))
        start = a.get("start", [0, 0, 0, 0, 0, 0])
        if isinstance(start, str):
            if start not in poses:
                raise r.fail(f"{key}.start", f"unknown pose {start!r} (known: {', '.join(sorted(poses)) or 'none'})")
            start_q = poses[start]
        else:
            start_q = np.radians(np.array(r.numbers(start, f"{key}.start", 6)))
        arms[name] = ArmConfig(name, urdf, base, poses, start_q)
    if not arms:
        raise r.fail("arms", "the cell needs at least one arm")
    return arms


def _check_symbol(r: _Reader, symbol: str, key: str) -> None:
    if symbol in RESERVED_CONSTANTS:
        raise r.fail(key, f"{symbol!r} is reserved (curr = the current pose, null = unused parameter)")
    if not symbol[:1].islower() or not all(c.isalnum() or c == "_" for c in symbol):
        raise r.fail(key, f"{symbol!r} is not an AgentSpeak constant (lower-case letter, then letters, digits, _)")


_BODY_KEYS = ["shape", "size", "type", "pose", "parent", "symbol", "class", "movable", "epc", "volume_m3"]


def _parse_bodies(r: _Reader, value: Any, catalog: Catalog, arms: Mapping[str, ArmConfig]) -> tuple[BodyConfig, ...]:
    raw = r.table(value, "bodies")
    out: list[BodyConfig] = []
    symbols_of_arms = set(arms)
    names = set(raw)
    for name, b in raw.items():
        key = f"bodies.{_quote(name)}"
        if name in arms or name.split("/")[0] in arms:
            raise r.fail(key, f"body name {name!r} clashes with arm {name.split('/')[0]!r}")
        b = r.table(b, key, _BODY_KEYS)
        type_spec: TypeSpec | None = None
        if "type" in b:
            tname = r.string(b["type"], f"{key}.type")
            type_spec = catalog.types.get(tname)
            if type_spec is None:
                raise r.fail(f"{key}.type", f"unknown type {tname!r} (known: {', '.join(sorted(catalog.types))})")
        if "shape" in b or "size" in b:
            shape = r.shape(b.get("shape"), b.get("size"), key)
        elif type_spec is not None:
            shape = type_spec.shape
        else:
            raise r.fail(key, "needs `shape` and `size`, or a catalog `type`")
        cls = r.string(b["class"], f"{key}.class") if "class" in b else (type_spec.cls if type_spec else "obstacle")
        movable = r.boolean(b["movable"], f"{key}.movable") if "movable" in b else cls in _CLASSES_MOVABLE
        parent = r.string(b["parent"], f"{key}.parent") if "parent" in b else None
        if parent is not None and parent not in names and parent not in arms:
            raise r.fail(f"{key}.parent", f"unknown body or arm {parent!r}")
        if parent == name:
            raise r.fail(f"{key}.parent", "a body cannot be its own parent")
        pose = r.pose(b["pose"], f"{key}.pose") if "pose" in b else None
        if pose is None:
            if parent is None:
                raise r.fail(f"{key}.pose", "missing (a body without a parent needs a world pose)")
            if parent in arms and (type_spec is None or type_spec.mount_pose is None):
                raise r.fail(f"{key}.pose", f"missing (only a gripper type has a mount pose on {parent})")
            if parent not in arms and raw.get(parent, {}).get("class") != "slot":
                raise r.fail(f"{key}.pose", f"missing (a pose relative to {parent!r} is needed unless it is a slot)")
        if parent is not None and not movable:
            raise r.fail(f"{key}.parent", "only a movable body can have a parent")
        symbol = r.string(b["symbol"], f"{key}.symbol") if "symbol" in b else None
        if symbol is not None:
            _check_symbol(r, symbol, f"{key}.symbol")
            if symbol in symbols_of_arms:
                raise r.fail(f"{key}.symbol", f"{symbol!r} is an arm's symbol")
        epc = r.string(b["epc"], f"{key}.epc") if "epc" in b else None
        vol = r.number(b["volume_m3"], f"{key}.volume_m3", positive=True) if "volume_m3" in b else (type_spec.volume_m3 if type_spec else None)
        out.append(BodyConfig(name, shape, cls, movable, pose, parent, symbol, type_spec.name if type_spec else None, epc, vol))
    _check_tree(r, out, arms)
    _check_symbol_map(r, out)
    return tuple(out)


def _quote(name: str) -> str:
    return f'"{name}"' if not all(c.isalnum() or c == "_" for c in name) else name


def _check_tree(r: _Reader, bodies: Sequence[BodyConfig], arms: Mapping[str, ArmConfig]) -> None:
    parent_of = {b.name: b.parent for b in bodies}
    for b in bodies:
        seen = {b.name}
        p = b.parent
        while p is not None and p not in arms:
            if p in seen:
                raise r.fail(f"bodies.{_quote(b.name)}.parent", f"attachment cycle through {p!r}")
            seen.add(p)
            p = parent_of.get(p)
    for arm in arms:
        tools = [b.name for b in bodies if b.parent == arm]
        if len(tools) > 1:
            raise r.fail(f"bodies.{_quote(tools[1])}.parent", f"{arm} already holds {tools[0]} (one tool per flange)")
    for b in bodies:
        if b.parent is not None and b.parent not in arms:
            siblings = [c.name for c in bodies if c.parent == b.parent and c.pose is None]
            if len(siblings) > 1:
                raise r.fail(f"bodies.{_quote(siblings[1])}.parent", f"slot {b.parent!r} already holds {siblings[0]}")


def _check_symbol_map(r: _Reader, bodies: Sequence[BodyConfig]) -> None:
    # Several bodies may share a symbol (a surjection), but a movable object and a static one may not:
    # the object would then be half movable, and att/obs facts would be ill-defined.
    first: dict[str, BodyConfig] = {}
    for b in bodies:
        if b.symbol is None:
            continue
        prev = first.setdefault(b.symbol, b)
        if prev is b:
            continue
        if prev.movable != b.movable:
            raise r.fail(f"bodies.{_quote(b.name)}.symbol", f"{b.symbol!r} maps both movable and static bodies")
        if b.movable:
            raise r.fail(f"bodies.{_quote(b.name)}.symbol", f"{b.symbol!r} names more than one movable body ({prev.name} too)")


def _parse_predicates(r: _Reader, value: Any, catalog: Catalog) -> dict[str, PredicateConfig]:
    out: dict[str, PredicateConfig] = {}
    for name, p in r.table(value, "predicates").items():
        key = f"predicates.{name}"
        if not name[:1].islower():
            raise r.fail(key, f"predicate name {name!r} must start with a lower-case letter")
        p = r.table(p, key, ["params", "arm", "target", "gripper", "held", "goals", "phi_true", "phi_false"])
        params = r.strings(p.get("params"), f"{key}.params")
        if len(set(params)) != len(params):
            raise r.fail(f"{key}.params", f"repeated parameter in {list(params)}")

        def index(role: str, required: bool) -> int | None:
            if role not in p:
                if required:
                    raise r.fail(f"{key}.{role}", "missing (which parameter it is)")
                return None
            v = r.string(p[role], f"{key}.{role}")
            if v not in params:
                raise r.fail(f"{key}.{role}", f"{v!r} is not one of the params {list(params)}")
            return params.index(v)

        arm_i = index("arm", True)
        target_i = index("target", True)
        gripper_i = index("gripper", False)
        held_i = index("held", False)
        curr_i = params.index("curr") if "curr" in params else None
        assert arm_i is not None and target_i is not None
        goals = []
        raw_goals = p.get("goals", [])
        if not isinstance(raw_goals, list):
            raise r.fail(f"{key}.goals", "expected an array of tables ([[predicates.P.goals]])")
        for gi, g in enumerate(raw_goals):
            goals.append(_parse_goal(r, g, f"{key}.goals[{gi}]", catalog, gripper_i is not None, held_i is not None))
        phi_t = r.strings(p.get("phi_true", []), f"{key}.phi_true")
        phi_f = r.strings(p.get("phi_false", []), f"{key}.phi_false")
        out[name] = PredicateConfig(name, params, arm_i, target_i, curr_i, gripper_i, held_i, tuple(goals), phi_t, phi_f)
    return out


def _parse_goal(r: _Reader, g: Any, key: str, catalog: Catalog, has_gripper: bool, has_held: bool) -> GoalSpec:
    g = r.table(g, key, ["target", "target_type", "target_class", "anchor", "tool0", "tcp", "held", "yaw_deg"])
    targets = r.strings(g.get("target", []), f"{key}.target", allow_single=True)
    types = r.strings(g.get("target_type", []), f"{key}.target_type", allow_single=True)
    classes = r.strings(g.get("target_class", []), f"{key}.target_class", allow_single=True)
    for t in types:
        if t not in catalog.types:
            raise r.fail(f"{key}.target_type", f"unknown type {t!r} (known: {', '.join(sorted(catalog.types))})")
    if not (targets or types or classes):
        raise r.fail(key, "needs `target`, `target_type` or `target_class`")
    anchor = r.string(g.get("anchor", "top"), f"{key}.anchor")
    if anchor not in _ANCHORS:
        raise r.fail(f"{key}.anchor", f"expected one of {', '.join(_ANCHORS)}, got {anchor!r}")
    frames = [f for f in _GOAL_FRAMES if f in g]
    if len(frames) != 1:
        raise r.fail(key, f"needs exactly one of {', '.join(_GOAL_FRAMES)} (got {', '.join(frames) or 'none'})")
    frame = frames[0]
    if frame == "tcp" and not has_gripper:
        raise r.fail(f"{key}.tcp", "tcp goals need a `gripper` parameter")
    if frame == "held" and not has_held:
        raise r.fail(f"{key}.held", "held goals need a `held` parameter")
    raw = g[frame]
    if not isinstance(raw, list) or not raw:
        raise r.fail(f"{key}.{frame}", "expected a non-empty list of poses [x, y, z, roll, pitch, yaw]")
    poses = tuple(r.pose(v, f"{key}.{frame}[{i}]") for i, v in enumerate(raw))
    yaws = g.get("yaw_deg", [0])
    if not isinstance(yaws, list) or not yaws:
        raise r.fail(f"{key}.yaw_deg", f"expected a list of angles, got {_show(yaws)}")
    yaws_rad = tuple(math.radians(r.number(y, f"{key}.yaw_deg[{i}]")) for i, y in enumerate(yaws))
    return GoalSpec(targets, types, classes, anchor, frame, poses, yaws_rad, key)


class UnknownEpc(GeobdiError):
    """An RFID tag whose EPC is not in the catalog."""

    def __init__(self, epc: str, catalog_path: str) -> None:
        self.epc = epc
        super().__init__(f"EPC {epc!r} is not in the catalog {catalog_path}")
