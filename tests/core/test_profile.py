"""Robot-profile validation: every error names the file, the field and what was got."""

import textwrap

import pytest

import skillgraph as sg

URDF = """<robot name="mini">
  <link name="base"/><link name="l1"/><link name="palm"/><link name="f1"/><link name="cam"/>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/>
    <limit lower="-1.5" upper="1.5" effort="10" velocity="2"/></joint>
  <joint name="j2" type="revolute"><parent link="l1"/><child link="palm"/>
    <limit lower="-1" upper="1" effort="10" velocity="2"/></joint>
  <joint name="g1" type="revolute"><parent link="palm"/><child link="f1"/>
    <limit lower="0" upper="1.2" effort="1" velocity="2"/></joint>
  <joint name="camj" type="fixed"><parent link="base"/><child link="cam"/></joint>
</robot>"""

PROFILE = """
name = "mini"
urdf = "mini.urdf"
control_rate_hz = 100
capabilities = ["gripper"]
[arms.right]
joints = ["j1", "j2"]
base_frame = "base"
ee_frame = "palm"
hand = "right"
[hands.right]
joints = ["g1"]
postures = { open = [0.0], side_grasp = [1.0] }
[cameras.head]
mount_frame = "cam"
width_px = 64
height_px = 48
fov_y_deg = 60
[limits.default]
velocity = 1.0
acceleration = 2.0
jerk = 10.0
[home]
j1 = 0.2
[workspace]
x_m = [0.3, 0.5]
y_m = [-0.2, 0.2]
table_height_m = 0.7
"""


@pytest.fixture
def write(tmp_path):
    (tmp_path / "mini.urdf").write_text(URDF)

    def _write(text: str):
        p = tmp_path / "profile.toml"
        p.write_text(textwrap.dedent(text))
        return p

    return _write


def test_good_profile_loads(write):
    p = sg.load_profile(write(PROFILE))
    assert p.arms["right"].joints == ["j1", "j2"]
    assert p.urdf.is_absolute() and p.urdf.name == "mini.urdf"
    assert p.joint_limits("j1").velocity == 1.0
    assert p.urdf_joints["g1"] == ("revolute", 0.0, 1.2)
    assert sg.load_profile(p.source.parent) == p  # a folder means its profile.toml


@pytest.mark.parametrize(
    "old, new, field, problem",
    [
        ('joints = ["j1", "j2"]', 'joints = ["j1", "elbow"]', "arms.right.joints[1]",
         "'elbow' is not a movable joint of mini.urdf"),
        ('ee_frame = "palm"', 'ee_frame = "wrist"', "arms.right.ee_frame", "'wrist' is not a link"),
        ("control_rate_hz = 100", "control_rate_hz = -5", "control_rate_hz",
         "greater than 0 (got -5)"),
        ("control_rate_hz = 100", 'control_rate_hz = "fast"', "control_rate_hz", "got 'fast'"),
        ("side_grasp = [1.0]", "side_grasp = [1.0, 2.0]", "hands.right",
         "posture 'side_grasp' has 2 values, expected 1"),
        ("side_grasp = [1.0]", "side_grasp = [3.0]", "hands.right.postures.side_grasp",
         "g1=3.0 outside [0.0, 1.2]"),
        ("j1 = 0.2", "j1 = 2.0", "home.j1", "2.0 outside the joint limits"),
        ('hand = "right"', 'hand = "claw"', "(top level)", "'claw' is not a hand"),
        ("x_m = [0.3, 0.5]", "x_m = [0.5, 0.3]", "workspace.x_m", "low < high"),
        ('urdf = "mini.urdf"', 'urdf = "gone.urdf"', "urdf", "file not found"),
        ("fov_y_deg = 60", "fov_y_deg = 60\nzoom = 2", "cameras.head.zoom", "Extra inputs"),
        ("postures = {", 'fingertip_links = ["tip"]\npostures = {', "hands.right.fingertip_links",
         "'tip' is not a link"),
        ("postures = {", 'contact_links = ["palm"]\nfingertip_links = ["f1"]\npostures = {',
         "hands.right", "fingertip_links ['f1'] are not among the hand's contact_links"),
    ],
)
def test_bad_profile_names_file_field_and_value(write, old, new, field, problem):
    path = write(PROFILE.replace(old, new))
    with pytest.raises(sg.ProfileError) as e:
        sg.load_profile(path)
    assert e.value.path == str(path)
    assert e.value.field == field
    assert problem in e.value.problem
    assert str(e.value).startswith(f"{path}: {field}: ")


def test_syntax_error_and_missing_file(write, tmp_path):
    with pytest.raises(sg.ProfileError, match=r"\(syntax\)"):
        sg.load_profile(write("name = "))
    with pytest.raises(sg.ProfileError, match="no such profile file"):
        sg.load_profile(tmp_path / "nope.toml")


def test_graph_refuses_a_skill_whose_posture_the_robot_lacks(write, fanta_state):
    robot = sg.load_profile(write(PROFILE))
    g = sg.SkillGraph()
    g.add("lift_up", {"obj": "fanta"})
    with pytest.raises(sg.GraphValidationError, match="needs hand posture 'lift_up'.*postures: open, side_grasp"):
        g.validate(fanta_state, robot=robot)
