"""Ground truth from the simulator: per-object masks and boxes in a rendered frame.

For labelling, evaluation and tests only: a policy or planner sees ``frame.rgb`` and nothing else.
Boxes are in pixels, OpenCV convention (see :mod:`skillgraph.sim.camera`).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from typing import NamedTuple

import numpy as np

from skillgraph.sim.camera import Camera, Frame


class BBox(NamedTuple):
    """An axis-aligned pixel box: inclusive extreme pixels ``x_min..x_max``, ``y_min..y_max``."""

    x_min: int
    y_min: int
    x_max: int
    y_max: int
    pixels: int = 0  # how many pixels the object covers (0 for projected boxes)

    @property
    def width(self) -> int:
        return self.x_max - self.x_min + 1

    @property
    def height(self) -> int:
        return self.y_max - self.y_min + 1

    @property
    def centre(self) -> tuple[float, float]:
        """``(u, v)`` of the box centre (px)."""
        return (self.x_min + self.x_max) / 2, (self.y_min + self.y_max) / 2

    def xyxy(self) -> tuple[int, int, int, int]:
        """``(x1, y1, x2, y2)`` with exclusive ``x2, y2`` (slice-friendly)."""
        return self.x_min, self.y_min, self.x_max + 1, self.y_max + 1


def _require_segmentation(frame: Frame) -> np.ndarray:
    if frame.segmentation is None:
        raise ValueError("this frame has no segmentation; render it with segmentation=True")
    return frame.segmentation


def object_masks(
    frame: Frame, bodies: Mapping[str, int], names: Iterable[str] | None = None
) -> dict[str, np.ndarray]:
    """Boolean (H, W) masks of the objects visible in ``frame``.

    Args:
        frame: rendered with ``segmentation=True``.
        bodies: object name -> body id (``scene.bodies``).
        names: restrict to these names (default: all of ``bodies``).

    Returns:
        name -> mask, only for objects with at least one visible pixel.

    """
    seg = _require_segmentation(frame)
    wanted = bodies.keys() if names is None else names
    out = {}
    for name in wanted:
        mask = seg == bodies[name]
        if mask.any():
            out[name] = mask
    return out


def bounding_boxes(frame: Frame, bodies: Mapping[str, int], min_pixels: int = 1) -> dict[str, BBox]:
    """Tight boxes around each object's visible pixels (occlusion taken into account).

    Objects covering fewer than ``min_pixels`` pixels are left out.
    """
    boxes = {}
    for name, mask in object_masks(frame, bodies).items():
        ys, xs = np.nonzero(mask)
        if len(xs) >= min_pixels:
            boxes[name] = BBox(int(xs.min()), int(ys.min()), int(xs.max()), int(ys.max()), len(xs))
    return boxes


def visible_names(frame: Frame, bodies: Mapping[str, int], min_pixels: int = 1) -> list[str]:
    """Names of the objects with at least ``min_pixels`` visible pixels, sorted."""
    return sorted(bounding_boxes(frame, bodies, min_pixels))


def projected_box(camera: Camera, corners_world: np.ndarray) -> BBox | None:
    """Box around the projection of world points (e.g. an object's 8 box corners).

    Clipped to the image; None if no point is in front of the camera or the box misses the image.
    """
    proj = camera.project(corners_world)
    front = proj.depth_m > camera.near_m
    if not front.any():
        return None
    uv = proj.uv[front]
    k = camera.intrinsics
    x0, y0 = np.floor(uv.min(axis=0) + 0.5).astype(int)
    x1, y1 = np.floor(uv.max(axis=0) + 0.5).astype(int)
    x0, x1 = max(x0, 0), min(x1, k.width_px - 1)
    y0, y1 = max(y0, 0), min(y1, k.height_px - 1)
    if x0 > x1 or y0 > y1:
        return None
    return BBox(int(x0), int(y0), int(x1), int(y1))
