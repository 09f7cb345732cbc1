"""A stand-in for the simulator in the demos tests: episodes made from the synthetic square task.

Seed s gets sample s of a square dataset: the frame, and a key pose equal to its target on the
arm of the seed's parity (even: right, odd: left), so a dataset mixes both arms as a real one
does. ``fail`` seeds fail with a reason; ``interrupt_at`` raises KeyboardInterrupt there.
``nominal_shift``: each episode also records a nominal (clutter-free) key pose, its target plus
that much on every joint, except the ``no_nominal`` seeds.
``make_policy`` builds an untrained 32x32 policy of the humanoid's arm joints.
"""

from __future__ import annotations

import numpy as np
import pytest
import torch

from skillgraph.demos.collecting import EpisodeFailed, Recorded
from skillgraph.demos.dataset import Episode, KeyPoseRecord
from skillgraph.policy import (
    ActionGMM,
    CheckpointMeta,
    DatasetInfo,
    InputContract,
    RASNet,
    RASNetConfig,
    RASNetPolicy,
    TargetNormalisation,
)
from skillgraph.policy.synthetic import square_dataset
from skillgraph.registry import load_robot

POOL = square_dataset(64, 64, 64, seed=1)

PROFILE = load_robot("humanoid")
RIGHT, LEFT = list(PROFILE.arms["right"].joints), list(PROFILE.arms["left"].joints)


def make_policy(joints=LEFT + RIGHT, robot="humanoid", skill="side_grasp", seeds=None):
    torch.manual_seed(0)
    cfg = RASNetConfig(image_width=32, image_height=32, channels=(8, 16, 16, 32),
                       head_channels=8, output_dim=len(joints))
    targets = np.random.default_rng(0).normal(0, 0.5, size=(12, len(joints)))
    meta = CheckpointMeta(
        robot=robot, skill=skill, joint_names=joints, input=InputContract(width=32, height=32),
        model=cfg, target=TargetNormalisation(mean=targets.mean(0).tolist(),
                                              std=targets.std(0).tolist()),
        dataset=DatasetInfo(hash="sha256:x", n_samples=12, n_train=10, n_val=2, seeds=seeds))
    return RASNetPolicy(RASNet(cfg), ActionGMM(cfg.gmm).fit(targets), meta)


def arm_of(seed: int) -> str:
    return "right" if seed % 2 == 0 else "left"


class FakeRunner:
    def __init__(self, fail=(), interrupt_at=None, nominal_shift=None, no_nominal=()):
        self.fail, self.interrupt_at = set(fail), interrupt_at
        self.nominal_shift, self.no_nominal = nominal_shift, set(no_nominal)
        self.ran: list[int] = []

    def __call__(self, case, seed, profile, skill) -> Recorded:
        if seed == self.interrupt_at:
            raise KeyboardInterrupt
        self.ran.append(seed)
        if seed in self.fail:
            raise EpisodeFailed(f"{skill}({case.obj}): the can slipped; effect not observed")
        arm = arm_of(seed)
        joints = list(profile.arms[arm].joints)
        every = [j for a in profile.arms.values() for j in a.joints]
        start = {j: 0.1 for j in every}
        key = dict(start, **dict(zip(joints, POOL.targets[seed].tolist(), strict=True)))
        t = np.arange(5) / 240.0
        q = np.tile(np.array([start[j] for j in joints]), (5, 1))
        nominal = None
        if self.nominal_shift is not None and seed not in self.no_nominal:
            nominal = KeyPoseRecord(arm=arm, joint_names=joints,
                                    q_rad=(POOL.targets[seed] + self.nominal_shift).tolist())
        ep = Episode(skill=skill, robot=profile.name, seed=seed, object=case.obj, arm=arm,
                     scene=case.scene, case=case.name, chain=list(case.chain), camera="head",
                     frame_size=(64, 64),
                     key_pose=KeyPoseRecord(arm=arm, joint_names=joints,
                                            q_rad=POOL.targets[seed].tolist()),
                     nominal_pose=nominal, key_config=key, start_config=start, trajectory_joints=joints,
                     trajectory_steps=5, trajectory_seconds=float(t[-1]), sim_seconds=1.0,
                     wall_seconds=0.0, created="2026-01-01T00:00:00+00:00",
                     skillgraph_version="test")
        return Recorded(ep, POOL.frames[seed], t, q)


@pytest.fixture(scope="module", autouse=True)
def one_thread():
    """One torch thread: on a busy 2-core machine, two threads spin against each other."""
    n = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(n)
