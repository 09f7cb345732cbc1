"""Feasibility: joint limits, reach, self- and scene collision, named; paths sampled."""

import numpy as np
import pytest

from skillgraph.errors import InfeasibleError
from skillgraph.kinematics import (
    Obstacle,
    Target,
    ViolationKind,
    check_configuration,
    check_path,
    check_target,
)
from skillgraph.kinematics.collision import CollisionChecker

TABLE = Obstacle.box("table", (0.70, 1.20, 0.04), (0.55, 0.0, 0.73))  # top at z = 0.75


def kinds(feasibility):
    return {v.kind for v in feasibility.violations}


def test_home_is_feasible(model):
    f = check_configuration(model, model.home_q(), [TABLE])
    assert f.ok and f.violations == []
    f.raise_if_infeasible("home")  # does not raise


def test_joint_limit_is_named(model):
    q = model.q_from_dict({"r_elbow": 3.0})
    f = check_configuration(model, q)
    (v,) = [v for v in f.violations if v.kind is ViolationKind.JOINT_LIMIT]
    assert v.subject == "r_elbow" and v.value == 3.0 and v.bounds == model.limits("r_elbow")
    assert "r_elbow" in str(v)


def test_limit_tolerates_what_position_control_reads_back(model):
    lo, hi = model.limits("r_elbow")
    read_back = check_configuration(model, model.q_from_dict({"r_elbow": lo - 2e-5}))
    assert ViolationKind.JOINT_LIMIT not in kinds(read_back)
    past = check_configuration(model, model.q_from_dict({"r_elbow": lo - 0.01}))
    assert ViolationKind.JOINT_LIMIT in kinds(past)


def test_self_collision_arm_into_torso(model):
    q = model.q_from_dict({"r_shoulder_roll": 0.7, "r_elbow": 1.5, "r_shoulder_yaw": 1.2})
    f = check_configuration(model, q)
    assert ViolationKind.SELF_COLLISION in kinds(f)
    links = {(v.subject, v.other) for v in f.violations}
    assert any("torso" in pair for pair in links), links


def test_far_target_is_unreachable(right_ik):
    check = check_target(right_ik, Target.position_only([1.4, -0.3, 0.8]), obstacles=[TABLE])
    assert not check.feasibility.ok
    (v,) = check.feasibility.violations
    assert v.kind is ViolationKind.UNREACHABLE and v.subject == "r_grasp"
    assert v.value > 0.3
    with pytest.raises(InfeasibleError, match="cannot reach"):
        check.feasibility.raise_if_infeasible("grasp at x = 1.4 m")


def test_target_inside_the_table_hits_the_table(right_ik):
    # reachable by IK, but the palm would be 5 cm inside the table top
    target = Target.axis_aligned([0.40, -0.15, 0.70], [0, 0, 1], [0, 0, -1])
    check = check_target(right_ik, target, obstacles=[TABLE])
    assert check.ik.converged
    assert not check.feasibility.ok
    scene = [v for v in check.feasibility.violations if v.kind is ViolationKind.SCENE_COLLISION]
    assert scene and all(v.other == "table" for v in scene)
    assert "r_palm" in {v.subject for v in scene}
    assert max(v.value for v in scene) > 0.01


def test_collision_free_grasp_is_found_and_the_object_may_touch_the_hand(model, right_ik):
    can = Obstacle.cylinder("can", 0.033, 0.122, (0.42, -0.12, 0.811))
    closed = model.hand_q("right", "side_grasp")
    target = Target.axis_aligned([0.42, -0.12, 0.811], [0, 1, 0], [0, 0, -1])
    check = check_target(right_ik, target, closed, [TABLE, can], touch_ok=["can"])
    assert check.feasibility.ok and check.ik.converged
    strict = check_configuration(model, check.ik.q, [TABLE, can])
    assert strict.violations and {v.other for v in strict.violations} == {"can"}
    assert {v.subject for v in strict.violations} <= set(model.profile.hands["right"].contact_links)


def test_the_parts_of_a_compound_object_may_touch_the_hand_like_the_object(model, right_ik):
    """A spray bottle's body is obstacle ``spray:0``: grasping ``spray`` lets the hand touch it,
    and nothing else of the same shape ("spraycan:0", another object)."""
    body = Obstacle.cylinder("spray:0", 0.033, 0.122, (0.42, -0.12, 0.811))
    closed = model.hand_q("right", "side_grasp")
    target = Target.axis_aligned([0.42, -0.12, 0.811], [0, 1, 0], [0, 0, -1])
    assert check_target(right_ik, target, closed, [TABLE, body], touch_ok=["spray"]).feasibility.ok
    other = Obstacle.cylinder("spraycan:0", 0.033, 0.122, (0.42, -0.12, 0.811))
    assert not check_target(right_ik, target, closed, [TABLE, other],
                            touch_ok=["spray"]).feasibility.ok


