import colorsys

import numpy as np
import pytest

from skillgraph.errors import UnknownNameError
from skillgraph.sim import CATALOG, Pose, SimClient, make_object
from skillgraph.sim.containers import Container
from skillgraph.sim.objects import Can, SquashedCan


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


def test_squashed_can_is_flat_and_irregular():
    coke = CATALOG["squashed_coke"]
    assert isinstance(coke, SquashedCan)
    lo, hi = coke.bounds_m
    assert 0.030 <= hi[2] - lo[2] <= 0.040
    mesh, points = coke._geometry
    # Irregular: the wall is far from a smooth elliptic cylinder (dents and creases).
    r = np.hypot(points[:, 1], points[:, 2] * 2.5)
    assert r.std() / r.mean() > 0.05
    assert np.isfinite(mesh.normals).all()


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
