"""Rigid poses in the world frame: metres, unit quaternions ``(x, y, z, w)`` (PyBullet's order).

Pure numpy, so poses can be built and composed without a physics client.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

from skillgraph.robot import Placement

Vec3 = tuple[float, float, float]
Quat = tuple[float, float, float, float]

IDENTITY_QUAT: Quat = (0.0, 0.0, 0.0, 1.0)


def quat_from_rpy(roll: float, pitch: float, yaw: float) -> Quat:
    """Quaternion ``(x, y, z, w)`` of the fixed-axis rotation R = Rz(yaw) Ry(pitch) Rx(roll)."""
    cr, sr = np.cos(roll / 2), np.sin(roll / 2)
    cp, sp = np.cos(pitch / 2), np.sin(pitch / 2)
    cy, sy = np.cos(yaw / 2), np.sin(yaw / 2)
    return (
        float(sr * cp * cy - cr * sp * sy),
        float(cr * sp * cy + sr * cp * sy),
        float(cr * cp * sy - sr * sp * cy),
        float(cr * cp * cy + sr * sp * sy),
    )


def quat_to_matrix(q: Sequence[float]) -> np.ndarray:
    """3x3 rotation matrix of a quaternion ``(x, y, z, w)`` (normalised first)."""
    x, y, z, w = np.asarray(q, dtype=float) / np.linalg.norm(q)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def matrix_to_quat(r: np.ndarray) -> Quat:
    """Quaternion ``(x, y, z, w)`` with w >= 0 of a 3x3 rotation matrix."""
    m = np.asarray(r, dtype=float)
    t = np.trace(m)
    if t > 0:
        s = 2.0 * np.sqrt(t + 1.0)
        q = [(m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s, s / 4]
    else:
        i = int(np.argmax(np.diag(m)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * np.sqrt(1.0 + m[i, i] - m[j, j] - m[k, k])
        q = [0.0, 0.0, 0.0, (m[k, j] - m[j, k]) / s]
        q[i] = s / 4
        q[j] = (m[j, i] + m[i, j]) / s
        q[k] = (m[k, i] + m[i, k]) / s
    q = np.asarray(q) / np.linalg.norm(q)
    if q[3] < 0:
        q = -q
    return (float(q[0]), float(q[1]), float(q[2]), float(q[3]))


class Pose(NamedTuple):
    """A pose: ``position`` in metres, ``orientation`` a unit quaternion ``(x, y, z, w)``."""

    position: Vec3
    orientation: Quat = (0.0, 0.0, 0.0, 1.0)

    @classmethod
    def from_xyz_rpy(cls, xyz: Sequence[float], rpy: Sequence[float] = (0, 0, 0)) -> Pose:
        """Build from a position (m) and roll-pitch-yaw (rad)."""
        return cls(_vec3(xyz), quat_from_rpy(*rpy))

    @classmethod
    def from_matrix(cls, t: np.ndarray) -> Pose:
        """Build from a 4x4 homogeneous transform."""
        t = np.asarray(t, dtype=float)
        return cls(_vec3(t[:3, 3]), matrix_to_quat(t[:3, :3]))

    @classmethod
    def from_placement(cls, placement: Placement) -> Pose:
        """Build from a profile :class:`~skillgraph.robot.Placement`."""
        return cls.from_xyz_rpy(placement.position, placement.rpy)

    def matrix(self) -> np.ndarray:
        """Return the 4x4 homogeneous transform of this pose."""
        t = np.eye(4)
        t[:3, :3] = quat_to_matrix(self.orientation)
        t[:3, 3] = self.position
        return t

    def rotation(self) -> np.ndarray:
        """Return the 3x3 rotation matrix of this pose."""
        return quat_to_matrix(self.orientation)

    def yaw(self) -> float:
        """Heading (rad) of the pose's +x axis projected on the world xy plane."""
        r = self.rotation()
        return float(np.arctan2(r[1, 0], r[0, 0]))

    def __matmul__(self, other: Pose) -> Pose:  # type: ignore[override]
        """Compose: ``a @ b`` is ``b`` expressed in ``a``'s frame, brought to the world."""
        return Pose.from_matrix(self.matrix() @ other.matrix())


def look_at(
    eye: Sequence[float], target: Sequence[float], up: Sequence[float] = (0.0, 0.0, 1.0)
) -> np.ndarray:
    """4x4 world transform of a camera optical frame (ROS: +z forward, +x right, +y down).

    Args:
        eye: camera position (m).
        target: the point the optical axis passes through (m).
        up: world direction that appears up in the image; must not be parallel to the view.

    Raises:
        ValueError: if ``eye == target`` or ``up`` is parallel to the viewing direction.

    """
    eye_v, target_v = np.asarray(eye, float), np.asarray(target, float)
    z = target_v - eye_v
    if np.linalg.norm(z) < 1e-9:
        raise ValueError(f"look_at: eye and target coincide at {eye_v.tolist()}")
    z /= np.linalg.norm(z)
    x = np.cross(z, np.asarray(up, float))  # right = forward x up
    if np.linalg.norm(x) < 1e-9:
        raise ValueError(f"look_at: up {list(up)} is parallel to the view direction {z.tolist()}")
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    t = np.eye(4)
    t[:3, 0], t[:3, 1], t[:3, 2], t[:3, 3] = x, y, z, eye_v
    return t


def _vec3(v: Sequence[float]) -> Vec3:
    return (float(v[0]), float(v[1]), float(v[2]))
