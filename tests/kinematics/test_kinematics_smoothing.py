"""ruckig smoothing: limits respected, waypoints hit, control-rate grid, result codes checked."""

import numpy as np
import pytest
import ruckig

from skillgraph.kinematics import SmoothingError, smooth
from skillgraph.kinematics import smoothing as smoothing_module


@pytest.fixture(scope="module")
def arm_path(model):
    joints = list(model.arm_joints("right")) + ["r_index"]
    idx = model.indices(joints)
    rng = np.random.default_rng(5)
    waypoints = [model.home_q()[idx]] + [model.random_q(rng, joints)[idx] for _ in range(3)]
    return joints, np.array(waypoints)


def test_limits_and_waypoints(profile, arm_path):
    joints, wps = arm_path
    tr = smooth(profile, joints, wps)
    rate = profile.control_rate_hz
    vmax = np.array([profile.joint_limits(j).velocity for j in joints])
    amax = np.array([profile.joint_limits(j).acceleration for j in joints])
    jmax = np.array([profile.joint_limits(j).jerk for j in joints])

    assert tr.joint_names == tuple(joints)
    assert np.allclose(np.diff(tr.times), 1.0 / rate)
    assert tr.duration == pytest.approx(tr.times[-1])
    assert np.all(np.abs(tr.velocities) <= vmax * (1 + 1e-6))
    assert np.all(np.abs(tr.accelerations) <= amax * (1 + 1e-6))
    jerk = np.diff(tr.accelerations, axis=0) * rate  # finite difference: within sampling slack
    assert np.all(np.abs(jerk) <= jmax * 1.05)
    # every waypoint is a sample, reached at rest
    for t, wp in zip(tr.waypoint_times, wps, strict=True):
        k = int(round(t * rate))
        assert tr.times[k] == pytest.approx(t)
        assert np.allclose(tr.positions[k], wp, atol=1e-9)
        assert np.allclose(tr.velocities[k], 0.0, atol=1e-9)


def test_segments_follow_straight_lines(profile, arm_path):
    """Phase synchronization: the path is the straight joint-space segment check_path checked."""
    joints, wps = arm_path
    tr = smooth(profile, joints, wps[:2])
    d = wps[1] - wps[0]
    s = (tr.positions - wps[0]) @ d / (d @ d)
    assert np.allclose(tr.positions, wps[0] + np.outer(s, d), atol=1e-6)
    assert np.all(np.diff(s) >= -1e-9)


def test_scale_slows_down(profile, arm_path):
    joints, wps = arm_path
    fast, slow = smooth(profile, joints, wps), smooth(profile, joints, wps, scale=0.5)
    assert slow.duration == pytest.approx(2 * fast.duration, rel=0.02)


def test_repeated_and_single_waypoints(profile, arm_path):
    joints, wps = arm_path
    tr = smooth(profile, joints, [wps[0], wps[0], wps[1]])
    assert tr.waypoint_times[0] == tr.waypoint_times[1] == 0.0
    one = smooth(profile, joints, [wps[0]])
    assert one.duration == 0.0 and one.positions.shape == (1, len(joints))


def test_bad_input_raises(profile, arm_path):
    joints, wps = arm_path
    with pytest.raises(ValueError):
        smooth(profile, joints, wps[:, :3])
    with pytest.raises(ValueError):
        smooth(profile, joints, [wps[0], wps[1] * np.nan])
    with pytest.raises(ValueError):
        smooth(profile, joints, wps, scale=0.0)


def test_ruckig_error_codes_raise(profile, arm_path, monkeypatch):
    joints, wps = arm_path

    class Failing:
        def __init__(self, *args):
            pass

        def calculate(self, inp, traj):
            return ruckig.Result.ErrorExecutionTimeCalculation

    monkeypatch.setattr(smoothing_module.ruckig, "Ruckig", Failing)
    with pytest.raises(SmoothingError, match="segment 0.*ErrorExecutionTimeCalculation"):
        smooth(profile, joints, wps)
