"""After a failed node the world brings empty arms home before the re-plan looks again.

"Hand me the squashed Coke" seed 7: a grasp that closed on nothing left the right hand
closed 12 cm over the puck, between the head camera and it, and the re-plan saw no coke.
"""

import numpy as np
import pytest

from skillgraph.kinematics.ik import ArmIK, Target
from skillgraph.registry import load_robot
from skillgraph.sim.scene import scene_spec
from skillgraph.sim.world import SimWorld

pytestmark = pytest.mark.sim


def _hover_closed(world, obj: str, arm: str, away_m: float = 0.15) -> None:
    """The arm as a failed lift leaves it: palm down, the hand closed, over ``obj`` on the
    camera's line of sight to it."""
    centre = np.array(world.scene.pose(obj).position)
    sight = world.camera_pose()[:3, 3] - centre
    at = centre + away_m * sight / np.linalg.norm(sight)
    target = Target.axis_aligned(at, (0.0, 0.0, 1.0), (0.0, 0.0, -1.0))
    res = ArmIK(world.model, arm).solve(target, world.q_full())
    assert res.converged
    hand = world.profile.hand_of(arm)
    q = {j: float(res.q[world.model.index(j)]) for j in world.profile.arms[arm].joints}
    q.update(zip(hand.joints, hand.postures["lift_up"], strict=True))
    world.robot.reset(q)
    world.robot.command(q)
    world.step(10)


def _pixels(world, obj: str) -> int:
    from skillgraph.sim.camera import Camera

    spec = world.profile.cameras[world.camera_name]
    frame = Camera.from_spec(spec, world.camera_pose()).render(world.client, segmentation=True)
    return int((frame.segmentation == world.scene[obj].body).sum())


def test_an_empty_arm_over_the_table_goes_home_and_the_object_is_seen_again():
    w = SimWorld(load_robot("humanoid"), scene_spec("bar").only("coke", "hand"), 7)
    try:
        arm = "right" if w.scene.pose("coke").position[1] <= 0 else "left"
        seen = _pixels(w, "coke")
        _hover_closed(w, "coke", arm)
        hidden = _pixels(w, "coke")
        assert hidden < 0.5 * seen                  # the hand hides most of it
        lines = w.recover()
        assert lines == [f"the empty {arm} arm went home"]
        joints = w.profile.arms[arm].joints
        home = w.model.home_q()[[w.model.index(j) for j in joints]]
        np.testing.assert_allclose(w.robot.q_array(joints), home, atol=0.05)
        hand = w.profile.hand_of(arm)
        np.testing.assert_allclose(w.robot.q_array(hand.joints), hand.postures["open"], atol=0.05)
        assert _pixels(w, "coke") > 0.9 * seen
        assert w.recover() == []                    # already home: nothing to do
    finally:
        w.close()
