import numpy as np
import pytest
import torch

from skillgraph.policy import (
    ActionGMM,
    CheckpointMeta,
    GMMConfig,
    InputContract,
    RASNet,
    RASNetConfig,
    RASNetPolicy,
    TargetNormalisation,
)
from skillgraph.policy.synthetic import square_dataset

JOINTS = [f"arm_joint_{i}" for i in range(6)]


@pytest.fixture(autouse=True, scope="session")
def _one_thread():
    """One torch thread: on a 2-core machine two threads fight each other (146 s vs 11 s for
    the synthetic training test when the machine is busy)."""
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


@pytest.fixture(autouse=True)
def _seed():
    torch.manual_seed(0)


@pytest.fixture
def tiny_config() -> RASNetConfig:
    """Build a CPU-cheap RASNet config with every component on: 64x64 input, narrow stages."""
    return RASNetConfig(image_width=64, image_height=64, channels=(8, 16, 16, 32), head_channels=8)


@pytest.fixture
def tiny_dataset():
    return square_dataset(24, 64, 64, seed=1)


def make_policy(config: RASNetConfig, targets: np.ndarray, skill="side_grasp",
                robot="humanoid") -> RASNetPolicy:
    """Build an untrained policy (random weights) with a GMM fitted on ``targets``."""
    torch.manual_seed(0)
    model = RASNet(config)
    gmm = ActionGMM(config.gmm).fit(targets)
    meta = CheckpointMeta(
        robot=robot, skill=skill, joint_names=JOINTS,
        input=InputContract(width=config.image_width, height=config.image_height),
        model=config,
        target=TargetNormalisation(mean=targets.mean(0).tolist(), std=targets.std(0).tolist()),
    )
    return RASNetPolicy(model, gmm, meta)


@pytest.fixture
def policy_factory():
    """``make_policy`` as a fixture, so tests need not import this conftest."""
    return make_policy


@pytest.fixture
def tiny_policy(tiny_config, tiny_dataset) -> RASNetPolicy:
    return make_policy(tiny_config, tiny_dataset.targets)


@pytest.fixture
def clustered():
    """Three well separated 6-D clusters of 20 points each, and their true centres."""
    rng = np.random.default_rng(3)
    centres = rng.uniform(-2, 2, size=(3, 6)) * np.array([1, 1, 1, 1, 1, 1.0])
    centres[1] += 3.0
    centres[2] -= 3.0
    pts = np.concatenate([c + rng.normal(0, 0.05, size=(20, 6)) for c in centres])
    return pts, centres, GMMConfig(n_components=3)
