"""Procedural objects: the base class, the cans (upright and crushed), boxes, balls and water.

Each object is a frozen dataclass: a ``name`` (unique in a scene), a semantic ``kind`` (what a
planner reasons about: ``can``, ``squashed_can``, ``tissue``, ``hand``...), a dominant ``colour``
(RGBA in [0, 1], what a colour detector looks for), physical parameters (kg, m, friction
coefficients) and ``spawn(client, pose) -> body id``. Geometry is generated in code; nothing is
downloaded. Containers, the hand and the table live in sibling modules; the named instances scenes
use are in :mod:`skillgraph.sim.catalog`.

Frames: an object's origin is the centre of its bounding box and its authored orientation is its
rest pose on a table (cans upright, the crushed can lying on its side), except the hand (origin at
the palm centre, palm up, fingers along +x), the mug (origin on its axis) and the table (origin on
the floor). ``bounds_m`` gives the box in the object frame either way.
"""

from abc import ABC, abstractmethod
from dataclasses import dataclass
from functools import cached_property
from typing import ClassVar, NamedTuple

import numpy as np
import pybullet

from skillgraph.errors import BackendError
from skillgraph.sim import _mesh
from skillgraph.sim._crush import crushed_can_mesh
from skillgraph.sim._mesh import Mesh, translation
from skillgraph.sim.client import SimClient
from skillgraph.sim.pose import IDENTITY_QUAT, Pose

RGBA = tuple[float, float, float, float]
Vec3 = tuple[float, float, float]

# Colours: hues kept apart so a colour detector tells them from each other and from the grey table.
ORANGE: RGBA = (1.00, 0.45, 0.00, 1.0)  # Fanta, hue ~27 deg
GREEN: RGBA = (0.05, 0.60, 0.15, 1.0)  # Sprite, ~128 deg
RED: RGBA = (0.80, 0.03, 0.05, 1.0)  # Coke, ~358 deg
WHITE: RGBA = (0.96, 0.96, 0.94, 1.0)  # tissue, unsaturated and bright
SKIN: RGBA = (0.88, 0.66, 0.53, 1.0)  # hand, ~22 deg but low saturation
TEAL: RGBA = (0.00, 0.55, 0.60, 1.0)  # cup, ~185 deg
LIGHT_BLUE: RGBA = (0.55, 0.75, 0.95, 1.0)  # bottle, ~210 deg, low saturation
WATER_BLUE: RGBA = (0.15, 0.40, 1.00, 1.0)  # water, ~222 deg
YELLOW: RGBA = (0.95, 0.88, 0.10, 1.0)  # box distractor, ~55 deg
PURPLE: RGBA = (0.45, 0.20, 0.70, 1.0)  # mug distractor, ~270 deg
MAGENTA: RGBA = (0.85, 0.15, 0.60, 1.0)  # ball distractor, ~321 deg
BLUE: RGBA = (0.10, 0.20, 0.75, 1.0)  # obstacle, ~231 deg
LIME: RGBA = (0.62, 0.80, 0.10, 1.0)  # bin, ~75 deg (between the yellow box and the green can)
PINK: RGBA = (0.95, 0.55, 0.75, 1.0)  # spray bottle, ~330 deg, half saturated (the ball is fully)
SILVER: RGBA = (0.78, 0.78, 0.80, 1.0)  # can lids and rims
TABLE_GREY: RGBA = (0.58, 0.58, 0.56, 1.0)
LEG_GREY: RGBA = (0.30, 0.30, 0.30, 1.0)
FLOOR_GREY: RGBA = (0.40, 0.40, 0.42, 1.0)


#: PyBullet keeps at most this many children of one compound collision shape and drops the rest
#: without a word (``MAX_COMPOUND_COLLISION_SHAPES``): the pour bottle, 49 parts, had lost its
#: shoulder, neck and a wall box, so the water left through the open top of its body; the cup
#: and the mug had a gap in the wall, the bin nine of its 24 staves.
MAX_COMPOUND_PARTS = 16


class Compound(NamedTuple):
    """A collision shape of more parts than PyBullet's compound holds: one compound per chunk of
    at most :data:`MAX_COMPOUND_PARTS` parts (``ids``), and how many parts each has."""

    ids: tuple[int, ...]
    parts: tuple[int, ...]


