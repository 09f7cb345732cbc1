import math

import numpy as np
import pytest
from pydantic import ValidationError

from skillgraph.errors import InfeasibleError, UnknownNameError
from skillgraph.sim import SceneSpec, SimClient, build_scene, scene_spec
from skillgraph.sim._placement import footprint, gap
from skillgraph.sim.objects import SquashedCan
from skillgraph.sim.pose import quat_to_matrix


def _poses(spec, workspace, seed):
    with SimClient() as sim:
        scene = build_scene(sim, spec, workspace, seed)
        return {n: scene.pose(n) for n in scene.names()}


@pytest.mark.sim
def test_same_seed_same_scene(workspace):
    a, b = _poses("bar", workspace, 7), _poses("bar", workspace, 7)
    assert a.keys() == b.keys()
    for name in a:
        np.testing.assert_allclose(a[name].position, b[name].position, atol=1e-9)
        np.testing.assert_allclose(a[name].orientation, b[name].orientation, atol=1e-9)


@pytest.mark.sim
def test_different_seeds_differ(workspace):
    a, b = _poses("bar", workspace, 1), _poses("bar", workspace, 2)
    moved = [
        n
        for n in set(a) & set(b)
        if np.linalg.norm(np.subtract(a[n].position, b[n].position)) > 0.01
    ]
    assert len(moved) >= 4


@pytest.mark.sim
@pytest.mark.parametrize("seed", [0, 1, 2, 3, 4, 5])
def test_bar_layout(workspace, seed):
    with SimClient() as sim:
        scene = build_scene(sim, "bar", workspace, seed)
        names = scene.names()
        assert {"fanta", "sprite", "coke", "tissue", "hand", "box"} <= set(names)
        table_top = scene.table_height_m
        fps = []
        for name in names:
            obj, pose = scene[name].model, scene.pose(name)
            x, y, z = pose.position
            if name != "hand":  # on the table, inside the workspace
                assert workspace.x_m[0] <= x <= workspace.x_m[1], name
                assert workspace.y_m[0] <= y <= workspace.y_m[1], name
                assert scene.box_corners(name)[:, 2].min() == pytest.approx(table_top, abs=0.005)
            fps.append(footprint(obj, x, y, pose.yaw()))
        for i, a in enumerate(fps):  # a hand's width apart (settling may shift them a little)
            for b in fps[i + 1 :]:
                assert gap(a, b) > 0.04, (a.name, b.name)
        for can in ("fanta", "sprite"):
            axis = quat_to_matrix(scene.pose(can).orientation)[:, 2]
            assert axis[2] > math.cos(math.radians(3)), can  # upright
        coke = scene["coke"].model
        assert isinstance(coke, SquashedCan)
        axis = quat_to_matrix(scene.pose("coke").orientation)[:, 2]
        assert axis[2] > math.cos(math.radians(3))  # crushed from the top, standing upright
        pts = coke._geometry[1] @ scene.pose("coke").rotation().T
        assert np.ptp(pts[:, 2]) < 0.050  # a flat puck
        hand = scene.pose("hand").position
        assert hand[2] == pytest.approx(table_top + 0.15)
        assert math.hypot(hand[0] - 0.40, hand[1] + 0.40) < 0.05  # the profile's handover spot


