"""The labelled scene set and the planner evaluation."""

import json

import numpy as np
import pytest
from skillgraph_planners.evaluation import evaluate_scene, make_planner, summarize
from skillgraph_planners.scenes import SPLIT_SIZE, scene_for, split_seeds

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