class Shapes(NamedTuple):
    """PyBullet ids an object's body is made of; ``texture`` is None for plain-coloured shapes.
    ``collision`` is one shape id, or a :class:`Compound` the body carries on fixed links."""

    collision: int | Compound
    visual: int
    texture: int | None


@dataclass(frozen=True, kw_only=True)
class SimObject(ABC):
    """An object that can be spawned into a :class:`~skillgraph.sim.client.SimClient` world.

    Attributes:
        name: unique name in a scene (``fanta``).
        kind: semantic kind (``can``).
        colour: dominant RGBA colour in [0, 1].
        mass_kg: mass (kg); ignored for fixed objects.
        friction: lateral (Coulomb) friction coefficient.
        rolling_friction, spinning_friction: PyBullet's rolling and torsional friction (m).
        restitution: bounciness in [0, 1].

    """

    name: str
    kind: str
    colour: RGBA
    mass_kg: float
    friction: float = 0.8
    rolling_friction: float = 0.0
    spinning_friction: float = 0.001
    restitution: float = 0.0

    fixed: ClassVar[bool] = False  # a static body (the hand, the table)
    round_footprint: ClassVar[bool] = False  # footprint on the table is a disc (else a rectangle)
    hover_m: ClassVar[float | None] = None  # held this far above the table instead of resting on it

    def __post_init__(self) -> None:
        if not self.name:
            raise ValueError(f"{type(self).__name__}: name must not be empty")
        if len(self.colour) != 4 or not all(0.0 <= c <= 1.0 for c in self.colour):
            raise ValueError(f"{self.name}: colour must be 4 values in [0, 1], got {self.colour}")
        if not self.fixed and self.mass_kg <= 0:
            raise ValueError(f"{self.name}: mass_kg must be > 0, got {self.mass_kg}")
        for field in ("friction", "rolling_friction", "spinning_friction"):
            if getattr(self, field) < 0:
                raise ValueError(f"{self.name}: {field} must be >= 0, got {getattr(self, field)}")
        if not 0.0 <= self.restitution <= 1.0:
            raise ValueError(f"{self.name}: restitution must be in [0, 1], got {self.restitution}")

    @property
    @abstractmethod
    def size_m(self) -> Vec3:
        """Extents of the bounding box in the object frame (m)."""

    @property
    def bounds_m(self) -> tuple[Vec3, Vec3]:
        """``(low, high)`` corners of the bounding box in the object frame (m)."""
        half = np.asarray(self.size_m) / 2
        return tuple(-half), tuple(half)  # type: ignore[return-value]

    @abstractmethod
    def _shapes(self, client: SimClient) -> Shapes:
        """Create (or fetch from the client's cache) the collision and visual shapes."""

    def spawn(self, client: SimClient, pose: Pose) -> int:
        """Create the body at ``pose`` (world frame) and return its PyBullet body id.

        Raises:
            BackendError: if PyBullet refuses a shape or the body.

        """
        shapes = self._shapes(client)
        col = shapes.collision
        ids, parts = (col.ids, col.parts) if isinstance(col, Compound) else ((col,), (1,))
        if min(ids) < -1 or shapes.visual < -1:
            raise BackendError(f"PyBullet could not create the shapes of {self.name!r}")
        # chunks past the first ride on fixed links, each with its share of the mass; every
        # link's inertial frame is the object's origin, as a single compound's is
        mass = 0.0 if self.fixed else self.mass_kg
        share = [mass * n / sum(parts) for n in parts]
        extra = len(ids) - 1
        # a link without a visual shape is drawn from its collision shape (white staves on the
        # cup and the bottle's neck in the camera image): give it one too small to see
        hidden = client.cached(("hidden visual",), lambda: client.createVisualShape(
            pybullet.GEOM_SPHERE, radius=1e-5, rgbaColor=[0.0, 0.0, 0.0, 1.0])) if extra else -1
        body = client.createMultiBody(
            baseMass=share[0],
            baseCollisionShapeIndex=ids[0],
            baseVisualShapeIndex=shapes.visual,
            basePosition=pose.position,
            baseOrientation=pose.orientation,
            linkMasses=share[1:],
            linkCollisionShapeIndices=list(ids[1:]),
            linkVisualShapeIndices=[hidden] * extra,
            linkPositions=[[0.0, 0.0, 0.0]] * extra,
            linkOrientations=[list(IDENTITY_QUAT)] * extra,
            linkInertialFramePositions=[[0.0, 0.0, 0.0]] * extra,
            linkInertialFrameOrientations=[list(IDENTITY_QUAT)] * extra,
            linkParentIndices=[0] * extra,
            linkJointTypes=[pybullet.JOINT_FIXED] * extra,
            linkJointAxis=[[0.0, 0.0, 1.0]] * extra,
        )
        if body < 0:
            raise BackendError(f"PyBullet could not create the body of {self.name!r}")
        for link in range(-1, extra):
            client.changeDynamics(
                body,
                link,
                lateralFriction=self.friction,
                rollingFriction=self.rolling_friction,
                spinningFriction=self.spinning_friction,
                restitution=self.restitution,
            )
        if shapes.texture is not None:
            client.changeVisualShape(
                body, -1, textureUniqueId=shapes.texture, rgbaColor=[1, 1, 1, 1]
            )
        return body

    # -- helpers for subclasses ----------------------------------------------------------------

    def _mesh_shapes(
        self, client: SimClient, mesh: Mesh, palette: tuple[RGBA, ...], collision: int | Compound
    ):
        texture = client.cached(("texture", palette), lambda: _load_texture(client, palette))
        visual = client.cached(("visual", self), lambda: _mesh_visual(client, mesh))
        return Shapes(collision, visual, texture)