@pytest.mark.sim
@pytest.mark.parametrize("seed", [0, 3])
def test_crushed_can_and_tissue_rest_still(workspace, seed):
    """The crushed can and the tissue settle flat and stay put: no rolling, no creeping."""
    with SimClient() as sim:
        scene = build_scene(sim, scene_spec("bar").only("coke", "tissue"), workspace, seed)
        before = {n: scene.pose(n) for n in ("coke", "tissue")}
        sim.run(1.5)
        for name, start in before.items():
            pose = scene.pose(name)
            assert np.linalg.norm(np.subtract(pose.position, start.position)) < 0.001, name
            assert quat_to_matrix(pose.orientation)[2, 2] > math.cos(math.radians(2)), name
            lin, ang = sim.getBaseVelocity(scene.body(name))
            assert np.linalg.norm(lin) < 1e-3 and np.linalg.norm(ang) < 1e-2, name
            bottom = scene.box_corners(name)[:, 2].min()
            assert bottom == pytest.approx(scene.table_height_m, abs=0.003), name
        # A shove slides the crushed can a little; it does not roll away or tip over.
        sim.resetBaseVelocity(scene.body("coke"), [0.3, 0.0, 0.0], [0.0, 0.0, 0.0])
        sim.run(1.5)
        pose = scene.pose("coke")
        assert np.linalg.norm(np.subtract(pose.position, before["coke"].position)) < 0.03
        assert quat_to_matrix(pose.orientation)[2, 2] > math.cos(math.radians(2))


@pytest.mark.sim
def test_obstacle_blocks_the_side_approach(workspace):
    spec = scene_spec("bar").only("fanta", "sprite").with_obstacle(beside="fanta")
    with SimClient() as sim:
        scene = build_scene(sim, spec, workspace, 3)
        can = np.array(scene.pose("fanta").position[:2])
        wall = np.array(scene.pose("obstacle").position[:2])
        to_robot = -can / np.linalg.norm(can)
        offset = wall - can
        assert offset @ to_robot > 0.05  # between the can and the robot
        assert abs(offset @ np.array([-to_robot[1], to_robot[0]])) < 0.01  # on the approach line
        assert np.linalg.norm(offset) < 0.033 + 0.02 + 0.02


@pytest.mark.sim
def test_subsets_and_inclusion(workspace):
    with SimClient() as sim:
        scene = build_scene(sim, scene_spec("bar").only("fanta", "tissue"), workspace, 0)
        assert scene.names() == ["fanta", "tissue"]
        assert scene.kind("tissue") == "tissue" and "sprite" not in scene
        with pytest.raises(UnknownNameError, match="fanta"):
            scene.pose("sprite")
        assert scene.names_by_body()[scene.table_body] == "table"
    with_mug = [s for s in range(12) if "mug" in _poses("bar", workspace, s)]
    assert 0 < len(with_mug) < 12  # the mug is in about half of the bar scenes


@pytest.mark.sim
def test_overfull_scene_says_what_failed(workspace):
    spec = SceneSpec(name="crowd", objects=[{"item": "tissue", "name": f"t{i}"} for i in range(40)])
    with SimClient() as sim, pytest.raises(InfeasibleError, match="crowd"):
        build_scene(sim, spec, workspace, 0)


def test_spec_validation():
    with pytest.raises(UnknownNameError, match="bar"):
        scene_spec("pub")
    with pytest.raises(ValidationError, match="unknown object 'fant'"):
        SceneSpec(name="x", objects=["fant"])
    with pytest.raises(ValidationError, match="unique"):
        SceneSpec(name="x", objects=["fanta", "fanta"])
    with pytest.raises(ValidationError, match="not a container"):
        SceneSpec(name="x", objects=["fanta"], water={"inside": "fanta"})
    with pytest.raises(ValidationError, match="beside.of"):
        scene_spec("bar").with_obstacle(beside="nothing")
    with pytest.raises(UnknownNameError):
        scene_spec("bar").only("nothing")
    pour = scene_spec("pour")
    assert pour.water is not None and pour.water.inside == "bottle"
    assert pour.without("bottle").water is None
    assert "hand" in pour.with_objects("hand").names()


@pytest.mark.sim
@pytest.mark.parametrize("seed", range(8))
def test_pour_cup_stays_near_the_bottle(workspace, seed):
    p = _poses("pour", workspace, seed)
    assert math.dist(p["cup"].position[:2], p["bottle"].position[:2]) <= 0.25


def test_near_must_name_another_object():
    with pytest.raises(ValidationError, match="near.of"):
        SceneSpec(name="x", objects=[{"item": "cup", "near": {"of": "bottle", "max_m": 0.2}}])
