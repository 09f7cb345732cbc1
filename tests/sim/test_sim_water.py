import numpy as np
import pytest

from skillgraph.sim import SceneSpec, SimClient, build_scene


def _inside(scene, container: str) -> np.ndarray:
    """Which drops lie inside ``container`` (within its wall radius, between floor and rim)."""
    model = scene[container].model
    inv = np.linalg.inv(scene.pose(container).matrix())
    lo, hi = model.bounds_m
    out = []
    for name in scene.names("water"):
        p = inv[:3, :3] @ scene.pose(name).position + inv[:3, 3]
        out.append(np.hypot(p[0], p[1]) < hi[0] and lo[2] < p[2] < hi[2])
    return np.array(out)


@pytest.mark.sim
def test_the_cup_holds_water(workspace):
    spec = SceneSpec(
        name="cup", objects=["cup"], water={"inside": "cup", "count": 40}, settle_s=1.5
    )
    with SimClient() as sim:
        scene = build_scene(sim, spec, workspace, 0)
        assert len(scene.names("water")) == 40
        assert _inside(scene, "cup").all()
        sim.run(1.0)
        assert _inside(scene, "cup").all()
        speeds = [
            np.linalg.norm(sim.getBaseVelocity(scene.body(n))[0]) for n in scene.names("water")
        ]
        assert max(speeds) < 0.05  # at rest, not leaking through the wall


@pytest.mark.sim
def test_the_pour_scene_starts_with_water_in_the_bottle(workspace):
    with SimClient() as sim:
        scene = build_scene(sim, "pour", workspace, 0)
        assert len(scene.names("water")) == 30
        assert _inside(scene, "bottle").all()
        up = scene.pose("bottle").rotation()[:, 2]
        assert up[2] > 0.999  # standing


@pytest.mark.sim
@pytest.mark.parametrize("item", ["cup", "bottle", "mug", "bin"])
def test_a_container_keeps_every_collision_part(item):
    """PyBullet's compound keeps 16 children and drops the rest silently: the bottle (49 parts)
    had lost its shoulder and neck. Each part must be in the body, and the mass all there."""
    from skillgraph.sim.catalog import CATALOG
    from skillgraph.sim.pose import Pose

    model = CATALOG[item]
    outer = model.outer_profile()
    expected = len(model._wall_parts(outer)) + len(model._extra_parts())
    assert expected > 16  # else this test says nothing
    with SimClient() as sim:
        body = model.spawn(sim, Pose((0.0, 0.0, 1.0)))
        links = range(-1, sim.getNumJoints(body))
        assert sum(len(sim.getCollisionShapeData(body, k)) for k in links) == expected
        assert sum(sim.getDynamicsInfo(body, k)[0] for k in links) == pytest.approx(model.mass_kg)


@pytest.mark.sim
def test_rays_from_inside_the_bottle_meet_its_wall_all_the_way_up():
    """Out from the axis at the body, the shoulder and the neck: no direction gets out."""
    from skillgraph.sim.catalog import CATALOG
    from skillgraph.sim.pose import Pose

    bottle = CATALOG["bottle"]
    with SimClient() as sim:
        body = bottle.spawn(sim, Pose((0.0, 0.0, 1.0)))
        for z in (0.05, 0.145, 0.155, 0.17, 0.185, 0.2):  # up from the bottle's base
            for a in np.radians(np.arange(0, 360, 5)):
                start = np.array([0.0, 0.0, 1.0 + z - bottle.height_m / 2])
                end = start + 0.1 * np.array([np.cos(a), np.sin(a), 0.0])
                assert sim.rayTest(start.tolist(), end.tolist())[0][0] == body, (z, a)


@pytest.mark.sim
def test_a_tilted_bottle_pours_through_its_mouth(workspace):
    """Held and tipped past the horizontal, the water leaves by the mouth and nowhere else
    (through the missing shoulder, every drop had left through the top of the body)."""
    from skillgraph.sim.pose import quat_from_rpy

    with SimClient(solver_iterations=120) as sim:
        scene = build_scene(sim, "pour", workspace, 0)
        body, bottle = scene.body("bottle"), scene["bottle"].model
        start, turn = sim.getBasePositionAndOrientation(body)
        hold = sim.createConstraint(body, -1, -1, -1, sim.JOINT_FIXED, [0, 0, 0], [0, 0, 0], start,
                                    childFrameOrientation=turn)
        up = np.array(start) + [0.0, 0.0, 0.25]
        for k in range(1, 121):
            sim.changeConstraint(hold, list(start + (up - start) * k / 120), turn, maxForce=500)
            sim.step()
        top, cav = bottle.bounds_m[1][2], bottle.cavity_m
        left: dict[str, str] = {}
        for k in range(1, 1201):  # to 120 deg at 24 deg/s, then held
            angle = np.radians(min(120.0, 0.1 * k))
            sim.changeConstraint(hold, list(up), quat_from_rpy(angle, 0.0, 0.0), maxForce=500)
            sim.step()
            inv = np.linalg.inv(scene.pose("bottle").matrix())
            for d in scene.names("water"):
                p = inv[:3, :3] @ scene.pose(d).position + inv[:3, 3]
                if d not in left and (p[2] > top or np.hypot(p[0], p[1]) > cav.radius_m + 0.003):
                    left[d] = "mouth" if p[2] > top - 0.006 else f"wall at z={p[2]:.3f}"
        assert len(left) >= 24, len(left)  # most of it poured
        assert set(left.values()) == {"mouth"}, left


@pytest.mark.sim
@pytest.mark.parametrize("item", ["cup", "bottle"])
def test_the_extra_collision_links_are_not_drawn(item):
    """PyBullet draws a link that has no visual shape from its collision shape: the extra
    chunks showed as white staves on the cup and the bottle's neck in the camera image, and
    the planner stopped reading the cup as a container. Seen from the side, every pixel of the
    object is its own colour."""
    import cv2

    from skillgraph.sim.catalog import CATALOG
    from skillgraph.sim.pose import Pose

    model = CATALOG[item]
    with SimClient() as sim:
        body = model.spawn(sim, Pose((0.0, 0.0, 1.0)))
        view = sim.computeViewMatrix([0.35, 0.2, 1.12], [0.0, 0.0, 1.0], [0, 0, 1])
        proj = sim.computeProjectionMatrixFOV(40, 1.0, 0.05, 5.0)
        _, _, rgb, _, seg = sim.getCameraImage(160, 160, view, proj,
                                               renderer=sim.ER_TINY_RENDERER)
        rgb = np.asarray(rgb, np.uint8).reshape(160, 160, 4)[..., :3]
        mask = np.asarray(seg).reshape(160, 160) == body
        assert mask.sum() > 500
        hsv = cv2.cvtColor(rgb[None, mask], cv2.COLOR_RGB2HSV)[0]
        grey = (hsv[:, 1] < 40) & (hsv[:, 2] > 150)  # whitish: the default drawing
        assert grey.mean() < 0.01, grey.mean()
