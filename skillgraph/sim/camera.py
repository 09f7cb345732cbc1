"""Pinhole cameras: render RGB (and, for ground truth, depth and segmentation) with TinyRenderer.

Conventions:
    * A camera's ``pose`` is the 4x4 world transform of its optical frame (ROS: +z forward, +x
      right, +y down).
    * Pixel coordinates follow OpenCV: ``(u, v)`` = (column, row), pixel centres at integers,
      (0, 0) the centre of the top-left pixel. :meth:`Camera.project` uses exactly the projection
      the renderer uses, so projected points land on the pixels that show them.
    * Square pixels, principal point at the image centre; ``fov_y_deg`` is kept when the caller
      picks another resolution, so the horizontal field of view follows the aspect ratio.

Rendering is software (``ER_TINY_RENDERER``), shadows off, one fixed light: about 0.15-0.2 s for a
640x480 frame on one core; render the resolution you need.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

from skillgraph.errors import BackendError, UnknownNameError
from skillgraph.robot import CameraSpec
from skillgraph.sim.client import SimClient
from skillgraph.sim.pose import Pose

_GL_FROM_OPTICAL = np.diag([1.0, -1.0, -1.0, 1.0])  # OpenGL camera: +x right, +y up, looks along -z


class Intrinsics(NamedTuple):
    """Pinhole intrinsics in pixels (OpenCV convention)."""

    fx: float
    fy: float
    cx: float
    cy: float
    width_px: int
    height_px: int

    @classmethod
    def from_fov(cls, fov_y_deg: float, width_px: int, height_px: int) -> Intrinsics:
        """Square pixels, centred principal point, vertical field of view ``fov_y_deg``."""
        if width_px <= 0 or height_px <= 0:
            raise ValueError(f"resolution must be positive, got {width_px}x{height_px}")
        f = 0.5 * height_px / math.tan(math.radians(fov_y_deg) / 2)
        return cls(f, f, (width_px - 1) / 2, (height_px - 1) / 2, width_px, height_px)

    def matrix(self) -> np.ndarray:
        """Return the 3x3 camera matrix K."""
        return np.array([[self.fx, 0, self.cx], [0, self.fy, self.cy], [0, 0, 1.0]])


class Lighting(NamedTuple):
    """TinyRenderer's one directional light; ``direction`` points from the scene to the light."""

    direction: tuple[float, float, float] = (-0.3, -0.2, 1.0)
    colour: tuple[float, float, float] = (1.0, 1.0, 1.0)
    ambient: float = 0.55
    diffuse: float = 0.45
    specular: float = 0.05


DEFAULT_LIGHTING = Lighting()


class Projection(NamedTuple):
    """World points seen by a camera.

    ``uv`` (N, 2) pixels, ``depth_m`` (N,) along the optical axis, ``visible`` (N,) in front of the
    camera, within near/far and inside the image.
    """

    uv: np.ndarray
    depth_m: np.ndarray
    visible: np.ndarray


class Frame(NamedTuple):
    """One rendered image.

    Attributes:
        rgb: (H, W, 3) uint8.
        depth_m: (H, W) float32 distance along the optical axis (m); ``far_m`` where nothing is
            hit. None unless asked for.
        segmentation: (H, W) int32 PyBullet body id per pixel, -1 for background. Ground truth
            only: never give it to a policy. None unless asked for.
        camera: the camera that took it.

    """

    rgb: np.ndarray
    depth_m: np.ndarray | None
    segmentation: np.ndarray | None
    camera: Camera


