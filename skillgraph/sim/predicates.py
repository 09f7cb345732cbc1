"""Live predicates read from the simulation, never from the plan.

Each reading is physical: contacts between the hand's links and the object, heights above the
table, distances to the human hand, the water drops inside the cup. The thresholds are the
success criteria of the scripted expert (lifted >= 5 cm, delivered within 5 cm and released,
>= 80% of the water in the cup).
"""

from __future__ import annotations

import numpy as np
from pydantic import BaseModel

from skillgraph.predicates import (
    ApproachClear,
    Delivered,
    HandEmpty,
    Holding,
    Inside,
    Lifted,
    OnTable,
    Poured,
    Predicate,
    Present,
    Shaken,
    ShapeIs,
    State,
    Upright,
)
from skillgraph.sim.pose import quat_to_matrix

# The object kinds the scene catalog knows, and the shape each one really has.
TRUE_SHAPE = {
    "can": "cylindrical", "bottle": "cylindrical", "spray_bottle": "cylindrical",
    "squashed_can": "crushed", "tissue": "thin_flat",
    "hand": "hand", "cup": "container", "mug": "container", "bin": "container", "box": "unknown", "ball": "unknown",
    "obstacle": "unknown",
}
# Upright: the body's z axis within upright_deg of vertical; for the flat kinds (a squashed
# can, a tissue) that is lying on their flat side, as they rest (a placed one must be, too).
UPRIGHT_KINDS = {"can", "bottle", "spray_bottle", "cup", "mug", "box", "squashed_can", "tissue"}
_GRASPABLE = {"can", "bottle", "spray_bottle", "squashed_can", "tissue", "cup", "mug", "box", "ball"}
# Containers things are put into (Inside); a cup receives water (Poured), not cans.
_OPEN_BINS = {"bin"}


class Thresholds(BaseModel):
    lifted_m: float = 0.05  # object bottom above the table
    on_table_m: float = 0.01  # object bottom within this of the table surface
    upright_deg: float = 20.0
    delivered_m: float = 0.05  # object surface to the human hand, released and off the table
    poured_fraction: float = 0.8
    side_clearance_m: float = 0.10  # as the planner's rule; measured on true footprints
    corridor_half_width_m: float = 0.07
    corridor_length_m: float = 0.16
    top_clearance_m: float = 0.05
    low_m: float = 0.035  # lower than this, a thing in the corridor is passed over (the planner's rule)


def read_state(world, th: Thresholds) -> State:
    """Every predicate that holds in ``world`` (a SimWorld) now."""
    sc, robot = world.scene, world.robot
    table_z = sc.table_height_m
    facts: set[Predicate] = set()
    held: dict[str, str] = {}
    taken = getattr(world, "taken", {})  # delivered and taken away by the recipient
    for arm, spec in world.profile.arms.items():
        links = world.profile.hands[spec.hand].contact_links or None
        for name in sc.names():
            if sc.kind(name) not in _GRASPABLE or name in taken:
                continue
            body = sc.body(name)
            touching = robot.contacts_with(body, links)
            lo, _ = sc.aabb(name)
            off_table = not world.client.getContactPoints(body, sc.table_body)
            if len(touching) >= 2 and off_table and lo[2] > table_z + th.on_table_m:
                held[name] = arm
                facts.add(Holding(arm, name))
    for arm in world.profile.arms:
        if arm not in held.values():
            facts.add(HandEmpty(arm))
    human = world.human_hand()
    for name in sc.names():
        kind = sc.kind(name)
        if name in taken:
            facts.add(Delivered(name, taken[name]))
            continue
        facts.add(Present(name))
        facts.add(ShapeIs(name, TRUE_SHAPE.get(kind, "unknown")))
        if kind not in _GRASPABLE:
            continue
        pose = sc.pose(name)
        lo, _ = sc.aabb(name)
        bottom = lo[2] - 0.004  # the AABB carries PyBullet's collision margin
        if bottom < table_z + th.on_table_m and world.client.getContactPoints(sc.body(name), sc.table_body):
            facts.add(OnTable(name))
        if bottom > table_z + th.lifted_m:
            facts.add(Lifted(name))
        z_axis = quat_to_matrix(pose.orientation)[:, 2]
        if kind in UPRIGHT_KINDS and z_axis[2] > np.cos(np.radians(th.upright_deg)):
            facts.add(Upright(name))
        if human is not None and name not in held and OnTable(name) not in facts:
            near = world.client.getClosestPoints(sc.body(name), sc.body(human), th.delivered_m)
            if near:
                facts.add(Delivered(name, human))
    for hand, arm in getattr(world, "shaken", {}).items():
        facts.add(Shaken(hand, arm))
    facts |= _approaches(world, th)
    facts |= _inside(world, held)
    for dst in world.water_targets():
        frac = world.water_fraction_in(dst)
        if frac >= th.poured_fraction:
            for src in sc.names("bottle"):
                facts.add(Poured(src, dst))
    return State(facts)


