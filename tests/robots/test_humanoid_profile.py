"""The humanoid profile and URDF: schema, geometry, symmetry, camera view and reach."""

import importlib.util
import math
import shutil
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
import skillgraph_robots

from skillgraph.errors import ProfileError
from skillgraph.kinematics import ArmIK, Obstacle, Target, check_target, placement_se3
from skillgraph.robot import load_profile

HERE = Path(skillgraph_robots.humanoid()).parent
FRAME_ONLY = {"r_grasp", "l_grasp", "r_pinch", "l_pinch"}  # markers: no collision on purpose
TABLE = Obstacle.box("table", (0.70, 1.20, 0.04), (0.55, 0.0, 0.73))


def test_profile_loads(humanoid):
    assert humanoid.name == "humanoid"
    assert humanoid.control_rate_hz == 240
    assert set(humanoid.capabilities) == {"dexterous_hand", "bimanual", "head_camera"}
    assert set(humanoid.arms) == {"left", "right"}
    for arm in humanoid.arms.values():
        assert len(arm.joints) == 6
        assert len(humanoid.hands[arm.hand].joints) == 6
    for hand in humanoid.hands.values():
        assert {"open", "side_grasp", "lift_up", "top_pinch"} <= set(hand.postures)
    cam = humanoid.cameras["head"]
    assert (cam.width_px, cam.height_px, cam.fov_y_deg) == (640, 480, 60.0)
    assert humanoid.workspace.table_height_m == 0.75


def test_malformed_copy_names_file_and_field(tmp_path):
    for f in ("profile.toml", "humanoid.urdf"):
        shutil.copy(HERE / f, tmp_path / f)
    bad = tmp_path / "profile.toml"
    bad.write_text(
        bad.read_text().replace(
            '"r_shoulder_pitch", "r_shoulder_roll"', '"r_shoulder_pitchh", "r_shoulder_roll"', 1
        )
    )
    with pytest.raises(ProfileError) as err:
        load_profile(bad)
    assert err.value.path == str(bad)
    assert err.value.field == "arms.right.joints[0]"
    assert "r_shoulder_pitchh" in str(err.value)


