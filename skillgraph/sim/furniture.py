"""The static furniture every scene stands on: the floor and the table."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import pybullet

from skillgraph.sim import _mesh
from skillgraph.sim.client import SimClient
from skillgraph.sim.objects import (
    FLOOR_GREY,
    LEG_GREY,
    RGBA,
    TABLE_GREY,
    Part,
    Shapes,
    SimObject,
    Vec3,
    compound_shape,
    part_mesh,
    primitive_shapes,
)
from skillgraph.sim.pose import Pose


@dataclass(frozen=True, kw_only=True)
class Table(SimObject):
    """A static table: a slab on four legs. Origin on the floor under the centre of the top."""

    kind: str = "table"
    mass_kg: float = 0.0
    colour: RGBA = TABLE_GREY
    top_m: tuple[float, float] = (0.80, 1.10)  # x, y extents of the top
    height_m: float = 0.75  # of the top surface above the floor
    thickness_m: float = 0.04
    legs: RGBA = LEG_GREY
    fixed: ClassVar[bool] = True

    @property
    def size_m(self) -> Vec3:
        return (self.top_m[0], self.top_m[1], self.height_m)

    @property
    def bounds_m(self) -> tuple[Vec3, Vec3]:
        x, y = self.top_m[0] / 2, self.top_m[1] / 2
        return (-x, -y, 0.0), (x, y, self.height_m)

    def _parts(self) -> list[tuple[Part, int]]:
        """Return the top (palette colour 0) and the four legs (colour 1)."""
        x, y, t, h = self.top_m[0] / 2, self.top_m[1] / 2, self.thickness_m, self.height_m
        top = Part(pybullet.GEOM_BOX, half_extents=(x, y, t / 2), position=(0.0, 0.0, h - t / 2))
        legs = [
            Part(
                pybullet.GEOM_BOX,
                half_extents=(0.025, 0.025, (h - t) / 2),
                position=(sx * (x - 0.06), sy * (y - 0.06), (h - t) / 2),
            )
            for sx in (-1, 1)
            for sy in (-1, 1)
        ]
        return [(top, 0)] + [(leg, 1) for leg in legs]

    def _shapes(self, client: SimClient) -> Shapes:
        parts = self._parts()
        mesh = _mesh.merge([part_mesh(p, c, 2) for p, c in parts])
        col = compound_shape(client, [p for p, _ in parts])
        return self._mesh_shapes(client, mesh, (self.colour, self.legs), col)


@dataclass(frozen=True, kw_only=True)
class Floor(SimObject):
    """A static floor slab whose top is at z = 0 when spawned at the origin."""

    kind: str = "floor"
    mass_kg: float = 0.0
    colour: RGBA = FLOOR_GREY
    extent_m: float = 8.0
    fixed: ClassVar[bool] = True

    @property
    def size_m(self) -> Vec3:
        return (self.extent_m, self.extent_m, 0.02)

    def spawn(self, client: SimClient, pose: Pose | None = None) -> int:
        p = pose.position if pose is not None else (0.0, 0.0, 0.0)
        pose = pose or Pose(p)
        return super().spawn(client, Pose((p[0], p[1], p[2] - 0.01), pose.orientation))

    def _shapes(self, client: SimClient) -> Shapes:
        half = [self.extent_m / 2, self.extent_m / 2, 0.01]
        return primitive_shapes(
            client, ("floor", self.extent_m), client.GEOM_BOX, self.colour, halfExtents=half
        )
