"""The expert's choice of a spot for a hand-to-hand pass: in the taker's reach, on free table."""

import numpy as np
import pytest

from skillgraph.registry import load_robot, skills
from skillgraph.sim.expert import ExpertPolicy, _footprint_clear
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


def test_a_spot_on_another_object_footprint_is_not_free(world):
    sc = world.scene
    fanta = np.array(sc.pose("fanta").position[:2])
    assert not _footprint_clear(world, "coke", fanta)
    # 5 cm from the can's centre the coke (6.6 cm across) would rest on it
    assert not _footprint_clear(world, "coke", fanta + [0.05, 0.0])
    assert _footprint_clear(world, "coke", np.array([2.0, 2.0]))
