"""The labelled scene set and the planner evaluation."""

import json

import numpy as np
import pytest
from skillgraph_planners.evaluation import evaluate_scene, make_planner, summarize
from skillgraph_planners.scenes import SPLIT_SIZE, scene_for, split_seeds

from skillgraph import ApproachClear

pytestmark = pytest.mark.sim


def test_scenes_are_seeded_and_the_splits_disjoint():
    assert scene_for(12) == scene_for(12) and scene_for(12) != scene_for(13)
    train, held = split_seeds("train", SPLIT_SIZE), split_seeds("heldout", 300)
    assert not set(held) & set(train) and held[0] == 1_000_000


def test_ground_truth_boxes_and_labels(bar_scene):
    t = {x.name: x for x in bar_scene.targets}
    assert (
        t["fanta"].skill,
        t["coke"].skill,
        t["tissue"].skill,
        t["hand"].skill,
        t["cup"].skill,
    ) == ("side_grasp", "lift_up", "top_pinch", "deliver", "pour")
    x1, y1, x2, y2 = t["fanta"].box
    ys, xs = np.nonzero(t["fanta"].mask)
    assert (x1, y1, x2, y2) == (xs.min(), ys.min(), xs.max() + 1, ys.max() + 1)


def test_geometric_planner_beats_the_semantic_one_on_a_scene(bar_scene):
    geo = {r.name: r for r in evaluate_scene(make_planner("rule_based"), bar_scene)}
    sem = {r.name: r for r in evaluate_scene(make_planner("rule_based", "semantic"), bar_scene)}
    assert set(geo) == {"fanta", "sprite", "coke", "tissue", "bottle", "cup", "hand"}
    assert geo["coke"].correct and geo["coke"].chosen == "lift_up"
    assert not sem["coke"].correct and sem["coke"].chosen == "side_grasp"
    assert all(r.box_iou >= 0.5 for r in geo.values() if r.expected)
    assert geo["fanta"].mask_iou > 0.9
    report = summarize(list(geo.values()), "rule_based", "none", "train", range(0, 1))
    assert report.overall.targets == 7 and 0 <= report.overall.acc_s <= 1
    assert report.latency_ms["total"] > 0 and "look" in report.latency_ms
    json.dumps(report.model_dump())


def test_cli_eval_planner_json():
    from typer.testing import CliRunner

    from skillgraph.cli import app

    r = CliRunner().invoke(app, ["eval-planner", "--split", "train", "--scenes", "2", "--json"])
    assert r.exit_code == 0, r.output
    data = json.loads(r.output)
    assert data["split"] == "train" and data["seeds"] == [0, 1] and data["overall"]["targets"] > 0


def _bar_with(item, gap_m):
    from skillgraph.registry import load_robot
    from skillgraph.sim.scene import scene_spec
    from skillgraph.sim.world import SimWorld

    spec = scene_spec("bar").with_obstacle("fanta", gap_m=gap_m, item=item, name="blocker")
    return SimWorld(load_robot("humanoid"), spec, 0)


def test_a_low_wall_right_in_front_blocks_the_side_and_leaves_the_top():
    """The 7 cm wall 1 cm in front of the Fanta: the planner reads it as tall and where it stands
    (it used to read 0 cm tall, 6 cm too far: on the can, blocking its top too), so lift_up."""
    from skillgraph_planners.rule_based import RuleBasedPlanner

    from skillgraph import PlanningContext

    world = _bar_with("obstacle", 0.01)
    try:
        state = world.state()
        assert ApproachClear("fanta", "side") not in state
        assert ApproachClear("fanta", "top") in state
        plan = RuleBasedPlanner().plan("Pick up the fanta", world.observe(), PlanningContext())
        assert [n.skill for n in plan.graph.nodes()] == ["lift_up"]
    finally:
        world.close()


def test_the_label_passes_over_a_tissue_right_beside_the_can():
    """A folded tissue (18 mm) 1 cm in front of the Fanta, inside the fingers' 10 cm radius: the
    side grasp closes at 6 cm up the can, above it, so the label says side_grasp, as the planner
    does (the live rule passes over low things in the corridor only: see
    scenes._side_passes_over_low).
    """
    from skillgraph_planners.rule_based import RuleBasedPlanner
    from skillgraph_planners.scenes import _side_passes_over_low

    from skillgraph import PlanningContext
    from skillgraph.sim.predicates import Thresholds

    world = _bar_with("tissue", 0.01)
    try:
        facts = _side_passes_over_low(world, world.state(), Thresholds())
        assert ApproachClear("fanta", "side") in facts
        plan = RuleBasedPlanner().plan("Pick up the fanta", world.observe(), PlanningContext())
        assert plan.graph.nodes()[0].skill == "side_grasp"
    finally:
        world.close()
    world = _bar_with("box", 0.01)  # an 8 cm box there does block it, in the label too
    try:
        assert ApproachClear("fanta", "side") not in _side_passes_over_low(
            world, world.state(), Thresholds()
        )
    finally:
        world.close()
