"""One joint vector per grasp: the demonstrator's equivalent wrist solutions folded together.

An arm whose last three joints form a spherical roll-pitch-roll wrist reaches every hand pose
two ways, ``(a, b, c)`` and ``(a + pi, -b, c + pi)``; a parallel gripper, symmetric about its
approach axis, holds an object the same way turned half a turn, ``(a, b, c + pi)``. The
expert's IK lands on any of these (desktop side_grasp: forearm roll +-1.6 rad with the wrist
pitch's sign flipped), and a regressor trained on the mixture averages them into a pose that
is none of them (validation RMSE 1.25 rad). :func:`canonical_demos` puts every target in one
form: the wrist pitch non-negative, then the last roll nearest 0, always within the limits.

Both symmetries are found on the kinematic model (forward kinematics at seeded random
configurations, :func:`wrist_symmetries`), not declared, so a user's profile gets them when its
arm has them; the humanoid's 2-DoF wrist and five-fingered hand have neither.
"""

from __future__ import annotations

import dataclasses
import itertools
import math

import numpy as np

from skillgraph.demos.loading import Demos

#: How far (m, and rotation-matrix entries) an equivalent solution may put the grasp frame.
TOLERANCE = 1e-4


def wrist_symmetries(profile, arm: str, model=None, samples: int = 8) -> tuple[bool, bool]:
    """``(flip, half_turn)`` for ``arm``: whether ``(a, b, c) -> (a + pi, -b, c + pi)`` on its
    last three joints leaves the grasp frame where it was, and whether ``c -> c + pi`` turns it
    half a turn about its approach axis (z) with a gripper on the arm, whose jaws are alike."""
    from skillgraph.kinematics.model import RobotModel

    spec = profile.arms[arm]
    if len(spec.joints) < 3:
        return False, False
    model = model or RobotModel(profile)
    ia, ib, ic = (model.index(j) for j in spec.joints[-3:])
    rng = np.random.default_rng(0)
    flip = half = True
    for _ in range(samples):
        q = model.random_q(rng)
        t = model.frame_pose(q, spec.ee_frame)
        f = q.copy()
        f[ia] += math.pi
        f[ib] = -f[ib]
        f[ic] += math.pi
        flip &= bool(np.abs(model.frame_pose(f, spec.ee_frame) - t).max() < TOLERANCE)
        h = q.copy()
        h[ic] += math.pi
        th = model.frame_pose(h, spec.ee_frame)
        turned = t[:3, :3] @ np.diag([-1.0, -1.0, 1.0])
        half &= bool(np.abs(th[:3, :3] - turned).max() < TOLERANCE
                     and np.abs(th[:3, 3] - t[:3, 3]).max() < TOLERANCE)
    return flip, half and profile.hand_of(arm).is_gripper


def _within(v: float, lo: float, hi: float) -> float | None:
    """``v`` moved by whole turns into ``[lo, hi]``, or None."""
    for k in (0, -1, 1, -2, 2):
        w = v + 2 * math.pi * k
        if lo - 1e-9 <= w <= hi + 1e-9:
            return w
    return None


def canonical_wrist(abc, limits, flip: bool, half_turn: bool) -> tuple[float, float, float]:
    """The canonical form of wrist values ``abc`` (see the module docstring) among the
    equivalent ones inside ``limits`` (three ``(lo, hi)``); ``abc`` itself if none is."""
    a, b, c = (float(v) for v in abc)
    options = []
    for fl, ht in itertools.product((False, True) if flip else (False,),
                                    (False, True) if half_turn else (False,)):
        v = (a + math.pi, -b, c + math.pi) if fl else (a, b, c)
        if ht:
            v = (v[0], v[1], v[2] + math.pi)
        w = [_within(x, *lim) for x, lim in zip(v, limits, strict=True)]
        if None not in w:
            options.append(tuple(w))
    if not options:
        return a, b, c
    return min(options, key=lambda o: (o[1] < 0, abs(math.remainder(o[2], 2 * math.pi)),
                                       abs(o[0])))


def canonical_demos(d: Demos, profile) -> tuple[Demos, dict[str, int]]:
    """``d`` with every arm's wrist targets in canonical form where its arm has a symmetry.

    Returns ``(demos, changed)``: ``changed[arm]`` counts the episodes whose targets moved.
    Only demonstrated values (the target mask) are touched.
    """
    from skillgraph.kinematics.model import RobotModel

    model = RobotModel(profile)
    targets = d.dataset.targets.astype(float).copy()
    mask = d.dataset.mask
    changed: dict[str, int] = {}
    for arm, spec in profile.arms.items():
        wrist = list(spec.joints[-3:])
        if len(spec.joints) < 3 or not set(wrist) <= set(d.joint_names):
            continue
        flip, half = wrist_symmetries(profile, arm, model)
        if not (flip or half):
            continue
        cols = [d.joint_names.index(j) for j in wrist]
        limits = [model.limits(j) for j in wrist]
        for i in range(len(targets)):
            if mask is not None and not mask[i, cols].all():
                continue
            new = canonical_wrist(targets[i, cols], limits, flip, half)
            if not np.allclose(new, targets[i, cols]):
                targets[i, cols] = new
                changed[arm] = changed.get(arm, 0) + 1
    if not changed:
        return d, changed
    return d._replace(dataset=dataclasses.replace(d.dataset, targets=targets)), changed
