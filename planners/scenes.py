"""A labelled scene set for the LGSS planners: seeded scenes with ground truth from the simulator.

Every scene is generated on the fly from its seed (nothing is stored): a layout template (the bar,
the pour table, or both mixed), a random subset of the catalog's objects, distractors the
planner has no name for (a box, a mug, a ball), clutter (objects placed right beside others,
which partly hides them from the camera) and obstacles (a block standing between an object and the
robot, which blocks the side approach). Ground truth comes from the simulation, never from the
planner: each target's box and mask from the renderer's segmentation buffer, its approaches from
the true footprints (:func:`skillgraph.sim.predicates.read_state`), and so the skill it needs:

    ============================  ===============================================
    target                        correct skill
    ============================  ===============================================
    upright can or bottle         side_grasp if the side approach is clear,
                                  else lift_up if the top is clear, else none
    crushed can                   lift_up if the top is clear, else none
    tissue (thin, flat)           top_pinch if the top is clear, else none
    the human hand                deliver
    cup (an open container)       pour
    ============================  ===============================================

"none" means no registered skill can do it; the right answer is then a refusal. A thing lower
than ``Thresholds.low_m`` (3.5 cm: the folded tissue) never blocks a side approach, beside the
object or in the corridor: the side grasp closes at the object's mid-height, above it
(:func:`_side_passes_over_low`).

Splits (by seed range; documented here and in planners/README.md):
    * ``train``: seeds 0 .. 99_999. Rules were tuned and in-context examples picked only here.
    * ``heldout``: seeds 1_000_000 .. 1_099_999. Never used to tune anything; report on it.
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Literal, NamedTuple

import numpy as np

from skillgraph.errors import InfeasibleError
from skillgraph.sim.scene import Beside, ObjectEntry, SceneSpec

Split = Literal["train", "heldout"]
SPLITS: dict[str, int] = {"train": 0, "heldout": 1_000_000}
SPLIT_SIZE = 100_000

# What each catalog item is, as a target of the evaluation (items left out are distractors).
TARGET_CLASS = {
    "fanta": "can",
    "sprite": "can",
    "squashed_coke": "crushed can",
    "tissue": "tissue",
    "bottle": "bottle",
    "hand": "hand",
    "cup": "cup",
}
_UPRIGHT = ("fanta", "sprite", "bottle")
_DISTRACTORS = ("box", "mug", "ball")


class Target(NamedTuple):
    """One labelled object of a rendered scene."""

    name: str  # its name in the scene (and in the planner's vocabulary)
    cls: str  # evaluation class: can, can (side blocked), crushed can, tissue, bottle, hand, cup
    skill: str | None  # the correct skill; None: no skill can do it (refuse)
    box: tuple[int, int, int, int]  # x1, y1, x2, y2 (exclusive end), from the segmentation buffer
    mask: np.ndarray  # bool HxW, visible pixels
    pixels: int
    side_clear: bool = True  # the true approaches (from the true footprints)
    top_clear: bool = True


class LabelledScene(NamedTuple):
    seed: int
    spec: SceneSpec
    observation: object  # skillgraph.Observation (rgb, camera model, table height)
    targets: list[Target]
    visible: list[str]  # every object with visible pixels, targets and distractors


def split_seeds(split: Split, n: int, start: int = 0) -> range:
    """The first ``n`` seeds of ``split`` (after skipping ``start``)."""
    if split not in SPLITS:
        raise ValueError(f"unknown split {split!r}; splits: {', '.join(SPLITS)}")
    if start + n > SPLIT_SIZE:
        raise ValueError(f"split {split!r} has {SPLIT_SIZE} seeds; asked for {start + n}")
    base = SPLITS[split] + start
    return range(base, base + n)


def scene_for(seed: int, simplify: int = 0) -> SceneSpec:
    """The scene spec of ``seed`` (deterministic). ``simplify`` drops the extras one by one when a
    layout does not fit (obstacle and clutter first, then distractors).
    """
    rng = np.random.default_rng([seed, 4])
    template = rng.choice(["bar", "pour", "mixed"], p=[0.5, 0.2, 0.3])
    pool = {
        "bar": ["fanta", "sprite", "squashed_coke", "tissue"],
        "pour": ["bottle", "cup"],
        "mixed": ["fanta", "sprite", "squashed_coke", "tissue", "bottle", "cup"],
    }[str(template)]
    keep = [o for o in pool if rng.random() < (0.8 if template != "pour" else 1.0)] or [pool[0]]
    if template == "pour":
        keep += [o for o in ("fanta", "squashed_coke", "tissue") if rng.random() < 0.35]
    hand = rng.random() < (0.9 if template != "pour" else 0.5)
    distractors = [d for d in _DISTRACTORS if rng.random() < 0.4]
    # Obstacles: a block standing between an object and the robot (its side approach is blocked).
    obstacle = rng.random() < 0.35
    blocked = str(rng.choice(keep))
    # Clutter: one object placed right beside another (behind it: partly hidden by it).
    clutter = rng.random() < 0.3 and len(keep) >= 2
    pair = [str(x) for x in rng.choice(keep, size=2, replace=False)] if len(keep) >= 2 else keep * 2
    side = str(rng.choice(["back", "left", "right"]))
    gap = float(rng.uniform(0.005, 0.03))
    clearance = float(rng.uniform(0.01, 0.04))

    drop = simplify
    if drop >= 1:
        obstacle = False
    if drop >= 2:
        clutter = False
    if drop >= 3:
        distractors = []
    entries: list[ObjectEntry] = []
    for item in keep:
        name = "coke" if item == "squashed_coke" else None
        beside = None
        if clutter and item == pair[1] and pair[0] != pair[1]:
            beside = Beside(of=_name(pair[0]), side=side, gap_m=gap)
        entries.append(ObjectEntry(item=item, name=name, beside=beside))
    if hand:
        entries.append(ObjectEntry(item="hand"))
    entries += [ObjectEntry(item=d) for d in distractors]
    if obstacle and not (clutter and blocked == pair[1]):
        entries.append(
            ObjectEntry(
                item="obstacle",
                beside=Beside(
                    of=_name(blocked), side="front", gap_m=float(rng.uniform(0.005, 0.03))
                ),
            )
        )
    return SceneSpec(name=f"labelled-{seed}", objects=entries, clearance_m=clearance, settle_s=0.3)


def _name(item: str) -> str:
    return "coke" if item == "squashed_coke" else item


def _approach(name: str, facts) -> tuple[bool, bool]:
    from skillgraph.predicates import ApproachClear

    return ApproachClear(name, "side") in facts, ApproachClear(name, "top") in facts


def _expected(kind_item: str, name: str, facts) -> tuple[str, str | None]:
    from skillgraph.predicates import Upright

    side, top = _approach(name, facts)
    cls = TARGET_CLASS[kind_item]
    if cls in ("can", "bottle"):
        if Upright(name) in facts and side:
            return cls, "side_grasp"
        return (f"{cls} (side blocked)" if cls == "can" else cls), ("lift_up" if top else None)
    if cls == "crushed can":
        return cls, "lift_up" if top else None
    if cls == "tissue":
        return cls, "top_pinch" if top else None
    return cls, {"hand": "deliver", "cup": "pour"}[cls]


def _side_passes_over_low(world, facts, th):
    """The facts, with ``ApproachClear(x, "side")`` re-read so that a thing lower than ``th.low_m``
    blocks no side grasp at all, beside the object as well as in the corridor.

    Why: a side grasp closes the hand round the object at its mid-height (6 cm up a can), and
    the hand comes in at that height; a thing under ``low_m`` (the folded tissue, 18 mm) is below
    the hand wherever it lies. The live rule (``skillgraph.sim.predicates.approaches_at``) passes
    over low things in the corridor only, so a tissue 9.7 cm in front of a can blocked its side
    while one 10.1 cm in front did not, and one right behind it (hidden from the camera by the can)
    blocked it too. The top approach is left as the live state reads it (a hand coming down next
    to a tissue does land on it).
    """
    from skillgraph.predicates import ApproachClear, State
    from skillgraph.sim.predicates import _GRASPABLE, _xyh, approaches_at

    sc = world.scene
    on_table = [n for n in sc.names() if sc.kind(n) in _GRASPABLE | {"obstacle"}]
    xyh = {n: _xyh(world, n) for n in on_table}
    out = {f for f in facts if not (isinstance(f, ApproachClear) and f.direction == "side")}
    for n in on_table:
        if sc.kind(n) not in _GRASPABLE:
            continue
        tall = [xyh[m] for m in on_table if m != n and xyh[m][2] >= th.low_m]
        if approaches_at(xyh[n], tall, th)[0]:
            out.add(ApproachClear(n, "side"))
    return State(out)


def render_labelled(seed: int, profile, min_pixels: int = 150) -> LabelledScene:
    """Build, settle and render the scene of ``seed`` and label its targets from the simulator."""
    from skillgraph.perception import PinholeCamera
    from skillgraph.sim.camera import Camera
    from skillgraph.sim.ground_truth import object_masks
    from skillgraph.sim.predicates import Thresholds, read_state
    from skillgraph.sim.world import SimWorld
    from skillgraph.world import Observation

    for simplify in range(4):
        spec = scene_for(seed, simplify)
        try:
            world = SimWorld(profile, spec, seed)
            break
        except InfeasibleError:
            continue
    else:
        raise InfeasibleError(f"labelled scene {seed}", ["no layout fits even without extras"])
    try:
        cam_spec = profile.cameras[world.camera_name]
        pose = world.camera_pose()
        cam = Camera.from_spec(cam_spec, pose)
        frame = cam.render(world.client, segmentation=True)
        k = cam.intrinsics
        obs = Observation(
            rgb=frame.rgb,
            camera=world.camera_name,
            table_z=profile.workspace.table_height_m,
            camera_model=PinholeCamera.from_opencv(k.fx, k.fy, k.cx, k.cy, k.width_px,
                                                   k.height_px, pose),
        )
        facts = _side_passes_over_low(world, read_state(world, Thresholds()), Thresholds())
        items = {e.scene_name: e.item for e in spec.objects}
        masks = object_masks(frame, world.scene.bodies)
        targets = []
        for name, mask in masks.items():
            item = items.get(name)
            if item not in TARGET_CLASS or mask.sum() < min_pixels:
                continue
            cls, skill = _expected(item, name, facts)
            ys, xs = np.nonzero(mask)
            box = (int(xs.min()), int(ys.min()), int(xs.max()) + 1, int(ys.max()) + 1)
            targets.append(
                Target(name, cls, skill, box, mask, int(mask.sum()), *_approach(name, facts))
            )
        visible = sorted(n for n in masks if not n.startswith("water"))
        return LabelledScene(seed, spec, obs, targets, visible)
    finally:
        world.close()


def labelled_scenes(split: Split, n: int, profile=None, start: int = 0) -> Iterator[LabelledScene]:
    """The first ``n`` labelled scenes of ``split``, rendered one at a time."""
    if profile is None:
        from skillgraph.registry import load_robot

        profile = load_robot("humanoid")
    for seed in split_seeds(split, n, start):
        yield render_labelled(seed, profile)
