"""The rule-based planner with a learned instance segmenter in place of the colour models."""

import numpy as np
import pytest

from skillgraph.perception import Detection

pytestmark = pytest.mark.sim


class _GroundTruthSegmenter:
    """A perfect instance segmenter: the simulation's segmentation buffer, labelled by the
    scene's item names (what a YOLO model fine-tuned on these objects would aim for)."""

    def __init__(self, masks: dict[str, np.ndarray], labels: dict[str, str]):
        self.masks, self.labels = masks, labels

    def detect_all(self, rgb):
        out = []
        for name, m in self.masks.items():
            ys, xs = np.nonzero(m)
            box = (int(xs.min()), int(ys.min()), int(xs.max()) + 1, int(ys.max()) + 1)
            out.append(Detection(self.labels.get(name, name), box, 0.9, m))
        return out


def test_the_planner_plans_from_a_learned_segmenter(bar_scene):
    from skillgraph_planners.perceive import look
    from skillgraph_planners.rule_based import RuleBasedPlanner

    from skillgraph import PlanningContext

    labels = {t.name: t.name for t in bar_scene.targets}
    labels["bottle"] = "water bottle"  # matched by alias
    masks = {t.name: t.mask for t in bar_scene.targets}
    masks["laptop"] = np.zeros_like(next(iter(masks.values())))
    masks["laptop"][5:20, 5:40] = True  # a class the vocabulary does not know: an obstacle
    learned = _GroundTruthSegmenter(masks, labels)
    planner = RuleBasedPlanner()
    seen = look(bar_scene.observation, planner.vocabulary, planner.detector, learned=learned)
    by_name = {s.name: s for s in seen}
    assert by_name["bottle"].entry is not None and by_name["laptop"].entry is None
    planner.learned = learned
    plan = planner.plan("I want Fanta", bar_scene.observation, PlanningContext())
    seg = next(t for t in plan.trace if t.step == "segment")
    assert f"mask of {int(masks['fanta'].sum())} px" in seg.detail  # the learned mask, as given
    assert [n.skill for n in plan.graph.nodes()][-1] == "deliver"
