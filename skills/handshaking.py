"""Handshake: take an offered human hand as a side grasp takes a can, hold it, let go.

The paper's zero-shot test of the side grasp: the policy learned on cans is run on a hand held
out upright. Its checkpoint is the side grasp's (``checkpoint = "side_grasp"``); nothing is
trained on hands.
"""

from skillgraph import Arm, Effects, HandEmpty, Present, Shaken, ShapeIs, Skill, SkillParams


class HandshakeParams(SkillParams):
    obj: str = "hand"  # the offered hand's name in the scene
    arm: Arm = "right"


class Handshake(Skill):
    name = "handshake"
    description = "Clasp an offered human hand from the side, hold it for a second, let go."
    Params = HandshakeParams
    motion = "handshake"
    approach = "side"
    posture = "side_grasp"
    preshape = "side_open"
    checkpoint = "side_grasp"  # zero-shot: the side grasp's network, never trained on hands

    def preconditions(self, p: HandshakeParams):
        return [HandEmpty(p.arm), Present(p.obj), ShapeIs(p.obj, "hand")]

    def effects(self, p: HandshakeParams):
        return Effects(add=[Shaken(p.obj, p.arm)])
