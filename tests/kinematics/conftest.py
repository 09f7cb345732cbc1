"""Shared fixtures: the humanoid profile, its model and one IK solver per arm (built once)."""

import pytest
import skillgraph_robots

from skillgraph.kinematics import ArmIK, RobotModel
from skillgraph.robot import load_profile


@pytest.fixture(scope="session")
def profile():
    return load_profile(skillgraph_robots.humanoid())


@pytest.fixture(scope="session")
def model(profile):
    return RobotModel(profile)


@pytest.fixture(scope="session")
def right_ik(model):
    return ArmIK(model, "right")


@pytest.fixture(scope="session")
def left_ik(model):
    return ArmIK(model, "left")
