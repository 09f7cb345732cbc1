"""Scenes as data: which objects, and the rules that lay them out.

A :class:`SceneSpec` lists catalog objects (:data:`skillgraph.sim.catalog.CATALOG`), each placed at
random in the profile's workspace (or at a fixed spot, or beside another object), optional water
stacked in a container, and the table around the workspace. :func:`skillgraph.sim.scene.build_scene`
turns a spec, a workspace and a seed into a world.

Named scenes live in :data:`SCENES` (``bar``, ``pour``); derive variants with the spec's methods::

    spec = scene_spec("bar").only("fanta", "hand").with_obstacle(beside="fanta")
"""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

from skillgraph.errors import UnknownNameError
from skillgraph.sim.catalog import CATALOG
from skillgraph.sim.containers import Container

Vec2 = tuple[float, float]


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class Beside(_Strict):
    """Place an object right next to another one, e.g. to block a can's side approach."""

    of: str  # scene name of the anchor object
    # front: between the anchor and the robot base (blocks the approach from the robot);
    # back: behind it; left / right: beside it, as seen from the robot.
    side: Literal["front", "back", "left", "right"] = "front"
    gap_m: float = Field(default=0.01, ge=0.0, le=0.2)  # free space between the two (m)


class Near(_Strict):
    """Keep an object's centre within ``max_m`` of another's (a cup one arm can pour into)."""

    of: str  # scene name of the anchor object (placed first)
    max_m: float = Field(gt=0.0, le=1.0)


class ObjectEntry(_Strict):
    """One object of a scene."""

    item: str  # a CATALOG name: fanta, sprite, squashed_coke, tissue, hand, cup, bottle, ...
    name: str | None = None  # the name in the scene (default: ``item``)
    p_include: float = Field(default=1.0, ge=0.0, le=1.0)  # chance it is in a given seed's scene
    # Placement: random in the workspace unless fixed here (world xy, m; yaw about +z, rad).
    xy_m: Vec2 | None = None
    yaw_rad: float | None = None
    beside: Beside | None = None
    near: Near | None = None

    @field_validator("item")
    @classmethod
    def _known(cls, v: str) -> str:
        if v not in CATALOG:
            raise ValueError(f"unknown object {v!r}; available: {', '.join(sorted(CATALOG))}")
        return v

    @model_validator(mode="after")
    def _one_placement(self) -> ObjectEntry:
        if self.beside is not None and self.xy_m is not None:
            raise ValueError("give either xy_m or beside, not both")
        return self

    @property
    def scene_name(self) -> str:
        return self.name or self.item


class WaterSpec(_Strict):
    """Water drops (small spheres) stacked inside a container at the start."""

    inside: str  # scene name of a cup or bottle
    count: int = Field(default=30, ge=1, le=400)
    radius_m: float = Field(default=0.006, ge=0.003, le=0.02)
    # contact-solver iterations per step for a world with water (the default world runs 50):
    # drops in a bottle squeezed by a hand are a stiff contact stack, and at 50 the solver's
    # leftover penetration pushed drops out through the 2.5 mm wall (humanoid pour, bench
    # seeds 1000-1014, the grasp 9 cm up: 5/12 poured at 50, 8/12 at 120 and at 200)
    solver_iterations: int = Field(default=120, ge=1, le=1000)


class TableSpec(_Strict):
    """How far the table top reaches beyond the workspace (m)."""

    near_m: float = Field(default=0.12, ge=0.0)  # towards the robot (-x)
    far_m: float = Field(default=0.20, ge=0.0)  # away from the robot (+x)
    side_m: float = Field(default=0.20, ge=0.0)  # on either side (y)


