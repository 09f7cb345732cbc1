"""A power grasp round a tall can's top may tilt the palm 30 deg about the fingers' axis.

lift_up/fanta with the side blocked, bench seed 1006: the can stands 0.54 m out with a 7 cm wall
6 cm in front of it. At every yaw the arm reaches there the opened thumb went 12-26 mm into the
wall with the palm tilted up to 20 deg, and the grasp was refused.
"""

import math
from types import SimpleNamespace

import pytest

from skillgraph.bench import CASES, case_world
from skillgraph.kinematics.ik import Target
from skillgraph.registry import load_robot, skills
from skillgraph.sim.expert import ExpertPolicy, _ik_seeds

pytestmark = pytest.mark.sim

CASE = {c.name: c for c in CASES}["lift_up/fanta (side blocked)"]


def _tilt_deg(pose) -> float:
    """The palm's tilt from palm-down about the fingers' axis (the grasp frame's x)."""
    return math.degrees(math.atan2(-pose[2, 1], -pose[2, 2]))


def test_the_first_clear_top_grasp_beside_the_wall_is_tilted_30_deg():
    policy = ExpertPolicy()
    policy._centred = True  # the search's second round (held toward the thumb, none is clear)
    world = case_world(CASE, load_robot("humanoid"), 1006, policy)
    try:
        skill = skills.get("lift_up")
        params = SimpleNamespace(obj="fanta", arm="right")
        accept = policy._collision_free(skill, params, world)
        ik = policy.ik(world, "right")
        for n, (_frame, pose) in enumerate(policy.grasp_candidates(skill, params, world)):
            assert n < 40, "no clear top grasp among the first 40 candidates"
            res = ik.solve(Target.pose(pose), _ik_seeds(world, "right")[0], accept=accept,
                           max_rejections=6)
            if res.converged:
                break
        # every candidate before it, tilted 20 deg or less, went into the wall or elsewhere
        assert abs(_tilt_deg(pose)) == pytest.approx(30.0, abs=0.5)
        # the thumb is clear of the wall, the hand touches nothing but the can
        assert not accept.last
    finally:
        world.close()


def test_a_low_object_and_a_pinch_keep_tilts_within_20_deg():
    world = case_world({c.name: c for c in CASES}["lift_up/coke"], load_robot("humanoid"), 1000,
                       ExpertPolicy())
    try:
        pose = world.scene.pose("coke")
        centre = pose.position
        for pinch in (False, True):
            tilts = {round(_tilt_deg(r)) for r in ExpertPolicy._top_rotations(
                world, "right", centre, pose, pinch=pinch)}
            assert max(abs(t) for t in tilts) == 20
        tall = {round(_tilt_deg(r)) for r in ExpertPolicy._top_rotations(
            world, "right", centre, pose, pinch=False, tall=True)}
        assert tall == {0, 10, -10, 20, -20, 30, -30}
    finally:
        world.close()


def test_a_pinch_30_deg_off_a_side_is_only_tried_level():
    """Along a side or 15 deg off it a pinch is tried level and tilted up to 20 deg; 30 deg off
    (``pinch_level_beyond_deg``), level only."""
    from skillgraph.sim.pose import quat_to_matrix

    world = case_world({c.name: c for c in CASES}["top_pinch/tissue"], load_robot("humanoid"),
                       1000, ExpertPolicy())
    try:
        pose = world.scene.pose("tissue")
        side = quat_to_matrix(pose.orientation)[:, 0]
        side_yaw = math.atan2(side[1], side[0])
        tilts: dict[int, set[int]] = {}
        for r in ExpertPolicy._top_rotations(world, "right", pose.position, pose, pinch=True):
            off = math.degrees(math.remainder(math.atan2(r[1, 0], r[0, 0]) - side_yaw,
                                              math.pi / 2))
            tilts.setdefault(round(abs(off)), set()).add(round(_tilt_deg(r)))
        assert tilts[0] == tilts[15] == {0, 10, -10, 20, -20}
        assert tilts[30] == {0}
    finally:
        world.close()
