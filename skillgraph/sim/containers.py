"""Open containers: a thin-walled solid of revolution that holds water drops (cup, bottle, mug).

The wall is a lathed mesh for the eye and, for physics, a bottom disc plus a ring of thin boxes per
wall segment (PyBullet's convex hulls would fill the inside). Frames: origin on the axis at half
height, opening towards +z.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import ClassVar, NamedTuple

import numpy as np
import pybullet

from skillgraph.sim import _mesh
from skillgraph.sim._mesh import Mesh, translation
from skillgraph.sim.client import SimClient
from skillgraph.sim.objects import RGBA, Compound, Part, Shapes, SimObject, Vec3, compound_shape
from skillgraph.sim.pose import quat_from_rpy


class Cavity(NamedTuple):
    """The inside of a container in its own frame (m).

    A cylinder of ``radius_m`` about +z from ``bottom_z_m`` (the inner floor) to ``top_z_m``.
    """

    radius_m: float
    bottom_z_m: float
    top_z_m: float


@dataclass(frozen=True, kw_only=True)
class Container(SimObject, ABC):
    """A thin-walled open solid of revolution that can hold water drops.

    Subclasses give the outer surface as an (r, z) polyline from the bottom centre to the rim; the
    wall is ``wall_m`` thick. Collision: a bottom disc plus a ring of thin boxes per wall segment.
    """

    wall_m: float = 0.003
    ring_boxes: int = 16
    round_footprint: ClassVar[bool] = True

    @abstractmethod
    def outer_profile(self) -> list[tuple[float, float]]:
        """Return the outer surface (r, z) in metres, from ``(0, 0)`` to the rim."""

    @property
    def height_m(self) -> float:
        return self.outer_profile()[-1][1]

    @property
    def cavity_m(self) -> Cavity:
        """The straight cylinder inside the wall, up to where the wall first narrows (m)."""
        outer = self.outer_profile()
        top = outer[-1][1]
        for (r0, z0), (r1, _) in zip(outer[1:-1], outer[2:], strict=True):
            if r1 < r0 - 1e-9:
                top = z0
                break
        h = self.height_m / 2
        return Cavity(outer[1][0] - self.wall_m, self.wall_m - h, top - h)

    @property
    def size_m(self) -> Vec3:
        r = max(p[0] for p in self.outer_profile())
        return (2 * r, 2 * r, self.height_m)

    def _extra_mesh(self, n_colours: int) -> Mesh | None:
        return None

    def _palette(self) -> tuple[RGBA, ...]:
        return (self.colour,)

    def _shapes(self, client: SimClient) -> Shapes:
        outer = self.outer_profile()
        inner = _offset_inward(outer, self.wall_m)
        palette = self._palette()
        section = outer + inner[::-1]
        mesh = _mesh.lathe(section, [0] * (len(section) - 1), len(palette), segments=40)
        extra = self._extra_mesh(len(palette))
        if extra is not None:
            mesh = _mesh.merge([mesh, extra])
        mesh = mesh.transformed(translation(0, 0, -self.height_m / 2))
        col = client.cached(("shell", self), lambda: self._collision(client, outer))
        return self._mesh_shapes(client, mesh, palette, col)

    def _collision(self, client: SimClient, outer: list[tuple[float, float]]) -> int | Compound:
        return compound_shape(client, self._wall_parts(outer) + self._extra_parts())

    def _wall_parts(self, outer: list[tuple[float, float]]) -> list[Part]:
        """Return a bottom disc, then a ring of thin boxes along each wall segment."""
        h0, t = self.height_m / 2, self.wall_m
        parts = [
            Part(pybullet.GEOM_CYLINDER, radius=outer[1][0], length=t, position=(0, 0, t / 2 - h0))
        ]
        for (r0, z0), (r1, z1) in zip(outer[1:-1], outer[2:], strict=True):
            seg = math.hypot(r1 - r0, z1 - z0)
            tilt = math.atan2(r1 - r0, z1 - z0)  # from vertical, towards +r
            nr, nz = (z1 - z0) / seg, -(r1 - r0) / seg  # outward normal
            rm, zm = (r0 + r1) / 2 - nr * t / 2, (z0 + z1) / 2 - nz * t / 2
            width = 2 * max(r0, r1) * math.tan(math.pi / self.ring_boxes) * 1.15  # overlapping
            for k in range(self.ring_boxes):
                a = 2 * math.pi * k / self.ring_boxes
                parts.append(
                    Part(
                        pybullet.GEOM_BOX,
                        half_extents=(t / 2, width / 2, (seg + t) / 2),
                        position=(rm * math.cos(a), rm * math.sin(a), zm - h0),
                        orientation=quat_from_rpy(0.0, tilt, a),
                    )
                )
        return parts

    def _extra_parts(self) -> list[Part]:
        return []


@dataclass(frozen=True, kw_only=True)
class Cup(Container):
    """A slightly tapered open cup (for pouring into)."""

    kind: str = "cup"
    mass_kg: float = 0.12
    bottom_radius_m: float = 0.034
    top_radius_m: float = 0.040
    cup_height_m: float = 0.095

    def outer_profile(self) -> list[tuple[float, float]]:
        return [(0.0, 0.0), (self.bottom_radius_m, 0.0), (self.top_radius_m, self.cup_height_m)]


@dataclass(frozen=True, kw_only=True)
class Bin(Cup):
    """A wide, slightly tapered waste bin: a can dropped from a few cm above its rim lands inside
    (the opening is 2.7 can diameters across, and deep enough that a can falling onto one
    already lying in it does not tip out). Heavy, so a falling can does not push it."""

    kind: str = "bin"
    mass_kg: float = 0.8
    wall_m: float = 0.004
    ring_boxes: int = 24
    bottom_radius_m: float = 0.075
    top_radius_m: float = 0.090
    cup_height_m: float = 0.120


@dataclass(frozen=True, kw_only=True)
class Bottle(Container):
    """An open bottle (for pouring from): a body, a conical shoulder and a neck, no cap."""

    kind: str = "bottle"
    mass_kg: float = 0.06
    wall_m: float = 0.0025
    body_radius_m: float = 0.034
    body_height_m: float = 0.150
    neck_radius_m: float = 0.016
    shoulder_top_m: float = 0.190
    bottle_height_m: float = 0.220
    friction: float = 0.9

    def outer_profile(self) -> list[tuple[float, float]]:
        return [
            (0.0, 0.0),
            (self.body_radius_m, 0.0),
            (self.body_radius_m, self.body_height_m),
            (self.neck_radius_m, self.shoulder_top_m),
            (self.neck_radius_m, self.bottle_height_m),
        ]


@dataclass(frozen=True, kw_only=True)
class Mug(Cup):
    """A straight mug with a handle on its +x side (a distractor); origin on its axis."""

    kind: str = "mug"
    mass_kg: float = 0.25
    wall_m: float = 0.005
    bottom_radius_m: float = 0.038
    top_radius_m: float = 0.038
    cup_height_m: float = 0.090
    round_footprint: ClassVar[bool] = False  # the handle sticks out

    @property
    def bounds_m(self) -> tuple[Vec3, Vec3]:
        r, h = self.top_radius_m, self.height_m
        return (-r, -r, -h / 2), (r + 0.033, r, h / 2)

    @property
    def size_m(self) -> Vec3:
        lo, hi = self.bounds_m
        return tuple(b - a for a, b in zip(lo, hi, strict=True))  # type: ignore[return-value]

    def _extra_mesh(self, n_colours: int) -> Mesh:
        arc = _mesh.tube_arc(0.027, 0.006, -math.pi / 2, math.pi / 2, 0, n_colours)
        return arc.transformed(translation(self.top_radius_m, 0.0, self.height_m / 2))

    def _extra_parts(self) -> list[Part]:
        handle = Part(
            pybullet.GEOM_BOX,
            half_extents=(0.015, 0.006, 0.03),
            position=(self.top_radius_m + 0.018, 0.0, 0.0),
        )
        return [handle]


def _offset_inward(outer: list[tuple[float, float]], t: float) -> list[tuple[float, float]]:
    """Return the inner surface of a wall ``t`` thick behind ``outer`` (mitred corners)."""
    p = np.asarray(outer, float)
    d = np.diff(p, axis=0)
    n = np.stack([d[:, 1], -d[:, 0]], 1) / np.linalg.norm(d, axis=1, keepdims=True)
    inner = [(0.0, t)]
    for i in range(1, len(p)):
        if i == len(p) - 1:
            m = n[i - 1]
        else:
            m = (n[i - 1] + n[i]) / (1.0 + float(n[i - 1] @ n[i]))
        q = p[i] - t * m
        inner.append((float(q[0]), float(q[1])))
    return inner
