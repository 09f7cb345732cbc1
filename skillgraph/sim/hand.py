"""Human hands, static, skin-coloured, made of capsules: held out palm up for a handover, or
upright for a handshake."""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property
from typing import ClassVar

import numpy as np
import pybullet

from skillgraph.sim import _mesh
from skillgraph.sim._mesh import Mesh, frame_along
from skillgraph.sim.client import SimClient
from skillgraph.sim.objects import (
    RGBA,
    SKIN,
    Part,
    Shapes,
    SimObject,
    Vec3,
    compound_shape,
    part_mesh,
)
from skillgraph.sim.pose import Pose

# Fingers from the thumb side: (y of the knuckle, length between the cap centres, radius), metres.
_FINGERS = [
    (-0.027, 0.072, 0.0085),
    (-0.009, 0.080, 0.009),
    (0.009, 0.074, 0.0085),
    (0.027, 0.058, 0.0075),
]


_KNUCKLES_X = 0.045  # the fingers' roots, from the palm centre (m)
_CURL = 0.14  # the fingers rise ~8 deg out of the palm's plane (rad)


def _capsule(radius: float, length: float, direction: np.ndarray, centre: np.ndarray) -> Part:
    pose = Pose.from_matrix(frame_along(np.asarray(direction, float), np.asarray(centre, float)))
    return Part(
        pybullet.GEOM_CAPSULE,
        radius=radius,
        length=length,
        position=pose.position,
        orientation=pose.orientation,
    )


@dataclass(frozen=True, kw_only=True)
class HumanHand(SimObject):
    """A right hand held out palm up for a handover: palm, four fingers, thumb, forearm. Static.

    Frame: origin at the palm centre, +z out of the palm, fingers along +x, thumb towards -y.
    """

    kind: str = "hand"
    mass_kg: float = 0.0
    colour: RGBA = SKIN
    hover_m: ClassVar[float | None] = 0.15  # palm surface height above the table
    fixed: ClassVar[bool] = True
    # where the scene puts it: the workspace's handover spot (else the robot's right half of the
    # workspace, as a hand offered across the table)
    at_handover: ClassVar[bool] = True

    @cached_property
    def _parts(self) -> list[Part]:
        x_axis, y_axis = (1.0, 0.0, 0.0), (0.0, 1.0, 0.0)
        parts = [Part(pybullet.GEOM_BOX, half_extents=(0.045, 0.031, 0.011))]  # the palm slab
        parts += [_capsule(0.011, 0.09, x_axis, (0.0, y, 0.0)) for y in (-0.031, 0.031)]  # rims
        parts += [_capsule(0.011, 0.062, y_axis, (x, 0.0, 0.0)) for x in (-0.045, 0.045)]
        curl = np.array([math.cos(_CURL), 0.0, math.sin(_CURL)])
        for y, length, radius in _FINGERS:
            centre = np.array([_KNUCKLES_X, y, 0.002]) + curl * (length / 2 + radius * 0.5)
            parts.append(_capsule(radius, length, curl, centre))
        thumb = np.array([math.cos(-0.9), math.sin(-0.9), 0.25])
        thumb /= np.linalg.norm(thumb)
        parts.append(_capsule(0.0105, 0.05, thumb, np.array([0.005, -0.038, 0.0]) + thumb * 0.03))
        parts.append(_capsule(0.021, 0.04, x_axis, (-0.07, 0.0, -0.002)))  # wrist
        parts.append(_capsule(0.026, 0.17, x_axis, (-0.175, 0.0, -0.004)))  # forearm
        return parts

    def fingers_at(self, along_m: float) -> np.ndarray:
        """The middle of the four fingers ``along_m`` from the palm centre toward their tips,
        in this hand's frame (they rise from the knuckles, ``_CURL`` toward the palm's side)."""
        rise = 0.002 + max(0.0, along_m - _KNUCKLES_X) * math.tan(_CURL)
        return np.array([along_m, 0.0, rise])

    @cached_property
    def _mesh(self) -> Mesh:
        return _mesh.merge([part_mesh(p, 0, 1) for p in self._parts])

    @property
    def bounds_m(self) -> tuple[Vec3, Vec3]:
        lo, hi = self._mesh.bounds()
        return tuple(map(float, lo)), tuple(map(float, hi))  # type: ignore[return-value]

    @property
    def size_m(self) -> Vec3:
        lo, hi = self._mesh.bounds()
        return tuple(float(v) for v in hi - lo)  # type: ignore[return-value]

    def _shapes(self, client: SimClient) -> Shapes:
        col = client.cached(("hand", self), lambda: compound_shape(client, self._parts))
        return self._mesh_shapes(client, self._mesh, (self.colour,), col)


# The handshake frame from the handover one: turned -90 deg about the fingers (+x), so the palm's
# normal (+z) becomes +y and the thumb (-y) points up.
_UPRIGHT = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])


@dataclass(frozen=True, kw_only=True)
class HandshakeHand(HumanHand):
    """A right hand held out for a handshake: the same hand turned upright, thumb up, the palm
    facing the person's left. Static.

    Frame: origin at the palm centre, fingers along +x (toward the robot, as placed), +z up
    (the thumb's side), +y out of the palm. The palm centre hovers 7 cm above the table, where
    a side grasp closes on a can (the hand is offered low, across the table).
    """

    hover_m: ClassVar[float | None] = 0.07
    at_handover: ClassVar[bool] = False

    def fingers_at(self, along_m: float) -> np.ndarray:
        return _UPRIGHT @ super().fingers_at(along_m)

    @cached_property
    def _parts(self) -> list[Part]:
        out = []
        for part in super()._parts:
            local = Pose(part.position, part.orientation).matrix()
            turned = np.eye(4)
            turned[:3, :3] = _UPRIGHT
            pose = Pose.from_matrix(turned @ local)
            out.append(part._replace(position=pose.position, orientation=pose.orientation))
        return out