class SceneSpec(_Strict):
    """A scene: objects, their layout rules, water and the table."""

    name: str
    objects: list[ObjectEntry] = Field(min_length=1)
    water: WaterSpec | None = None
    table: TableSpec = TableSpec()
    # Layout
    clearance_m: float = Field(default=0.02, ge=0.0)  # free space between footprints
    max_tries: int = Field(default=400, ge=1)  # random draws per object before giving up
    handover_jitter_m: float = Field(default=0.03, ge=0.0)  # the hand's spot varies this much
    # Physics
    settle_s: float = Field(default=0.5, ge=0.0)  # simulated time to let things come to rest

    @field_validator("objects", mode="before")
    @classmethod
    def _strings_are_items(cls, v: object) -> object:
        if isinstance(v, list | tuple):
            return [{"item": e} if isinstance(e, str) else e for e in v]
        return v

    @model_validator(mode="after")
    def _consistent(self) -> SceneSpec:
        names = [e.scene_name for e in self.objects]
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise ValueError(f"object names must be unique; repeated: {dup} (give each a name)")
        for e in self.objects:
            if e.beside is not None and e.beside.of not in names:
                raise ValueError(f"{e.scene_name}.beside.of: {e.beside.of!r} is not in {names}")
            if e.beside is not None and e.beside.of == e.scene_name:
                raise ValueError(f"{e.scene_name} cannot be placed beside itself")
            if e.near is not None and (e.near.of not in names or e.near.of == e.scene_name):
                raise ValueError(f"{e.scene_name}.near.of: {e.near.of!r} is not another object of {names}")
        if self.water is not None:
            by_name = {e.scene_name: e for e in self.objects}
            inside = by_name.get(self.water.inside)
            if inside is None or not isinstance(CATALOG[inside.item], Container):
                containers = [
                    n for n, e in by_name.items() if isinstance(CATALOG[e.item], Container)
                ]
                raise ValueError(
                    f"water.inside: {self.water.inside!r} is not a container of this scene; "
                    f"containers: {containers}"
                )
        return self

    # -- variants ------------------------------------------------------------------------------

    def names(self) -> list[str]:
        """Scene names of the objects, in order."""
        return [e.scene_name for e in self.objects]

    def only(self, *names: str) -> SceneSpec:
        """Return the same scene with just ``names`` (water stays if its container does).

        Raises:
            UnknownNameError: for a name the scene does not have.

        """
        for n in names:
            if n not in self.names():
                raise UnknownNameError("object", n, self.names())
        kept = [e for e in self.objects if e.scene_name in names]
        kept = [
            e.model_copy(update={"beside": None}) if e.beside and e.beside.of not in names else e
            for e in kept
        ]
        kept = [  # a placement rule relative to a removed object goes with it
            e.model_copy(update={"near": None}) if e.near and e.near.of not in names else e
            for e in kept
        ]
        water = self.water if self.water and self.water.inside in names else None
        return self.model_validate(
            {
                **self.model_dump(),
                "objects": [e.model_dump() for e in kept],
                "water": water and water.model_dump(),
            }
        )

    def without(self, *names: str) -> SceneSpec:
        """Return the same scene minus ``names``."""
        for n in names:
            if n not in self.names():
                raise UnknownNameError("object", n, self.names())
        return self.only(*[n for n in self.names() if n not in names])

    def with_objects(self, *entries: ObjectEntry | str) -> SceneSpec:
        """Return the same scene plus more objects (entries or catalog names)."""
        extra = [ObjectEntry(item=e) if isinstance(e, str) else e for e in entries]
        objects = [e.model_dump() for e in [*self.objects, *extra]]
        return self.model_validate({**self.model_dump(), "objects": objects})

    def with_obstacle(
        self,
        beside: str,
        side: str = "front",
        gap_m: float = 0.01,
        item: str = "obstacle",
        name: str | None = None,
    ) -> SceneSpec:
        """Return the same scene plus an obstacle right next to ``beside``.

        By default it stands between ``beside`` and the robot, blocking a side grasp from there.
        """
        entry = ObjectEntry(item=item, name=name, beside=Beside(of=beside, side=side, gap_m=gap_m))
        return self.with_objects(entry)

    def with_water(self, inside: str, count: int = 30, radius_m: float = 0.006) -> SceneSpec:
        """Return the same scene with ``count`` water drops in container ``inside``."""
        water = WaterSpec(inside=inside, count=count, radius_m=radius_m)
        return self.model_validate({**self.model_dump(), "water": water.model_dump()})


