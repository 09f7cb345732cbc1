"""Deliver: carry a held object to a recipient (the human hand) and release it there."""

from skillgraph import Arm, Delivered, Effects, HandEmpty, Holding, Present, Skill, SkillParams


class DeliverParams(SkillParams):
    obj: str
    to: str = "hand"  # the recipient's name in the scene
    arm: Arm = "right"


class Deliver(Skill):
    name = "deliver"
    description = "Move the held object to the recipient and open the hand once it is there."
    Params = DeliverParams
    motion = "deliver"
    checkpoint = "deliver"
    target_param = "to"  # the handover pose is set by where the hand is, not by the held object
    state_input = True   # ... and by how the arm holds it (thumb up or down, its posture)

    def preconditions(self, p: DeliverParams):
        return [Holding(p.arm, p.obj), Present(p.to)]

    def effects(self, p: DeliverParams):
        return Effects(
            add=[Delivered(p.obj, p.to), HandEmpty(p.arm)],
            delete=[Holding(p.arm, p.obj)],
        )