_DIGITS = ("thumb", "index", "middle", "ring", "little")


def clasp_digits(world, arm: str, obj: str) -> set[str]:
    """The digits of ``arm``'s hand touching ``obj`` now: thumb, index... for a dexterous hand
    (from its contact links' names), each jaw link of a gripper; the palm does not count."""
    hand = world.profile.hand_of(arm)
    touching = world.robot.contacts_with(world.scene.body(obj), hand.contact_links or None)
    digits = set()
    for link in touching:
        digit = next((d for d in _DIGITS if d in link), None)
        if digit is None and "finger" in link:  # a gripper's jaw
            digit = link
        if digit is not None:
            digits.add(digit)
    return digits


def clasping(world, arm: str, obj: str) -> bool:
    """Whether ``arm``'s hand clasps ``obj``: the thumb and at least two fingers touch it (a
    parallel gripper: both jaws), the issue's handshake criterion."""
    digits = clasp_digits(world, arm, obj)
    if world.profile.hand_of(arm).is_gripper:
        return len(digits) >= 2
    return "thumb" in digits and len(digits - {"thumb"}) >= 2


def _inside(world, held: dict[str, str]) -> set[Predicate]:
    """Inside(obj, c): a loose object whose centre is within the open container ``c``'s
    cavity (in its own frame: inside the inner radius, between the floor and the rim)."""
    from skillgraph.sim.containers import Container

    sc = world.scene
    out: set[Predicate] = set()
    for c in sc.names():
        model = sc[c].model
        if not isinstance(model, Container) or sc.kind(c) not in _OPEN_BINS:
            continue
        inv = np.linalg.inv(sc.pose(c).matrix())
        cav = model.cavity_m
        for name in sc.names():
            if name == c or name in held or sc.kind(name) not in _GRASPABLE:
                continue
            p = inv @ np.r_[sc.pose(name).position, 1.0]
            if np.hypot(p[0], p[1]) < cav.radius_m and cav.bottom_z_m < p[2] < cav.top_z_m:
                out.add(Inside(name, c))
    return out


def _approaches(world, th: Thresholds) -> set[Predicate]:
    """ApproachClear from the true footprints, with the same geometry the planner uses."""
    sc = world.scene
    taken = getattr(world, "taken", {})
    on_table = [n for n in sc.names()
                if sc.kind(n) in _GRASPABLE | _OPEN_BINS | {"obstacle"} and n not in taken]
    xy = {n: _xyh(world, n) for n in on_table}
    out: set[Predicate] = set()
    for n in on_table:
        if sc.kind(n) not in _GRASPABLE:
            continue
        side, top = approaches_at(xy[n], [xy[m] for m in on_table if m != n], th)
        if side:
            out.add(ApproachClear(n, "side"))
        if top:
            out.add(ApproachClear(n, "top"))
    return out


def _xyh(world, name: str) -> np.ndarray:
    """(x, y, height above the table) of an object."""
    sc = world.scene
    top = sc.box_corners(name)[:, 2].max()
    return np.r_[sc.pose(name).position[:2], top - world.profile.workspace.table_height_m]


def table_neighbours(world, exclude: str) -> list[np.ndarray]:
    """(x, y, height) of everything on the table that blocks an approach, but ``exclude``."""
    sc = world.scene
    return [_xyh(world, n) for n in sc.names()
            if n != exclude and sc.kind(n) in _GRASPABLE | {"obstacle"}]


def approaches_at(p: np.ndarray, others: list[np.ndarray], th: Thresholds) -> tuple[bool, bool]:
    """(side clear, top clear) for an object at ``p`` (xy, m) among ``others`` (xy, or xy and
    height): nothing within the clearances nor in the corridor from ``p`` toward the robot base;
    for the side, things lower than ``th.low_m`` (a tissue the hand passes over) do not count."""
    p = np.asarray(p, dtype=float)[:2]
    toward = -p / max(np.linalg.norm(p), 1e-9)
    side = top = True
    for o in others:
        low = len(o) > 2 and o[2] < th.low_m
        q = np.asarray(o[:2], dtype=float) - p
        dist = float(np.linalg.norm(q))
        along = float(q @ toward)
        across = abs(float(q[0] * toward[1] - q[1] * toward[0]))
        in_corridor = 0 < along < th.corridor_length_m and across < th.corridor_half_width_m
        # a low thing (an 18 mm tissue) passes under the side grasp, which closes about 6 cm
        # up the object: near it or in the corridor alike (the labelled scene set's rule)
        if not low and (dist < th.side_clearance_m or in_corridor):
            side = False
        if dist < th.top_clearance_m:
            top = False
    return side, top
