"""Build a scene in a world: the table, the objects laid out per a :class:`SceneSpec`, settled.

Layout rules (world frame, metres; robot base at the origin facing +x):
    * Table-top objects get a uniform random position with its origin inside the workspace
      rectangle, a uniform random yaw, their authored (upright) orientation, and a footprint that
      stays on the table and ``clearance_m`` away from every other footprint.
    * An object with ``beside`` sits ``gap_m`` from its anchor, on the given side as seen from the
      robot, turned so its thin side faces the anchor; it may lie outside the workspace.
    * The human hand hovers ``hover_m`` above the table at the workspace's ``handover_xy_m`` (or,
      if the profile has none, just past the workspace's -y edge), fingers towards the robot;
      a hand offered for a handshake, anywhere in the robot's right half of the workspace.
    * Water drops are stacked in their container, then everything settles for ``settle_s``.

All random draws come from ``numpy.random.default_rng(seed)`` in a fixed order, and PyBullet is
deterministic, so a seed fixes the scene.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from skillgraph.errors import InfeasibleError, UnknownNameError
from skillgraph.robot import Workspace
from skillgraph.sim._placement import Footprint, fits, footprint, gap, within
from skillgraph.sim.catalog import make_object
from skillgraph.sim.client import SimClient
from skillgraph.sim.containers import Container
from skillgraph.sim.furniture import Floor, Table
from skillgraph.sim.objects import SimObject, body_aabb
from skillgraph.sim.pose import Pose, quat_from_rpy
from skillgraph.sim.spec import (
    SCENES,
    Beside,
    Near,
    ObjectEntry,
    SceneSpec,
    TableSpec,
    WaterSpec,
    scene_spec,
)

__all__ = [
    "SCENES",
    "Beside",
    "ObjectEntry",
    "Scene",
    "SceneObject",
    "SceneSpec",
    "TableSpec",
    "WaterSpec",
    "build_scene",
    "scene_spec",
]

_DROP_MARGIN_M = 0.0008  # space between stacked water drops and the walls


class SceneObject(NamedTuple):
    """An object in a built scene: its ``name``, semantic ``kind``, PyBullet ``body`` and model."""

    name: str
    kind: str
    body: int
    model: SimObject


class Scene:
    """A built scene: object name -> body, kinds, and live poses read from the world."""

    def __init__(
        self,
        client: SimClient,
        spec: SceneSpec,
        seed: int,
        workspace: Workspace,
        table: Table,
        table_body: int,
        floor_body: int,
        objects: dict[str, SceneObject],
    ):
        self.client, self.spec, self.seed, self.workspace = client, spec, seed, workspace
        self.table, self.table_body, self.floor_body = table, table_body, floor_body
        self.objects = objects

    @property
    def bodies(self) -> dict[str, int]:
        """Object name -> body id (table and floor not included)."""
        return {n: o.body for n, o in self.objects.items()}

    @property
    def table_height_m(self) -> float:
        return self.workspace.table_height_m

    def names(self, kind: str | None = None) -> list[str]:
        """Object names in build order, optionally only those of semantic ``kind``."""
        return [n for n, o in self.objects.items() if kind is None or o.kind == kind]

    def __getitem__(self, name: str) -> SceneObject:
        try:
            return self.objects[name]
        except KeyError:
            raise UnknownNameError("object", name, self.objects) from None

    def __contains__(self, name: object) -> bool:
        return name in self.objects

    def body(self, name: str) -> int:
        return self[name].body

    def kind(self, name: str) -> str:
        return self[name].kind

    def pose(self, name: str) -> Pose:
        """World pose of the object's origin (its bounding-box centre; see objects)."""
        pos, orn = self.client.getBasePositionAndOrientation(self[name].body)
        return Pose(tuple(pos), tuple(orn))

    def poses(self) -> dict[str, Pose]:
        return {n: self.pose(n) for n in self.objects}

    def aabb(self, name: str) -> tuple[np.ndarray, np.ndarray]:
        """World axis-aligned bounds ``(low, high)`` of the object's collision shape (m).

        PyBullet pads these by its collision margin (a few mm per side); :meth:`box_corners`
        gives the object's own geometry.
        """
        return body_aabb(self.client, self[name].body)

    def box_corners(self, name: str) -> np.ndarray:
        """(8, 3) world corners of the object's own bounding box at its current pose (m)."""
        lo, hi = self[name].model.bounds_m
        local = np.array(
            [[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])]
        )
        t = self.pose(name).matrix()
        return local @ t[:3, :3].T + t[:3, 3]

    def names_by_body(self) -> dict[int, str]:
        """Body id -> name for every body of the scene, including ``table`` and ``floor``."""
        out = {o.body: n for n, o in self.objects.items()}
        out[self.table_body], out[self.floor_body] = "table", "floor"
        return out

    def __repr__(self) -> str:
        return f"Scene({self.spec.name!r}, seed={self.seed}, objects={self.names()})"


