import numpy as np
import pytest

from skillgraph.robot import CameraSpec, Placement
from skillgraph.sim import (
    Camera,
    Pose,
    SimClient,
    bounding_boxes,
    build_scene,
    link_pose,
    look_at,
    make_object,
    mounted_camera,
    mounted_pose,
    object_masks,
    projected_box,
)


def test_look_at_gives_a_ros_optical_frame():
    t = look_at((0.0, 0.0, 1.0), (1.0, 0.0, 1.0))
    np.testing.assert_allclose(t[:3, 2], [1, 0, 0], atol=1e-12)  # forward
    np.testing.assert_allclose(t[:3, 0], [0, -1, 0], atol=1e-12)  # right = -y when facing +x
    np.testing.assert_allclose(t[:3, 1], [0, 0, -1], atol=1e-12)  # down
    with pytest.raises(ValueError, match="parallel"):
        look_at((0, 0, 1), (0, 0, 0))


def test_projection_of_the_optical_axis_is_the_image_centre(camera_spec):
    cam = Camera.from_spec(camera_spec, look_at((0, 0, 1), (1, 0, 1)))
    proj = cam.project([[2.0, 0.0, 1.0], [-1.0, 0.0, 1.0]])
    np.testing.assert_allclose(proj.uv[0], [159.5, 119.5])
    assert proj.depth_m[0] == pytest.approx(2.0)
    assert proj.visible.tolist() == [True, False]  # the second point is behind


def test_resolution_keeps_the_vertical_field_of_view(camera_spec):
    k = Camera.from_spec(camera_spec, np.eye(4), (640, 480)).intrinsics
    assert (k.width_px, k.height_px) == (640, 480)
    assert k.fy == pytest.approx(2 * camera_spec.fy)


@pytest.mark.sim
def test_every_object_is_seen_where_it_is_projected(workspace, top_camera):
    with SimClient() as sim:
        scene = build_scene(sim, "bar", workspace, 4)
        cam = top_camera
        frame = cam.render(sim, segmentation=True, depth=True)
        assert frame.rgb.shape == (240, 320, 3) and frame.rgb.dtype == np.uint8
        assert frame.depth_m.shape == (240, 320) and frame.segmentation.dtype == np.int32
        masks = object_masks(frame, scene.bodies)
        assert set(masks) == set(scene.names())  # every object is in view
        boxes = bounding_boxes(frame, scene.bodies)
        for name in scene.names():
            centre = scene.pose(name).position
            if scene.kind(name) == "hand":
                centre = (centre[0], centre[1], centre[2] + 0.005)  # the palm surface
            proj = cam.project([centre])
            u, v = np.round(proj.uv[0]).astype(int)
            assert proj.visible[0], name
            assert masks[name][v, u], f"{name}: projected centre {(u, v)} misses its mask"
            box = boxes[name]
            assert box.x_min <= u <= box.x_max and box.y_min <= v <= box.y_max
            outer = projected_box(cam, scene.box_corners(name))
            assert (
                outer is not None and outer.x_min <= box.x_min + 1 and box.x_max <= outer.x_max + 1
            )


@pytest.mark.sim
def test_a_small_sphere_lands_on_its_projection(camera_spec):
    with SimClient() as sim:
        ball = make_object("ball", radius_m=0.01)
        ball_body = ball.spawn(sim, Pose((0.47, 0.13, 0.9)))
        cam = Camera.from_spec(camera_spec, look_at((0.2, -0.1, 1.3), (0.5, 0.0, 0.75)), (640, 480))
        frame = cam.render(sim, segmentation=True, depth=True)
        ys, xs = np.nonzero(frame.segmentation == ball_body)
        proj = cam.project([[0.47, 0.13, 0.9]])
        assert np.hypot(xs.mean() - proj.uv[0, 0], ys.mean() - proj.uv[0, 1]) < 0.35
        u, v = np.round(proj.uv[0]).astype(int)
        assert frame.depth_m[v, u] == pytest.approx(proj.depth_m[0] - 0.01, abs=0.003)
        assert frame.segmentation[0, 0] == -1  # background
        assert (frame.depth_m[0, 0]) == pytest.approx(cam.far_m, rel=1e-3)


@pytest.mark.sim
def test_mounted_camera_follows_its_link(tmp_path):
    urdf = tmp_path / "stick.urdf"
    urdf.write_text(
        '<robot name="stick"><link name="base"/><link name="head"/>'
        '<joint name="neck" type="revolute"><parent link="base"/><child link="head"/>'
        '<origin xyz="0 0 1.2"/><axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="1" '
        'velocity="1"/></joint></robot>'
    )
    spec = CameraSpec(
        mount_frame="head",
        offset=Placement(position=(0.1, 0, 0), rpy=(0, 0, 0)),
        width_px=64,
        height_px=48,
        fov_y_deg=50,
    )
    with SimClient() as sim:
        body = sim.loadURDF(str(urdf), useFixedBase=True)
        sim.resetJointState(body, 0, np.pi / 2)
        head = link_pose(sim, body, "head")
        np.testing.assert_allclose(head[:3, 3], [0, 0, 1.2], atol=1e-9)
        np.testing.assert_allclose(link_pose(sim, body, "neck"), head)
        cam = mounted_camera(sim, body, spec)
        np.testing.assert_allclose(cam.pose[:3, 3], [0, 0.1, 1.2], atol=1e-9)  # turned 90 deg
        np.testing.assert_allclose(cam.pose, mounted_pose(head, spec))
        np.testing.assert_allclose(link_pose(sim, body, "base"), np.eye(4), atol=1e-9)
        with pytest.raises(KeyError, match="head"):
            link_pose(sim, body, "eye")


@pytest.mark.sim
def test_the_humanoid_head_camera_sees_the_bar():
    from pathlib import Path

    from skillgraph.robot import load_profile

    path = Path(__file__).parents[2] / "robots" / "humanoid" / "profile.toml"
    if not path.is_file():
        pytest.skip("robots/humanoid is not there yet")
    profile = load_profile(path)
    with SimClient() as sim:
        scene = build_scene(sim, "bar", profile.workspace, 0)
        robot = sim.loadURDF(str(profile.urdf), useFixedBase=True)
        cam = mounted_camera(sim, robot, profile.cameras["head"], resolution=(320, 240))
        assert cam.pose[2, 2] < -0.3  # looking down at the table
        boxes = bounding_boxes(cam.render(sim, segmentation=True), scene.bodies, min_pixels=20)
        assert {"fanta", "sprite", "coke", "tissue"} <= set(boxes)
