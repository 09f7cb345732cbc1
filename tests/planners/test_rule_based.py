"""The rule-based LGSS planner on rendered scenes: the reasoning trace and long-horizon requests."""

import json

import pytest
from skillgraph_planners.rule_based import RuleBasedConfig, RuleBasedPlanner

from skillgraph import ApproachClear, ObjectNotFoundError, PlanningContext, PlanningError, skills
from skillgraph.pipeline import RunOptions, plan_request

pytestmark = pytest.mark.sim


def _plan(instruction, scene="bar", seed=3):
    return plan_request(RunOptions(instruction=instruction, scene=scene, seed=seed))


def _nodes(plan):
    return [
        (n.skill, n.params.get("obj"), n.params.get("to") or n.params.get("into"))
        for n in plan.graph.nodes()
    ]


def test_left_object_is_reached_across_for_the_hand_on_the_right():
    """Seed 3 puts the Fanta on the left (y = 12 cm); the recipient waits on the right, out of
    the left arm's reach: the right arm reaches across for it first (no pass to fail)."""
    plan, _ = _plan("I want Fanta")
    chain = [(n.skill, n.params.get("arm")) for n in plan.graph.nodes()]
    assert chain == [("side_grasp", "right"), ("deliver", "right")]
    reach = next(t for t in plan.trace if t.step == "reach")
    assert "reaches across" in reach.detail and "left arm takes it" in reach.detail


def test_a_refused_reach_across_is_re_planned_as_a_pass():
    """The right arm's reach across was refused as infeasible: the left arm takes the Fanta, puts
    it down in the middle toward the right hand, and the right hand takes it from there."""
    from skillgraph.graph import Invocation
    from skillgraph.planning import Failure
    from skillgraph.registry import load_robot
    from skillgraph.sim.world import SimWorld

    world = SimWorld(load_robot("humanoid"), "bar", 3)
    try:
        obs = world.observe()
        first = RuleBasedPlanner().plan("I want Fanta", obs, PlanningContext())
        n0 = first.graph.nodes()[0]
        refused = Failure(node="n0", invocation=Invocation(skill=n0.skill, params=n0.params),
                          reason="side_grasp of fanta with the right arm is infeasible")
        again = RuleBasedPlanner().plan("I want Fanta", obs, PlanningContext(failed=[refused]))
    finally:
        world.close()
    chain = [(n.skill, n.params.get("arm")) for n in again.graph.nodes()]
    assert chain == [("side_grasp", "left"), ("place", "left"), ("side_grasp", "right"),
                     ("deliver", "right")]
    place = next(n for n in again.graph.nodes() if n.skill == "place")
    assert place.params["toward"] == "right" and place.params["region"] == "middle"
    assert any(t.step == "pass" for t in again.trace)


def test_a_planner_that_never_reaches_across_passes_at_once():
    """With ``direct_reach_m`` at the shared strip's width, a Fanta 12 cm left of the middle goes
    by a pass from the start."""
    from skillgraph.registry import load_robot
    from skillgraph.sim.world import SimWorld

    world = SimWorld(load_robot("humanoid"), "bar", 3)
    try:
        plan = RuleBasedPlanner(RuleBasedConfig(direct_reach_m=0.10)).plan(
            "I want Fanta", world.observe(), PlanningContext())
    finally:
        world.close()
    assert [n.params.get("arm") for n in plan.graph.nodes()] == ["left", "left", "right", "right"]


def test_every_reasoning_step_is_in_the_trace_and_the_json():
    plan, _ = _plan("I want Fanta", seed=0)  # the Fanta on the right: no pass
    steps = [t.step for t in plan.trace]
    assert steps == [
        "parse",
        "look",
        "ground",
        "segment",
        "shape",
        "approach",
        "score",
        "choose",
        "goal",
        "graph",
    ]
    score = next(t for t in plan.trace if t.step == "score")
    assert {s["skill"] for s in score.data["scores"]} == set(
        skills.names()
    )  # every registered skill
    best = max((s for s in score.data["scores"] if s["feasible"]), key=lambda s: s["score"])
    assert best["skill"] == "side_grasp"
    assert next(s for s in score.data["scores"] if s["skill"] == "top_pinch")["why"].startswith(
        "unmet"
    )
    data = json.loads(json.dumps(plan.to_dict()))
    assert [t["step"] for t in data["trace"]] == steps and set(data["timings"]) >= {"look", "score"}


