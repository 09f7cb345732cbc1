"""placo IK: random reachable targets are reached to < 2 mm and < 1 deg, one arm only."""

import math

import numpy as np
import pinocchio as pin
import pytest

from skillgraph.kinematics import ArmIK, Target


def _reachable_targets(model, arm, n, seed):
    """Targets made by FK of random arm configurations (other joints at home)."""
    rng = np.random.default_rng(seed)
    frame = model.profile.arms[arm].ee_frame
    out = []
    for _ in range(n):
        q = model.random_q(rng, model.arm_joints(arm))
        out.append(model.frame_pose(q, frame))
    return out


@pytest.mark.parametrize("arm", ["right", "left"])
def test_random_reachable_poses(model, request, arm):
    ik = request.getfixturevalue(f"{arm}_ik")
    pos_err, rot_err = [], []
    for pose in _reachable_targets(model, arm, 25, seed=7):
        r = ik.solve(Target.pose(pose))
        assert r.converged, f"not converged: {r.position_error_m:.4f} m"
        # the errors are re-measured with the Pinocchio model, not taken from the solver
        reached = model.frame_placement(r.q, ik.ee_frame)
        pos_err.append(np.linalg.norm(reached.translation - pose[:3, 3]))
        rot_err.append(np.linalg.norm(pin.log3(pose[:3, :3].T @ reached.rotation)))
    assert max(pos_err) < 2e-3
    assert max(rot_err) < math.radians(1.0)


def test_only_the_arm_moves(model, right_ik):
    seed = model.hand_q("left", "side_grasp", model.hand_q("right", "side_open"))
    pose = _reachable_targets(model, "right", 1, seed=11)[0]
    r = right_ik.solve(Target.pose(pose), seed)
    arm = model.indices(model.arm_joints("right"))
    others = np.setdiff1d(np.arange(model.nq), arm)
    assert r.converged
    assert np.array_equal(r.q[others], seed[others])
    assert np.all(r.q >= model.lower - 1e-9) and np.all(r.q <= model.upper + 1e-9)


def test_axis_aligned_side_grasp_target(model, right_ik):
    """A side grasp only fixes the can axis (grasp +y down for the right hand: thumb up)."""
    target = Target.axis_aligned([0.42, -0.12, 0.81], [0, 1, 0], [0, 0, -1])
    r = right_ik.solve(target)
    assert r.converged
    pose = model.frame_placement(r.q, "r_grasp")
    assert np.linalg.norm(pose.translation - target.position) < 2e-3
    assert pose.rotation[:, 1] @ np.array([0, 0, -1.0]) > math.cos(math.radians(1.0))
    assert abs(pose.rotation[2, 2]) < 0.02  # approach axis horizontal


@pytest.mark.parametrize("pose_seed", [3, 5, 8])
def test_a_point_held_off_the_frame_goes_to_the_target_whatever_the_free_turn(model, right_ik,
                                                                             pose_seed):
    """A palm-down hand holding an object 5 cm toward its wrist: an axis-aligned target leaves
    the turn about the vertical to the solver, and the object's centre (``point_local``), not
    the frame's origin, must land on the target: re-measured with Pinocchio at the solution."""
    point = np.array([-0.05, 0.01, 0.03])
    goal = _reachable_targets(model, "right", 1, seed=pose_seed)[0]
    where = goal[:3, 3] + goal[:3, :3] @ point
    target = Target.axis_aligned(where, [0, 0, 1], goal[:3, 2], point_local=point)
    r = right_ik.solve(target)
    assert r.converged
    pose = model.frame_placement(r.q, "r_grasp")
    assert np.linalg.norm(pose.translation + pose.rotation @ point - where) < 2e-3
    assert pose.rotation[:, 2] @ goal[:3, 2] > math.cos(math.radians(1.0))
    # the full-pose form puts the point there too, with the rotation fixed
    full = right_ik.solve(Target(where, rotation=goal[:3, :3], point_local=point))
    assert full.converged
    reached = model.frame_placement(full.q, "r_grasp")
    assert np.linalg.norm(reached.translation - goal[:3, 3]) < 2e-3


def test_position_only_target(model, left_ik):
    r = left_ik.solve(Target.position_only([0.40, 0.15, 0.90]))
    assert r.converged and r.orientation_error_rad == 0.0
    assert np.linalg.norm(model.frame_position(r.q, "l_grasp") - [0.40, 0.15, 0.90]) < 2e-3


def test_far_target_does_not_converge(right_ik):
    r = right_ik.solve(Target.position_only([1.5, -0.2, 0.8]))
    assert not r.converged
    assert r.position_error_m > 0.5


def test_frame_must_be_moved_by_the_arm(model):
    assert ArmIK(model, "right", frame="r_pinch").ee_frame == "r_pinch"
    with pytest.raises(ValueError, match="not moved by the arm"):
        ArmIK(model, "right", frame="l_pinch")
