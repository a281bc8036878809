"""KUKA arm kinematics on pinocchio: URDF load with a base pose, forward kinematics, damped-least-squares IK.

API (the G1/G2 contract, /work/notes/geometry-interface.md):
    ArmSpec(name, urdf_path, base_pose)          load_arm(spec) -> Arm       arm_from_urdf_text(name, text, base_pose)
    Arm.name, .lower, .upper, .vmax_rad_s, .link_names ("k1/base_link".."k1/link_6"), .base_pose
    Arm.adjacent_pairs, .self_collision_excluded (adjacent + BOX_OVERLAP_PAIRS, frozensets of link names)
    Arm.link_poses(q) -> {link name: world pose of the link frame}
    Arm.collision_boxes(q) -> {link name: (Shape, world pose of the shape centre)}
    Arm.tool_pose(q), Arm.flange_pose(q)          world poses of tool0 and the flange
    Arm.ik(target, seed, rng, options) -> IkResult(ok, q, iterations, error, error_m, error_rad, restarts, reason)
    Arm.ik_solutions(target, seed, rng, max_solutions, options, accept) -> list of distinct joint vectors
    Arm.copy()                                    same model, fresh pinocchio Data (one per thread)

Thread safety: an Arm owns one pinocchio Data scratch buffer, so one Arm must not be used from two
threads at once; `copy()` is cheap (the Model is shared read-only, only Data is new).
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pinocchio as pin

from bus.errors import GeobdiError
from geometry_server.budget import Budget
from geometry_server.shapes import Shape

__all__ = [
    "ArmSpec",
    "Arm",
    "IkOptions",
    "IkResult",
    "RobotModelError",
    "load_arm",
    "arm_from_urdf_text",
    "DEFAULT_URDF",
    "LINKS",
    "BOX_OVERLAP_PAIRS",
    "TOOL_FRAME",
    "FLANGE_FRAME",
]

log = logging.getLogger(__name__)

DEFAULT_URDF = Path(__file__).resolve().parent.parent / "configs" / "robots" / "kr6r900sixx.urdf"
LINKS = ("base_link", "link_1", "link_2", "link_3", "link_4", "link_5", "link_6")
TOOL_FRAME = "tool0"
FLANGE_FRAME = "flange"
# Links two apart whose *bounding boxes* overlap around the joint between them although the real links
# are built not to touch there (link_4's fork straddles the 8 cm link_5; link_2's elbow end vs the back of
# link_4): with boxes they "collide" in ~65% / ~70% of random configurations, so, like the "Never" entries
# of a MoveIt SRDF, they are left out of self-collision together with the adjacent pairs.
BOX_OVERLAP_PAIRS = (("link_2", "link_4"), ("link_4", "link_6"))


class RobotModelError(GeobdiError):
    """The URDF does not describe the 6-joint serial arm the engine expects."""

    def __init__(self, source: str, problem: str) -> None:
        self.source = source
        self.problem = problem
        super().__init__(f"{source}: {problem}")


@dataclass(frozen=True, slots=True)
class ArmSpec:
    """What the world config says about one arm: its name, its URDF, its base pose in the world (4x4)."""

    name: str
    urdf_path: Path = DEFAULT_URDF
    base_pose: np.ndarray = field(default_factory=lambda: np.eye(4))


@dataclass(frozen=True, slots=True)
class IkOptions:
    """Damped least squares: q += step * J^T (J J^T + damping I)^-1 e, clipped to the joint limits."""

    max_iterations: int = 60
    max_restarts: int = 10  # random restarts after the attempt from the seed
    tolerance_m: float = 1e-4
    tolerance_rad: float = 1e-3
    damping: float = 1e-4
    max_step_rad: float = 0.5  # per-iteration cap on |dq|; keeps far-from-goal steps from overshooting
    near_seed_sigma_rad: float = 0.3  # the first restarts perturb the seed before going uniform


@dataclass(frozen=True, slots=True)
class IkResult:
    """Outcome of one IK query; `q` is the best joint vector found even when `ok` is False."""

    ok: bool
    q: np.ndarray
    iterations: int
    error: float  # error_m + error_rad, a single number to rank attempts by
    error_m: float
    error_rad: float
    restarts: int
    reason: str = ""


def load_arm(spec: ArmSpec) -> Arm:
    """Read the URDF file of `spec` and build the Arm (the only file I/O of this module)."""
    path = Path(spec.urdf_path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise RobotModelError(str(path), f"cannot read URDF: {exc}") from exc
    return arm_from_urdf_text(spec.name, text, spec.base_pose, source=str(path))


def arm_from_urdf_text(name: str, urdf_text: str, base_pose: np.ndarray | None = None, source: str = "<urdf>") -> Arm:
    try:
        model = pin.buildModelFromXML(urdf_text)
        geom = pin.buildGeomFromUrdfString(model, urdf_text, pin.GeometryType.COLLISION)
    except Exception as exc:  # pinocchio raises plain RuntimeError/ValueError on bad XML
        raise RobotModelError(source, f"pinocchio could not build the model: {exc}") from exc
    return Arm(name, model, geom, np.eye(4) if base_pose is None else np.asarray(base_pose, dtype=float), source)


class Arm:
    """One arm: a pinocchio model whose universe frame is the world (the base pose is baked in)."""

    def __init__(self, name: str, model: pin.Model, geom: pin.GeometryModel, base_pose: np.ndarray, source: str = "<urdf>") -> None:
        if model.nq != 6 or model.nv != 6:
            raise RobotModelError(source, f"expected 6 joints, got nq={model.nq}")
        for frame in (*LINKS, FLANGE_FRAME, TOOL_FRAME):
            if not model.existFrame(frame):
                raise RobotModelError(source, f"missing frame {frame!r}")
        self.name = name
        self.base_pose = np.array(base_pose, dtype=float)
        self.model = _with_base(model, self.base_pose)
        self.data = self.model.createData()
        self.lower = np.array(self.model.lowerPositionLimit, dtype=float)
        self.upper = np.array(self.model.upperPositionLimit, dtype=float)
        self.vmax_rad_s = np.array(self.model.velocityLimit, dtype=float)
        self.link_names = tuple(f"{name}/{link}" for link in LINKS)
        self._link_frame_ids = tuple(self.model.getFrameId(link) for link in LINKS)
        self._tool_id = self.model.getFrameId(TOOL_FRAME)
        self._flange_id = self.model.getFrameId(FLANGE_FRAME)
        # The flange->tool0 offset, so attached bodies can be given relative to tool0 but hang on joint 6.
        self.tool_in_joint6 = np.array(self.model.frames[self._tool_id].placement.homogeneous)
        # Joint 1's origin (a1 does not move it) and a bound on how far tool0 can get from it: IK rejects
        # targets beyond it at once.
        self._shoulder = np.array(self.model.jointPlacements[1].translation)
        self._reach_m = sum(float(np.linalg.norm(self.model.jointPlacements[j].translation)) for j in range(2, self.model.njoints)) \
            + float(np.linalg.norm(self.tool_in_joint6[:3, 3])) + 1e-6
        self.joint_of_link = {f"{name}/{link}": int(self.model.frames[fid].parentJoint) for link, fid in zip(LINKS, self._link_frame_ids)}
        self.link_shapes: dict[str, tuple[Shape, np.ndarray]] = {}
        for obj in geom.geometryObjects:
            link = self.model.frames[obj.parentFrame].name
            if link not in LINKS:
                continue
            if not hasattr(obj.geometry, "halfSide"):
                raise RobotModelError(source, f"collision geometry of {link} is not a box")
            size = tuple(float(2.0 * h) for h in obj.geometry.halfSide)
            # Offset of the shape relative to its link frame (geometry placement is relative to the joint).
            frame_in_joint = self.model.frames[obj.parentFrame].placement
            offset = (frame_in_joint.inverse() * _base_fix(obj, self.model, self.base_pose)).homogeneous
            self.link_shapes[f"{name}/{link}"] = (Shape("box", size), np.array(offset))
        missing = [n for n in self.link_names if n not in self.link_shapes]
        if missing:
            raise RobotModelError(source, f"links without a collision box: {missing}")
        # Parent/child links: they always touch at the joint, so self-collision skips these pairs.
        self.adjacent_pairs = tuple((self.link_names[i], self.link_names[i + 1]) for i in range(len(LINKS) - 1))
        self.self_collision_excluded = frozenset(
            [frozenset(p) for p in self.adjacent_pairs] + [frozenset((f"{name}/{a}", f"{name}/{b}")) for a, b in BOX_OVERLAP_PAIRS]
        )
        self._source = source

    def copy(self) -> Arm:
        """Same model (shared, read-only), own Data: use one copy per thread."""
        other = object.__new__(Arm)
        for slot, value in self.__dict__.items():
            other.__dict__[slot] = value
        other.data = self.model.createData()
        return other

    def __repr__(self) -> str:
        return f"Arm({self.name!r}, base at {np.round(self.base_pose[:3, 3], 3).tolist()})"

    # ---- forward kinematics -------------------------------------------------------------------
    def _fk(self, q: np.ndarray) -> None:
        pin.framesForwardKinematics(self.model, self.data, np.asarray(q, dtype=float))

    def link_poses(self, q: np.ndarray) -> dict[str, np.ndarray]:
        """World pose of each link frame at q, keyed "<arm>/<link>"."""
        self._fk(q)
        return {n: np.array(self.data.oMf[fid].homogeneous) for n, fid in zip(self.link_names, self._link_frame_ids)}

    def collision_boxes(self, q: np.ndarray) -> dict[str, tuple[Shape, np.ndarray]]:
        """World pose of each link's collision box centre at q, with its Shape."""
        poses = self.link_poses(q)
        return {n: (shape, poses[n] @ off) for n, (shape, off) in self.link_shapes.items()}

    def tool_pose(self, q: np.ndarray) -> np.ndarray:
        self._fk(q)
        return np.array(self.data.oMf[self._tool_id].homogeneous)

    def flange_pose(self, q: np.ndarray) -> np.ndarray:
        self._fk(q)
        return np.array(self.data.oMf[self._flange_id].homogeneous)

    # ---- joint-space helpers ------------------------------------------------------------------
    def clip(self, q: np.ndarray) -> np.ndarray:
        return np.clip(np.asarray(q, dtype=float), self.lower, self.upper)

    def within_limits(self, q: np.ndarray, tol_rad: float = 1e-9) -> bool:
        q = np.asarray(q, dtype=float)
        return bool(np.all(q >= self.lower - tol_rad) and np.all(q <= self.upper + tol_rad))

    def random_q(self, rng: np.random.Generator) -> np.ndarray:
        return rng.uniform(self.lower, self.upper)

    # ---- inverse kinematics -------------------------------------------------------------------
    def ik(self, target: np.ndarray, seed: np.ndarray, rng: np.random.Generator, options: IkOptions = IkOptions()) -> IkResult:
        """tool0 to `target` (world 4x4): first from `seed` (the current pose), then restarts from rng."""
        beyond = self._out_of_reach(target)
        if beyond is not None:
            gap_m, why = beyond
            return IkResult(False, self.clip(seed), 0, gap_m, gap_m, float("inf"), 0, f"no solution: {why}")
        goal = pin.SE3(np.asarray(target, dtype=float))
        seed = self.clip(seed)
        best: tuple[float, np.ndarray, float, float] | None = None
        total_iters = 0
        for attempt in range(options.max_restarts + 1):
            q0 = seed if attempt == 0 else self._restart_seed(seed, attempt, rng, options)
            q, iters, em, er = self._dls(goal, q0, options)
            total_iters += iters
            if em <= options.tolerance_m and er <= options.tolerance_rad:
                return IkResult(True, q, total_iters, em + er, em, er, attempt)
            if best is None or em + er < best[0]:
                best = (em + er, q, em, er)
        assert best is not None
        reason = f"no solution within {options.tolerance_m} m / {options.tolerance_rad} rad after {options.max_restarts} restarts (best {best[2]:.3g} m, {best[3]:.3g} rad)"
        return IkResult(False, best[1], total_iters, best[0], best[2], best[3], options.max_restarts, reason)

    def ik_solutions(
        self,
        target: np.ndarray,
        seed: np.ndarray,
        rng: np.random.Generator,
        max_solutions: int = 4,
        options: IkOptions = IkOptions(),
        accept: Callable[[np.ndarray], bool] | None = None,
        min_separation_rad: float = 0.1,
        budget: Budget | None = None,
    ) -> list[np.ndarray]:
        """Up to `max_solutions` distinct IK solutions (goal states for GoalStates), nearest the seed first.

        Runs 1 + options.max_restarts attempts in total; `accept` (e.g. a collision check) filters them;
        `budget` is checked before each attempt (geometry_server.budget raises when it is spent).
        """
        if self._out_of_reach(target) is not None:
            return []  # an absurd or far target has no solution (and would only make the iteration overflow)
        goal = pin.SE3(np.asarray(target, dtype=float))
        seed = self.clip(seed)
        found: list[np.ndarray] = []
        for attempt in range(options.max_restarts + 1):
            if budget is not None:
                budget.check("inverse kinematics")
            q0 = seed if attempt == 0 else self._restart_seed(seed, attempt, rng, options)
            q, _, em, er = self._dls(goal, q0, options)
            if em > options.tolerance_m or er > options.tolerance_rad:
                continue
            if any(np.max(np.abs(q - f)) < min_separation_rad for f in found):
                continue
            if accept is not None and not accept(q):
                continue
            found.append(q)
            if len(found) >= max_solutions:
                break
        found.sort(key=lambda f: float(np.linalg.norm(f - seed)))
        return found

    def _restart_seed(self, seed: np.ndarray, attempt: int, rng: np.random.Generator, options: IkOptions) -> np.ndarray:
        # Perturbing the current pose first keeps solutions in the arm's current "elbow/wrist" branch,
        # which gives short motions; uniform samples then reach the other branches.
        if attempt <= 2:
            return self.clip(seed + rng.normal(0.0, options.near_seed_sigma_rad, size=6))
        return self.random_q(rng)

    def _out_of_reach(self, target: np.ndarray) -> tuple[float, str] | None:
        """None for a finite pose within the sum of the link lengths from joint 1; else (a lower bound of the
        position error, why): such a target has no solution."""
        if not _finite_pose(target):
            return float("inf"), "the target is not a finite pose"
        offset = np.asarray(target, dtype=float)[:3, 3] - self._shoulder
        # the largest component first: squaring 1e300 (as the norm does) would overflow
        d = float(np.max(np.abs(offset)))
        if d <= self._reach_m:
            d = float(np.linalg.norm(offset))
        if d > self._reach_m:
            return d - self._reach_m, f"the target is {d:.4g} m from joint a1, beyond the arm's reach of {self._reach_m:.3f} m"
        return None

    def _dls(self, goal: pin.SE3, q0: np.ndarray, options: IkOptions) -> tuple[np.ndarray, int, float, float]:
        with np.errstate(over="ignore", invalid="ignore"):  # non-finite values are caught below, not printed
            return self._dls_steps(goal, q0, options)

    def _dls_steps(self, goal: pin.SE3, q0: np.ndarray, options: IkOptions) -> tuple[np.ndarray, int, float, float]:
        model, data, fid = self.model, self.data, self._tool_id
        q = q0.copy()
        eye6 = np.eye(6)
        em = er = float("inf")
        for it in range(options.max_iterations + 1):
            pin.framesForwardKinematics(model, data, q)
            current = data.oMf[fid]
            em = float(np.linalg.norm(current.translation - goal.translation))
            er = float(np.linalg.norm(pin.log3(current.rotation.T @ goal.rotation)))
            if not (math.isfinite(em) and math.isfinite(er)):
                return q, it, float("inf"), float("inf")  # a non-finite value is no solution, whatever caused it
            if em <= options.tolerance_m and er <= options.tolerance_rad:
                return q, it, em, er
            if it == options.max_iterations:
                break
            i_m_d = current.actInv(goal)
            err = pin.log6(i_m_d).vector
            jac = pin.Jlog6(i_m_d.inverse()) @ pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL)
            dq = jac.T @ np.linalg.solve(jac @ jac.T + options.damping * eye6, err)
            norm = float(np.max(np.abs(dq)))
            if not math.isfinite(norm):
                return q, it, float("inf"), float("inf")
            if norm > options.max_step_rad:
                dq *= options.max_step_rad / norm
            q = np.clip(pin.integrate(model, q, dq), self.lower, self.upper)
        return q, options.max_iterations, em, er


