"""A calibrated pinhole camera: pixels to rays, and rays onto the table plane.

The robot knows where its camera is (forward kinematics of the mount frame) and where the table
surface is (the profile's workspace), so a single RGB frame gives metric geometry: the lowest pixels
of an object's mask meet the table at its footprint, and the vertical line through the footprint
meets the ray of the mask's top pixel at the object's height. This is the "apparent thickness" the
shape rules read.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np


class PinholeCamera(NamedTuple):
    """Intrinsics in pixels and the optical frame's pose in the world (ROS: +z forward, +y down)."""

    fx: float
    fy: float
    cx: float
    cy: float
    width: int
    height: int
    world_from_camera: np.ndarray  # 4x4

    @staticmethod
    def from_fov(width: int, height: int, fov_y_deg: float, world_from_camera: np.ndarray) -> PinholeCamera:
        fy = 0.5 * height / np.tan(np.radians(fov_y_deg) / 2)
        return PinholeCamera(fy, fy, width / 2.0, height / 2.0, width, height,
                             np.asarray(world_from_camera, dtype=float))

    @staticmethod
    def from_opencv(fx: float, fy: float, cx: float, cy: float, width: int, height: int,
                    world_from_camera: np.ndarray) -> PinholeCamera:
        """Return the camera of intrinsics in OpenCV's convention (pixel ``i``'s centre at
        coordinate ``i``), as ``skillgraph.sim.camera.Intrinsics`` are.

        This model's pixel ``i`` spans ``[i, i + 1]`` (its ray goes through ``i + 0.5``), so
        the principal point moves half a pixel. Taken as they are, the rays were half a pixel
        off: the humanoid's head camera put every face and footprint 0.9 mm toward the world's
        -x and 0.8 mm toward its -y (the tissues of bar seeds 100000-100011; 0.01 mm after).
        """
        return PinholeCamera(fx, fy, cx + 0.5, cy + 0.5, width, height,
                             np.asarray(world_from_camera, dtype=float))

    def scaled(self, width: int, height: int) -> PinholeCamera:
        sx, sy = width / self.width, height / self.height
        return self._replace(fx=self.fx * sx, fy=self.fy * sy, cx=self.cx * sx, cy=self.cy * sy,
                             width=width, height=height)

    @property
    def origin(self) -> np.ndarray:
        return self.world_from_camera[:3, 3]

    def ray(self, u: float, v: float) -> np.ndarray:
        """Unit direction (world frame) of the ray through pixel centre (u, v)."""
        d_cam = np.array([(u + 0.5 - self.cx) / self.fx, (v + 0.5 - self.cy) / self.fy, 1.0])
        d = self.world_from_camera[:3, :3] @ d_cam
        return d / np.linalg.norm(d)

    def project(self, p_world: np.ndarray) -> np.ndarray:
        """Pixel coordinates (u, v) of world points (N x 3 or 3); NaN behind the camera."""
        p = np.atleast_2d(p_world)
        cam_from_world = np.linalg.inv(self.world_from_camera)
        pc = (cam_from_world[:3, :3] @ p.T).T + cam_from_world[:3, 3]
        with np.errstate(divide="ignore", invalid="ignore"):
            uv = np.stack([self.fx * pc[:, 0] / pc[:, 2] + self.cx - 0.5,
                           self.fy * pc[:, 1] / pc[:, 2] + self.cy - 0.5], axis=1)
        uv[pc[:, 2] <= 0] = np.nan
        return uv if np.ndim(p_world) > 1 else uv[0]

    def on_plane(self, u: float, v: float, z: float) -> np.ndarray | None:
        """Where the ray through (u, v) meets the horizontal plane at height ``z`` (m), if ahead."""
        d = self.ray(u, v)
        if abs(d[2]) < 1e-9:
            return None
        t = (z - self.origin[2]) / d[2]
        return self.origin + t * d if t > 0 else None

    def height_above(self, foot: np.ndarray, u: float, v: float) -> float:
        """Height (m) above ``foot`` where the ray through (u, v) passes closest to the vertical
        line through ``foot``.
        """
        o, d = self.origin, self.ray(u, v)
        # closest points between the ray o + t d and the line foot + s z
        z = np.array([0.0, 0.0, 1.0])
        w0 = o - foot
        a, b, c = d @ d, d @ z, z @ z
        dd, e = d @ w0, z @ w0
        denom = a * c - b * b
        if abs(denom) < 1e-12:
            return 0.0
        s = (a * e - b * dd) / denom
        return float(s)
