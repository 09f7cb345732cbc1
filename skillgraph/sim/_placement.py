"""Footprints on the table and the test that keeps them apart.

A footprint is the convex polygon an object covers on the table (world xy, metres): its bounding
rectangle at its yaw, or a circumscribed 16-gon for round objects. Two footprints are apart when
some edge normal separates them by at least the clearance (separating-axis test; conservative).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from skillgraph.sim.objects import SimObject

_CIRCLE_SIDES = 16


class Footprint(NamedTuple):
    """``polygon`` (K, 2) counter-clockwise world xy corners (m) of ``name`` at ``(x, y, yaw)``."""

    name: str
    x: float
    y: float
    yaw: float
    polygon: np.ndarray


def footprint(obj: SimObject, x: float, y: float, yaw: float) -> Footprint:
    """Return the footprint of ``obj`` with its origin at ``(x, y)`` (m), turned ``yaw`` (rad)."""
    lo, hi = obj.bounds_m
    if obj.round_footprint:
        r = max(abs(lo[0]), abs(lo[1]), hi[0], hi[1]) / math.cos(math.pi / _CIRCLE_SIDES)
        a = np.arange(_CIRCLE_SIDES) * 2 * math.pi / _CIRCLE_SIDES
        local = np.stack([r * np.cos(a), r * np.sin(a)], axis=1)
    else:
        local = np.array([[lo[0], lo[1]], [hi[0], lo[1]], [hi[0], hi[1]], [lo[0], hi[1]]])
    c, s = math.cos(yaw), math.sin(yaw)
    world = local @ np.array([[c, s], [-s, c]]) + (x, y)
    return Footprint(obj.name, x, y, yaw, world)


def gap(a: Footprint, b: Footprint) -> float:
    """Return a lower bound on the distance between two footprints (m); <= 0: may overlap."""
    best = -math.inf
    for poly in (a.polygon, b.polygon):
        edges = np.roll(poly, -1, axis=0) - poly
        normals = np.stack([edges[:, 1], -edges[:, 0]], axis=1)
        normals /= np.linalg.norm(normals, axis=1, keepdims=True)
        pa, pb = a.polygon @ normals.T, b.polygon @ normals.T  # (K, axes)
        sep = np.maximum(pb.min(axis=0) - pa.max(axis=0), pa.min(axis=0) - pb.max(axis=0))
        best = max(best, float(sep.max()))
    return best


def fits(fp: Footprint, placed: list[Footprint], clearance_m: float) -> bool:
    """Tell whether ``fp`` keeps ``clearance_m`` from every footprint in ``placed``."""
    return all(gap(fp, other) >= clearance_m for other in placed)


def within(fp: Footprint, x_m: tuple[float, float], y_m: tuple[float, float]) -> bool:
    """Tell whether the whole footprint lies inside the rectangle ``x_m`` x ``y_m``."""
    p = fp.polygon
    return bool(
        p[:, 0].min() >= x_m[0]
        and p[:, 0].max() <= x_m[1]
        and p[:, 1].min() >= y_m[0]
        and p[:, 1].max() <= y_m[1]
    )
