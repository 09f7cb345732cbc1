"""Outline and opening descriptors on synthetic masks (no simulator)."""

import cv2
import numpy as np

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
