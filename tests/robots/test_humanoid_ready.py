"""The profile's ready waypoints: validated on load, and a collision-free way out of home."""

import shutil
from pathlib import Path

import numpy as np
import pytest
import skillgraph_robots

from skillgraph.errors import ProfileError
from skillgraph.kinematics import CollisionChecker, Obstacle, RobotModel, check_path
from skillgraph.robot import load_profile

HERE = Path(skillgraph_robots.humanoid()).parent


def _copy(tmp_path) -> Path:
    for f in ("profile.toml", "humanoid.urdf"):
        shutil.copy(HERE / f, tmp_path / f)
    return tmp_path / "profile.toml"


def test_ready_waypoint_of_wrong_length_names_the_field(tmp_path):
    bad = _copy(tmp_path)
    bad.write_text(bad.read_text().replace("ready = [[0.8, -0.15, 0.0, 0.1, 0.0, 0.0]",
                                           "ready = [[0.8, -0.15, 0.0, 0.1, 0.0]", 1))
    with pytest.raises(ProfileError) as err:
        load_profile(bad)
    assert "arms.right" in err.value.field and "5 values" in str(err.value)


def test_ready_waypoint_outside_the_limits_is_refused(tmp_path):
    bad = _copy(tmp_path)
    bad.write_text(bad.read_text().replace("ready = [[0.8, -0.15, 0.0, 0.1, 0.0, 0.0]",
                                           "ready = [[3.5, -0.15, 0.0, 0.1, 0.0, 0.0]", 1))
    with pytest.raises(ProfileError) as err:
        load_profile(bad)
    assert err.value.field == "arms.right.ready[0]" and "r_shoulder_pitch=3.5" in str(err.value)


@pytest.mark.parametrize("arm", ["right", "left"])
def test_home_to_ready_clears_the_table(humanoid, arm):
    """Straight from home into the table's edge collides; through the waypoints it does not,
    and the last one holds the hand above the table top."""
    model = RobotModel(humanoid)
    ws = humanoid.workspace
    top = ws.table_height_m
    table = Obstacle.box("table", (0.57, 1.0, 0.04), (0.465, 0.0, top - 0.02))  # the bar table
    checker = CollisionChecker(model, [table])
    home = model.home_q()
    spec = humanoid.arms[arm]
    chain = []
    for wp in spec.ready:
        q = home.copy()
        q[model.indices(spec.joints)] = wp
        chain.append(q)
    assert not check_path(model, [home, chain[-1]], checker=checker).ok
    assert check_path(model, [home, *chain], checker=checker).ok
    assert model.frame_position(chain[-1], spec.ee_frame)[2] > top + 0.2
