"""Outline and opening descriptors on synthetic masks (no simulator)."""

import math

import cv2
import numpy as np
import pytest

from skillgraph.perception import ColourDetector, ColourModel, describe, fill_holes, opening


def _disc(r=30, size=100):
    m = np.zeros((size, size), np.uint8)
    cv2.circle(m, (size // 2, size // 2), r, 1, -1)
    return m > 0


def test_straightness_tells_a_square_from_a_disc():
    square = np.zeros((100, 100), bool)
    square[20:80, 20:80] = True
    assert describe(square).straightness > 0.9
    assert describe(_disc()).straightness < 0.7


def test_straightness_ignores_edges_cut_by_something_in_front():
    half = _disc()
    half[50:, :] = False  # a disc cut by a straight edge
    front = np.zeros_like(half)
    front[50:, :] = True
    zone = cv2.dilate(front.astype(np.uint8), np.ones((7, 7), np.uint8)) > 0
    assert describe(half).straightness > 0.9  # the cut looks straight...
    assert describe(half, ignore=zone).straightness < 0.85  # ...but it is not the object's own edge


def test_fill_holes():
    ring = _disc(30) & ~_disc(10)
    assert fill_holes(ring).sum() == _disc(30).sum()


def test_an_opening_is_a_bright_rim_around_a_darker_inside():
    rgb = np.full((100, 100, 3), 90, np.uint8)
    cup = _disc(30)
    rgb[cup] = (0, 120, 130)
    rgb[_disc(28)] = (0, 60, 65)  # dark inside, a 2 px bright lip around it
    assert opening(rgb, cup)[0]
    solid = rgb.copy()
    solid[cup] = (0, 120, 130)
    solid[_disc(30) & (np.arange(100)[None, :] > 60)] = (0, 60, 65)  # shading on one side
    assert not opening(solid, cup)[0]


def test_speckles_inside_a_painted_region_belong_to_it():
    rgb = np.full((120, 160, 3), 140, np.uint8)
    rgb[30:90, 40:100] = (200, 10, 10)
    rgb[40:90:6, 45:100:6] = (220, 220, 220)  # white specks, as on a crumpled can
    red = ColourModel(name="red", ranges=[((0, 150, 60), (5, 255, 255))])
    dets = ColourDetector().detect(rgb, red, "coke")
    assert len(dets) == 1 and dets[0].box == (40, 30, 100, 90)
    assert dets[0].mask[32:88, 42:98].all()  # no speck is left as a hole


# --- metric geometry of boxes on the table, seen by a head camera (synthetic, no simulator) ------


def _head_camera():
    """640x480, 60 deg vertical field of view, 1.36 m up at x = 0.1, pitched 60 deg down (+x)."""
    from skillgraph.perception import PinholeCamera

    z = np.array([0.5, 0.0, -np.sqrt(3) / 2])  # optical axis
    x = np.array([0.0, -1.0, 0.0])  # image right
    pose = np.eye(4)
    pose[:3, :3] = np.column_stack([x, np.cross(z, x), z])
    pose[:3, 3] = (0.1, 0.0, 1.36)
    return PinholeCamera.from_fov(640, 480, 60.0, pose)


TABLE_Z = 0.75


def _box_mask(cam, centre, size, yaw_deg):
    """The silhouette of a box standing on the table: the hull of its projected corners."""
    c, s = np.cos(np.radians(yaw_deg)), np.sin(np.radians(yaw_deg))
    rot = np.array([[c, -s], [s, c]])
    corners = []
    for dx in (-0.5, 0.5):
        for dy in (-0.5, 0.5):
            xy = np.asarray(centre) + rot @ (np.array([dx, dy]) * size[:2])
            for z in (TABLE_Z, TABLE_Z + size[2]):
                corners.append([*xy, z])
    uv = cam.project(np.array(corners))
    m = np.zeros((cam.height, cam.width), np.uint8)
    cv2.fillConvexPoly(m, cv2.convexHull(np.round(uv).astype(np.int32)), 1)
    return m > 0


@pytest.mark.parametrize("centre", [(0.40, -0.10), (0.30, 0.20)])
@pytest.mark.parametrize("turn", [0.0, 15.0, 30.0])
def test_a_low_wall_reads_its_height_and_stands_where_it_is(centre, turn):
    """A wall 16 cm wide, 4 cm deep and 7 cm tall, its thin side toward the robot (turned by up to
    30 deg): its shadow is shallower than wide, so the square-base reading put its foot ~6 cm too
    far and read 0 cm; the sides' magnification reads it tall (not low) and where it stands."""
    cam = _head_camera()
    yaw = np.degrees(np.arctan2(centre[1], centre[0] - 0.1)) + turn
    d = describe(_box_mask(cam, centre, np.array([0.04, 0.16, 0.07]), yaw), cam, TABLE_Z)
    assert d.on_table
    assert 0.05 < d.height_m < 0.11
    assert np.hypot(d.foot_xy_m[0] - centre[0], d.foot_xy_m[1] - centre[1]) < 0.015


def test_a_can_sized_box_and_a_tissue_keep_the_square_base_reading():
    cam = _head_camera()
    tall = describe(_box_mask(cam, (0.45, 0.05), np.array([0.066, 0.066, 0.122]), 0), cam, TABLE_Z)
    flat = describe(_box_mask(cam, (0.45, 0.05), np.array([0.06, 0.06, 0.018]), 30), cam, TABLE_Z)
    assert tall.height_m > 0.09 and flat.height_m < 0.03
    assert flat.depth_ratio > 0.9 and tall.depth_ratio > 1.5  # seen whole: as deep as wide or more
    for d in (tall, flat):
        assert np.hypot(d.foot_xy_m[0] - 0.45, d.foot_xy_m[1] - 0.05) < 0.012


def _top_face_mask(cam, centre, side_m, z, yaw_deg):
    """Only the top face of a square slab (what a tissue's colour grounding keeps)."""
    c, s = np.cos(np.radians(yaw_deg)), np.sin(np.radians(yaw_deg))
    rot = np.array([[c, -s], [s, c]])
    corners = [[*(np.asarray(centre) + rot @ (np.array([dx, dy]) * side_m)), z]
               for dx, dy in ((-0.5, -0.5), (0.5, -0.5), (0.5, 0.5), (-0.5, 0.5))]
    m = np.zeros((cam.height, cam.width), np.uint8)
    cv2.fillConvexPoly(m, np.round(cam.project(np.array(corners))).astype(np.int32), 1)
    return m > 0


@pytest.mark.parametrize("centre", [(0.45, -0.20), (0.35, 0.10)])
@pytest.mark.parametrize("yaw", [0.0, 25.0, 62.0])
def test_a_top_face_cast_at_its_height_gives_its_centre_sides_and_size(centre, yaw):
    """A 6 cm square face 1.8 cm over the table: its centre within 2 mm, a side's direction
    within 1 deg (sides repeat every 90 deg), its sides within 3 mm; cast on the table
    plane instead, the same square comes out scaled about the camera's foot (further, larger)."""
    from skillgraph.perception.geometry import top_face

    cam = _head_camera()
    z = TABLE_Z + 0.018
    face = top_face(_top_face_mask(cam, centre, 0.06, z, yaw), cam, z)
    assert np.hypot(face.centre_xy_m[0] - centre[0], face.centre_xy_m[1] - centre[1]) < 0.002
    assert abs(math.remainder(face.side_yaw_rad - math.radians(yaw), math.pi / 2)) < math.radians(1)
    np.testing.assert_allclose(face.size_m, (0.06, 0.06), atol=0.003)

    low = top_face(_top_face_mask(cam, centre, 0.06, z, yaw), cam, TABLE_Z)
    scale = (cam.origin[2] - TABLE_Z) / (cam.origin[2] - z)
    foot = cam.origin[:2]
    np.testing.assert_allclose(low.centre_xy_m, foot + (np.asarray(centre) - foot) * scale,
                               atol=0.002)
    assert low.size_m[1] > 0.06 * scale - 0.003


def test_a_top_face_on_a_plane_no_ray_meets_is_none():
    from skillgraph.perception.geometry import top_face

    cam = _head_camera()
    mask = _top_face_mask(cam, (0.4, 0.0), 0.06, TABLE_Z, 0.0)
    assert top_face(mask, cam, cam.origin[2] + 0.5) is None  # every ray goes down, away from it


def test_a_folded_tissue_reads_surely_flat():
    """The tissue is 18 mm thick: read at 2 cm with straight edges it is surely thin and flat
    (confident enough for top_pinch to outscore the shape-agnostic lift_up)."""
    from skillgraph.perception import classify

    cam = _head_camera()
    d = describe(_box_mask(cam, (0.45, 0.05), np.array([0.06, 0.06, 0.018]), 30), cam, TABLE_Z)
    verdict = classify(d._replace(height_m=0.02))
    assert verdict.shape == "thin_flat" and verdict.confidence >= 0.9
    ragged = classify(d._replace(height_m=0.02, straightness=0.87))
    assert ragged.shape == "thin_flat" and ragged.confidence < 0.9


def _hull_mask(cam, points):
    uv = cam.project(np.asarray(points))
    m = np.zeros((cam.height, cam.width), np.uint8)
    cv2.fillConvexPoly(m, cv2.convexHull(np.round(uv).astype(np.int32)), 1)
    return m > 0


def _ball_mask(cam, centre, r):
    """The silhouette of a ball of radius ``r`` resting on the table at ``centre``."""
    u, v = np.meshgrid(np.linspace(0, np.pi, 40), np.linspace(0, 2 * np.pi, 80))
    pts = np.stack([np.sin(u) * np.cos(v), np.sin(u) * np.sin(v), np.cos(u)], -1).reshape(-1, 3)
    return _hull_mask(cam, np.array([*centre, TABLE_Z + r]) + r * pts)


def _can_mask(cam, centre, r, h):
    """The silhouette of an upright cylinder (a can) standing on the table at ``centre``."""
    a = np.linspace(0, 2 * np.pi, 120, endpoint=False)
    ring = np.stack([centre[0] + r * np.cos(a), centre[1] + r * np.sin(a)], -1)
    return _hull_mask(cam, [[*p, z] for p in ring for z in (TABLE_Z, TABLE_Z + h)])


@pytest.mark.parametrize("centre", [(0.40, -0.10), (0.45, 0.05), (0.30, 0.20)])
def test_a_ball_stands_where_it_touches_the_table(centre):
    """A ball's shadow starts only r tan(a/2) in front of where it touches the table (a can's base
    starts r in front): read as a square base it stood ~1.5 cm too far from the camera, enough to
    read a ball 9 cm behind a can as clear of its 10 cm side clearance."""
    cam = _head_camera()
    d = describe(_ball_mask(cam, centre, 0.035), cam, TABLE_Z)
    assert d.on_table
    assert np.hypot(d.foot_xy_m[0] - centre[0], d.foot_xy_m[1] - centre[1]) < 0.005


@pytest.mark.parametrize("centre", [(0.40, -0.10), (0.45, 0.05), (0.30, 0.20)])
def test_a_round_base_is_not_read_too_far(centre):
    """A can's round front is a sliver: a coarse percentile of the shadow's depth lands behind it,
    and the rays' fan widens the shadow of its sides; both put the foot too far."""
    cam = _head_camera()
    d = describe(_can_mask(cam, centre, 0.033, 0.122), cam, TABLE_Z)
    assert d.on_table and d.height_m > 0.09  # still a tall thing, not a ball
    assert np.hypot(d.foot_xy_m[0] - centre[0], d.foot_xy_m[1] - centre[1]) < 0.004


def test_trim_goes_to_the_body_it_touches_and_is_split_between_two():
    """A can's lid joins its body; a trim strip touching two bodies is split by nearness; a trim
    region far larger than the bodies (the backdrop) joins neither."""
    from skillgraph.perception import Detection, attach_trim

    rgb = np.full((120, 200, 3), 20, np.uint8)
    silver = ColourModel(name="silver", ranges=[((0, 0, 150), (179, 40, 255))])
    a = np.zeros((120, 200), bool)
    a[40:80, 20:50] = True
    b = np.zeros_like(a)
    b[40:80, 70:90] = True
    rgb[a | b] = (200, 10, 10)
    rgb[30:40, 20:50] = 200  # a lid on top of a
    rgb[60:64, 50:70] = 200  # a strip between a and b
    rgb[80:120, 60:200] = 200  # a backdrop right under b, larger than it thrice
    bodies = [Detection("x", (20, 40, 50, 80), 1.0, a), Detection("y", (70, 40, 90, 80), 1.0, b)]
    out = attach_trim(rgb, bodies, silver)
    assert out[0].mask[30:40, 20:50].all() and not out[1].mask[30:40].any()
    assert out[0].box == (20, 30, 60, 80)  # lid and half the strip
    strip = np.zeros_like(a)
    strip[60:64, 50:70] = True
    assert (out[0].mask | out[1].mask)[strip].all()
    assert out[0].mask[60:64, 50:59].all() and out[1].mask[60:64, 61:70].all()
    assert not (out[0].mask | out[1].mask)[80:].any() and out[1].box == (60, 40, 90, 80)