def test_pour_water_into_the_cup_then_put_the_bottle_down():
    plan, final = _plan("Pour water into the cup", scene="pour", seed=0)
    shape = [t for t in plan.trace if t.step == "shape"]
    assert [t.data["shape"] for t in shape] == ["cylindrical", "container"]
    assert "Poured(bottle, cup)" in map(str, final)  # validated against the simulated world
    pour = [("side_grasp", "bottle", None), ("pour", "bottle", "cup")]
    if "place" in skills:  # a skill that puts a held object back on the table
        assert _nodes(plan) == [*pour, ("place", "bottle", None)]
        assert "OnTable(bottle)" in map(str, final) and "HandEmpty(left)" in map(str, final)
    else:
        assert _nodes(plan) == pour
        note = next(t for t in plan.trace if t.step == "note")
        assert "stays in the" in note.detail


def test_two_deliveries_in_the_order_asked():
    plan, final = _plan("Give me the Fanta and then a tissue")
    nodes = _nodes(plan)
    # (the Fanta stands on the left in this seed: it is passed over via place + a second grasp)
    assert [n for n in nodes if n[0] == "deliver"] == [("deliver", "fanta", "hand"),
                                                       ("deliver", "tissue", "hand")]
    assert nodes.index(("top_pinch", "tissue", None)) > nodes.index(("deliver", "fanta", "hand"))
    assert nodes[0] == ("side_grasp", "fanta", None)
    assert {"Delivered(fanta, hand)", "Delivered(tissue, hand)"} <= set(map(str, final))


def _expected_can_skills(seed, scene="bar"):
    """What each can needs in a simulated scene: lift_up when crushed or its side is blocked
    (true footprints), else side_grasp."""
    from skillgraph.registry import load_robot
    from skillgraph.sim.world import SimWorld

    world = SimWorld(load_robot("humanoid"), scene, seed)
    try:
        state = world.state()
        return {c: "lift_up" if c == "coke" or ApproachClear(c, "side") not in state else "side_grasp"
                for c in ("fanta", "sprite", "coke")}
    finally:
        world.close()


def test_all_the_cans_one_branch_each_with_the_skill_its_shape_needs():
    plan, final = _plan("Give me all the cans")
    nodes = _nodes(plan)
    grasps = {obj: skill for skill, obj, to in nodes if skill not in ("deliver", "place")}
    assert grasps == _expected_can_skills(3)  # the coke is crushed: lift_up whatever its approaches
    # one branch per can, in order: grasp (-> place -> grasp with the other hand) -> deliver
    order = list(dict.fromkeys(o for _, o, _ in nodes))
    for can in order:
        branch = [s for s, o, _ in nodes if o == can]
        assert branch[-1] == "deliver" and branch[0] == grasps[can]
        assert branch in ([grasps[can], "deliver"], [grasps[can], "place", grasps[can], "deliver"])
        first, last = (i for i in (nodes.index(next(n for n in nodes if n[1] == can)),
                                   max(i for i, n in enumerate(nodes) if n[1] == can)))
        assert all(n[1] == can for n in nodes[first:last + 1])  # branches do not interleave
    assert {f"Delivered({c}, hand)" for c in grasps} <= set(map(str, final))


def test_put_the_cans_in_a_bin_that_is_not_there_says_so():
    with pytest.raises(ObjectNotFoundError) as e:
        _plan("Put all the cans in the bin")
    assert str(e.value).startswith("no 'bin' in view; I can see: coke, fanta, hand, sprite, tissue")


