"""The scripted expert and the simulator with parallel-jaw grippers (desktop, ALOHA).

Grippers differ from the humanoid's hand in where the grasp frame sits over an object from above
(between the jaws, 2 cm above the fingertips), in how the fingers move (geared together), in the
IK of a palm-down hold (the yaw is sampled) and in what the checks must keep clear (a lift, the
carried object). Each behaviour is gated on the hand being a gripper, so the humanoid is checked
to be unchanged where it shares the code. The slow tests replay bench seeds that failed before
(`skillgraph bench expert --robot desktop|aloha`), one per failure mode.
"""

import math
from types import SimpleNamespace

import numpy as np
import pytest

from skillgraph.bench import CASES, run_trial
from skillgraph.registry import load_robot, skills
from skillgraph.sim import motion
from skillgraph.sim.client import SimClient
from skillgraph.sim.expert import DELIVER_YAWS_DEG, ExpertPolicy, _yawed_holds
from skillgraph.sim.robot_body import RobotBody
from skillgraph.sim.scene import scene_spec
from skillgraph.sim.world import SimWorld

CASE = {c.name: c for c in CASES}


def _heights(robot: str, skill: str, obj: str, n: int = 60) -> set[float]:
    """Grasp-frame heights above the object's bottom of the first ``n`` candidates."""
    w = SimWorld(load_robot(robot), scene_spec("bar").only(obj), 0)
    try:
        params = SimpleNamespace(obj=obj, arm="right")
        bottom = w.scene.box_corners(obj)[:, 2].min()
        out = set()
        candidates = ExpertPolicy().grasp_candidates(skills.get(skill), params, w)
        for k, (_, pose) in enumerate(candidates):
            if k >= n:
                break
            out.add(round(float(pose[2, 3] - bottom), 4))
        return out
    finally:
        w.close()


@pytest.mark.parametrize("robot", ["desktop", "aloha"])
def test_a_gripper_pinches_at_its_profiles_top_grasp_height(robot):
    # the humanoid's pinch heights (6-11 mm) put a gripper's fingertips 1.5 cm into the table
    spec = load_robot(robot).arms["right"].grasp("top_pinch", "top")
    want = {round(spec.height_m + d, 4) for d in ExpertPolicy.gripper_height_offsets_m}
    assert _heights(robot, "top_pinch", "tissue") == want


def test_the_humanoids_pinch_heights_are_unchanged():
    want = {round(h, 4) for h in ExpertPolicy.pinch_heights_m}
    assert _heights("humanoid", "top_pinch", "tissue") == want


def test_a_gripper_holds_a_low_object_from_above_over_its_height():
    spec = load_robot("desktop").arms["right"].grasp("lift_up", "top")
    want = {round(spec.height_m + d, 4) for d in ExpertPolicy.gripper_height_offsets_m}
    assert _heights("desktop", "lift_up", "coke") == want


def _side_heights(profile, obj: str = "fanta") -> set[float]:
    w = SimWorld(profile, scene_spec("bar").only(obj), 0)
    try:
        corners = w.scene.box_corners(obj)[:, 2]
        centre = np.asarray(w.scene.pose(obj).position)
        poses = ExpertPolicy.side_poses(w, "right", centre, corners.min(), corners.max())
        return {round(float(p[2, 3] - corners.min()), 4) for p in poses}
    finally:
        w.close()


def test_side_grasps_close_at_the_profiles_side_grasp_height():
    profile = load_robot("desktop")
    arm = profile.arms["right"]
    spec = arm.grasp("side_grasp", "side")
    lowered = arm.model_copy(update={"grasps": {**arm.grasps, "side_grasp": spec.model_copy(
        update={"height_m": spec.height_m - 0.01})}})
    moved = profile.model_copy(update={"arms": {**profile.arms, "right": lowered}})
    # the expert's steps (+1.5 cm, -1.2 cm) around the declared height (lowered: half way up the
    # 12 cm can caps it), 1 cm lower when the profile says so
    assert round(spec.height_m, 4) in _side_heights(profile)
    assert _side_heights(moved) == {round(h - 0.01, 4) for h in _side_heights(profile)}


def test_yawed_holds_turn_the_hand_about_the_object():
    ee = np.eye(4)
    ee[:3, :3] = np.diag([1.0, -1.0, -1.0])  # palm down
    ee[:3, 3] = [0.3, -0.3, 1.0]
    offset = np.array([0.0, 0.02, 0.04])  # the hand 2 cm beside and 4 cm above the object
    goal = np.array([0.3, -0.4, 0.95])
    down = np.array([0.0, 0.0, -1.0])
    targets = list(_yawed_holds(ee, goal, offset, np.array([0.0, 0.0, 1.0]), down))
    assert len(targets) == len(DELIVER_YAWS_DEG)
    for t, deg in zip(targets, DELIVER_YAWS_DEG, strict=True):
        assert t.rotation[:, 2] == pytest.approx([0.0, 0.0, -1.0])  # still palm down
        # the object (offset back from the turned hand) lands on the goal
        assert t.position - t.rotation @ ee[:3, :3].T @ offset == pytest.approx(goal)
        x = t.rotation[:, 0]
        turn = math.remainder(math.atan2(x[1], x[0]) - math.radians(deg), 2 * math.pi)
        assert turn == pytest.approx(0.0, abs=1e-9)


