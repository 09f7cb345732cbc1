"""Grasping skills: side grasp, lift up and top pinch.

They share one shape (reach the object on the table, close the hand to a posture, lift it) and
differ in what they demand of the object and of the approach, so they are one base class and three
declarations of those differences.
"""

from typing import ClassVar

from skillgraph import (
    ApproachClear,
    Arm,
    Effects,
    HandEmpty,
    Holding,
    Lifted,
    OnTable,
    ShapeIs,
    Skill,
    SkillParams,
    Upright,
)


class GraspParams(SkillParams):
    obj: str  # the object's name in the scene
    arm: Arm = "right"


class _Grasp(Skill):
    """Reach ``obj`` from ``approach``, close the hand to ``posture``, lift it off the table."""

    Params = GraspParams
    motion = "grasp"
    approach: ClassVar[str]
    shape: ClassVar[str | None] = None  # required perceived shape, if any
    upright: ClassVar[bool] = False

    def preconditions(self, p: GraspParams):
        pre = [HandEmpty(p.arm), OnTable(p.obj), ApproachClear(p.obj, self.approach)]
        if self.shape:
            pre.append(ShapeIs(p.obj, self.shape))
        if self.upright:
            pre.append(Upright(p.obj))
        return pre

    def effects(self, p: GraspParams):
        return Effects(
            add=[Holding(p.arm, p.obj), Lifted(p.obj)],
            delete=[HandEmpty(p.arm), OnTable(p.obj)],
        )


class SideGrasp(_Grasp):
    name = "side_grasp"
    description = "Wrap the hand around an upright cylinder from the side, then lift it."
    approach = "side"
    shape = "cylindrical"
    upright = True
    posture = "side_grasp"
    preshape = "side_open"
    checkpoint = "side_grasp"


class LiftUp(_Grasp):
    name = "lift_up"
    description = "Grasp from above: for crushed objects and for objects whose side is blocked."
    approach = "top"
    posture = "lift_up"
    preshape = "top_open"
    # The fingers curl under the palm round the object: a palm tipped on the way pours it out
    # (humanoid, deliver/coke seed 1012: a carry through 75 deg dropped the squashed can).
    max_carry_tilt_deg = 45.0
    # Where no pose clears the table, the thumb may rest 1 cm into it: the squashed can is 4 cm
    # tall and the open thumb reaches 8 cm below the palm (Skill.tip_rest_m).
    tip_rest_m = 0.010
    checkpoint = "lift_up"


class TopPinch(_Grasp):
    name = "top_pinch"
    description = "Pinch a thin, flat object between thumb and index from above."
    approach = "top"
    shape = "thin_flat"
    posture = "top_pinch"
    preshape = "pinch_open"
    closing = "guarded"
    checkpoint = "top_pinch"
    # The thickness of the thin, flat things it pinches (a tissue folded a few times): one RGB
    # frame does not measure it, and the learned policy's projection (``--project axis``)
    # casts the object's top face from the frame onto the plane this far above the table.
    # Each cm off moves the face's centre about 0.8 cm along the line of sight (the shipped
    # checkpoint on 20 unseen scenes, session 31: 0.80 at 1.8 cm, 0.50 at 1.0, 0.70 at 2.6).
    thickness_m = 0.018
