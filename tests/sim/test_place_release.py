"""A placed object is let go with the pre-shape of the grasp that took it, not a flat hand.

"I want Fanta", bar seed 19: only thumb-down side grasps were clear for the left arm; at every
spot of the pass the flat hand's thumb swung out of opposition into the table, so the place
was refused 40 times over and the can never reached the right hand.
"""

from types import SimpleNamespace

import numpy as np
import pytest

from skillgraph.kinematics.ik import ArmIK, Target
from skillgraph.registry import load_robot, skills
from skillgraph.sim import motion
from skillgraph.sim.expert import ExpertPolicy
from skillgraph.sim.scene import scene_spec
from skillgraph.sim.world import SimWorld

pytestmark = pytest.mark.sim


@pytest.fixture(scope="module")
def world():
    w = SimWorld(load_robot("humanoid"), scene_spec("bar"), 19)  # the Fanta on the left
    yield w
    w.close()


def _thumb_down_grasps(world, n=4):
    """Clear, reachable thumb-down left side grasps of the Fanta, as put down 8 mm up."""
    sc = world.scene
    corners = sc.box_corners("fanta")
    centre = np.array(sc.pose("fanta").position)
    ik = ArmIK(world.model, "left")
    checks = motion._Checks(world, touch=("fanta",))
    out = []
    for pose in ExpertPolicy.side_poses(world, "left", centre, corners[:, 2].min(), corners[:, 2].max()):
        if pose[2, 1] > 0:  # the left hand's grasp frame y is up with the thumb up
            continue
        res = ik.solve(Target.pose(pose), world.q_full())
        if not res.converged or checks.config(motion._with_posture(world, res.q, "left", "side_open"),
                                              touching=True):
            continue
        up = pose.copy()
        up[2, 3] += ExpertPolicy.place_drops_m[0]
        res = ik.solve(Target.pose(up), res.q)
        assert res.converged
        out.append(res.q)
        if len(out) == n:
            return out
    raise AssertionError("no clear thumb-down side grasp of the Fanta")


def test_a_flat_hand_drives_a_thumb_down_grasps_thumb_into_the_table(world):
    table = motion._Checks(world, skip=tuple(world.scene.names()))
    for q in _thumb_down_grasps(world):
        flat = table.config(motion._with_posture(world, q, "left", "open"))
        preshape = table.config(motion._with_posture(world, q, "left", "side_open"))
        assert flat and "thumb" in flat[0] and "table" in flat[0]
        assert preshape == []


def test_the_release_posture_is_the_grasps_preshape(world):
    assert motion._release_posture(world, "left", "fanta") == "open"  # nothing grasped it yet
    world.grasped_with["fanta"] = skills.get("side_grasp")
    try:
        assert motion._release_posture(world, "left", "fanta") == "side_open"
        world.grasped_with["fanta"] = skills.get("lift_up")
        assert motion._release_posture(world, "left", "fanta") == "top_open"
    finally:
        world.grasped_with.pop("fanta")


@pytest.mark.slow
def test_fanta_seed_19_is_passed_and_delivered(monkeypatch):
    """With the planner's reach across turned off (the right arm takes this Fanta directly), so
    that the left hand has to pass it."""
    from skillgraph_planners import rule_based

    from skillgraph.bench import run_one_request

    class PassOnly(rule_based.RuleBasedConfig):
        direct_reach_m: float | None = 0.10

    monkeypatch.setattr(rule_based, "RuleBasedConfig", PassOnly)
    r = run_one_request("I want Fanta", 19)
    assert r.ok, r.reason
    assert r.plan == "side_grasp -> place -> side_grasp -> deliver"


def test_a_side_placed_hand_withdraws_back_then_straight_up_past_the_top():
    side = np.eye(4)  # palm normal (z) horizontal, toward the object
    side[:3, :3] = [[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]]
    side[:3, 3] = [0.4, 0.1, 0.82]
    back, up, back5, up5 = motion.PlaceMotion._retreats(
        SimpleNamespace(retreats_m=(0.08, 0.05)), side, top_m=0.88)
    np.testing.assert_allclose(back[:3, 3], [0.32, 0.1, 0.82])
    np.testing.assert_allclose(up[:3, 3], [0.4, 0.1, 0.96])  # 8 cm above the object's top
    np.testing.assert_allclose(back5[:3, 3], [0.35, 0.1, 0.82])  # then the shorter ones
    np.testing.assert_allclose(up5[:3, 3], [0.4, 0.1, 0.93])
    for pose in (back, up, back5, up5):
        np.testing.assert_allclose(pose[:3, :3], side[:3, :3])
    above = np.eye(4)  # from above: back along the normal is already up
    above[:3, :3] = np.diag([1.0, -1.0, -1.0])
    above[:3, 3] = [0.4, 0.1, 0.9]
    far, near = motion.PlaceMotion._retreats(SimpleNamespace(retreats_m=(0.08, 0.05)), above,
                                             top_m=0.88)
    np.testing.assert_allclose(far[:3, 3], [0.4, 0.1, 0.98])
    np.testing.assert_allclose(near[:3, 3], [0.4, 0.1, 0.95])


@pytest.mark.slow
def test_sprite_seed_14_is_passed_with_the_hand_withdrawn_upward_and_delivered():
    """The pass's half-opened side grasp, drawn back, put its thumb through the placed can at
    every spot; withdrawn straight up it is clear."""
    from skillgraph.bench import run_one_request

    r = run_one_request("I want Sprite", 14)
    assert r.ok, r.reason
