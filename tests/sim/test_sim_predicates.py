"""Live predicates read from the simulation: a flat object is upright lying on its flat side."""

import numpy as np
import pybullet
import pytest

from skillgraph.predicates import Upright
from skillgraph.registry import load_robot
from skillgraph.sim.world import SimWorld


@pytest.fixture(scope="module")
def world():
    w = SimWorld(load_robot("humanoid"), "bar", 0)
    yield w
    w.close()


def test_flat_objects_resting_flat_are_upright(world):
    state = world.state()
    for name in ("fanta", "coke", "tissue"):
        assert Upright(name) in state, name


def test_a_tissue_on_its_edge_is_not_upright(world):
    body = world.scene["tissue"].body
    pos, orn = world.client.getBasePositionAndOrientation(body)
    edge = pybullet.getQuaternionFromEuler((1.5708, 0.0, 0.0))
    world.client.resetBasePositionAndOrientation(body, (pos[0], pos[1], pos[2] + 0.03), edge)
    try:
        assert Upright("tissue") not in world.state()
    finally:
        world.client.resetBasePositionAndOrientation(body, pos, orn)


def test_a_delivered_object_taken_by_the_recipient_stays_delivered():
    """The simulated hand is static: before the next delivery its owner takes what it was
    given, which leaves the scene (out of view and reach) and stays Delivered."""
    from skillgraph.predicates import Delivered, OnTable, Present
    from skillgraph.registry import load_robot
    from skillgraph.sim.world import SimWorld

    world = SimWorld(load_robot("humanoid"), "bar", 0)
    try:
        assert OnTable("fanta") in world.state()
        world.take("fanta", "hand")
        state = world.state()
        assert Delivered("fanta", "hand") in state
        assert OnTable("fanta") not in state and Present("fanta") not in state
        assert np.linalg.norm(world.scene.pose("fanta").position[:2]) > 3.0
    finally:
        world.close()