def test_path_through_an_obstacle_is_caught_midway(model):
    """Both ends are clear; a ball sits where the hand passes halfway along the second segment."""
    a = model.q_from_dict({"r_shoulder_pitch": -1.4, "r_shoulder_roll": -0.5, "r_elbow": 0.4})
    a2 = model.q_from_dict({"r_shoulder_pitch": -1.45, "r_shoulder_roll": -0.5, "r_elbow": 0.4})
    b = model.q_from_dict({"r_shoulder_pitch": -1.4, "r_shoulder_roll": 0.1, "r_elbow": 0.4})
    ball = Obstacle.sphere("ball", 0.03, model.frame_position((a2 + b) / 2, "r_palm"))
    scene = [TABLE, ball]
    assert check_configuration(model, a2, scene).ok and check_configuration(model, b, scene).ok
    f = check_path(model, [a, a2, b], scene)
    assert not f.ok
    assert {v.kind for v in f.violations} == {ViolationKind.SCENE_COLLISION}
    assert {v.other for v in f.violations} == {"ball"}
    assert "r_palm" in {v.subject for v in f.violations}
    first = min(v.at for v in f.violations)
    assert 1.2 < first < 1.5  # inside the second segment, before its middle
    keys = [(v.kind, v.subject, v.other) for v in f.violations]
    assert len(keys) == len(set(keys))  # reported once each


def test_path_of_one_waypoint_and_bad_resolution(model):
    assert check_path(model, [model.home_q()]).ok
    with pytest.raises(ValueError):
        check_path(model, [model.home_q()], resolution_rad=0.0)


def test_scene_margin_flags_near_obstacles_but_not_the_robots_own_links(model):
    from skillgraph.kinematics.collision import CollisionChecker

    q = model.q_from_dict({"r_shoulder_pitch": -1.4, "r_shoulder_roll": -0.5, "r_elbow": 0.4})
    palm = model.frame_position(q, "r_palm")
    ball = Obstacle.sphere("ball", 0.03, palm + [0.0, 0.0, 0.10])  # clear of the palm by cm
    exact = CollisionChecker(model, [ball])
    near = CollisionChecker(model, [ball], scene_margin_m=0.10)
    everything = CollisionChecker(model, [ball], margin_m=0.10)
    assert exact.contacts(q) == []
    assert {c.other for c in near.contacts(q)} == {"ball"}  # within 10 cm of the scene
    # a margin on every pair also flags links that sit close to each other by design
    assert any(not c.scene for c in everything.contacts(q))


def test_ik_gives_up_after_the_allowed_rejections(right_ik, model):
    target = Target.axis_aligned([0.40, -0.15, 0.85], [0, 0, 1], [0, 0, -1])
    calls = []

    def never(q):
        calls.append(q)
        return False

    res = right_ik.solve(target, model.home_q(), accept=never, max_rejections=3)
    assert not res.converged and len(calls) == 3
    assert right_ik.solve(target, model.home_q(), accept=lambda q: True).converged


def _thumb_tip(model):
    """A configuration with the right hand opened to lift_up's pre-shape, the centre and the
    radius of the thumb's round tip (the URDF's sphere)."""
    prof = model.profile
    q = model.home_q()
    hand = prof.hands["right"]
    for j, v in zip(hand.joints, hand.postures["top_open"], strict=True):
        q[model.index(j)] = v
    tip = model.frame_pose(q, "r_thumb_distal")
    return q, tip[:3, :3] @ np.array([0.0, -0.032, 0.0]) + tip[:3, 3], 0.009


def test_a_fingertip_may_rest_on_the_table_only_as_deep_as_allowed(model):
    q, centre, radius = _thumb_tip(model)

    def slab(name, dz):  # 3 x 3 cm under the thumb's tip, its top dz above the tip's bottom
        top = centre[2] - radius + dz
        return Obstacle.box(name, (0.03, 0.03, 0.02), (centre[0], centre[1], top - 0.01))

    pressed = slab("table", 0.003)
    hits = CollisionChecker(model, [pressed]).contacts(q)  # the tip and its segment's box
    assert {(c.link, c.other) for c in hits} == {("r_thumb_distal", "table")}
    depth = max(c.depth_m for c in hits)
    assert 0.002 < depth < 0.01
    assert CollisionChecker(model, [pressed], tip_rest_m=depth + 0.001).contacts(q) == []
    # deeper than allowed, or on anything but what fingertips may rest on: reported
    assert CollisionChecker(model, [pressed], tip_rest_m=depth - 0.001).contacts(q)
    assert CollisionChecker(model, [slab("box", 0.003)], tip_rest_m=depth + 0.001).contacts(q)


def test_only_fingertips_rest(model):
    """The palm pressed into the table is a collision whatever the fingertips may do."""
    q = model.home_q()
    palm = model.frame_pose(q, "r_palm")[:3, 3]
    slab = Obstacle.box("table", (0.02, 0.02, 0.02), tuple(palm))
    hits = CollisionChecker(model, [slab], tip_rest_m=0.05).contacts(q)
    assert "r_palm" in {c.link for c in hits}