def _finite_pose(pose: np.ndarray) -> bool:
    """A 4x4 pose with finite entries and a rotation part that is one (IK on anything else is meaningless)."""
    p = np.asarray(pose, dtype=float)
    if p.shape != (4, 4) or not np.all(np.isfinite(p)):
        return False
    r = p[:3, :3]
    return bool(np.allclose(r.T @ r, np.eye(3), atol=1e-6))


def _with_base(model: pin.Model, base_pose: np.ndarray) -> pin.Model:
    """A copy of `model` whose universe is the world: everything hanging on joint 0 is moved by base_pose."""
    out = pin.Model(model)
    base = pin.SE3(base_pose)
    for j in range(1, out.njoints):
        if out.parents[j] == 0:
            out.jointPlacements[j] = base * out.jointPlacements[j]
    for f in range(out.nframes):
        frame = out.frames[f]
        if frame.parentJoint == 0 and frame.name != "universe":
            frame.placement = base * frame.placement
            out.frames[f] = frame
    return out


def _base_fix(obj: pin.GeometryObject, model: pin.Model, base_pose: np.ndarray) -> pin.SE3:
    # Geometry placements are relative to the parent joint; for joint 0 (base_link) that is the world,
    # so the shift by the base pose applied to the frames must be applied here as well.
    if obj.parentJoint == 0:
        return pin.SE3(base_pose) * obj.placement
    return obj.placement