def build_scene(client: SimClient, spec: SceneSpec | str, workspace: Workspace, seed: int) -> Scene:
    """Lay out ``spec`` on a table around ``workspace`` in ``client``'s world and settle it.

    Args:
        client: an empty world (the scene adds a floor and a table).
        spec: a spec or the name of one in :data:`SCENES`.
        workspace: the profile's workspace (table height, the region objects go in).
        seed: fixes every random choice.

    Raises:
        UnknownNameError: for an unknown scene name.
        InfeasibleError: if an object finds no free spot in ``spec.max_tries`` draws.

    """
    if isinstance(spec, str):
        spec = scene_spec(spec)
    rng = np.random.default_rng(seed)
    table, table_xy, top_x, top_y = _table(workspace, spec.table)
    floor_body = Floor(name="floor").spawn(client)
    table_body = table.spawn(client, Pose((table_xy[0], table_xy[1], 0.0)))

    included = [e for e in spec.objects if rng.random() < e.p_include]
    names = {e.scene_name for e in included}
    included = [e for e in included if e.beside is None or e.beside.of in names]
    models = {e.scene_name: make_object(e.item, e.scene_name) for e in included}
    anchors = [e for e in included if e.beside is None]
    # The hand first (its spot is nearly fixed), then large footprints first (they pack better).
    # Objects kept near another go after it.
    anchors.sort(key=lambda e: (models[e.scene_name].hover_m is None, e.near is not None,
                                -_area(models[e.scene_name])))

    layout = _Layout(spec, workspace, top_x, top_y, rng, seed)
    poses: dict[str, Pose] = {}
    for entry in anchors:
        group = [e for e in included if e.beside is not None and e.beside.of == entry.scene_name]
        poses.update(layout.place(entry, models[entry.scene_name], group, models))

    objects = {}
    for entry in included:  # spawn in spec order so body ids follow the spec
        model = models[entry.scene_name]
        body = model.spawn(client, poses[entry.scene_name])
        objects[model.name] = SceneObject(model.name, model.kind, body, model)
    if spec.water is not None and spec.water.inside in objects:
        objects.update(_pour_in(client, spec.water, objects[spec.water.inside], poses))
    client.run(spec.settle_s)
    return Scene(client, spec, seed, workspace, table, table_body, floor_body, objects)


def _table(ws: Workspace, t: TableSpec) -> tuple[Table, tuple[float, float], tuple, tuple]:
    x0, x1 = ws.x_m[0] - t.near_m, ws.x_m[1] + t.far_m
    y0, y1 = ws.y_m[0] - t.side_m, ws.y_m[1] + t.side_m
    table = Table(name="table", top_m=(x1 - x0, y1 - y0), height_m=ws.table_height_m)
    return table, ((x0 + x1) / 2, (y0 + y1) / 2), (x0, x1), (y0, y1)


def _area(model: SimObject) -> float:
    lo, hi = model.bounds_m
    return (hi[0] - lo[0]) * (hi[1] - lo[1])


