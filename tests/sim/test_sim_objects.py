import colorsys

import numpy as np
import pytest

from skillgraph.errors import UnknownNameError
from skillgraph.sim import CATALOG, Pose, SimClient, make_object
from skillgraph.sim.containers import Container
from skillgraph.sim.objects import RED, Can, SquashedCan


def test_catalog_has_what_the_scenes_need():
    needed = {
        "fanta",
        "sprite",
        "squashed_coke",
        "tissue",
        "hand",
        "cup",
        "bottle",
        "water",
        "box",
        "mug",
        "ball",
        "obstacle",
    }
    assert needed <= set(CATALOG)
    assert CATALOG["fanta"].kind == CATALOG["sprite"].kind == "can"
    assert CATALOG["squashed_coke"].kind == "squashed_can"


def test_fanta_dimensions():
    fanta = CATALOG["fanta"]
    assert isinstance(fanta, Can)
    assert fanta.size_m == pytest.approx((0.066, 0.066, 0.122))
    assert 0.15 <= fanta.mass_kg <= 0.4


def test_squashed_can_is_an_upright_crushed_puck():
    coke = CATALOG["squashed_coke"]
    assert isinstance(coke, SquashedCan)
    assert coke.mass_kg == pytest.approx(0.03)
    lo, hi = coke.bounds_m
    width, length, height = np.subtract(hi, lo)
    assert 0.038 <= height <= 0.045  # stomped flat from the top, standing upright
    assert 0.070 <= min(width, length) and max(width, length) <= 0.078
    assert min(width, length) / max(width, length) > 0.85  # roughly round in plan
    mesh, points = coke._geometry
    np.testing.assert_allclose(points.min(0), lo, atol=1e-9)  # centred on its bounding box
    np.testing.assert_allclose(points.max(0), hi, atol=1e-9)
    assert np.isfinite(mesh.normals).all()
    # Irregular outline from above: the farthest point in each direction varies by several mm.
    angle, radius = np.arctan2(points[:, 1], points[:, 0]), np.hypot(points[:, 0], points[:, 1])
    sector = ((angle + np.pi) / (2 * np.pi) * 24).astype(int) % 24
    outline = np.array([radius[sector == k].max() for k in range(24)])
    assert np.ptp(outline) > 0.003
    # Irregular from the side: the wall is folded (its radius swings up and down the height) and
    # the top is not level.
    wall = (points[:, 2] > lo[2] + 0.008) & (points[:, 2] < hi[2] - 0.008)
    assert np.ptp(radius[wall]) > 0.008
    near_top = points[points[:, 2] > hi[2] - 0.008]
    assert np.ptp(near_top[:, 2]) > 0.002
    # Red folds bulging past the rims, a silver lid and bottom (palette: body, metal, mouth).
    tri = mesh.vertices[mesh.indices]
    area = np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    centre = tri.mean(axis=1)
    colour = np.rint((1.0 - mesh.uvs[mesh.indices[:, 0], 1]) * 3 - 0.5).astype(int)  # palette row
    folds = np.hypot(centre[:, 0], centre[:, 1]) > coke.radius_m
    ends = np.hypot(centre[:, 0], centre[:, 1]) < 0.8 * coke.radius_m
    assert area[folds & (colour == 0)].sum() > 0.85 * area[folds].sum()
    assert area[ends & (colour == 1)].sum() > 0.85 * area[ends].sum()


def test_squashed_can_shape_is_seeded():
    a, b = SquashedCan(name="a", colour=RED), SquashedCan(name="b", colour=RED)
    np.testing.assert_array_equal(a._geometry[1], b._geometry[1])
    other = SquashedCan(name="c", colour=RED, seed=1)
    assert other._geometry[1].shape != a._geometry[1].shape or not np.allclose(
        other._geometry[1], a._geometry[1]
    )
    for seed in range(8):  # every seed keeps the size
        lo, hi = SquashedCan(name="s", colour=RED, seed=seed).bounds_m
        x, y, z = np.subtract(hi, lo)
        assert 0.070 <= min(x, y) and max(x, y) <= 0.078 and 0.038 <= z <= 0.045, seed


def test_tissue_is_a_small_folded_square():
    tissue = CATALOG["tissue"]
    assert tissue.kind == "tissue"
    w, d, h = tissue.size_m
    assert w == pytest.approx(d)  # a square
    # flat enough to read as thin_flat (under 3 cm), thick enough for round fingertips to pinch
    assert 0.015 <= h < 0.03 and h < w / 3
    assert tissue.rolling_friction > 0  # soft paper: contact patches resist the pinch's seesaw
    assert tissue.mass_kg == pytest.approx(0.01) and tissue.friction == pytest.approx(1.0)


def test_colours_are_distinguishable():
    def hue(name: str) -> float:
        return colorsys.rgb_to_hsv(*CATALOG[name].colour[:3])[0] * 360

    saturated = ["fanta", "sprite", "squashed_coke", "cup", "box", "mug", "ball", "obstacle"]
    hues = sorted(hue(n) for n in saturated)
    gaps = np.diff(hues + [hues[0] + 360])
    assert gaps.min() >= 25, dict(zip(saturated, [round(hue(n)) for n in saturated], strict=True))
    assert colorsys.rgb_to_hsv(*CATALOG["tissue"].colour[:3])[1] < 0.1  # white


def test_make_object_renames_and_changes():
    red = make_object("box", name="red_box", colour=(0.8, 0.1, 0.1, 1.0))
    assert red.name == "red_box" and red.colour[0] == 0.8
    assert CATALOG["box"].name == "box"  # the catalog entry is untouched


def test_unknown_object_lists_the_catalog():
    with pytest.raises(UnknownNameError, match="fanta"):
        make_object("fantaa")


def test_constructors_validate():
    with pytest.raises(ValueError, match="mass_kg"):
        Can(name="x", colour=(1, 0, 0, 1), mass_kg=-1)
    with pytest.raises(ValueError, match="colour"):
        Can(name="x", colour=(2, 0, 0, 1))


def test_container_cavities():
    cup, bottle = CATALOG["cup"], CATALOG["bottle"]
    assert isinstance(cup, Container) and isinstance(bottle, Container)
    cav = bottle.cavity_m
    assert cav.radius_m == pytest.approx(0.034 - 0.0025)
    assert cav.top_z_m < bottle.size_m[2] / 2  # below the shoulder


@pytest.mark.sim
def test_every_object_spawns_and_rests():
    with SimClient() as sim:
        bodies = {}
        for i, (name, obj) in enumerate(CATALOG.items()):
            lo, _ = obj.bounds_m
            pose = Pose((0.5 * (i % 4), 0.5 * (i // 4), -lo[2] + 0.3))
            bodies[name] = obj.spawn(sim, pose)
        start = {n: sim.getBasePositionAndOrientation(b)[0] for n, b in bodies.items()}
        sim.run(0.2)  # no floor: movable objects fall, the hand is fixed in the air
        for name, body in bodies.items():
            z = sim.getBasePositionAndOrientation(body)[0][2]
            if CATALOG[name].fixed:
                assert z == pytest.approx(start[name][2])
            else:
                assert z < start[name][2] - 0.05, name
