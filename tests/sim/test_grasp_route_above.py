"""A grasp's route may come down onto its pre-grasp pose from above with the hand turned.

side_grasp/spray, bench seed 1006: the bottle stands 0.54 m out on the right, the offered hand
beside it. At every reachable grasp the shoulder's yaw is at its limit, so the hand cannot be
carried straight up from the pre-grasp pose as it is turned, the route's roadmap had no node
above it, and every way from the hanging arm met the table or the offered hand.
"""

import numpy as np
import pytest

from skillgraph.kinematics.ik import ArmIK, Target
from skillgraph.registry import load_robot
from skillgraph.sim import motion
from skillgraph.sim.expert import ExpertPolicy
from skillgraph.sim.scene import scene_spec
from skillgraph.sim.world import SimWorld

pytestmark = pytest.mark.sim


@pytest.fixture(scope="module")
def world():
    w = SimWorld(load_robot("humanoid"), scene_spec("zero_shot"), 1006)
    yield w
    w.close()


def _first_pre_grasp(world):
    """The first clear side grasp's pre-grasp pose (8 cm back), its configuration and the checks."""
    sc = world.scene
    corners = sc.box_corners("spray")
    centre = np.array(sc.pose("spray").position)
    checks = motion._Checks(world, touch=("spray",))
    ik = ArmIK(world.model, "right")

    def clear(q):
        return not checks.config(motion._with_posture(world, q, "right", "side_open"), touching=True)

    for pose in ExpertPolicy.side_poses(world, "right", centre, corners[:, 2].min(), corners[:, 2].max()):
        res = ik.solve(Target.pose(pose), world.q_full(), accept=clear, max_rejections=6)
        if res.converged:
            pre = pose.copy()
            pre[:3, 3] -= pose[:3, 2] * motion.GraspMotion.approaches_m[0]
            q_pre = motion._continue(world, "right", [Target.pose(pre)], res.q)
            assert q_pre is not None
            return pre, q_pre, checks
    raise AssertionError("no reachable side grasp of the bottle")


def test_raised_with_the_turn_free_where_the_turned_hand_cannot_be_raised(world):
    pre, q_pre, checks = _first_pre_grasp(world)
    heights = motion.GraspMotion.clearances_m
    # the premise: straight up as the hand is turned stalls at every height
    assert all(motion._continue(world, "right", [Target.pose(motion._raised(pre, dz))], q_pre) is None
               for dz in heights)
    raised = motion._raised_configs(world, "right", q_pre, heights, checks)
    assert len(raised) == len(heights)
    frame = world.profile.arms["right"].ee_frame
    for q, dz in zip(raised, heights, strict=True):
        ee = world.model.frame_pose(q, frame)
        assert ee[:3, 3] == pytest.approx(pre[:3, 3] + [0, 0, dz], abs=2e-3)
        assert ee[:3, 1] @ pre[:3, 1] > np.cos(np.radians(1.0))  # the hand's vertical axis kept
    # nodes for the roadmap, whose edges are checked: here the higher ones are clear of the
    # scene (at 6 cm the wrist is in the offered hand)
    assert not checks.config(raised[1]) and not checks.config(raised[2])


@pytest.mark.slow
def test_the_bottle_at_the_far_right_is_grasped_and_lifted():
    from skillgraph.bench import CASES, run_trial

    t = run_trial({c.name: c for c in CASES}["side_grasp/spray"], 1006)
    assert t.prereq_ok and t.ok, t.reason