def test_urdf_is_generated_from_make_urdf():
    if not (HERE / "make_urdf.py").is_file():
        pytest.skip("make_urdf.py ships with the source tree only")
    spec = importlib.util.spec_from_file_location("humanoid_make_urdf", HERE / "make_urdf.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod
    try:
        spec.loader.exec_module(mod)
        assert (HERE / "humanoid.urdf").read_text() == mod.to_urdf(*mod.build()), (
            "humanoid.urdf is stale: run python robots/humanoid/make_urdf.py"
        )
    finally:
        del sys.modules[spec.name]


def test_every_link_and_joint_is_complete(humanoid):
    root = ET.parse(humanoid.urdf).getroot()
    assert root.find(".//mimic") is None and root.find(".//mesh") is None
    for link in root.iter("link"):
        name = link.get("name")
        inertial = link.find("inertial")
        mass = float(inertial.find("mass").get("value"))
        i = {k: float(v) for k, v in inertial.find("inertia").attrib.items()}
        tensor = np.array(
            [
                [i["ixx"], i["ixy"], i["ixz"]],
                [i["ixy"], i["iyy"], i["iyz"]],
                [i["ixz"], i["iyz"], i["izz"]],
            ]
        )
        eig = np.linalg.eigvalsh(tensor)
        assert mass > 0 and eig.min() > 0, name
        assert eig.sum() >= 2 * eig.max() - 1e-12, f"{name}: inertia violates triangle inequality"
        assert link.find("visual") is not None, name
        assert (link.find("collision") is None) == (name in FRAME_ONLY), name
        for geom in link.iter("geometry"):
            assert {c.tag for c in geom} <= {"box", "cylinder", "sphere"}, name
    for joint in root.iter("joint"):
        if joint.get("type") == "fixed":
            continue
        lim = joint.find("limit")
        assert lim is not None and {"lower", "upper", "effort", "velocity"} <= set(lim.attrib)
        assert float(lim.get("lower")) < float(lim.get("upper"))


def test_left_arm_mirrors_the_right(humanoid_model):
    m = humanoid_model
    rng = np.random.default_rng(0)
    mirror = np.diag([1.0, -1.0, 1.0])
    for _ in range(10):
        q = m.random_q(
            rng, m.arm_joints("right") + tuple(humanoid_model.profile.hands["right"].joints)
        )
        for name in m.joint_names:
            if name.startswith("r_"):
                q[m.index("l_" + name[2:])] = q[m.index(name)]
        for frame in ("r_grasp", "r_pinch", "r_index_distal", "r_thumb_distal", "r_forearm"):
            right = m.frame_placement(q, frame)
            left = m.frame_placement(q, "l_" + frame[2:])
            assert np.allclose(mirror @ right.translation, left.translation, atol=1e-9)
            assert np.allclose(mirror @ right.rotation @ mirror, left.rotation, atol=1e-9)


def _project(humanoid, model, q, points):
    cam = humanoid.cameras["head"]
    pose = model.frame_placement(q, cam.mount_frame) * placement_se3(cam.offset)
    p = (pose.inverse().rotation @ np.asarray(points).T).T + pose.inverse().translation
    fx = fy = cam.fy
    uv = np.stack(
        [fx * p[:, 0] / p[:, 2] + cam.width_px / 2, fy * p[:, 1] / p[:, 2] + cam.height_px / 2],
        axis=1,
    )
    return uv, p[:, 2]


def test_head_camera_sees_the_workspace_and_not_the_arms_at_home(humanoid, humanoid_model):
    ws = humanoid.workspace
    corners = [(x, y, ws.table_height_m + h) for x in ws.x_m for y in ws.y_m for h in (0, 0.13)]
    uv, depth = _project(humanoid, humanoid_model, humanoid_model.home_q(), corners)
    assert np.all(depth > 0)
    assert np.all((uv[:, 0] > 20) & (uv[:, 0] < 620) & (uv[:, 1] > 20) & (uv[:, 1] < 460)), uv
    # optical frame: +x right (world -y on the image right), +y down
    left_px = _project(humanoid, humanoid_model, humanoid_model.home_q(), [(0.4, 0.2, 0.75)])[0]
    right_px = _project(humanoid, humanoid_model, humanoid_model.home_q(), [(0.4, -0.2, 0.75)])[0]
    assert left_px[0, 0] < right_px[0, 0]
    q = humanoid_model.home_q()
    arm_links = [
        n for n in humanoid_model.frame_names if n.startswith(("r_", "l_")) and "joint" not in n
    ]
    pts = [humanoid_model.frame_position(q, n) for n in arm_links]
    uv, depth = _project(humanoid, humanoid_model, q, pts)
    inside = (depth > 0) & (uv[:, 0] > 0) & (uv[:, 0] < 640) & (uv[:, 1] > 0) & (uv[:, 1] < 480)
    assert not inside.any(), [n for n, i in zip(arm_links, inside, strict=True) if i]


# Grasp centres over each arm's half of the workspace.
GRID = {
    "right": [(x, y) for x in (0.30, 0.42, 0.55) for y in (-0.30, -0.10, 0.0)],
    "left": [(x, y) for x in (0.30, 0.42, 0.55) for y in (0.30, 0.10, 0.0)],
}


@pytest.mark.parametrize("arm", ["right", "left"])
def test_side_and_top_grasps_reach_the_workspace(humanoid_model, arm):
    """Collision-free side grasps (thumb up) and top-down grasps over the arm's half."""
    ik = ArmIK(humanoid_model, arm)
    thumb_up = [0, 0, -1.0] if arm == "right" else [0, 0, 1.0]
    for x, y in GRID[arm]:
        can = Obstacle.cylinder("can", 0.033, 0.122, (x, y, 0.811))
        seed = humanoid_model.hand_q(arm, "side_open")
        side = check_target(
            ik,
            Target.axis_aligned([x, y, 0.811], [0, 1, 0], thumb_up),
            seed,
            [TABLE, can],
            touch_ok=["can"],
        )
        assert side.feasibility.ok, f"side grasp at {(x, y)}: {side.feasibility.violations}"
        flat = Obstacle.box("flat", (0.066, 0.09, 0.03), (x, y, 0.765))
        top = check_target(
            ik,
            Target.axis_aligned([x, y, 0.765], [0, 0, 1], [0, 0, -1]),
            humanoid_model.hand_q(arm, "open"),
            [TABLE, flat],
            touch_ok=["flat"],
        )
        assert top.feasibility.ok, f"top grasp at {(x, y)}: {top.feasibility.violations}"


def test_handover_point_is_reachable(humanoid, humanoid_model):
    x, y = humanoid.workspace.handover_xy_m
    ik = ArmIK(humanoid_model, "right")
    check = check_target(
        ik,
        Target.axis_aligned([x, y, 0.95], [0, 1, 0], [0, 0, -1]),
        humanoid_model.hand_q("right", "side_grasp"),
        [TABLE],
    )
    assert check.feasibility.ok, check.feasibility.violations


def test_grasp_frame_axes(humanoid_model):
    """r_grasp: +z out of the palm, +x toward the fingertips, 36 mm in front of the palm face."""
    m = humanoid_model
    q = m.home_q()
    palm, grasp = m.frame_placement(q, "r_palm"), m.frame_placement(q, "r_grasp")
    local = palm.actInv(grasp)
    assert np.allclose(local.rotation, np.eye(3))
    tip = palm.actInv(m.frame_position(q, "r_middle_distal"))
    assert tip[0] > 0.1  # fingers along +x
    assert math.isclose(local.translation[2], 0.048, abs_tol=1e-9)
