"""A collected dataset as a :class:`~skillgraph.policy.DemoDataset`: frames and joint targets.

The target of an episode is the key configuration of every arm the dataset's demonstrations
use (arms in name order, each in the profile's joint order): an episode done with the right arm
gives the right arm's key pose and the left arm's joints as they were. So one checkpoint covers
objects on both sides of the table. The dataset's ``mask`` marks the moving arm's joints as the
demonstrated values: training fits those (``TrainConfig.masked_loss``), since the arm is the
planner's choice, known before the policy runs, and the other arm's joints are simply where they
are; the policy adapter takes the joints of the arm the skill runs on.

``labels`` picks the moving arm's target: ``executed``, the key pose the demonstrator took;
``nominal``, the one it would take with nothing else on the table (``Episode.nominal_pose``):
the executed one also turns away from clutter, which the frame shows only indirectly, and a
regressor averages those turns into poses that are none of them. ``auto``: ``nominal`` where
every episode has it (datasets collected before it was recorded do not), else ``executed``.
"""

from __future__ import annotations

from pathlib import Path
from typing import NamedTuple

import numpy as np

from skillgraph.demos.dataset import Episode, Manifest, read_episode, read_manifest
from skillgraph.policy.data import DemoDataset
from skillgraph.policy.errors import DatasetError


class Demos(NamedTuple):
    """A loaded dataset.

    Attributes:
        dataset: frames (N, H, W, 3) uint8 and targets (N, D) rad, ids ``seed-XXXXXX``;
            its ``states`` are the same joints when the skill started (a ``state_input``
            model's input; training leaves them out otherwise).
        joint_names: the D joints of the targets.
        seeds: the scene seed of each sample.
        episodes: each sample's ``episode.json``.
        manifest: the dataset's index.
        root: its folder.

    """

    dataset: DemoDataset
    joint_names: list[str]
    seeds: list[int]
    episodes: list[Episode]
    manifest: Manifest
    root: Path
    labels: str = "executed"  # the moving arm's targets: "executed" or "nominal"


#: ``load_demos(labels=...)`` and ``skillgraph train --labels``
LABELS = ("auto", "nominal", "executed")


def target_joints(episodes: list[Episode]) -> list[str]:
    """Every arm's joints the episodes use: arms in name order, joints in the profile's order."""
    by_arm: dict[str, list[str]] = {}
    for e in episodes:
        by_arm.setdefault(e.arm, list(e.key_pose.joint_names))
    return [j for arm in sorted(by_arm) for j in by_arm[arm]]


def load_demos(root: str | Path, skill: str | None = None, robot: str | None = None,
               limit: int | None = None, labels: str = "executed") -> Demos:
    """Read the dataset at ``root``; ``limit`` keeps the first episodes by seed.

    Raises:
        DatasetError: no dataset, another skill or robot, too few episodes, a bad file, or
            ``labels="nominal"`` with an episode that has no nominal pose.
        UnknownNameError: ``labels`` is not one of :data:`LABELS`.

    """
    if labels not in LABELS:
        from skillgraph.errors import UnknownNameError

        raise UnknownNameError("label form", labels, LABELS)
    root = Path(root)
    m = read_manifest(root)
    if skill is not None and m.skill != skill:
        raise DatasetError(f"{root} holds demonstrations of {m.skill!r}, not {skill!r}")
    if robot is not None and m.robot != robot:
        raise DatasetError(f"{root} holds demonstrations on robot {m.robot!r}, not {robot!r}")
    kept = m.ok
    if limit is not None:
        if limit > len(kept):
            raise DatasetError(f"{root} has {len(kept)} episodes, {limit} asked for; collect "
                               "more with `skillgraph collect`")
        kept = kept[:limit]
    if not kept:
        raise DatasetError(f"{root} has no successful episodes yet")
    files = [read_episode(root, r.episode, trajectory=False) for r in kept]
    sizes = {f.frame.shape for f in files}
    if len(sizes) > 1:
        raise DatasetError(f"{root}: frames of different sizes {sorted(sizes)}")
    episodes = [f.episode for f in files]
    lacking = [e.seed for e in episodes if e.nominal_pose is None]
    if labels == "auto":
        labels = "executed" if lacking else "nominal"
    elif labels == "nominal" and lacking:
        raise DatasetError(f"{root}: episode seed {lacking[0]} has no nominal pose ({len(lacking)} "
                           "of the episodes lack one: collected before it was recorded, or out "
                           "of reach); collect again or train on the executed poses")
    joints = target_joints(episodes)
    targets = np.empty((len(files), len(joints)))
    states = np.empty(targets.shape)
    mask = np.zeros(targets.shape, bool)
    for i, e in enumerate(episodes):
        mask[i] = [j in e.key_pose.joint_names for j in joints]
        missing = [j for j in joints if j not in e.key_config or j not in e.start_config]
        if missing:
            raise DatasetError(f"{root}: episode seed {e.seed} lacks joint {missing[0]!r}")
        states[i] = [e.start_config[j] for j in joints]
        config = dict(e.key_config)
        if labels == "nominal":
            config.update(zip(e.nominal_pose.joint_names, e.nominal_pose.q_rad, strict=True))
        targets[i] = [config[j] for j in joints]
    ds = DemoDataset(np.stack([f.frame for f in files]), targets,
                     ids=tuple(r.episode for r in kept), mask=mask, states=states)
    return Demos(ds, joints, [r.seed for r in kept], episodes, m, root, labels)
