"""Pour: tilt a held container over another until its contents are in it."""

from skillgraph import Arm, Effects, Holding, Poured, Present, ShapeIs, Skill, SkillParams


class PourParams(SkillParams):
    obj: str  # the held container (a bottle)
    into: str  # the receiving container (a cup)
    arm: Arm = "right"


class Pour(Skill):
    name = "pour"
    description = "Bring the held bottle over the cup, tilt it until the contents are in, level it."
    Params = PourParams
    motion = "pour"
    checkpoint = "pour"
    state_input = True   # the pouring pose depends on how the arm holds the bottle
    target_param = "into"  # ... and on where the cup is: the network is given the cup's box

    def preconditions(self, p: PourParams):
        return [Holding(p.arm, p.obj), Present(p.into), ShapeIs(p.into, "container")]

    def effects(self, p: PourParams):
        return Effects(add=[Poured(p.obj, p.into)])