SCENES: dict[str, SceneSpec] = {
    "bar": SceneSpec(
        name="bar",
        objects=[
            "fanta",
            "sprite",
            ObjectEntry(item="squashed_coke", name="coke"),
            "tissue",
            "hand",
            "box",
            ObjectEntry(item="mug", p_include=0.5),
        ],
        # a hand's width between footprints: a bar keeps its glasses apart, and a 6-DoF arm with
        # a dexterous hand cannot reach between objects packed 2 cm apart
        clearance_m=0.05,
    ),
    # The cup within reach of the arm that takes the bottle: one arm pours, there is no
    # hand-to-hand pass.
    "pour": SceneSpec(
        name="pour",
        objects=["bottle", ObjectEntry(item="cup", near=Near(of="bottle", max_m=0.25))],
        water=WaterSpec(inside="bottle", count=30),
    ),
    # The bar with objects no skill was demonstrated on (the RASNet-GMM issue's zero-shot
    # setting): an upright Coke can and a spray bottle where the Fanta and the squashed Coke
    # were; the Sprite, the tissue, the hand and the distractors as in ``bar``.
    "zero_shot": SceneSpec(
        name="zero_shot",
        objects=[
            ObjectEntry(item="coke_can", name="coke"),
            ObjectEntry(item="spray_bottle", name="spray"),
            "sprite",
            "tissue",
            "hand",
            "box",
            ObjectEntry(item="mug", p_include=0.5),
        ],
        clearance_m=0.05,
    ),
    # The handshake (RASNet-GMM issue, zero-shot): a human hand offered upright across the table,
    # low, on the robot's right; the bar's drinks and tissue around it.
    "handshake": SceneSpec(
        name="handshake",
        objects=[
            ObjectEntry(item="handshake_hand", name="hand"),
            "fanta",
            "sprite",
            "tissue",
            ObjectEntry(item="box", p_include=0.5),
        ],
        clearance_m=0.05,
    ),
    # "Put all the cans in the bin": the bin stands in the middle at the table's near edge, where
    # both arms reach it (each can goes in with the hand that took it, no pass) and where it is
    # not in the way of a hand coming for a can behind it.
    "bin": SceneSpec(
        name="bin",
        objects=[
            ObjectEntry(item="bin", xy_m=(0.29, 0.0)),
            "fanta",
            "sprite",
            ObjectEntry(item="squashed_coke", name="coke"),
            ObjectEntry(item="box", p_include=0.5),
        ],
        clearance_m=0.05,
    ),
}
"""The named scenes: ``bar`` (drinks, tissue, squashed can, the human hand, 1-2 distractors),
``pour`` (an open bottle holding water drops, a cup), ``zero_shot`` (the bar with an upright
Coke can and a spray bottle, never demonstrated), ``handshake`` (a hand offered upright
across the table) and ``bin`` (three cans, a bin in the
middle)."""


def scene_spec(name: str) -> SceneSpec:
    """Return the named scene ``name``, or read a SceneSpec from a ``.json`` file.

    Raises:
        UnknownNameError: listing the named scenes.
        SkillGraphError: for a scene file that is missing or does not validate.

    """
    if name.endswith(".json"):
        return _scene_file(name)
    try:
        return SCENES[name]
    except KeyError:
        raise UnknownNameError("scene", name, SCENES) from None


def _scene_file(path: str) -> SceneSpec:
    from pathlib import Path

    from pydantic import ValidationError

    from skillgraph.errors import SkillGraphError

    p = Path(path)
    if not p.is_file():
        raise SkillGraphError(f"{p}: no such scene file")
    try:
        return SceneSpec.model_validate_json(p.read_text())
    except ValidationError as e:
        err = e.errors()[0]
        where = ".".join(str(x) for x in err["loc"]) or "(top level)"
        raise SkillGraphError(f"{p}: {where}: {err['msg']} (got {err.get('input')!r})") from None
