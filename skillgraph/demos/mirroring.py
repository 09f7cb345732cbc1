"""One arm's key pose from every demonstration, through the robot's left-right mirror symmetry.

A two-armed robot whose arms are mirror images (the same joint values put the two hands at
mirrored poses about the plane y = 0) and whose head camera sits on that plane looking straight
ahead sees, for a grasp with the left arm of an object at (x, y), the left-right flipped image
of a grasp with the right arm of the object at (x, -y), done with the same joint values. So
"flip the frame, predict the right arm" is the left arm's key pose. :func:`mirror_demos` puts
every episode in that canonical form: the frames of the other arm's episodes (and their target
regions) flipped, each target the moving arm's joints (D = one arm's joint count). One function
image -> joints is then learned from all N episodes rather than two from about N/2 each, and
the target no longer holds an arm that did not move (see ``skillgraph/policy/README.md``).

:func:`check_mirror_symmetry` verifies the premise on the profile's kinematic model before any
of this is done; it is refused with the reason otherwise.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from skillgraph.demos.loading import Demos
from skillgraph.policy.errors import DatasetError

#: How far (m) mirrored joint values may put the two arms' frames off mirrored poses.
TOLERANCE_M = 1e-3


def arm_pairs(profile) -> dict[str, str]:
    """``{arm: its mirror image}`` for the profile's two arms (by their base's y), or {}."""
    arms = list(profile.arms)
    if len(arms) != 2:
        return {}
    a, b = arms
    return {a: b, b: a}


def check_mirror_symmetry(profile, camera: str = "head", samples: int = 8) -> str | None:
    """Why ``profile`` is not left-right mirror symmetric for the policy, or None if it is.

    Checked on the kinematic model (Pinocchio), at the home configuration with ``samples``
    seeded random values put on both arms: every joint frame and the end-effector frame of one
    arm are at the y-mirrored positions of the other's (to :data:`TOLERANCE_M`), with the
    end-effector's approach axis (z) mirrored; the camera's mount lies on the plane y = 0 with
    its optical axes in it, so that flipping its image left-right is the mirror.
    """
    from skillgraph.kinematics.model import RobotModel

    pairs = arm_pairs(profile)
    if not pairs:
        return f"it has {len(profile.arms)} arms, not two"
    a, b = sorted(pairs)
    ja, jb = list(profile.arms[a].joints), list(profile.arms[b].joints)
    if len(ja) != len(jb):
        return f"the {a} arm has {len(ja)} joints and the {b} arm {len(jb)}"
    model = RobotModel(profile)
    q0 = model.home_q()
    rng = np.random.default_rng(0)
    flip = np.array([1.0, -1.0, 1.0])
    frames_a = ja + [profile.arms[a].ee_frame]
    frames_b = jb + [profile.arms[b].ee_frame]
    for _ in range(samples):
        qa, qb = q0.copy(), q0.copy()
        for j_a, j_b in zip(ja, jb, strict=True):
            lo, hi = model.limits(j_a)
            v = rng.uniform(max(lo, -1.5), min(hi, 1.5))
            qa[model.index(j_a)] = v
            qb[model.index(j_b)] = v
        for fa, fb in zip(frames_a, frames_b, strict=True):
            ta, tb = model.frame_pose(qa, fa), model.frame_pose(qb, fb)
            if np.linalg.norm(ta[:3, 3] * flip - tb[:3, 3]) > TOLERANCE_M:
                return (f"the same joint values put {fa} and {fb} at "
                        f"{np.round(ta[:3, 3], 3).tolist()} and {np.round(tb[:3, 3], 3).tolist()},"
                        " not mirrored positions")
        ea, eb = model.frame_pose(qa, frames_a[-1]), model.frame_pose(qb, frames_b[-1])
        if np.linalg.norm(ea[:3, 2] * flip - eb[:3, 2]) > 1e-3:
            return f"{frames_a[-1]} and {frames_b[-1]} do not approach along mirrored axes"
    cams = getattr(profile, "cameras", {}) or {}
    if camera not in cams:
        return f"it has no {camera!r} camera"
    from skillgraph.sim.camera import mounted_pose

    cam = mounted_pose(model.frame_pose(q0, cams[camera].mount_frame), cams[camera])
    if abs(cam[1, 3]) > TOLERANCE_M:
        return f"its {camera} camera is {cam[1, 3]:+.3f} m off the plane y = 0"
    # one camera axis along y (the image's rows run across the plane), the other two in it
    row = np.sort(np.abs(cam[1, :3]))
    if not (row[:2] < 1e-6).all():
        return f"its {camera} camera is turned or rolled out of the plane y = 0"
    return None


def mirror_demos(d: Demos, profile, canonical: str | None = None) -> tuple[Demos, dict]:
    """``d`` in canonical form: one arm's joints as targets, the other arm's frames flipped.

    Args:
        d: loaded demonstrations (with regions, if the model has a target channel: they are
            flipped with the frames).
        profile: the robot's profile (checked with :func:`check_mirror_symmetry`).
        canonical: the arm whose joints the network predicts; default the arm with the most
            episodes (ties: name order).

    Returns:
        ``(demos, mirrored_arms)``: ``demos.joint_names`` are the canonical arm's joints, and
        ``mirrored_arms`` is ``{other arm: its joints}`` for ``CheckpointMeta.mirrored_arms``.

    Raises:
        DatasetError: the robot is not mirror symmetric.

    """
    why = check_mirror_symmetry(profile)
    if why is not None:
        raise DatasetError(f"cannot mirror the {profile.name} demonstrations: {why}; train "
                           "with --targets arms")
    pairs = arm_pairs(profile)
    arms = [e.arm for e in d.episodes]
    if canonical is None:
        canonical = max(sorted(pairs), key=arms.count)
    other = pairs[canonical]
    names = list(profile.arms[canonical].joints)
    other_names = list(profile.arms[other].joints)
    ds = d.dataset
    frames = ds.frames.copy()
    regions = None if ds.regions is None else ds.regions.copy()
    # the loaded targets (every arm's joints, the moving arm's as ``d.labels`` says: executed
    # or nominal), the moving arm's columns taken; from key_config the nominal labels were lost
    column = {j: k for k, j in enumerate(d.joint_names)}
    targets = np.empty((len(ds), len(names)))
    states = None if ds.states is None else np.empty(targets.shape)
    for i, e in enumerate(d.episodes):
        own = names if e.arm == canonical else other_names
        targets[i] = [ds.targets[i][column[j]] for j in own]
        if states is not None:   # the moving arm's start, as the same values mirrored
            states[i] = [ds.states[i][column[j]] for j in own]
        if e.arm != canonical:
            frames[i] = frames[i][:, ::-1]
            if regions is not None:
                regions[i] = regions[i][:, ::-1]
    out = dataclasses.replace(ds, frames=frames, targets=targets, mask=None, regions=regions,
                              states=states)
    return d._replace(dataset=out, joint_names=names), {other: other_names}
