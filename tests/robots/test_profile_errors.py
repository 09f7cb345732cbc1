"""Malformed robot profiles fail with the file, the field and the value; gripper schema."""

import shutil
import subprocess
import sys

import pytest

from skillgraph import registry
from skillgraph.errors import ProfileError
from skillgraph.robot import load_profile


@pytest.fixture
def desktop_copy(tmp_path):
    here = registry.robots.get("desktop").parent
    for f in ("profile.toml", "desktop.urdf"):
        shutil.copy(here / f, tmp_path / f)
    return tmp_path / "profile.toml"


@pytest.mark.parametrize(
    "old,new,field,value",
    [
        ('"r_waist", "r_shoulder"', '"r_waistt", "r_shoulder"', "arms.right.joints[0]", "r_waistt"),
        ("r_shoulder = -1.1", "r_shoulder = -2.5", "home.r_shoulder", "-2.5"),
        ("max_width_m = 0.09\n", "max_width_m = 0.07\n", "hands.right.gripper", "0.09"),
        (
            "open = [0.045, 0.045]",
            "open = [0.06, 0.045]",
            "hands.right.gripper.widths_m.open",
            "r_left_finger=0.06",
        ),
        ("closed = [0.0, 0.0]", "closed = [0.0]", "hands.right.gripper", "closed has 1 values"),
        ('ee_frame = "r_grasp"', 'ee_frame = "r_grip"', "arms.right.ee_frame", "r_grip"),
        (
            'mount_frame = "overhead_camera"',
            'mount_frame = "overhead_cam"',
            "cameras.overhead.mount_frame",
            "overhead_cam",
        ),
        (
            "axis_world = [0.0, 0.0, -1.0]",
            "axis_world = [0.0, 0.0, 0.0]",
            "arms.right.grasps.side_grasp.axis_world",
            "non-zero",
        ),
    ],
)
def test_bad_field_names_file_field_and_value(desktop_copy, old, new, field, value):
    text = desktop_copy.read_text()
    assert old in text
    desktop_copy.write_text(text.replace(old, new, 1))
    with pytest.raises(ProfileError) as err:
        load_profile(desktop_copy)
    assert err.value.path == str(desktop_copy)
    assert err.value.field.startswith(field), err.value
    assert value in str(err.value)


def test_missing_profile_is_one_line_with_exit_code_4(tmp_path):
    missing = tmp_path / "nope" / "profile.toml"
    r = subprocess.run(
        [sys.executable, "-m", "skillgraph.cli", "robots", "check", str(missing)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode == 4
    assert r.stderr.strip().count("\n") == 0 and str(missing) in r.stderr
    assert "Traceback" not in r.stderr


def test_malformed_toml_names_the_file(desktop_copy):
    desktop_copy.write_text(desktop_copy.read_text().replace("[workspace]", "[workspace", 1))
    with pytest.raises(ProfileError) as err:
        load_profile(desktop_copy)
    assert err.value.field == "(syntax)" and err.value.path == str(desktop_copy)


def test_postures_and_widths_must_not_both_name_a_posture(desktop_copy):
    text = desktop_copy.read_text().replace(
        'contact_links = ["r_gripper_link"',
        'postures = { open = [0.01, 0.01] }\ncontact_links = ["r_gripper_link"',
        1,
    )
    desktop_copy.write_text(text)
    with pytest.raises(ProfileError) as err:
        load_profile(desktop_copy)
    assert err.value.field == "hands.right" and "'open'" in str(err.value)


@pytest.mark.sim
def test_failed_check_exits_4_and_names_the_check(desktop_copy):
    # a home posture that drives the right gripper into the pedestal
    text = desktop_copy.read_text().replace(
        "r_shoulder = -1.1\nr_elbow = 0.85\nr_wrist_pitch = 1.8",
        "r_shoulder = -1.2\nr_elbow = 1.9\nr_wrist_pitch = 0.9",
    )
    desktop_copy.write_text(text)
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "skillgraph.cli",
            "robots",
            "check",
            str(desktop_copy),
            "--no-reach",
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode == 4, r.stdout + r.stderr
    assert "FAIL" in r.stdout and "self-collision" in r.stderr
