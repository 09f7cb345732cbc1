"""The demonstrator's equivalent wrist solutions are folded into one form before training."""

import math
from pathlib import Path

import numpy as np
import pytest

from skillgraph.demos.loading import Demos
from skillgraph.demos.wrist import canonical_demos, canonical_wrist, wrist_symmetries
from skillgraph.kinematics.model import RobotModel
from skillgraph.policy.data import DemoDataset
from skillgraph.registry import load_robot

HALF_TURN = np.diag([-1.0, -1.0, 1.0])


@pytest.mark.parametrize("robot, want", [("desktop", (True, True)), ("aloha", (True, True)),
                                         ("humanoid", (False, False))])
def test_symmetries_are_found_on_the_kinematic_model(robot, want):
    profile = load_robot(robot)
    assert all(wrist_symmetries(profile, arm) == want for arm in profile.arms)


@pytest.mark.parametrize("robot", ["desktop", "aloha"])
def test_the_canonical_form_holds_the_same_grasp_with_the_pitch_non_negative(robot):
    profile = load_robot(robot)
    model = RobotModel(profile)
    rng = np.random.default_rng(3)
    for arm, spec in profile.arms.items():
        idx = [model.index(j) for j in spec.joints[-3:]]
        limits = [model.limits(j) for j in spec.joints[-3:]]
        for _ in range(20):
            q = model.random_q(rng)
            new = canonical_wrist(q[idx], limits, True, True)
            assert all(lo - 1e-9 <= v <= hi + 1e-9 for v, (lo, hi) in zip(new, limits))
            q2 = q.copy()
            q2[idx] = new
            t, t2 = model.frame_pose(q, spec.ee_frame), model.frame_pose(q2, spec.ee_frame)
            assert np.abs(t2[:3, 3] - t[:3, 3]).max() < 1e-4
            same = np.abs(t2[:3, :3] - t[:3, :3]).max() < 1e-4
            turned = np.abs(t2[:3, :3] - t[:3, :3] @ HALF_TURN).max() < 1e-4
            assert same or turned
            # the pitch is non-negative unless the flipped forearm roll is out of its limits
            assert new[1] >= 0 or not _reachable(new[0] + math.pi, limits[0])
            # the last roll is within a quarter turn of 0 unless its half-turn is out of limits
            assert abs(new[2]) <= math.pi / 2 + 1e-9 or not _reachable(new[2] + math.pi,
                                                                         limits[2])


def _reachable(v, lim):
    """Some whole-turn shift of ``v`` is within ``lim``."""
    return any(lim[0] <= v + 2 * math.pi * k <= lim[1] for k in range(-2, 3))


def _demos(profile, rows, arm="right"):
    names = [j for a in profile.arms.values() for j in a.joints]
    own = list(profile.arms[arm].joints)
    targets = np.zeros((len(rows), len(names)))
    mask = np.zeros_like(targets, bool)
    for i, r in enumerate(rows):
        targets[i, [names.index(j) for j in own]] = r
        mask[i, [names.index(j) for j in own]] = True
    ds = DemoDataset(frames=np.zeros((len(rows), 8, 8, 3), np.uint8), targets=targets,
                     mask=mask)
    return Demos(ds, names, list(range(len(rows))), [], None, Path("."))


def test_equivalent_demonstrations_get_one_target():
    # a desktop side grasp as the expert's IK found it twice (wrist flipped, jaws turned)
    profile = load_robot("desktop")
    a = [0.14, 0.6, 0.78, -1.48, 1.59, 2.95]
    b = [0.14, 0.6, 0.78, -1.48 + math.pi, -1.59, 2.95 + math.pi - 2 * math.pi]
    c = [0.14, 0.6, 0.78, -1.48, 1.59, 2.95 - math.pi]
    d, changed = canonical_demos(_demos(profile, [a, b, c]), profile)
    cols = [d.joint_names.index(j) for j in profile.arms["right"].joints]
    got = d.dataset.targets[:, cols]
    assert np.allclose(got, got[0]) and np.allclose(got[0], c)
    assert changed == {"right": 2}
    # the idle (masked-out) arm's values are left as they were
    other = [d.joint_names.index(j) for j in profile.arms["left"].joints]
    assert (d.dataset.targets[:, other] == 0).all()


def test_the_humanoid_is_left_alone():
    profile = load_robot("humanoid")
    demos = _demos(profile, [[0.1, -0.2, 0.3, 1.0, 2.5, -1.2]])
    d, changed = canonical_demos(demos, profile)
    assert changed == {} and d is demos
