"""A grasp's lift is checked like any other path, on the humanoid as on the grippers.

"I want Fanta", bar seeds 11 and 13: the humanoid's lift was not checked, the forearm rose into
the offered human hand, the can was not lifted, and every carry from there pressed further in.
"""

import numpy as np
import pytest

from skillgraph.kinematics.collision import Obstacle
from skillgraph.kinematics.ik import ArmIK, Target
from skillgraph.registry import load_robot, skills
from skillgraph.sim import motion
from skillgraph.sim.expert import ExpertPolicy
from skillgraph.sim.scene import scene_spec
from skillgraph.sim.world import SimWorld

pytestmark = pytest.mark.sim


@pytest.fixture(scope="module")
def world():
    w = SimWorld(load_robot("humanoid"), scene_spec("bar").only("fanta", "hand"), 0)
    yield w
    w.close()


def _side_grasp(world, arm="right"):
    """A reachable side-grasp configuration of the Fanta can and its grasp frame."""
    sc = world.scene
    corners = sc.box_corners("fanta")
    centre = np.array(sc.pose("fanta").position)
    ik = ArmIK(world.model, arm)
    for pose in ExpertPolicy.side_poses(world, arm, centre, corners[:, 2].min(), corners[:, 2].max()):
        res = ik.solve(Target.pose(pose), world.q_full())
        if res.converged:
            return res.q, world.model.frame_pose(res.q, world.profile.arms[arm].ee_frame)
    raise AssertionError("no reachable side grasp of the can")


def _lift(world, extra=()):
    grasp = motion.GraspMotion.__new__(motion.GraspMotion)  # only its lift, not the behaviour
    grasp.world = world
    q_key, key_ee = _side_grasp(world)
    checks = motion._Checks(world, touch=("fanta",), extra=tuple(extra))
    posture = skills.get("side_grasp").posture
    return grasp._lift("right", posture, key_ee, q_key, checks), key_ee


def test_a_clear_lift_raises_the_hand_12_cm(world):
    (q, problems), key_ee = _lift(world)
    assert problems == [] and q is not None
    ee = world.model.frame_pose(q, world.profile.arms["right"].ee_frame)
    assert ee[2, 3] - key_ee[2, 3] == pytest.approx(motion.GraspMotion.lifts_m[0], abs=2e-3)


def test_a_lift_into_something_above_the_hand_is_refused(world):
    _, key_ee = _lift(world)
    # a slab 6 cm over the grasp frame: both the 12 and the 8 cm lift run into it
    slab = Obstacle.box("shelf", (0.3, 0.3, 0.02), key_ee[:3, 3] + [0.0, 0.0, 0.06])
    (q, problems), _ = _lift(world, extra=[slab])
    assert q is None
    assert any("shelf" in p for p in problems), problems


def test_under_something_low_the_hand_lifts_6_cm_rather_than_not_at_all(world):
    # "Give me a tissue" seed 18: the 12 and 8 cm lifts raised the forearm into the offered
    # hand at every good pinch; the grasp taken instead did not hold
    _, key_ee = _lift(world)
    slab = Obstacle.box("shelf", (0.3, 0.3, 0.02), key_ee[:3, 3] + [0.0, 0.0, 0.145])
    (q, problems), _ = _lift(world, extra=[slab])
    assert problems == []
    rise = world.model.frame_pose(q, world.profile.arms["right"].ee_frame)[2, 3] - key_ee[2, 3]
    assert rise == pytest.approx(motion.GraspMotion.lifts_m[-1], abs=2e-3)
    assert rise >= 0.05  # still a lift by the benchmark's measure


def test_a_lift_may_brush_a_collision_model_by_under_a_millimetre(world, monkeypatch):
    # lift_up/coke seed 1005: the forearm passed 0.6 mm into the human hand's primitives
    _, key_ee = _lift(world)
    slab = Obstacle.box("shelf", (0.3, 0.3, 0.02), key_ee[:3, 3] + [0.0, 0.0, 0.1842])
    rises = []
    for graze in (motion.GraspMotion.lift_graze_m, 0.0):
        monkeypatch.setattr(motion.GraspMotion, "lift_graze_m", graze)
        (q, problems), _ = _lift(world, extra=[slab])
        assert problems == []
        rises.append(world.model.frame_pose(q, world.profile.arms["right"].ee_frame)[2, 3]
                     - key_ee[2, 3])
    assert rises == pytest.approx([0.12, 0.08], abs=2e-3)  # brushed by 12 cm, else only 8


@pytest.mark.slow
def test_the_fanta_whose_lift_met_the_offered_hand_is_delivered():
    from skillgraph.bench import run_one_request

    r = run_one_request("I want Fanta", 11)
    assert r.ok, r.reason


@pytest.mark.slow
def test_the_tissue_pinched_under_the_offered_hand_is_lifted_6_cm_and_delivered():
    from skillgraph.bench import run_one_request

    r = run_one_request("Give me a tissue", 18)
    assert r.ok, r.reason
