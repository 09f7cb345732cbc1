"""The expert's choice of a spot for a hand-to-hand pass: in the taker's reach, on free table."""

import numpy as np
import pytest

from skillgraph.registry import load_robot, skills
from skillgraph.sim.expert import ExpertPolicy, Landing, _footprint_clear
from skillgraph.sim.world import SimWorld

pytestmark = pytest.mark.sim


@pytest.fixture(scope="module")
def world():
    w = SimWorld(load_robot("humanoid"), "bar", 0)  # the coke on the left, at y = 14 cm
    yield w
    w.close()


def test_the_taker_reach_is_checked_for_the_grasp_it_makes_next(world):
    expert, lift_up = ExpertPolicy(), skills.get("lift_up")
    # palm down, the right hand reaches a puck near the body in the middle ...
    assert expert.can_grasp_at(world, lift_up, "right", "coke", np.array([0.30, -0.05]),
                               free=("left",), tries=60)
    # ... and not one far out on the left side of the table
    assert not expert.can_grasp_at(world, lift_up, "right", "coke", np.array([0.55, 0.25]),
                                   free=("left",), tries=60)


def _goal(candidate) -> np.ndarray:
    """Where a put-down candidate puts the held object's centre."""
    return candidate.goal if isinstance(candidate, Landing) else candidate.position


def test_a_spot_on_another_object_footprint_is_not_free(world):
    sc = world.scene
    fanta = np.array(sc.pose("fanta").position[:2])
    assert not _footprint_clear(world, "coke", fanta)
    # 5 cm from the can's centre the coke (6.6 cm across) would rest on it
    assert not _footprint_clear(world, "coke", fanta + [0.05, 0.0])
    assert _footprint_clear(world, "coke", np.array([2.0, 2.0]))


