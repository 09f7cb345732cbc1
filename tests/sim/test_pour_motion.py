"""The pour's tilt: about the grasp until the mouth is over the cup, then about the mouth; and
the carried bottle's collision check against the scene."""

import math

import numpy as np
import pytest

from skillgraph.sim.motion import PourMotion, pour_targets, tilted_axis

PIVOT, TILT = PourMotion.pivot_rad, PourMotion.tilt_rad


def _mouth_of(target, mouth_len):
    """Where the mouth is for a hand at the target (the grasp on the bottle's axis)."""
    return target.position + mouth_len * target.axis_world


@pytest.mark.parametrize("toward", [np.array([1.0, 0.0, 0.0]), np.array([0.6, -0.8, 0.0])])
def test_the_mouth_stays_put_once_the_bottle_is_tipped_to_the_pivot(toward):
    key = np.array([0.4, -0.2, 0.9])
    mouth = np.array([0.0, -0.16, 0.0])  # in the hand frame: the humanoid's side grasp
    steps = pour_targets(key, mouth, toward, PIVOT, TILT)
    angles = [a for a, _ in steps]
    assert angles == sorted(angles) and math.isclose(angles[-1], TILT)
    assert max(np.diff([0.0, *angles])) <= math.radians(5.0) + 1e-9
    at = key + 0.16 * tilted_axis(toward, PIVOT)
    for angle, target in steps:
        # the hand's mouth direction follows the axis tipped toward the cup by the angle
        assert np.allclose(target.axis_local, mouth / 0.16)
        tipped = math.acos(target.axis_world[2])
        assert math.isclose(tipped, angle, abs_tol=1e-8)
        assert np.allclose(target.axis_world[:2] / np.linalg.norm(target.axis_world[:2]),
                           toward[:2])
        if angle <= PIVOT + 1e-12:
            assert np.allclose(target.position, key)  # turning about the grasp
        else:
            assert np.allclose(_mouth_of(target, 0.16), at, atol=1e-9)  # about the mouth
    # past 90 deg the hand is above and behind the mouth it pours from
    end = steps[-1][1].position
    assert end[2] > at[2] and (at - end)[:2] @ toward[:2] > 0


def test_the_expert_puts_the_mouth_short_of_the_cup_at_the_pivot():
    """The mouth pours from short of the cup's centre, toward the hand, by the way the water
    travels along the tilt while it falls to the rim (pour seed 0: poured from over the
    centre, most of it crossed the rim 5-6 cm past it)."""
    from skillgraph.registry import load_robot, skills
    from skillgraph.sim.expert import ExpertPolicy
    from skillgraph.sim.motion import mouth_in_hand, pour_lead_m
    from skillgraph.sim.scene import scene_spec
    from skillgraph.sim.world import SimWorld

    w = SimWorld(load_robot("humanoid"), scene_spec("pour"), 1000)
    try:
        skill = skills.get("pour")
        arm = "right" if w.scene.pose("bottle").position[1] <= 0 else "left"
        params = skill.Params(obj="bottle", into="cup", arm=arm)
        mouth = mouth_in_hand(w, arm, "bottle")
        cup = np.array(w.scene.pose("cup").position)
        rim = w.scene.box_corners("cup")[:, 2].max()
        targets = [t for _, t in ExpertPolicy().pour_candidates(skill, params, w)]
        assert len(targets) > 8
        for t in targets:
            toward = np.r_[cup[:2] - t.position[:2], 0.0]
            toward /= np.linalg.norm(toward)
            at = t.position + np.linalg.norm(mouth) * tilted_axis(toward, PIVOT)
            assert 0.03 < at[2] - rim < 0.11
            lead = pour_lead_m(at[2] - rim)
            assert 0.02 < lead < 0.05
            assert np.allclose(at[:2], cup[:2] - lead * toward[:2], atol=1e-9)
            assert np.allclose(t.axis_world, [0.0, 0.0, 1.0])  # held upright before the tilt
    finally:
        w.close()


@pytest.mark.sim
def test_a_carried_bottle_is_checked_against_the_cup_not_only_the_arm():
    """The humanoid's bottle, carried to its pouring pose along a path clear for the arm,
    knocked the cup over (bench seed 1008): the pour's checks carry the bottle's box too."""
    from skillgraph.registry import load_robot
    from skillgraph.sim.motion import _HeldChecks
    from skillgraph.sim.scene import scene_spec
    from skillgraph.sim.world import SimWorld

    w = SimWorld(load_robot("humanoid"), scene_spec("pour"), 1000)
    try:
        arm = "right" if w.scene.pose("bottle").position[1] <= 0 else "left"
        q = w.q_full()
        far = _HeldChecks(w, arm, "bottle", everything=True, skip=("bottle",))
        assert far.path([q]) == []
        # the cup moved into the bottle's place: the bottle, "held" where it stands, hits it
        bottle = w.scene.pose("bottle").position
        w.client.resetBasePositionAndOrientation(
            w.scene.body("cup"), [bottle[0] + 0.05, bottle[1], bottle[2]], [0, 0, 0, 1])
        hit = _HeldChecks(w, arm, "bottle", everything=True, skip=("bottle",)).path([q])
        assert hit and "the held object hits the cup" in hit[0]
        # the handover's check keeps the held object off the human hand alone
        assert _HeldChecks(w, arm, "bottle", skip=("bottle",)).path([q]) == []
    finally:
        w.close()


def test_the_lead_is_where_a_drop_leaving_the_mouth_crosses_the_rim():
    from skillgraph.sim.motion import POUR_EXIT_VELOCITY_M_S, pour_lead_m

    along, down = POUR_EXIT_VELOCITY_M_S
    assert pour_lead_m(0.0) == 0.0
    for drop in (0.02, 0.05, 0.1):
        lead = pour_lead_m(drop)
        t = lead / along  # the time to travel the lead at the exit speed
        assert down * t + 0.5 * 9.81 * t * t == pytest.approx(drop)  # ... is the time to fall
    assert pour_lead_m(0.04) < pour_lead_m(0.08)


def test_a_tall_object_is_held_further_up_than_a_can():
    from skillgraph.registry import load_robot
    from skillgraph.sim.expert import SIDE_GRASP_MIN_FRACTION, side_grasp_height

    for robot in ("humanoid", "desktop"):
        profile = load_robot(robot)
        declared = profile.arms["right"].grasp("side_grasp", "side").height_m
        can = side_grasp_height(profile, "right", 0.75, 0.75 + 0.122)
        assert can - 0.75 == pytest.approx(declared)  # a can: as the profile declares
        bottle = side_grasp_height(profile, "right", 0.75, 0.75 + 0.22) - 0.75
        assert bottle == pytest.approx(max(declared, SIDE_GRASP_MIN_FRACTION * 0.22))
        assert bottle > 0.08


def test_a_world_with_water_runs_the_solver_longer():
    from skillgraph.registry import load_robot
    from skillgraph.sim.scene import scene_spec
    from skillgraph.sim.world import SimWorld

    profile = load_robot("humanoid")
    for scene, iterations in (("pour", scene_spec("pour").water.solver_iterations), ("bar", 50)):
        w = SimWorld(profile, scene, 0)
        try:
            assert w.client.solver_iterations == iterations
        finally:
            w.close()
    assert scene_spec("pour").water.solver_iterations > 50
