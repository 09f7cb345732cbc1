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


def test_a_can_dropped_into_the_bin_is_inside_it():
    """Inside is read from where the object came to rest: dropped over the bin's opening it is
    inside (and no longer on the table); standing on the table beside the bin it is not."""
    from skillgraph.predicates import Inside, OnTable

    world = SimWorld(load_robot("humanoid"), "bin", 0)
    try:
        assert not any(isinstance(p, Inside) for p in world.state())
        bin_xy = world.scene.pose("bin").position[:2]
        body = world.scene["sprite"].body
        _, orn = world.client.getBasePositionAndOrientation(body)
        world.client.resetBasePositionAndOrientation(body, (bin_xy[0], bin_xy[1], 0.95), orn)
        for _ in range(480):  # 2 s: fall, land, settle
            world.client.stepSimulation()
        state = world.state()
        assert Inside("sprite", "bin") in state and OnTable("sprite") not in state
        assert Inside("fanta", "bin") not in state
    finally:
        world.close()
