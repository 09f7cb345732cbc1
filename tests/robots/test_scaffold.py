# ruff: noqa: E501  (the URDF literal)
"""`robots new`: a profile scaffolded from a URDF loads; an existing file is never overwritten."""

import subprocess
import sys
from pathlib import Path

import pytest

from skillgraph.profiles.packages import search_dirs
from skillgraph.profiles.scaffold import ScaffoldError, ee_candidates, read_urdf, scaffold
from skillgraph.robot import load_profile

LINK = '<link name="{0}"><collision><geometry><box size="0.04 0.04 0.04"/></geometry></collision></link>'
TINY = (
    "<robot name='tiny'>"
    + "".join(LINK.format(n) for n in ("base", "l1", "l2", "hand", "f1", "f2"))
    + "<link name='tool0'/><link name='camera_link'/>"
    "<joint name='j1' type='revolute'><parent link='base'/><child link='l1'/><origin xyz='0 0 0.2'/>"
    "<axis xyz='0 0 1'/><limit lower='-3' upper='3' effort='10' velocity='2'/></joint>"
    "<joint name='j2' type='revolute'><parent link='l1'/><child link='l2'/><origin xyz='0 0 0.3'/>"
    "<axis xyz='0 1 0'/><limit lower='-2' upper='2' effort='10' velocity='2'/></joint>"
    "<joint name='j3' type='revolute'><parent link='l2'/><child link='hand'/><origin xyz='0.3 0 0'/>"
    "<axis xyz='0 1 0'/><limit lower='-2' upper='2' effort='10' velocity='2'/></joint>"
    "<joint name='tool' type='fixed'><parent link='hand'/><child link='tool0'/><origin xyz='0.1 0 0'/></joint>"
    "<joint name='fa' type='prismatic'><parent link='hand'/><child link='f1'/><origin xyz='0.06 0.03 0'/>"
    "<axis xyz='0 1 0'/><limit lower='0' upper='0.03' effort='10' velocity='0.1'/></joint>"
    "<joint name='fb' type='prismatic'><parent link='hand'/><child link='f2'/><origin xyz='0.06 -0.03 0'/>"
    "<axis xyz='0 -1 0'/><limit lower='0' upper='0.03' effort='10' velocity='0.1'/></joint>"
    "<joint name='cam' type='fixed'><parent link='base'/><child link='camera_link'/><origin xyz='0 0 1'/></joint>"
    "</robot>"
)


@pytest.fixture
def tiny(tmp_path):
    p = tmp_path / "urdf" / "tiny.urdf"
    p.parent.mkdir()
    p.write_text(TINY)
    return p


def test_candidates_prefer_tool_frames(tiny):
    tree = read_urdf(tiny)
    assert ee_candidates(tree)[0] == "tool0"
    assert [j.name for j in tree.chain("tool0")] == ["j1", "j2", "j3"]


def test_scaffold_loads_and_fills_in_the_urdf(tiny, tmp_path):
    path = scaffold("tiny", tiny, tmp_path / "out")
    text = path.read_text()
    assert "TODO" in text and 'urdf = "../urdf/tiny.urdf"' in text
    p = load_profile(path)
    assert p.arms["right"].joints == ["j1", "j2", "j3"] and p.arms["right"].ee_frame == "tool0"
    hand = p.hands["right"]
    assert hand.joints == ["fa", "fb"] and hand.gripper.max_width_m == pytest.approx(0.06)
    assert p.cameras["scene"].mount_frame == "camera_link"
    assert {"open", "side_grasp", "lift_up", "top_pinch"} <= set(hand.postures)


def test_never_overwrites(tiny, tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "profile.toml").write_text("# mine\n")
    with pytest.raises(ScaffoldError, match="already exists"):
        scaffold("tiny", tiny, out)
    assert (out / "profile.toml").read_text() == "# mine\n"
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "skillgraph.cli",
            "robots",
            "new",
            "tiny",
            "--urdf",
            str(tiny),
            "--out",
            str(out),
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode == 4 and "already exists" in r.stderr and "Traceback" not in r.stderr


def _example_robot_data_urdf(rel: str) -> Path:
    for d in search_dirs():
        p = d / "example-robot-data" / "robots" / rel
        if p.is_file():
            return p
    pytest.skip("example-robot-data is not installed (pip install example-robot-data)")


@pytest.mark.sim
def test_scaffold_of_the_example_robot_data_panda_loads(tmp_path):
    urdf = _example_robot_data_urdf("panda_description/urdf/panda.urdf")
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "skillgraph.cli",
            "robots",
            "new",
            "panda",
            "--urdf",
            str(urdf),
            "--out",
            str(tmp_path / "panda"),
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode == 0, r.stderr
    p = load_profile(tmp_path / "panda" / "profile.toml")
    assert p.arms["right"].ee_frame == "panda_hand_tcp"
    assert p.hands["right"].joints == ["panda_finger_joint1", "panda_finger_joint2"]
    assert p.urdf_original == urdf.resolve() and "package://" not in p.urdf.read_text()
    # the Panda's jaws move along its tcp frame's y: the side grasp holds x vertical
    assert p.arms["right"].grasp("side_grasp", "side").axis_local == (1.0, 0.0, 0.0)
