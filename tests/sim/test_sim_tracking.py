"""The arm follows its smoothed trajectory closely enough for the collision checks to mean
something: the path that was checked is the path the simulated arm takes."""

import numpy as np
import pytest

from skillgraph.registry import load_robot, skills
from skillgraph.sim.motion import MotionBehaviour
from skillgraph.sim.world import SimWorld


@pytest.fixture(scope="module")
def world():
    w = SimWorld(load_robot("humanoid"), "bar", 0)
    yield w
    w.close()


def test_a_fast_reach_is_tracked_within_a_hundredth_of_a_radian(world):
    arm = world.profile.arms["right"]
    start = world.robot.q(list(arm.joints))
    # out of the hanging pose through the profile's ready waypoints, at full speed
    waypoints = [start] + [dict(zip(arm.joints, wp, strict=True)) for wp in arm.ready]
    motion = MotionBehaviour(skills.get("side_grasp"), None, world)
    for _ in motion.play("reach", waypoints):
        pass
    seg = motion.segments[-1]
    assert seg.duration_s > 1.0
    # with the trajectory's velocities as feed-forward about 0.006 rad; without, 0.015
    assert seg.max_tracking_error_rad < 0.01
    final = world.robot.q_array(list(arm.joints))
    np.testing.assert_allclose(final, arm.ready[-1], atol=0.02)