def _load_texture(client: SimClient, palette: tuple[RGBA, ...]) -> int:
    tex = client.loadTexture(str(_mesh.palette_png(palette)))
    if tex < 0:
        raise BackendError("PyBullet could not load a palette texture")
    return tex


def _mesh_visual(client: SimClient, mesh: Mesh) -> int:
    return client.createVisualShape(
        client.GEOM_MESH,
        vertices=mesh.vertices.tolist(),
        indices=mesh.indices.reshape(-1).astype(int).tolist(),
        normals=mesh.normals.tolist(),
        uvs=mesh.uvs.tolist(),
        rgbaColor=[1, 1, 1, 1],
    )


class Part(NamedTuple):
    """One primitive of a compound collision shape, placed in the object frame (m, quaternion)."""

    shape: int  # pybullet.GEOM_BOX, GEOM_CYLINDER, GEOM_CAPSULE or GEOM_SPHERE
    half_extents: Vec3 = (0.0, 0.0, 0.0)  # boxes
    radius: float = 0.0  # cylinders, capsules, spheres
    length: float = 0.0  # cylinders, capsules: along the part's +z
    position: Vec3 = (0.0, 0.0, 0.0)
    orientation: tuple[float, float, float, float] = IDENTITY_QUAT


def compound_shape(client: SimClient, parts: list[Part]) -> int | Compound:
    """Create the collision shape made of ``parts``: its id, or a :class:`Compound` of several
    where there are more parts than one PyBullet compound keeps."""
    chunks = [parts[i : i + MAX_COMPOUND_PARTS] for i in range(0, len(parts), MAX_COMPOUND_PARTS)]
    ids = tuple(
        client.createCollisionShapeArray(
            shapeTypes=[p.shape for p in chunk],
            halfExtents=[list(p.half_extents) for p in chunk],
            radii=[p.radius for p in chunk],
            lengths=[p.length for p in chunk],
            collisionFramePositions=[list(p.position) for p in chunk],
            collisionFrameOrientations=[list(p.orientation) for p in chunk],
        )
        for chunk in chunks
    )
    return ids[0] if len(ids) == 1 else Compound(ids, tuple(len(c) for c in chunks))


def body_aabb(client: SimClient, body: int) -> tuple[np.ndarray, np.ndarray]:
    """World axis-aligned bounds of a body over all its links (PyBullet's ``getAABB`` gives one
    link's; a :class:`Compound` object's other chunks are on links)."""
    boxes = [client.getAABB(body, link) for link in range(-1, client.getNumJoints(body))]
    return (np.min([b[0] for b in boxes], axis=0), np.max([b[1] for b in boxes], axis=0))


