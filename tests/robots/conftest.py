"""Shared fixtures for the built-in robot profiles."""

import pytest
import skillgraph_robots

from skillgraph.kinematics import RobotModel
from skillgraph.robot import load_profile


@pytest.fixture(scope="session")
def humanoid():
    return load_profile(skillgraph_robots.humanoid())


@pytest.fixture(scope="session")
def humanoid_model(humanoid):
    return RobotModel(humanoid)
