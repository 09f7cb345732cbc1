"""The named objects scenes are built from, and a way to copy one with changes."""

from __future__ import annotations

import dataclasses

from skillgraph.errors import UnknownNameError
from skillgraph.sim.containers import Bin, Bottle, Cup, Mug
from skillgraph.sim.hand import HandshakeHand, HumanHand
from skillgraph.sim.objects import (
    BLUE,
    GREEN,
    LIGHT_BLUE,
    LIME,
    MAGENTA,
    ORANGE,
    PINK,
    PURPLE,
    RED,
    TEAL,
    WATER_BLUE,
    WHITE,
    YELLOW,
    Ball,
    Block,
    Can,
    SimObject,
    SprayBottle,
    SquashedCan,
    WaterDrop,
)

CATALOG: dict[str, SimObject] = {
    o.name: o
    for o in (
        Can(name="fanta", colour=ORANGE),
        Can(name="sprite", colour=GREEN),
        SquashedCan(name="squashed_coke", colour=RED),
        # Zero-shot objects: never demonstrated (RASNet-GMM issue: an upright Coke can, a spray
        # bottle); the side grasp learned on the Fanta is evaluated on them as they are.
        Can(name="coke_can", colour=RED),
        SprayBottle(name="spray_bottle", colour=PINK),
        Block(
            name="tissue",
            kind="tissue",
            colour=WHITE,
            mass_kg=0.01,
            friction=1.0,
            # soft paper under soft fingertips: contact patches resist rolling and twisting
            rolling_friction=0.005,
            spinning_friction=0.005,
            extents_m=(0.06, 0.06, 0.018),  # folded a few times: round fingertips need an edge to hold
        ),
        HumanHand(name="hand"),
        HandshakeHand(name="handshake_hand"),  # zero-shot: the side grasp as a handshake
        Cup(name="cup", colour=TEAL),
        Bottle(name="bottle", colour=LIGHT_BLUE),
        WaterDrop(name="water", colour=WATER_BLUE),
        Block(name="box", colour=YELLOW, extents_m=(0.06, 0.06, 0.08)),
        Mug(name="mug", colour=PURPLE),
        Bin(name="bin", colour=LIME),
        Ball(name="ball", colour=MAGENTA),
        # A low wall (7 cm): it blocks a side grasp (a hand at a can's mid-height) and leaves the top
        # free. At 16 cm, taller than the cans, it blocked every approach: no hand reaches over
        # a wall 1 cm in front of a can to grasp its top, whatever a 2D clearance test says.
        Block(
            name="obstacle", kind="obstacle", colour=BLUE, mass_kg=0.5, extents_m=(0.04, 0.16, 0.07)
        ),
    )
}
"""Named object instances; scenes refer to these names."""


def make_object(item: str, name: str | None = None, **changes: object) -> SimObject:
    """Return a copy of catalog entry ``item``, renamed to ``name`` and with fields changed.

    Raises:
        UnknownNameError: if ``item`` is not in :data:`CATALOG` (the message lists the valid names).

    """
    try:
        base = CATALOG[item]
    except KeyError:
        raise UnknownNameError("object", item, CATALOG) from None
    if name is not None:
        changes["name"] = name
    return dataclasses.replace(base, **changes) if changes else base
