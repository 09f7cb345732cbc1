"""Fixtures for the simulator tests: the humanoid's workspace and a fixed top-down camera."""

from __future__ import annotations

import pytest

from skillgraph.robot import CameraSpec, Workspace
from skillgraph.sim import Camera, SimClient, look_at

WORKSPACE = Workspace(
    x_m=(0.30, 0.55), y_m=(-0.30, 0.30), table_height_m=0.75, handover_xy_m=(0.40, -0.40)
)
TOP_SPEC = CameraSpec(
    mount_frame="world", width_px=320, height_px=240, fov_y_deg=60.0, near_m=0.05, far_m=3.0
)


@pytest.fixture
def workspace() -> Workspace:
    return WORKSPACE


@pytest.fixture
def sim():
    with SimClient() as client:
        yield client


@pytest.fixture
def camera_spec() -> CameraSpec:
    """Return a 320x240 camera placed in the world."""
    return TOP_SPEC


@pytest.fixture
def top_camera() -> Camera:
    """Straight down from 1 m above the table, image up = +x (away from the robot)."""
    pose = look_at((0.42, -0.05, 1.75), (0.42, -0.05, 0.75), up=(1.0, 0.0, 0.0))
    return Camera.from_spec(TOP_SPEC, pose)