class Camera:
    """A pinhole camera at a world pose.

    Args:
        pose: 4x4 world transform of the optical frame (ROS convention).
        intrinsics: pixels and focal lengths.
        near_m, far_m: clipping planes (m).

    """

    def __init__(
        self, pose: np.ndarray, intrinsics: Intrinsics, near_m: float = 0.05, far_m: float = 3.0
    ):
        pose = np.asarray(pose, dtype=float)
        if pose.shape != (4, 4):
            raise ValueError(f"camera pose must be a 4x4 transform, got shape {pose.shape}")
        if not 0 < near_m < far_m:
            raise ValueError(f"need 0 < near_m < far_m, got near_m={near_m}, far_m={far_m}")
        self.pose = pose
        self.intrinsics = intrinsics
        self.near_m, self.far_m = float(near_m), float(far_m)

    @classmethod
    def from_spec(
        cls, spec: CameraSpec, pose: np.ndarray, resolution: tuple[int, int] | None = None
    ) -> Camera:
        """Make a camera with a profile's optics at ``pose``.

        Args:
            spec: the profile's camera (field of view, resolution, clipping).
            pose: 4x4 world transform of the optical frame; see :func:`mounted_pose`.
            resolution: ``(width_px, height_px)`` to render instead of the spec's.

        """
        w, h = resolution if resolution is not None else (spec.width_px, spec.height_px)
        return cls(pose, Intrinsics.from_fov(spec.fov_y_deg, w, h), spec.near_m, spec.far_m)

    # -- geometry ------------------------------------------------------------------------------

    def view_matrix(self) -> list[float]:
        """PyBullet (OpenGL, column-major) view matrix."""
        return np.linalg.inv(self.pose @ _GL_FROM_OPTICAL).flatten(order="F").tolist()

    def projection_matrix(self) -> list[float]:
        """PyBullet (OpenGL, column-major) projection matrix matching :attr:`intrinsics`.

        Exact for TinyRenderer; the GUI's OpenGL renderer may differ by half a pixel.
        """
        k, n, f = self.intrinsics, self.near_m, self.far_m
        p = np.zeros((4, 4))
        p[0, 0] = 2 * k.fx / k.width_px
        p[1, 1] = 2 * k.fy / k.height_px
        # TinyRenderer samples pixel i at viewport coordinate i (not i + 0.5) and flips rows as
        # H - 1 - j; these offsets make its pixels agree with the OpenCV-convention intrinsics.
        p[0, 2] = 1 - 2 * k.cx / k.width_px
        p[1, 2] = 2 * (k.cy + 1) / k.height_px - 1
        p[2, 2], p[2, 3], p[3, 2] = -(f + n) / (f - n), -2 * f * n / (f - n), -1.0
        return p.flatten(order="F").tolist()

    def project(self, points_world: Sequence[Sequence[float]] | np.ndarray) -> Projection:
        """Project world points (N, 3) in metres to pixels."""
        pts = np.atleast_2d(np.asarray(points_world, dtype=float))
        world_to_cam = np.linalg.inv(self.pose)
        cam = pts @ world_to_cam[:3, :3].T + world_to_cam[:3, 3]
        z = cam[:, 2]
        k = self.intrinsics
        with np.errstate(divide="ignore", invalid="ignore"):
            uv = np.stack([k.fx * cam[:, 0] / z + k.cx, k.fy * cam[:, 1] / z + k.cy], axis=1)
        inside = (
            (uv[:, 0] > -0.5)
            & (uv[:, 0] < k.width_px - 0.5)
            & (uv[:, 1] > -0.5)
            & (uv[:, 1] < k.height_px - 0.5)
        )
        visible = (z > self.near_m) & (z < self.far_m) & inside
        return Projection(uv, z, visible)

    # -- rendering -----------------------------------------------------------------------------

    def render(
        self,
        client: SimClient,
        *,
        depth: bool = False,
        segmentation: bool = False,
        lighting: Lighting = DEFAULT_LIGHTING,
    ) -> Frame:
        """Render the world of ``client`` from this camera (TinyRenderer, no shadows).

        Raises:
            BackendError: if PyBullet returns no image.

        """
        k = self.intrinsics
        flags = 0 if segmentation else client.ER_NO_SEGMENTATION_MASK
        result = client.getCameraImage(
            k.width_px,
            k.height_px,
            self.view_matrix(),
            self.projection_matrix(),
            lightDirection=list(lighting.direction),
            lightColor=list(lighting.colour),
            lightAmbientCoeff=lighting.ambient,
            lightDiffuseCoeff=lighting.diffuse,
            lightSpecularCoeff=lighting.specular,
            shadow=0,
            flags=flags,
            renderer=client.ER_TINY_RENDERER,
        )
        w, h, rgba, zbuf, seg = result
        if (w, h) != (k.width_px, k.height_px):
            raise BackendError(f"PyBullet rendered {w}x{h}, expected {k.width_px}x{k.height_px}")
        rgb = np.asarray(rgba, dtype=np.uint8).reshape(h, w, 4)[:, :, :3].copy()
        depth_m = None
        if depth:
            d = np.asarray(zbuf, dtype=np.float64).reshape(h, w)
            n, f = self.near_m, self.far_m
            depth_m = (f * n / (f - (f - n) * d)).astype(np.float32)
        mask = np.asarray(seg, dtype=np.int32).reshape(h, w) if segmentation else None
        return Frame(rgb, depth_m, mask, self)

    def __repr__(self) -> str:
        k, p = self.intrinsics, self.pose[:3, 3]
        return f"Camera({k.width_px}x{k.height_px}, fy={k.fy:.1f} px, at {np.round(p, 3).tolist()})"


# -- mounting --------------------------------------------------------------------------------


def mounted_pose(mount_world: np.ndarray, spec: CameraSpec) -> np.ndarray:
    """Compute a camera's optical-frame world pose from its mount frame's world pose.

    The spec's ``offset`` is the optical frame expressed in the mount frame.
    """
    return np.asarray(mount_world, float) @ Pose.from_placement(spec.offset).matrix()


def link_pose(client: SimClient, body: int, frame: str) -> np.ndarray:
    """4x4 world pose of a URDF link (or of a joint, i.e. its child link's frame) of ``body``.

    Raises:
        UnknownNameError: if the body has no such link or joint.

    """
    base_name = client.getBodyInfo(body)[0].decode()
    if frame == base_name:
        pos, orn = client.getBasePositionAndOrientation(body)  # the base's inertial frame
        inertial = client.getDynamicsInfo(body, -1)
        com = Pose(tuple(pos), tuple(orn)).matrix()
        local = Pose(tuple(inertial[3]), tuple(inertial[4])).matrix()
        return com @ np.linalg.inv(local)
    names = {base_name}
    for j in range(client.getNumJoints(body)):
        info = client.getJointInfo(body, j)
        joint, link = info[1].decode(), info[12].decode()
        names |= {joint, link}
        if frame in (joint, link):
            state = client.getLinkState(body, j, computeForwardKinematics=1)
            return Pose(tuple(state[4]), tuple(state[5])).matrix()
    raise UnknownNameError("frame", frame, names)


def mounted_camera(
    client: SimClient,
    body: int | None,
    spec: CameraSpec,
    resolution: tuple[int, int] | None = None,
) -> Camera:
    """Make a profile camera where the robot (``body``) carries it now.

    ``mount_frame = "world"`` (or ``body=None``) puts it at ``offset`` in the world.
    """
    if spec.mount_frame == "world" or body is None:
        mount = np.eye(4)
    else:
        mount = link_pose(client, body, spec.mount_frame)
    return Camera.from_spec(spec, mounted_pose(mount, spec), resolution)