def test_a_placed_object_is_let_go_8_mm_up_else_2_cm_up(world):
    # "Give me a tissue", bar seed 8: pinched, the index fingertip reached below the tissue
    # and met the table at every spot 8 mm up; let go 2 cm up, the pass went on. Every spot
    # is offered low first (the checked poses are budgeted), then each again 2 cm up.
    from types import SimpleNamespace

    expert = ExpertPolicy()
    params = SimpleNamespace(obj="tissue", arm="left", region="middle", toward=None,
                             then=None, approach="top")
    targets = [_goal(t) for _, t in expert.place_candidates(skills.get("place"), params, world)]
    assert len(targets) % 2 == 0 and targets
    low, high = targets[:len(targets) // 2], targets[len(targets) // 2:]
    assert np.allclose(np.array(high) - np.array(low), [0.0, 0.0, 0.012], atol=1e-9)


def test_a_pass_tries_every_drop_at_the_spots_its_taker_reaches_before_any_other_spot(world):
    # "Hand me the squashed Coke" seed 7: the one spot the taker reached was refused 8 mm up,
    # and the can went down 8 mm up on the far side, where the taker could not take it
    from types import SimpleNamespace

    class RightHalf(ExpertPolicy):  # the taker's reach, stood in by a rule the test can see
        def can_grasp_at(self, world, skill, arm, obj, at, free=(), tries=24):
            return at[1] < -0.05

    params = SimpleNamespace(obj="coke", arm="left", region="middle", toward="right",
                             then="lift_up", approach="top")
    goals = np.array([_goal(t) for _, t in
                      RightHalf().place_candidates(skills.get("place"), params, world)])
    reached = goals[:, 1] < -0.05
    first_other = int(np.argmin(reached))
    assert 0 < first_other and not reached[first_other:].any()
    heights = np.round(goals[:first_other, 2] - goals[:first_other, 2].min(), 4)
    assert set(heights) == {0.0, 0.012}  # both drops, before any spot out of reach


def _hold_tissue_over_table(world, arm="left", yaw_in_hand_deg=10.0):
    """Put ``arm``'s hand palm down over the table and the tissue in its pinch, turned
    ``yaw_in_hand_deg`` about the vertical from square (as a pinch 10 deg off holds it)."""
    import math

    from skillgraph.kinematics.ik import Target
    from skillgraph.sim.pose import matrix_to_quat

    frame = world.profile.arms[arm].grasp("top_pinch", "top").frame
    down = np.array([0.0, 0.0, -1.0])
    x = np.array([math.cos(-0.8), math.sin(-0.8), 0.0])
    pose = np.eye(4)
    pose[:3, :3] = np.column_stack([x, np.cross(down, x), down])
    pose[:3, 3] = [0.42, 0.18, world.profile.workspace.table_height_m + 0.15]
    res = ExpertPolicy().ik(world, arm, frame).solve(Target.pose(pose), world.q_full())
    assert res.converged
    world.robot.reset(world.model.q_to_dict(res.q, world.profile.arms[arm].joints))
    a = math.radians(yaw_in_hand_deg)
    turn = np.array([[math.cos(a), -math.sin(a), 0.0], [math.sin(a), math.cos(a), 0.0], [0, 0, 1]])
    world.client.resetBasePositionAndOrientation(
        world.scene.body("tissue"), tuple(pose[:3, 3]), tuple(matrix_to_quat(turn @ pose[:3, :3])))


def test_a_pass_to_a_pinching_taker_lands_the_object_square_to_a_yaw_the_taker_reaches():
    """Left to the IK, the giver's and the taker's hands in the middle turn mirror-wise, and a
    tissue let go as held lay 30 deg off every pinch the taker reached ("Give me a tissue"
    seed 3: that pinch dropped it on the way to the human hand). The pass's first put-downs
    turn the giving hand so that a side lands on a yaw the taker's palm-down hand reaches."""
    import itertools
    import math
    from types import SimpleNamespace

    from skillgraph.kinematics.ik import Target
    from skillgraph.sim.pose import quat_to_matrix

    w = SimWorld(load_robot("humanoid"), "bar", 0)
    try:
        _hold_tissue_over_table(w)

        class Reached(ExpertPolicy):  # the taker's reach filter, stood in (not under test)
            def can_grasp_at(self, world, skill, arm, obj, at, free=(), tries=24):
                return True

        expert = Reached()
        ee = w.model.frame_pose(w.q_full(), w.profile.arms["left"].ee_frame)
        pose = w.scene.pose("tissue")
        obj = np.eye(4)
        obj[:3, :3], obj[:3, 3] = quat_to_matrix(pose.orientation), pose.position
        in_hand = np.linalg.inv(ee) @ obj  # the tissue as the hand holds it
        params = SimpleNamespace(obj="tissue", arm="left", region="middle", toward="right",
                                 then="top_pinch", approach="top")
        cands = [t for _, t in itertools.islice(
            expert.place_candidates(skills.get("place"), params, w), 12)]
        squared = [t for t in cands if isinstance(t, Target) and t.rotation is not None]
        assert squared and isinstance(cands[0], Target) and cands[0].rotation is not None
        down = np.array([0.0, 0.0, -1.0])
        for t in squared:
            hand = np.eye(4)
            hand[:3, :3], hand[:3, 3] = t.rotation, t.position
            landed = hand @ in_hand
            assert abs(landed[2, 2]) > 0.9999  # levelled: flat on the table
            taker = expert._taker_yaws(w, skills.get("top_pinch"), params, landed[:2, 3])
            side = math.atan2(landed[1, 0], landed[0, 0])
            off = min(abs(math.remainder(side - y, math.pi / 2)) for y in taker)
            assert math.degrees(off) < 1e-6
            # and the taker's square pinch is reachable there
            yaw = min(taker, key=lambda y: abs(math.remainder(side - y, math.pi / 2)))
            x = np.array([math.cos(yaw), math.sin(yaw), 0.0])
            target = np.eye(4)
            target[:3, :3] = np.column_stack([x, np.cross(down, x), down])
            target[:3, 3] = np.r_[landed[:2, 3], w.profile.workspace.table_height_m + 0.006]
            frame = w.profile.arms["right"].grasp("top_pinch", "top").frame
            assert expert.ik(w, "right", frame).solve(Target.pose(target), w.q_full()).converged
        # a taker that grasps with its yaw free (lift_up) gets no such turn
        params.then = "lift_up"
        cands = [t for _, t in itertools.islice(
            expert.place_candidates(skills.get("place"), params, w), 12)]
        assert not any(isinstance(t, Target) and t.rotation is not None for t in cands)
    finally:
        w.close()


@pytest.mark.slow
def test_the_tissue_whose_fingertip_met_the_table_is_passed_and_delivered():
    from skillgraph.bench import run_one_request

    r = run_one_request("Give me a tissue", 8)
    assert r.ok, r.reason


@pytest.mark.slow  # 18 s: the taker's reach at 40 spots
def test_a_refused_pass_is_searched_once(world):
    """The centred second search belongs to a grasp: a place whose spots were filtered by the
    taker's (offset) lift_up reach is not searched again when every pose is refused."""
    from types import SimpleNamespace

    from skillgraph.errors import InfeasibleError

    class Counting(ExpertPolicy):
        searches = 0

        def _key_pose(self, *a):
            Counting.searches += 1
            return super()._key_pose(*a)

    expert = Counting()
    params = SimpleNamespace(obj="coke", arm="left", region="middle", toward="right",
                             then="lift_up", approach="top")
    with pytest.raises(InfeasibleError):
        expert.key_pose(skills.get("place"), params, world, lambda *a: ["refused"])
    assert Counting.searches == 1


def test_a_put_down_pose_whose_object_would_land_off_its_goal_is_passed_over(world):
    """A handover or place target leaves the hand's turn to the IK; the held object, off the
    grasp frame's axis, swings with it (Coke seed 15: let go 7 cm from the palm's centre). Such
    a candidate is checked on the IK's solution and passed over beyond the tolerance."""
    from types import SimpleNamespace

    from skillgraph.errors import InfeasibleError
    from skillgraph.kinematics.ik import Target

    arm = "right"
    ee = world.profile.arms[arm].ee_frame
    p0 = np.array([0.40, -0.20, world.profile.workspace.table_height_m + 0.15])
    down = Target.axis_aligned(p0, (0.0, 0.0, 1.0), (0.0, 0.0, -1.0))
    held = np.zeros(3)  # the object's centre at the frame's origin: it lands where the hand is
    off_goal = Landing(down, held, p0 + [0.04, 0.0, 0.0])

    class Fixed(ExpertPolicy):
        candidates = []

        def _candidates(self, skill, params, world):
            yield from ((None, c) for c in self.candidates)

    expert, params = Fixed(), SimpleNamespace(obj="coke", arm=arm)
    Fixed.candidates = [off_goal]
    with pytest.raises(InfeasibleError, match="would land 4 cm off its goal"):
        expert._key_pose(skills.get("place"), params, world, lambda *a: [])
    Fixed.candidates = [Landing(down, held, p0 + [0.01, 0.0, 0.0])]  # within the tolerance
    within = expert._key_pose(skills.get("place"), params, world, lambda *a: [])
    Fixed.candidates = [off_goal, down]        # passed over: the next candidate is taken
    after = expert._key_pose(skills.get("place"), params, world, lambda *a: [])
    for key in (within, after):
        q = world.q_full()
        for j, v in zip(world.profile.arms[arm].joints, key.q_arm, strict=True):
            q[world.model.index(j)] = v
        np.testing.assert_allclose(world.model.frame_pose(q, ee)[:3, 3], p0, atol=0.002)


def test_a_tilted_held_object_is_checked_at_a_spot_as_it_will_stand_there(world):
    """Bar seed 11: held tilted, the squashed can's box stood 6 cm tall, so the taker's reach
    was checked for a tall object's centred grasp, not the grasp it would make once put down."""
    import itertools
    from types import SimpleNamespace

    expert, lift_up = ExpertPolicy(), skills.get("lift_up")
    params = SimpleNamespace(obj="coke", arm="right")
    at = np.array([0.33, 0.0])
    c, body = world.client, world.scene.body("coke")
    pos, orn = (tuple(v) for v in c.getBasePositionAndOrientation(body))

    def candidates():
        return [p for _, p in itertools.islice(
            expert.grasp_candidates(lift_up, params, world, at=at), 8)]

    standing = candidates()
    try:  # as in the hand: 12 cm up, tipped 35 deg
        _, tipped = c.multiplyTransforms((0, 0, 0), c.getQuaternionFromEuler((0.6, 0, 0)), (0, 0, 0), orn)
        c.resetBasePositionAndOrientation(body, (pos[0], pos[1], pos[2] + 0.12), tipped)
        held = candidates()
    finally:
        c.resetBasePositionAndOrientation(body, pos, orn)
    for a, b in zip(standing, held, strict=True):
        np.testing.assert_allclose(b[:3, 3], a[:3, 3], atol=1e-3)


def test_a_hand_opens_part_of_the_way_to_a_posture():
    from skillgraph.sim.motion import _with_posture

    w = SimWorld(load_robot("humanoid"), "bar", 0)
    try:
        hand = w.profile.hand_of("left")
        idx = w.model.indices(hand.joints)
        closed = _with_posture(w, w.q_full(), "left", "lift_up")
        half = _with_posture(w, closed, "left", "open", 0.5)
        np.testing.assert_allclose(half[idx], 0.5 * np.array(hand.postures["lift_up"]))
        np.testing.assert_allclose(np.delete(half, idx), np.delete(closed, idx))
    finally:
        w.close()


@pytest.mark.slow  # 100 s: a lift and a place
def test_a_put_down_does_not_sweep_the_fingers_through_what_stands_beside_the_spot():
    """Bar seed 11: the flat opening's end was clear, but on its way the fingers swung through
    the mug beside the spot and threw it 7 cm."""
    from skillgraph.graph import SkillGraph
    from skillgraph.runtime import Executor

    w = SimWorld(load_robot("humanoid"), "bar", 11, policy=ExpertPolicy())
    try:
        mug = np.array(w.scene.pose("mug").position)
        g = SkillGraph()
        a = g.add("lift_up", {"obj": "coke", "arm": "left"})
        g.add("place", {"obj": "coke", "arm": "left", "region": "middle", "toward": "right",
                        "approach": "top", "then": "lift_up"}, after=[a])
        report = Executor().run(g, w)
        assert report.ok, report.reason
        assert np.linalg.norm(np.array(w.scene.pose("mug").position) - mug) < 0.005
    finally:
        w.close()


@pytest.mark.slow  # 40 s
def test_the_squashed_coke_is_passed_where_the_taker_reaches_it_and_delivered():
    """Seed 7: the one spot the right arm reaches takes the can put down by the pre-shaped
    hand and a 5 cm retreat (the 8 cm one ends a fingertip in the human hand)."""
    from skillgraph.bench import run_one_request

    r = run_one_request("Hand me the squashed Coke", 7)
    assert r.ok, r.reason
    # the report lists the right arm's refused lift_up first, then the pass
    assert r.plan == "lift_up -> lift_up -> place -> lift_up -> deliver"


@pytest.mark.slow  # 4-5 min: the refused delivery searches every route first
def test_the_squashed_coke_whose_delivery_is_refused_in_the_hand_is_taken_again_and_delivered():
    """Seed 12: from the right hand's hold every route to the human palm put the forearm into
    the human fingers. The re-plan puts the can down in the middle and the same hand takes it
    again, from where it delivers."""
    from skillgraph.bench import run_one_request

    r = run_one_request("Hand me the squashed Coke", 12)
    assert r.ok, r.reason
    assert r.plan == "lift_up -> deliver -> place -> lift_up -> deliver"


@pytest.mark.slow  # 75 s: a pass and a delivery
def test_the_tissue_passed_square_to_the_taker_is_delivered():
    """"Give me a tissue" seed 3: the right arm does not reach the tissue on the left; the left
    arm puts it down in the middle, turned so that the right arm's pinch closes square on it
    (let go as held, it lay 30 deg off, and the pinch dropped it on the way)."""
    from skillgraph.bench import run_one_request

    r = run_one_request("Give me a tissue", 3)
    assert r.ok, r.reason
    assert r.plan.count("top_pinch") == 2 and "place" in r.plan