@pytest.mark.parametrize("robot, constraints", [("desktop", 2), ("aloha", 2), ("humanoid", 0)])
def test_gripper_fingers_are_geared_together(robot, constraints):
    with SimClient() as client:
        body = RobotBody(client, load_robot(robot))
        assert client.getNumConstraints() == constraints
        if not constraints:
            return
        hand = body.profile.hands["right"]
        a, b = hand.joints
        # one finger driven shut harder than the other holds open: without the gear the one
        # closes alone; geared, both move, the same way
        body.command({a: 0.0}, force_scale=3.0)
        client.step(480)
        q = body.q([a, b])
        assert q[a] < 0.035 and q[b] == pytest.approx(q[a], abs=2e-3)


def test_the_carry_checks_include_the_held_object_on_every_hand():
    for robot in ("desktop", "humanoid"):  # a gripper's jaws, a dexterous hand
        w = SimWorld(load_robot(robot), scene_spec("bar").only("fanta", "hand"), 0)
        try:
            assert type(motion._carry_checks(w, "right", "fanta")) is motion._HeldChecks
        finally:
            w.close()


def test_the_held_object_is_checked_against_the_human_hand():
    """The fanta, as if held where it stands, moved onto the human palm collides; at home not."""
    w = SimWorld(load_robot("desktop"), scene_spec("bar").only("fanta", "hand"), 0)
    try:
        checks = motion._HeldChecks(w, "right", "fanta", touch=("fanta",), skip=("fanta",))
        q = w.q_full()
        assert checks._held_path([q]) == []
        # teleport the can's box onto the hand: shift the hand-to-object transform
        palm = w.handover_pose()[:3, 3]
        ee = w.model.frame_pose(q, w.profile.arms["right"].ee_frame)
        checks._in_hand[:3, 3] += ee[:3, :3].T @ (palm - (ee @ checks._in_hand)[:3, 3])
        assert checks._held_path([q])
    finally:
        w.close()


@pytest.mark.slow
@pytest.mark.parametrize("robot, case, seed", [
    ("desktop", "top_pinch/tissue", 1000),  # fingertips in the table, 50 mm pre-shape
    ("aloha", "top_pinch/tissue", 1000),
    ("desktop", "deliver/fanta", 1001),  # the can slid in the jaws, swept the human fingers
    ("aloha", "side_grasp/fanta", 1009),  # the wrist lifted into the human hand
    ("desktop", "deliver/coke", 1004),  # a puck held from above: the handover out of reach
    ("desktop", "deliver/fanta", 1050),  # the carry turned the can upside down in the jaws
])
def test_bench_seeds_that_failed_on_grippers(robot, case, seed):
    t = run_trial(CASE[case], seed, robot)
    assert t.ok, t.reason


def test_a_carry_that_turns_the_wrist_over_tips_the_held_object():
    from skillgraph.kinematics.model import RobotModel

    profile = load_robot("desktop")
    world = SimpleNamespace(profile=profile, model=RobotModel(profile))
    joints = profile.arms["right"].joints
    q0 = world.model.home_q()
    q0[world.model.index(joints[4])] = 0.6  # wrist pitched
    waist, roll = q0.copy(), q0.copy()
    waist[world.model.index(joints[0])] += 1.0  # about the vertical: the can stays upright
    roll[world.model.index(joints[3])] += math.pi  # forearm roll: the hand turns over
    assert motion._carry_tilt_deg(world, "right", [q0, waist]) < 1e-6
    tipped = motion._carry_tilt_deg(world, "right", [q0, waist, roll])
    assert tipped > motion.MAX_CARRY_TILT_DEG
    assert motion._tilting(world, "right", [q0, roll, q0], "fanta")[0].startswith(
        "the carry tips the fanta")  # over and back
    assert motion._tilting(world, "right", [q0, waist], "fanta") == []
    assert motion._tilting(world, "right", [q0, roll], "fanta") == []  # the end pose is turned
    humanoid = load_robot("humanoid")  # a wrapped grasp: not checked
    hw = SimpleNamespace(profile=humanoid, model=RobotModel(humanoid))
    hq = hw.model.home_q()
    hr = hq.copy()
    hr[hw.model.index(humanoid.arms["right"].joints[4])] += 2.0
    assert motion._tilting(hw, "right", [hq, hr, hq], "fanta") == []