class _Layout:
    """Rejection sampling of non-overlapping footprints."""

    def __init__(
        self,
        spec: SceneSpec,
        ws: Workspace,
        top_x: tuple,
        top_y: tuple,
        rng: np.random.Generator,
        seed: int,
    ):
        self.spec, self.ws, self.rng, self.seed = spec, ws, rng, seed
        self.top_x, self.top_y = top_x, top_y
        self.placed: list[Footprint] = []

    def place(
        self,
        entry: ObjectEntry,
        model: SimObject,
        group: list[ObjectEntry],
        models: dict[str, SimObject],
    ) -> dict[str, Pose]:
        """Poses for ``entry`` and the objects placed beside it."""
        clearance = self.spec.clearance_m
        for _ in range(self.spec.max_tries):
            x, y, yaw = self._draw(entry, model)
            fp = footprint(model, x, y, yaw)
            hovering = model.hover_m is not None
            if not (hovering or within(fp, self.top_x, self.top_y)):
                continue
            if not fits(fp, self.placed, clearance):
                continue
            if entry.near is not None and not self._near(fp, entry.near):
                continue
            extra = [self._beside(e.beside, models[e.scene_name], fp) for e in group]
            if all(
                within(f, self.top_x, self.top_y)
                and fits(f, self.placed, clearance)
                and gap(f, fp) >= 0.0
                for f in extra
            ):
                if all(
                    fits(a, [b], clearance) for i, a in enumerate(extra) for b in extra[i + 1 :]
                ):
                    break
        else:
            raise InfeasibleError(
                f"laying out {entry.scene_name!r} in scene {self.spec.name!r} (seed {self.seed})",
                [
                    f"no spot {clearance} m clear of {[p.name for p in self.placed]} inside "
                    f"x {list(self.ws.x_m)}, y {list(self.ws.y_m)} in {self.spec.max_tries} draws"
                ],
            )
        self.placed += [fp, *extra]
        out = {model.name: self._pose(model, fp)}
        for e, f in zip(group, extra, strict=True):
            out[e.scene_name] = self._pose(models[e.scene_name], f)
        return out

    def _near(self, fp: Footprint, rule) -> bool:
        anchor = next((p for p in self.placed if p.name == rule.of), None)
        if anchor is None:  # the anchor was left out of this seed's scene
            return True
        return math.hypot(fp.x - anchor.x, fp.y - anchor.y) <= rule.max_m

    def _draw(self, entry: ObjectEntry, model: SimObject) -> tuple[float, float, float]:
        rng = self.rng
        if model.hover_m is not None:  # a human hand, reaching to the robot
            if getattr(model, "at_handover", True):  # at the handover spot
                hx, hy = self.ws.handover_xy_m or (sum(self.ws.x_m) / 2, self.ws.y_m[0] - 0.06)
                j = self.spec.handover_jitter_m
                x, y = (hx + rng.uniform(-j, j), hy + rng.uniform(-j, j))
            else:  # offered across the table, in the robot's right half of the workspace
                x = rng.uniform(*self.ws.x_m)
                y = rng.uniform(self.ws.y_m[0], sum(self.ws.y_m) / 2)
            yaw = math.atan2(-y, -x) + rng.uniform(-0.15, 0.15)
        else:
            x, y = rng.uniform(*self.ws.x_m), rng.uniform(*self.ws.y_m)
            yaw = rng.uniform(-math.pi, math.pi)
        if entry.xy_m is not None:
            x, y = entry.xy_m
        if entry.yaw_rad is not None:
            yaw = entry.yaw_rad
        return x, y, yaw

    def _beside(self, rule: Beside, model: SimObject, anchor: Footprint) -> Footprint:
        d = np.array([anchor.x, anchor.y])
        d = d / np.linalg.norm(d) if np.linalg.norm(d) > 1e-9 else np.array([1.0, 0.0])
        u = {
            "front": -d,
            "back": d,
            "left": np.array([-d[1], d[0]]),
            "right": np.array([d[1], -d[0]]),
        }[rule.side]
        reach = float(((anchor.polygon - (anchor.x, anchor.y)) @ u).max())
        behind = -model.bounds_m[0][0]  # origin to the face that will look at the anchor
        x, y = np.array([anchor.x, anchor.y]) + u * (reach + behind + rule.gap_m)
        yaw = math.atan2(-u[1], -u[0])  # local +x points back at the anchor
        return footprint(model, float(x), float(y), yaw)

    def _pose(self, model: SimObject, fp: Footprint) -> Pose:
        h = self.ws.table_height_m
        z = h + model.hover_m if model.hover_m is not None else h - model.bounds_m[0][2] + 5e-4
        return Pose((fp.x, fp.y, z), quat_from_rpy(0.0, 0.0, fp.yaw))


def _pour_in(
    client: SimClient, water: WaterSpec, container: SceneObject, poses: dict[str, Pose]
) -> dict[str, SceneObject]:
    """Water drops stacked in hexagonal layers inside ``container``'s cavity."""
    model = container.model
    assert isinstance(model, Container)  # checked by SceneSpec
    cav, r = model.cavity_m, water.radius_m
    spots = _stack(
        cav.radius_m - r - _DROP_MARGIN_M,
        cav.bottom_z_m + r + _DROP_MARGIN_M,
        cav.top_z_m - r,
        r,
        water.count,
    )
    if len(spots) < water.count:
        raise InfeasibleError(
            f"putting {water.count} water drops in {container.name!r}",
            [f"only {len(spots)} drops of radius {r} m fit in its cavity {tuple(cav)}"],
        )
    t = poses[container.name].matrix()
    drop = make_object("water", radius_m=r)
    out = {}
    for i, p in enumerate(spots):
        name = f"water_{i:03d}"
        world = t[:3, :3] @ p + t[:3, 3]
        body = drop.spawn(client, Pose(tuple(world)))
        out[name] = SceneObject(name, drop.kind, body, drop)
    return out


def _stack(radius: float, z0: float, z1: float, r: float, count: int) -> list[np.ndarray]:
    """Up to ``count`` sphere centres in hexagonal layers inside a cylinder (container frame)."""
    pitch = 2 * r + _DROP_MARGIN_M
    spots: list[np.ndarray] = []
    z, layer = z0, 0
    while z <= z1 and len(spots) < count:
        shift = (pitch / 2) * (layer % 2)
        n = int(radius // pitch) + 1
        layer_spots = []
        for i in range(-n, n + 1):
            for j in range(-n, n + 1):
                x = (i + j / 2) * pitch + shift
                y = j * pitch * math.sqrt(3) / 2
                if math.hypot(x, y) <= radius:
                    layer_spots.append(np.array([x, y, z]))
        layer_spots.sort(key=lambda p: (round(math.hypot(p[0], p[1]), 6), p[0], p[1]))
        spots += layer_spots[: count - len(spots)]
        z += pitch
        layer += 1
    return spots
