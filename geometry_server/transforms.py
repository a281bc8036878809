"""4x4 homogeneous pose helpers (float64 numpy arrays): build, invert, compare, convert."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

__all__ = [
    "identity",
    "from_xyz_rpy",
    "from_xyz_rpy_deg",
    "from_rotation_translation",
    "translation",
    "rotation",
    "to_xyz_rpy",
    "rot_x",
    "rot_y",
    "rot_z",
    "rpy_to_matrix",
    "matrix_to_rpy",
    "invert",
    "relative",
    "pose_distance",
    "poses_close",
]


def identity() -> np.ndarray:
    """A fresh 4x4 identity pose."""
    return np.eye(4)


def rot_x(angle_rad: float) -> np.ndarray:
    c, s = np.cos(angle_rad), np.sin(angle_rad)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def rot_y(angle_rad: float) -> np.ndarray:
    c, s = np.cos(angle_rad), np.sin(angle_rad)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def rot_z(angle_rad: float) -> np.ndarray:
    c, s = np.cos(angle_rad), np.sin(angle_rad)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def rpy_to_matrix(roll_rad: float, pitch_rad: float, yaw_rad: float) -> np.ndarray:
    """URDF convention: fixed-axis roll about x, then pitch about y, then yaw about z (R = Rz Ry Rx)."""
    return rot_z(yaw_rad) @ rot_y(pitch_rad) @ rot_x(roll_rad)


def matrix_to_rpy(rot: np.ndarray) -> tuple[float, float, float]:
    """Inverse of rpy_to_matrix; at the pitch = ±90° singularity roll is set to 0 and yaw takes it all."""
    r = np.asarray(rot, dtype=float)
    pitch = float(np.arctan2(-r[2, 0], np.hypot(r[0, 0], r[1, 0])))
    if np.hypot(r[0, 0], r[1, 0]) < 1e-9:
        roll = 0.0
        yaw = float(np.arctan2(-r[0, 1], r[1, 1]))
    else:
        roll = float(np.arctan2(r[2, 1], r[2, 2]))
        yaw = float(np.arctan2(r[1, 0], r[0, 0]))
    return roll, pitch, yaw


def from_rotation_translation(rot: np.ndarray, xyz: Sequence[float] | np.ndarray) -> np.ndarray:
    t = np.eye(4)
    t[:3, :3] = rot
    t[:3, 3] = xyz
    return t


def from_xyz_rpy(
    xyz: Sequence[float] | np.ndarray = (0.0, 0.0, 0.0),
    rpy_rad: Sequence[float] | np.ndarray = (0.0, 0.0, 0.0),
) -> np.ndarray:
    """Pose from a translation (m) and URDF roll/pitch/yaw (rad)."""
    r, p, y = (float(v) for v in rpy_rad)
    return from_rotation_translation(rpy_to_matrix(r, p, y), xyz)


def from_xyz_rpy_deg(
    xyz: Sequence[float] | np.ndarray = (0.0, 0.0, 0.0),
    rpy_deg: Sequence[float] | np.ndarray = (0.0, 0.0, 0.0),
) -> np.ndarray:
    """Same as from_xyz_rpy with angles in degrees (the unit configs are written in)."""
    return from_xyz_rpy(xyz, np.radians(np.asarray(rpy_deg, dtype=float)))


def translation(pose: np.ndarray) -> np.ndarray:
    return np.array(pose[:3, 3], dtype=float)


def rotation(pose: np.ndarray) -> np.ndarray:
    return np.array(pose[:3, :3], dtype=float)


def to_xyz_rpy(pose: np.ndarray) -> tuple[np.ndarray, tuple[float, float, float]]:
    return translation(pose), matrix_to_rpy(pose[:3, :3])


def invert(pose: np.ndarray) -> np.ndarray:
    """Inverse of a rigid transform, using the transpose (cheaper and exacter than np.linalg.inv)."""
    r = pose[:3, :3]
    out = np.eye(4)
    out[:3, :3] = r.T
    out[:3, 3] = -r.T @ pose[:3, 3]
    return out


def relative(parent: np.ndarray, child: np.ndarray) -> np.ndarray:
    """The pose of `child` in the frame of `parent` (both world poses): parent^-1 @ child."""
    return invert(parent) @ child


def pose_distance(a: np.ndarray, b: np.ndarray) -> tuple[float, float]:
    """(translation distance in m, rotation angle in rad) between two poses."""
    dt = float(np.linalg.norm(a[:3, 3] - b[:3, 3]))
    r = a[:3, :3].T @ b[:3, :3]
    cos = np.clip((np.trace(r) - 1.0) / 2.0, -1.0, 1.0)
    return dt, float(np.arccos(cos))


def poses_close(a: np.ndarray, b: np.ndarray, tol_m: float = 1e-6, tol_rad: float = 1e-6) -> bool:
    dt, dr = pose_distance(a, b)
    return dt <= tol_m and dr <= tol_rad
