"""The handshake (the side grasp's third zero-shot test): a hand offered upright, clasped with
the thumb and two fingers (a gripper: both jaws) throughout a one-second hold, then let go."""

import numpy as np
import pytest

from skillgraph.pipeline import RunOptions, plan_request
from skillgraph.predicates import HandEmpty, Present, Shaken, ShapeIs
from skillgraph.sim import CATALOG
from skillgraph.sim.hand import HandshakeHand
from skillgraph_planners.request import parse

pytestmark = pytest.mark.sim


def test_handshake_hand_is_the_handover_hand_turned_thumb_up():
    hand = CATALOG["handshake_hand"]
    assert isinstance(hand, HandshakeHand) and hand.kind == "hand"
    palm_up = CATALOG["hand"]
    # same parts, turned: the palm's normal (+z of the handover hand) is +y, the thumb points up
    for a, b in zip(palm_up._parts, hand._parts, strict=True):
        pa, pb = np.array(a.position), np.array(b.position)
        assert pb == pytest.approx([pa[0], pa[2], -pa[1]], abs=1e-9)
        assert (a.shape, a.radius, a.length) == (b.shape, b.radius, b.length)
    thumb = np.array(hand._parts[-3].position)  # the thumb: above the palm
    assert thumb[2] > 0.02
    lo, hi = hand.bounds_m
    assert hi[2] - lo[2] > 0.08  # upright: about the palm's width and the thumb above it


def test_handshake_scene_offers_the_hand_low_on_the_robots_right():
    from skillgraph.registry import load_robot
    from skillgraph.sim.world import SimWorld

    profile = load_robot("humanoid")
    ws = profile.workspace
    for seed in range(3):
        w = SimWorld(profile, "handshake", seed)
        try:
            x, y, z = w.scene.pose("hand").position
            assert ws.x_m[0] <= x <= ws.x_m[1] and ws.y_m[0] <= y <= sum(ws.y_m) / 2
            assert z == pytest.approx(ws.table_height_m + HandshakeHand.hover_m)
            state = w.state()
            assert state.holds(Present("hand")) and state.holds(ShapeIs("hand", "hand"))
            assert not any(isinstance(p, Shaken) for p in state)  # nobody shook it yet
        finally:
            w.close()


@pytest.mark.parametrize("text", ["Shake my hand", "shake hands, please", "Give me a handshake"])
def test_shake_requests_parse_to_the_hand(text):
    request = parse(text)
    assert (request.goal, request.targets) == ("shake", ["hand"])


def test_planner_grounds_the_offered_hand_and_picks_the_handshake():
    plan, _ = plan_request(RunOptions(instruction="Shake my hand", scene="handshake", seed=0))
    (node,) = plan.graph.nodes()
    assert (node.skill, node.params["obj"], node.params["arm"]) == ("handshake", "hand", "right")
    assert any(t.step == "goal" and "Shaken(hand, right)" in t.detail for t in plan.trace)


def test_handshake_runs_the_side_grasp_checkpoint():
    from skillgraph.policy.sim_policy import find_checkpoint
    from skillgraph.registry import skills

    path = find_checkpoint(skills.get("handshake"), "humanoid")
    assert path.name == "side_grasp" and path.parent.name == "humanoid"


def test_an_open_hand_beside_the_offered_one_does_not_clasp_it():
    from skillgraph.registry import load_robot
    from skillgraph.sim.predicates import clasp_digits, clasping
    from skillgraph.sim.world import SimWorld

    w = SimWorld(load_robot("aloha"), "handshake", 0)
    try:
        assert clasp_digits(w, "right", "hand") == set() and not clasping(w, "right", "hand")
        # the hand moved onto the gripper's jaws: touching is not enough, both must touch
        tip = w.robot.link_index["r_left_finger_link"]
        at = w.client.getLinkState(w.robot.id, tip)[0]
        w.client.resetBasePositionAndOrientation(w.scene.body("hand"), at, (0.0, 0.0, 0.0, 1.0))
        w.client.performCollisionDetection()
        digits = clasp_digits(w, "right", "hand")
        assert digits and clasping(w, "right", "hand") == (len(digits) >= 2)
    finally:
        w.close()


def test_aloha_expert_shakes_the_hand_and_lets_go():
    """The scripted handshake on ALOHA: jaws on the hand throughout the hold, hand empty after."""
    from skillgraph.bench import CASES, case_graph, case_world
    from skillgraph.registry import load_robot
    from skillgraph.runtime import Executor, ExecutorConfig
    from skillgraph.sim.expert import ExpertPolicy

    case = {c.name: c for c in CASES}["handshake/hand"]
    profile = load_robot("aloha")
    w = case_world(case, profile, 1001, ExpertPolicy())
    try:
        report = Executor(ExecutorConfig(max_attempts=1, max_replans=0), robot=profile).run(
            case_graph(case, w), w)
        assert report.nodes[-1].status == "success", report.reason
        state = w.state()
        (arm,) = w.shaken.values()  # the arm on the hand's side, or the other (middle strip)
        assert w.shaken == {"hand": arm}
        assert state.holds(Shaken("hand", arm)) and state.holds(HandEmpty(arm))
    finally:
        w.close()


@pytest.mark.slow
def test_humanoid_expert_shakes_the_hand():
    from skillgraph.bench import CASES, run_trial

    t = run_trial({c.name: c for c in CASES}["handshake/hand"], 1000)
    assert t.prereq_ok and t.ok, t.reason


@pytest.mark.parametrize("along", [0.06, 0.09, 0.105])
def test_fingers_at_lies_on_the_finger_axes(along):
    """The gripper's jaws aim at ``fingers_at``: the fingers' mid-line, where each finger's axis
    crosses that distance from the palm centre (turned with the hand for the handshake)."""
    import pybullet

    from skillgraph.sim.pose import quat_to_matrix

    for name in ("hand", "handshake_hand"):
        hand = CATALOG[name]
        fingers = [p for p in hand._parts
                   if p.shape == pybullet.GEOM_CAPSULE and np.array(p.position) @ [1, 0, 0] > 0.06]
        assert len(fingers) == 4
        crossings = []
        for p in fingers:
            axis = quat_to_matrix(p.orientation)[:, 2]
            c = np.array(p.position)
            crossings.append(c + axis * (along - c[0]) / axis[0])
        assert hand.fingers_at(along) == pytest.approx(np.mean(crossings, axis=0), abs=1e-3)


def test_replanning_a_failed_handshake_tries_the_other_arm_then_gives_up():
    from skillgraph.errors import PlanningError
    from skillgraph.graph import Invocation
    from skillgraph.planning import Failure, PlanningContext
    from skillgraph.registry import load_robot, planners
    from skillgraph.sim.world import SimWorld

    profile = load_robot("humanoid")
    w = SimWorld(profile, "handshake", 0)
    try:
        obs, planner = w.observe(), planners.get("rule_based")()

        def failed(*arms):
            return [Failure(node="n0", reason="refused",
                            invocation=Invocation(skill="handshake", params={"obj": "hand", "arm": a}))
                    for a in arms]

        plan = planner.plan("Shake my hand", obs, PlanningContext(robot=profile, failed=failed("right")))
        assert plan.graph.nodes()[0].params["arm"] == "left"
        with pytest.raises(PlanningError, match="failed with both arms"):
            planner.plan("Shake my hand", obs, PlanningContext(robot=profile,
                                                                failed=failed("right", "left")))
    finally:
        w.close()
