"""Place: put a held object down upright on a free spot of the table and let go; put in: let it
drop into an open container.

Not one of the paper's five skills: it is how a long-horizon plan passes an object from one
hand to the other (the left arm cannot reach a recipient on the robot's right, so it puts the
can down where both arms reach, and the right arm takes it from there) and how a pour ends
(put the bottle down). The spot is the policy's choice, within ``region``; the effects promise
the ``approach`` the next grasp needs is clear there, and the executor verifies that on the world like every other effect.
"""

from typing import Literal

from skillgraph import (
    ApproachClear,
    Arm,
    Effects,
    HandEmpty,
    Holding,
    Inside,
    Lifted,
    OnTable,
    Present,
    ShapeIs,
    Skill,
    SkillParams,
    Upright,
)


class PlaceParams(SkillParams):
    obj: str
    arm: Arm = "right"
    # middle: the strip both arms reach (a hand-to-hand pass); near: close to where the hand is
    region: Literal["middle", "near"] = "middle"
    toward: Arm | None = None  # in the middle, prefer the side of the arm that takes it next
    approach: Literal["side", "top"] = "side"  # the approach the spot must leave clear
    # the grasp skill the ``toward`` arm takes it with next: the spot must be in its reach
    then: str | None = None


class Place(Skill):
    name = "place"
    description = "Put the held object down upright on a free spot of the table and release it."
    Params = PlaceParams
    motion = "place"
    checkpoint = None  # scripted: no learned policy in the paper for it

    def preconditions(self, p: PlaceParams):
        return [Holding(p.arm, p.obj)]

    def effects(self, p: PlaceParams):
        return Effects(
            add=[OnTable(p.obj), Upright(p.obj), HandEmpty(p.arm), ApproachClear(p.obj, p.approach)],
            delete=[Holding(p.arm, p.obj), Lifted(p.obj)],
        )


class PutInParams(SkillParams):
    obj: str
    into: str  # the open container (a bin)
    arm: Arm = "right"


class PutIn(Skill):
    """Not one of the paper's five either: "Put all the cans in the bin" needs a skill whose effect
    is ``Inside``. The hand holds the object over the container's opening and lets go."""

    name = "put_in"
    description = "Carry the held object over an open container and let it drop in."
    Params = PutInParams
    motion = "drop"
    checkpoint = None  # scripted, like place

    def preconditions(self, p: PutInParams):
        return [Holding(p.arm, p.obj), Present(p.into), ShapeIs(p.into, "container")]

    def effects(self, p: PutInParams):
        return Effects(
            add=[Inside(p.obj, p.into), HandEmpty(p.arm)],
            delete=[Holding(p.arm, p.obj), Lifted(p.obj), OnTable(p.obj)],
        )
