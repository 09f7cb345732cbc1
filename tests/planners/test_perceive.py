"""What the rule-based planner reads from pixels, on constructed situations (no simulator)."""

import cv2
import numpy as np
from skillgraph_planners.perceive import (
    ApproachConfig,
    LookConfig,
    Seen,
    _unknown,
    approaches,
    base_hidden,
    hue_edges,
    passed_over,
)
from skillgraph_planners.rule_based import RuleBasedPlanner
from skillgraph_planners.vocabulary import VOCABULARY

from skillgraph.perception import ColourDetector
from skillgraph.perception.geometry import ShapeVerdict

ENTRY = {e.name: e for e in VOCABULARY}


def _seen(name, xy, height_m, straightness=1.0, entry=None, depth_ratio=1.05):
    """A seen object standing at ``xy`` (m), already measured: boxes near each other."""
    return Seen(name=name, entry=entry, box=(100, 100, 140, 140), score=1.0,
                mask=np.zeros((4, 4), bool), foot_xy_m=xy, height_m=height_m,
                straightness=straightness, depth_ratio=depth_ratio, foot_known=True)


TARGET = _seen("fanta", (0.45, 0.0), 0.10, 0.5, ENTRY["fanta"])


def _approach(*others):
    return approaches(TARGET, TARGET.foot_xy_m, [TARGET, *others], ApproachConfig(), obs=None)


def test_a_flat_tissue_beside_the_can_leaves_the_side_free_but_not_a_close_top():
    """The side grasp closes at the can's mid-height, above an 18 mm tissue, wherever it lies;
    a top-down hand does come down on it."""
    side, top, _ = _approach(_seen("tissue", (0.39, 0.0), 0.015))  # 6 cm in front
    assert side and top
    side, top, why = _approach(_seen("tissue", (0.41, 0.0), 0.015))  # 4 cm in front
    assert side and not top, why
    side, _, _ = _approach(_seen("tissue", (0.52, 0.03), 0.015))  # beside it, behind
    assert side


def test_a_low_reading_with_a_rounded_outline_is_not_trusted_as_low():
    """A crushed can (4 cm) or a ball (7 cm) reads 1.5-2 cm at the far edge of its base: with a
    rounded outline that reading is no proof it is low, so it blocks the corridor."""
    crushed = _seen("coke", (0.33, 0.0), 0.016, straightness=0.6)  # 12 cm in front
    assert not passed_over(crushed, ApproachConfig())
    side, top, why = _approach(crushed)
    assert not side and top and "coke" in why
    box = _seen("object 1", (0.33, 0.0), 0.08, straightness=1.0)
    assert not _approach(box)[0]
    assert _approach(_seen("object 1", (0.33, 0.0), 0.016, straightness=1.0))[0]


def test_two_touching_unknown_things_of_different_colours_are_two_obstacles():
    rgb = np.full((240, 320, 3), 120, np.uint8)  # grey table
    rgb[100:160, 60:200] = (30, 60, 200)  # a blue block
    cv2.circle(rgb, (230, 130), 30, (200, 30, 160), -1)  # a magenta ball against it
    hsv = cv2.cvtColor(rgb, cv2.COLOR_RGB2HSV)
    seam = hue_edges(hsv, 30.0)
    assert seam[:, 195:205].any() and not seam[110:150, 70:190].any()  # no seam inside a colour
    regions = _unknown(hsv, [], ColourDetector(), None, LookConfig())
    assert len(regions) == 2
    xs = sorted((r.box[0], r.box[2]) for r in regions)
    assert xs[0][1] <= 201 and xs[1][0] >= 195  # the block, then the ball


def test_base_hidden_is_the_share_of_the_lowest_edge_on_something_in_front():
    can = np.zeros((100, 100), bool)
    can[20:50, 40:60] = True  # shows above...
    wall = np.zeros_like(can)
    wall[50:80, 20:80] = True  # ...a wall in front of it
    assert base_hidden(can, wall) == 1.0
    beside = np.zeros_like(can)
    beside[20:80, 0:10] = True
    assert base_hidden(can, beside) == 0.0 and base_hidden(can, None) == 0.0


def test_a_hidden_low_thing_takes_the_low_shape_its_name_has():
    """Behind something, a tissue's outline is mostly the other thing's edge: measured low, but
    flat or crushed cannot be read; its name says flat. A coke (typically an upright can) measured
    low and crushed stays crushed: the name never overrides the geometry's 'low'."""
    planner = RuleBasedPlanner()
    tissue = _seen("tissue", (0.45, 0.0), 0.01, entry=ENTRY["tissue"])
    coke = _seen("coke", (0.45, 0.0), 0.02, entry=ENTRY["coke"])
    v = planner._low_shape_from_name(tissue, ShapeVerdict("crushed", [], 0.85))
    assert v.shape == "thin_flat" and v.confidence >= 0.9
    v = planner._low_shape_from_name(tissue, ShapeVerdict("thin_flat", [], 0.35))  # base hidden
    assert v.shape == "thin_flat" and v.confidence >= 0.9
    assert planner._low_shape_from_name(coke, ShapeVerdict("crushed", [], 0.85)).shape == "crushed"
    fanta = _seen("fanta", (0.45, 0.0), 0.01, entry=ENTRY["fanta"])  # a can's top above a wall
    kept = planner._low_shape_from_name(fanta, ShapeVerdict("thin_flat", [], 0.45))
    assert kept.confidence == 0.45


def test_hue_edges_wrap_round_the_hue_circle():
    """A jump counts by the shorter way round the hue circle (OpenCV: 0..179): red at 2 next to red
    at 176 is no seam; orange next to teal is. Same answer as the signed-integer reference."""
    import numpy as np

    from skillgraph_planners.perceive import hue_edges

    rng = np.random.default_rng(0)
    hsv = rng.integers(0, 180, (40, 50, 3)).astype(np.uint8)
    h = hsv[..., 0].astype(np.int16)
    ref = np.zeros(h.shape, bool)
    for a, b, sl in ((h[:, 1:], h[:, :-1], np.s_[:, 1:]), (h[1:, :], h[:-1, :], np.s_[1:, :])):
        d = np.abs(a - b)
        ref[sl] |= np.minimum(d, 180 - d) > 15
    assert (hue_edges(hsv, 30.0) == ref).all()
    wrap = np.zeros((4, 4, 3), np.uint8)
    wrap[..., 0] = 2
    wrap[:, 2:, 0] = 176  # 6 hue steps apart the short way: 12 degrees
    assert not hue_edges(wrap, 30.0).any()
    wrap[:, 2:, 0] = 90  # teal next to red
    assert hue_edges(wrap, 30.0)[:, 2].all()
