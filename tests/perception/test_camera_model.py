import numpy as np

from skillgraph.perception import PinholeCamera


def _look_down_camera():
    # optical frame at (0, 0, 1.5) looking along +x and 45 degrees down; +y of the image points down
    fwd = np.array([1.0, 0.0, -1.0]) / np.sqrt(2)
    right = np.array([0.0, -1.0, 0.0])
    down = np.cross(fwd, right)
    t = np.eye(4)
    t[:3, :3] = np.stack([right, down, fwd], axis=1)
    t[:3, 3] = [0.0, 0.0, 1.5]
    return PinholeCamera.from_fov(640, 480, 60.0, t)


def test_project_and_back_project_agree():
    cam = _look_down_camera()
    rng = np.random.default_rng(0)
    pts = np.c_[rng.uniform(0.6, 1.2, 50), rng.uniform(-0.3, 0.3, 50), np.full(50, 0.75)]
    uv = cam.project(pts)
    back = np.array([cam.on_plane(u, v, 0.75) for u, v in uv])
    assert np.abs(back - pts).max() < 1e-9


def test_height_above_recovers_a_vertical_offset():
    cam = _look_down_camera()
    foot = np.array([0.9, 0.1, 0.75])
    top = foot + [0, 0, 0.12]
    u, v = cam.project(top)
    assert abs(cam.height_above(foot, u, v) - 0.12) < 1e-9


def test_scaling_keeps_rays():
    cam = _look_down_camera()
    small = cam.scaled(160, 120)
    p = np.array([1.0, 0.05, 0.75])
    assert np.allclose(small.project(p), (cam.project(p) + 0.5) / 4 - 0.5)
