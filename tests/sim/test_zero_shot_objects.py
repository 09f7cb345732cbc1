"""The zero-shot objects (never demonstrated): an upright Coke can and a spray bottle.

In the ``zero_shot`` scene the planner finds each from the pixels and picks the side grasp.
"""

import numpy as np
import pytest

from skillgraph.pipeline import RunOptions, plan_request
from skillgraph.predicates import OnTable, ShapeIs, Upright
from skillgraph.sim import CATALOG
from skillgraph.sim.objects import SprayBottle

pytestmark = pytest.mark.sim


def test_spray_bottle_bounds_cover_the_body_and_the_nozzle():
    spray = CATALOG["spray_bottle"]
    assert isinstance(spray, SprayBottle)
    lo, hi = spray.bounds_m
    assert hi[2] - lo[2] == pytest.approx(spray.neck_top_m + spray.head_m[2])
    assert hi[0] == pytest.approx(spray.head_m[0] - spray.head_back_m)  # the nozzle, in front
    assert lo[0] == pytest.approx(-spray.body_radius_m)


def test_zero_shot_scene_stands_both_objects_upright_on_the_table():
    from skillgraph.registry import load_robot
    from skillgraph.sim.expert import ExpertPolicy
    from skillgraph.sim.world import SimWorld

    w = SimWorld(load_robot("humanoid"), "zero_shot", 0, policy=ExpertPolicy())
    try:
        state = w.state()
        for name in ("coke", "spray"):
            assert state.holds(OnTable(name)) and state.holds(Upright(name))
            assert state.holds(ShapeIs(name, "cylindrical"))
        lo, hi = w.scene.aabb("spray")  # standing: as tall as the model (PyBullet pads a few mm)
        assert hi[2] - lo[2] == pytest.approx(CATALOG["spray_bottle"].size_m[2], abs=0.012)
        assert w.scene.kind("coke") == "can"  # upright here, not the squashed one of the bar
    finally:
        w.close()


@pytest.mark.parametrize(("request_", "obj", "seed"), [
    ("I want coke", "coke", 0),
    ("I want the spray bottle", "spray", 0),
    ("Give me the sprayer", "spray", 1),
])
def test_planner_grounds_the_new_object_and_picks_the_side_grasp(request_, obj, seed):
    plan, _ = plan_request(RunOptions(instruction=request_, scene="zero_shot", seed=seed))
    first = plan.graph.nodes()[0]
    assert (first.skill, first.params["obj"]) == ("side_grasp", obj)
    assert plan.graph.nodes()[-1].skill == "deliver"
    ground = next(t for t in plan.trace if t.step == "ground")
    assert ("pink" if obj == "spray" else "red") in ground.detail


def test_pink_is_not_the_magenta_ball_nor_the_red_can():
    import cv2
    from skillgraph_planners.vocabulary import PINK

    def seen_as_pink(rgba) -> bool:
        px = np.uint8([[[round(c * 255) for c in rgba[:3]]]])
        return bool(PINK.mask(cv2.cvtColor(px, cv2.COLOR_RGB2HSV)).any())

    assert seen_as_pink(CATALOG["spray_bottle"].colour)
    assert not seen_as_pink(CATALOG["ball"].colour)
    assert not seen_as_pink(CATALOG["coke_can"].colour)


@pytest.mark.slow
@pytest.mark.parametrize(("case", "seed"), [("side_grasp/coke (upright)", 1000),
                                            ("side_grasp/spray", 1000)])
def test_expert_side_grasps_the_zero_shot_object(case, seed):
    """The demonstrator (the comparison for the learned policy) lifts each one and holds it."""
    from skillgraph.bench import CASES, run_trial

    t = run_trial({c.name: c for c in CASES}[case], seed)
    assert t.prereq_ok and t.ok, t.reason