def part_mesh(part: Part, colour: int, n_colours: int) -> Mesh:
    """Return a visual mesh of a box or capsule :class:`Part`, in the object frame."""
    pose = Pose(part.position, part.orientation).matrix()
    if part.shape == pybullet.GEOM_BOX:
        return _mesh.box_mesh(part.half_extents, colour, n_colours).transformed(pose)
    if part.shape == pybullet.GEOM_CAPSULE:
        return _mesh.capsule_mesh(part.radius, part.length, colour, n_colours).transformed(pose)
    raise ValueError(f"part_mesh: only boxes and capsules, got PyBullet shape {part.shape}")


def primitive_shapes(client: SimClient, key: object, shape: int, colour: RGBA, **dims) -> Shapes:
    """Return a PyBullet primitive's collision and visual shapes, made once per world."""

    def make() -> Shapes:
        col = client.createCollisionShape(shape, **dims)
        vis = client.createVisualShape(shape, rgbaColor=list(colour), **dims)
        return Shapes(col, vis, None)

    return client.cached(("primitive", key), make)


# -- cans ------------------------------------------------------------------------------------


@dataclass(frozen=True, kw_only=True)
class Can(SimObject):
    """An upright drink can: painted wall, silver lid, bottom and necked rims."""

    kind: str = "can"
    mass_kg: float = 0.2
    radius_m: float = 0.033
    height_m: float = 0.122
    metal: RGBA = SILVER
    round_footprint: ClassVar[bool] = True

    @property
    def size_m(self) -> Vec3:
        return (2 * self.radius_m, 2 * self.radius_m, self.height_m)

    def _shapes(self, client: SimClient) -> Shapes:
        r, h = self.radius_m, self.height_m
        profile = [
            (0, 0),
            (r - 0.006, 0),
            (r, 0.008),
            (r, h - 0.012),
            (r - 0.006, h - 0.003),
            (r - 0.006, h),
            (0, h),
        ]
        mesh = _mesh.lathe(profile, [1, 1, 0, 1, 1, 1], 2, segments=40)
        mesh = mesh.transformed(translation(0, 0, -h / 2))
        col = client.cached(
            ("can", r, h),
            lambda: client.createCollisionShape(client.GEOM_CYLINDER, radius=r, height=h),
        )
        return self._mesh_shapes(client, mesh, (self.colour, self.metal), col)


@dataclass(frozen=True, kw_only=True)
class SprayBottle(SimObject):
    """A trigger spray bottle: round body, neck, and a white head whose nozzle points along +x.

    Origin on the body's axis, at mid-height of the bounds; collision is the body, the neck and
    the head as primitives.
    """

    kind: str = "spray_bottle"
    mass_kg: float = 0.3
    body_radius_m: float = 0.030
    body_height_m: float = 0.160
    neck_radius_m: float = 0.014
    neck_top_m: float = 0.200
    head_m: tuple[float, float, float] = (0.060, 0.028, 0.035)  # x, y, z extents
    head_back_m: float = 0.015  # the head's back face behind the axis (the nozzle is in front)
    trim: RGBA = WHITE

    @property
    def height_m(self) -> float:
        return self.neck_top_m + self.head_m[2]

    @property
    def bounds_m(self) -> tuple[Vec3, Vec3]:
        r, h = self.body_radius_m, self.height_m
        front = max(r, self.head_m[0] - self.head_back_m)
        return (-r, -r, -h / 2), (front, r, h / 2)

    @property
    def size_m(self) -> Vec3:
        lo, hi = self.bounds_m
        return tuple(b - a for a, b in zip(lo, hi, strict=True))  # type: ignore[return-value]

    def _head_centre(self) -> Vec3:
        hx, _, hz = self.head_m
        return (hx / 2 - self.head_back_m, 0.0, self.neck_top_m + hz / 2 - self.height_m / 2)

    def _shapes(self, client: SimClient) -> Shapes:
        r, n = self.body_radius_m, self.neck_radius_m
        profile = [(0, 0), (r, 0), (r, self.body_height_m), (n, self.body_height_m + 0.02),
                   (n, self.neck_top_m), (0, self.neck_top_m)]
        body = _mesh.lathe(profile, [0] * (len(profile) - 1), 2, segments=40)
        body = body.transformed(translation(0, 0, -self.height_m / 2))
        head = _mesh.box_mesh(np.asarray(self.head_m) / 2, 1, 2).transformed(
            translation(*self._head_centre()))
        mesh = _mesh.merge([body, head])
        col = client.cached(("spray", self), lambda: compound_shape(client, self._parts))
        return self._mesh_shapes(client, mesh, (self.colour, self.trim), col)

    @cached_property
    def _parts(self) -> list[Part]:
        # also what the motion checker sees (``scene_obstacles``): body, neck and head as they are
        h0 = self.height_m / 2
        neck_len = self.neck_top_m - self.body_height_m
        return [
            Part(pybullet.GEOM_CYLINDER, radius=self.body_radius_m, length=self.body_height_m,
                 position=(0, 0, self.body_height_m / 2 - h0)),
            Part(pybullet.GEOM_CYLINDER, radius=self.neck_radius_m, length=neck_len,
                 position=(0, 0, self.body_height_m + neck_len / 2 - h0)),
            Part(pybullet.GEOM_BOX, half_extents=tuple(np.asarray(self.head_m) / 2),
                 position=self._head_centre()),
        ]


