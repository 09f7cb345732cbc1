"""Contract over every registered robot profile.

It loads, Pinocchio and PyBullet agree on it, home is inside the limits and free of self-
collision, its frames exist, the camera sees the table.
"""

import importlib.util
import sys
from pathlib import Path

import pytest

from skillgraph import registry
from skillgraph.profiles.check import check_profile
from skillgraph.profiles.reach import grasp_skills
from skillgraph.robot import load_profile

pytestmark = pytest.mark.sim

ROBOTS = registry.robots.names()
GRASP_POSTURES = {"open", "side_grasp", "lift_up", "top_pinch"}


def test_the_three_embodiments_are_registered():
    assert {"humanoid", "desktop", "aloha"} <= set(ROBOTS)


@pytest.mark.parametrize("name", ROBOTS)
def test_profile_passes_every_check_but_reach(name):
    profile = registry.load_robot(name)
    report = check_profile(profile, samples=20, reach=False)
    assert report.ok, [r for r in report.results if not r.ok]
    fk = next(r for r in report.results if r.name == "fk")
    assert "tolerance 1e-06 m" in fk.detail


@pytest.mark.parametrize("name", ROBOTS)
def test_hands_map_the_grasp_skills_postures(name):
    profile = registry.load_robot(name)
    for arm in profile.arms.values():
        assert GRASP_POSTURES <= set(profile.hands[arm.hand].postures)
    assert {s.name for s in grasp_skills(profile)} >= {"side_grasp", "lift_up", "top_pinch"}


@pytest.mark.parametrize("name", ["desktop", "aloha"])
def test_gripper_postures_are_jaw_widths(name):
    profile = registry.load_robot(name)
    for hand in profile.hands.values():
        g = hand.gripper
        assert g is not None and len(hand.joints) == 2
        assert hand.postures["open"] == g.open
        assert hand.postures["side_grasp"] == g.closed
        assert g.width(hand.postures["pinch_open"]) == pytest.approx(g.widths_m["pinch_open"])
        assert g.widths_m["side_open"] > 0.066  # a 66 mm can fits between the open jaws


def test_aloha_has_a_scene_camera_and_two_wrist_cameras():
    p = registry.load_robot("aloha")
    assert p.scene_camera == "high" and next(iter(p.cameras)) == "high"
    assert {c.role for n, c in p.cameras.items() if n != "high"} == {"wrist"}


@pytest.mark.parametrize("name", ["desktop", "aloha"])
def test_urdf_is_generated_from_make_urdf(name):
    here = Path(registry.robots.get(name)).parent
    if not (here / "make_urdf.py").is_file():
        pytest.skip("make_urdf.py ships with the source tree only")
    spec = importlib.util.spec_from_file_location(f"{name}_make_urdf", here / "make_urdf.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod
    try:
        spec.loader.exec_module(mod)
        assert (here / f"{name}.urdf").read_text() == mod.urdf_text(), (
            f"{name}.urdf is stale: run python robots/{name}/make_urdf.py"
        )
    finally:
        del sys.modules[spec.name]


def test_coarse_reach_map_of_the_desktop(tmp_path):
    profile = load_profile(registry.robots.get("desktop"))
    report = check_profile(profile, samples=5, step_m=0.14, png=tmp_path / "reach.png")
    assert report.ok, [r for r in report.results if not r.ok]
    assert report.reach.share("side_grasp") > 0.9
    assert (tmp_path / "reach.png").stat().st_size > 10_000


@pytest.mark.slow
@pytest.mark.parametrize("name", ROBOTS)
def test_full_check_with_the_reach_map(name, tmp_path):
    report = check_profile(registry.load_robot(name), png=tmp_path / "reach.png")
    assert report.ok, [r for r in report.results if not r.ok]