def test_put_all_the_cans_in_the_bin_one_branch_each():
    """The bin scene: the bin grounded and seen open first, then per can the grasp its shape
    needs -> put_in, branches in order, and the final state has every can inside."""
    plan, final = _plan("Put all the cans in the bin", scene="bin", seed=0)
    steps = [t.step for t in plan.trace]
    assert steps[:5] == ["parse", "look", "ground", "segment", "shape"]
    assert "bin is container" in plan.trace[4].detail and "opening" in plan.trace[4].detail
    nodes = _nodes(plan)
    grasps = {obj: skill for skill, obj, _ in nodes if skill != "put_in"}
    assert grasps == _expected_can_skills(0, "bin")
    for i in range(0, len(nodes), 2):  # grasp -> put_in, one can at a time
        assert nodes[i + 1] == ("put_in", nodes[i][1], "bin")
    assert {f"Inside({c}, bin)" for c in grasps} <= set(map(str, final))


def test_put_into_a_container_too_small_for_it_is_refused(bar_scene):
    """A can is 85% of a cup's opening: it would not go in; refused before anything moves."""
    with pytest.raises(PlanningError, match=r"the fanta \(\d.\d cm wide\) does not fit into the cup"):
        RuleBasedPlanner().plan("Put the fanta in the cup", bar_scene.observation, PlanningContext())


def test_put_into_a_container_without_a_skill_for_it_says_so(bar_scene):
    put_in = skills.get("put_in")
    skills.unregister("put_in")
    try:
        with pytest.raises(PlanningError, match=r"no registered skill can make Inside\(tissue, cup\)"):
            RuleBasedPlanner(RuleBasedConfig(fit_share=1.0)).plan(
                "Put the tissue in the cup", bar_scene.observation, PlanningContext())
    finally:
        skills.register("put_in", put_in)


def test_semantic_ablation_picks_from_the_name(bar_scene):
    geo = RuleBasedPlanner().plan("Pick up the coke", bar_scene.observation, PlanningContext())
    sem = RuleBasedPlanner(RuleBasedConfig(geometry=False)).plan(
        "Pick up the coke", bar_scene.observation, PlanningContext()
    )
    assert [n.skill for n in geo.graph.nodes()] == ["lift_up"]  # crushed: measured
    assert [n.skill for n in sem.graph.nodes()] == ["side_grasp"]  # "a can is a cylinder"


@pytest.mark.parametrize("item, skill", [("tissue", "side_grasp"), ("box", "lift_up")])
def test_only_a_thing_tall_enough_to_meet_the_hand_blocks_the_side(item, skill):
    """Something 12 cm in front of the Fanta, in the corridor the hand comes along: a flat
    tissue is passed over, an 8 cm box blocks it; the planner (from pixels) and the live state
    (from true poses) agree."""
    from skillgraph.registry import load_robot
    from skillgraph.sim.scene import scene_spec
    from skillgraph.sim.world import SimWorld

    spec = scene_spec("bar").with_obstacle("fanta", gap_m=0.055, item=item, name="blocker")
    world = SimWorld(load_robot("humanoid"), spec, 0)
    try:
        plan = RuleBasedPlanner().plan("I want Fanta", world.observe(), PlanningContext())
        assert plan.graph.nodes()[0].skill == skill
        assert (ApproachClear("fanta", "side") in world.state()) == (skill == "side_grasp")
    finally:
        world.close()


