"""A carry that starts in a contact may leave it by a short move of the hand first.

"Hand me the squashed Coke", bar seeds 2 and 4: the lift ended with the forearm resting on a
finger of the offered hand (a lift may brush a collision model by 1 mm), and every roadmap edge
out of there pressed further in, so the delivery was refused 30 times over.
"""

import numpy as np
import pytest

from skillgraph.registry import load_robot
from skillgraph.sim import motion
from skillgraph.sim.scene import scene_spec
from skillgraph.sim.world import SimWorld

pytestmark = pytest.mark.sim


@pytest.fixture(scope="module")
def world():
    w = SimWorld(load_robot("humanoid"), scene_spec("bar").only("fanta", "hand"), 0)
    yield w
    w.close()


def test_escape_moves_are_3_cm_hand_translations_that_keep_the_held_object_upright(world):
    from tests.sim.test_grasp_lift import _side_grasp

    q0, ee0 = _side_grasp(world)
    frame = world.profile.arms["right"].ee_frame
    moves = motion._escape_configs(world, "right", q0)
    assert len(moves) >= 3  # down and most sideways moves are in reach in the middle
    seen = set()
    for q in moves:
        ee = world.model.frame_pose(q, frame)
        d = ee[:3, 3] - ee0[:3, 3]
        assert np.linalg.norm(d) == pytest.approx(0.03, abs=1e-3)
        axis = int(np.argmax(np.abs(d)))
        seen.add((axis, float(np.sign(d[axis]))))
        assert abs(d[axis]) == pytest.approx(0.03, abs=1e-3)  # along one world axis
        if axis == 2:
            assert d[2] < 0  # never up: up is where a lift that grazed came from
        # the held object stays upright: the grasp frame's most vertical axis is kept
        k = int(np.argmax(np.abs(ee0[2, :3])))
        assert np.degrees(np.arccos(np.clip(ee0[:3, k] @ ee[:3, k], -1.0, 1.0))) < 0.5
    assert len(seen) == len(moves)


@pytest.mark.slow
def test_the_squashed_can_whose_lift_ended_on_a_finger_is_delivered():
    from skillgraph.bench import run_one_request

    r = run_one_request("Hand me the squashed Coke", 4)
    assert r.ok, r.reason
    assert r.plan == "lift_up -> deliver"


def test_turned_moves_turn_the_hand_about_the_vertical_where_it_is_and_above(world):
    """Deliver/coke seed 1006: the elbow hung over the human fingers, and every way out but
    one that first turned the hand about the vertical (which swings the elbow) dipped into
    them."""
    from tests.sim.test_grasp_lift import _side_grasp

    q0, ee0 = _side_grasp(world)
    frame = world.profile.arms["right"].ee_frame
    moves = motion._turned_configs(world, "right", q0, degrees=(15, -15, 30, -30),
                                   heights=(0.0, 0.04))
    assert len(moves) >= 4
    turns = set()
    for q in moves:
        ee = world.model.frame_pose(q, frame)
        d = ee[:3, 3] - ee0[:3, 3]
        assert np.linalg.norm(d[:2]) < 1e-3 and min(abs(d[2]), abs(d[2] - 0.04)) < 1e-3
        rel = ee[:3, :3] @ ee0[:3, :3].T  # a turn about the world's vertical
        np.testing.assert_allclose(rel[:, 2], [0.0, 0.0, 1.0], atol=0.01)  # IK: 1 deg
        turns.add(round(float(np.degrees(np.arctan2(rel[1, 0], rel[0, 0])))))
    assert turns <= {15, -15, 30, -30} and len(turns) >= 2


@pytest.mark.slow  # 2-3 min: a lift and a delivery
def test_the_coke_whose_elbow_hung_over_the_human_fingers_is_delivered():
    from skillgraph.bench import CASES, run_trial

    case = {c.name: c for c in CASES}["deliver/coke"]
    t = run_trial(case, 1006)
    assert t.ok, t.reason