@dataclass(frozen=True, kw_only=True)
class SquashedCan(SimObject):
    """A can crushed flat from the top: an upright, crumpled, roughly round puck (axis along z).

    The red wall is folded into irregular creases bulging past the silver rims; the outline in
    plan is round to within a few mm, so it can be grasped from above at any yaw. Collision is the
    convex hull of the mesh points; the flat standing ring keeps it from rolling.
    """

    kind: str = "squashed_can"
    mass_kg: float = 0.03
    radius_m: float = 0.033  # before crushing: the rims and the lid
    height_m: float = 0.040  # standing upright, after crushing
    width_m: float = 0.075  # larger extent in plan after crushing (the folds bulge out)
    seed: int = 0  # the shape of the folds and dents
    metal: RGBA = SILVER
    mouth: RGBA = (0.12, 0.11, 0.10, 1.0)  # the opened drinking hole in the lid

    @cached_property
    def _geometry(self) -> tuple[Mesh, np.ndarray]:
        return crushed_can_mesh(
            self.radius_m, self.height_m, self.width_m, self.seed, 0, 1, 2, n_colours=3
        )

    @property
    def size_m(self) -> Vec3:
        lo, hi = self._geometry[0].bounds()
        return tuple(float(v) for v in hi - lo)  # type: ignore[return-value]

    def _shapes(self, client: SimClient) -> Shapes:
        mesh, points = self._geometry
        col = client.cached(
            ("hull", self),
            lambda: client.createCollisionShape(client.GEOM_MESH, vertices=points.tolist()),
        )
        return self._mesh_shapes(client, mesh, (self.colour, self.metal, self.mouth), col)


# -- flat things, boxes, balls, water --------------------------------------------------------


@dataclass(frozen=True, kw_only=True)
class Block(SimObject):
    """A box: a tissue (thin and light), a distractor, an obstacle."""

    kind: str = "box"
    mass_kg: float = 0.1
    extents_m: Vec3 = (0.06, 0.06, 0.08)

    @property
    def size_m(self) -> Vec3:
        return self.extents_m

    def _shapes(self, client: SimClient) -> Shapes:
        half = [e / 2 for e in self.extents_m]
        return primitive_shapes(
            client,
            ("box", self.extents_m, self.colour),
            client.GEOM_BOX,
            self.colour,
            halfExtents=half,
        )


@dataclass(frozen=True, kw_only=True)
class Ball(SimObject):
    """A sphere; rolling friction keeps it from rolling away forever."""

    kind: str = "ball"
    mass_kg: float = 0.06
    radius_m: float = 0.035
    rolling_friction: float = 0.002
    round_footprint: ClassVar[bool] = True

    @property
    def size_m(self) -> Vec3:
        return (2 * self.radius_m,) * 3  # type: ignore[return-value]

    def _shapes(self, client: SimClient) -> Shapes:
        key = ("sphere", self.radius_m, self.colour)
        return primitive_shapes(client, key, client.GEOM_SPHERE, self.colour, radius=self.radius_m)


@dataclass(frozen=True, kw_only=True)
class WaterDrop(Ball):
    """One sphere of "water": small, light, slippery. All drops in a world share their shapes."""

    kind: str = "water"
    mass_kg: float = 0.001
    radius_m: float = 0.006
    friction: float = 0.05
    rolling_friction: float = 0.0001
    spinning_friction: float = 0.0001