def test_a_grasp_refused_for_one_arm_is_tried_with_the_other_and_passed_over():
    """Re-planning after the right arm's grasp was refused: the left arm takes the object (it is
    within the middle strip both reach), puts it down for the right, which takes it from there
    with the same skill; the place names that grasp so its spot is chosen within its reach."""
    from skillgraph.planning import Failure
    from skillgraph.registry import load_robot
    from skillgraph.graph import Invocation
    from skillgraph.sim.world import SimWorld

    world = SimWorld(load_robot("humanoid"), "bar", 1)  # the coke near the middle, y = 2 cm
    try:
        obs = world.observe()
        first = RuleBasedPlanner().plan("Hand me the squashed Coke", obs, PlanningContext())
        n0 = first.graph.nodes()[0]
        assert (n0.skill, n0.params["arm"]) == ("lift_up", "right")
        refused = Failure(node="n0", invocation=Invocation(skill="lift_up", params=n0.params),
                          reason="lift_up of coke with the right arm is infeasible: unreachable")
        again = RuleBasedPlanner().plan("Hand me the squashed Coke", obs,
                                        PlanningContext(failed=[refused]))
    finally:
        world.close()
    chain = [(n.skill, n.params.get("arm")) for n in again.graph.nodes()]
    assert chain == [("lift_up", "left"), ("place", "left"), ("lift_up", "right"),
                     ("deliver", "right")]
    place = again.graph.nodes()[1]
    assert place.params["then"] == "lift_up" and place.params["toward"] == "right"
    assert any(t.step == "recover" for t in again.trace)


@pytest.mark.parametrize("shape, grasp", [("cylindrical", "side_grasp"), ("crushed", "lift_up")])
def test_re_planning_with_the_object_in_the_hand_that_cannot_deliver_passes_it_over(shape, grasp):
    """A pass failed after the left hand took the object (the place was refused): the plan from
    there puts it down again for the right hand, which takes it with the grasp its shape needs."""
    from skillgraph import HandEmpty, Holding, ShapeIs, State
    from skillgraph.registry import load_robot
    from skillgraph.sim.world import SimWorld

    world = SimWorld(load_robot("humanoid"), "bar", 3)
    try:
        obs = world.observe()
        state = State({Holding("left", "fanta"), HandEmpty("right"), ShapeIs("fanta", shape)})
        plan = RuleBasedPlanner().plan("I want Fanta", obs, PlanningContext(state=state))
    finally:
        world.close()
    chain = [(n.skill, n.params.get("arm")) for n in plan.graph.nodes()]
    assert chain == [("place", "left"), (grasp, "right"), ("deliver", "right")]
    assert plan.graph.nodes()[0].params["then"] == grasp


@pytest.mark.parametrize("refused", [True, False])
def test_a_delivery_refused_as_the_hand_holds_it_is_re_planned_as_a_regrasp(refused):
    """"Hand me the squashed Coke" seed 12: every route to the human palm from the right hand's
    hold was refused. The plan from there puts the can down in the middle and the same hand
    takes it again; a delivery that was tried and failed (not refused) is planned again as it
    is."""
    from skillgraph import HandEmpty, Holding, ShapeIs, State
    from skillgraph.graph import Invocation
    from skillgraph.planning import Failure
    from skillgraph.registry import load_robot
    from skillgraph.sim.world import SimWorld

    world = SimWorld(load_robot("humanoid"), "bar", 0)  # the human hand on the right
    try:
        obs = world.observe()
        state = State({Holding("right", "fanta"), HandEmpty("left"), ShapeIs("fanta", "crushed")})
        deliver = Invocation(skill="deliver", params={"obj": "fanta", "arm": "right", "to": "hand"})
        failed = [Failure(node="n1", invocation=deliver, reason="deliver ... is infeasible",
                          refused=refused)]
        plan = RuleBasedPlanner().plan("I want Fanta", obs,
                                       PlanningContext(state=state, failed=failed))
    finally:
        world.close()
    chain = [(n.skill, n.params.get("arm")) for n in plan.graph.nodes()]
    if refused:
        assert chain == [("place", "right"), ("lift_up", "right"), ("deliver", "right")]
        place = plan.graph.nodes()[0]
        assert place.params["toward"] == "right" and place.params["then"] == "lift_up"
        assert any(t.step == "recover" and "takes it again" in t.detail for t in plan.trace)
    else:
        assert chain == [("deliver", "right")]
