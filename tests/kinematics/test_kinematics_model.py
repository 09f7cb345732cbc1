"""RobotModel: name maps, limits, home, and forward kinematics against PyBullet."""

import numpy as np
import pinocchio as pin
import pybullet as pb
import pytest

from skillgraph.errors import UnknownNameError
from skillgraph.kinematics import RobotModel
from skillgraph.robot import Placement


def _pybullet_link_positions(profile, qs, base: Placement):
    """World positions of every URDF link frame of ``profile`` for each q (PyBullet's FK)."""
    cid = pb.connect(pb.DIRECT)
    try:
        quat = pb.getQuaternionFromEuler(base.rpy)
        body = pb.loadURDF(
            str(profile.urdf), base.position, quat, useFixedBase=True, physicsClientId=cid
        )
        n = pb.getNumJoints(body, physicsClientId=cid)
        info = [pb.getJointInfo(body, i, physicsClientId=cid) for i in range(n)]
        links = [i[12].decode() for i in info]
        out = []
        for names_q in qs:
            for i, inf in enumerate(info):
                name = inf[1].decode()
                if name in names_q:
                    pb.resetJointState(body, i, names_q[name], physicsClientId=cid)
            states = pb.getLinkStates(
                body, list(range(n)), computeForwardKinematics=True, physicsClientId=cid
            )
            out.append({link: np.array(s[4]) for link, s in zip(links, states, strict=True)})
        return out
    finally:
        pb.disconnect(cid)


def _fk_agreement(model, base, n=50, seed=0):
    rng = np.random.default_rng(seed)
    qs = [model.random_q(rng) for _ in range(n)]
    bullet = _pybullet_link_positions(model.profile, [model.q_to_dict(q) for q in qs], base)
    worst = 0.0
    for q, links in zip(qs, bullet, strict=True):
        for link, p_bullet in links.items():
            worst = max(worst, float(np.linalg.norm(model.frame_position(q, link) - p_bullet)))
    return worst, len(bullet[0])


def test_fk_agrees_with_pybullet_on_every_link(model):
    worst, n_links = _fk_agreement(model, model.profile.base)
    assert n_links > 40
    assert worst < 1e-6, f"max link position disagreement {worst:.2e} m"


def test_fk_agrees_with_pybullet_with_a_base_placement(profile):
    base = Placement(position=(0.3, -0.2, 0.1), rpy=(0.0, 0.0, 0.7))
    moved = RobotModel(profile.model_copy(update={"base": base}))
    worst, _ = _fk_agreement(moved, base, n=10, seed=1)
    assert worst < 1e-6
    # and the whole robot moved rigidly: the base link sits at the placement
    assert np.allclose(moved.frame_position(moved.home_q(), "base_link"), base.position)


def test_name_maps_round_trip(model):
    q = model.random_q(np.random.default_rng(2))
    d = model.q_to_dict(q)
    assert list(d) == list(model.joint_names)
    assert np.array_equal(model.q_from_dict(d), q)
    assert model.joint_names[model.index("r_elbow")] == "r_elbow"
    assert model.nq == len(model.joint_names) == 24


def test_unknown_names_list_the_valid_ones(model):
    with pytest.raises(UnknownNameError, match="r_elbow"):
        model.index("r_ebow")
    with pytest.raises(UnknownNameError):
        model.frame_pose(model.home_q(), "no_such_frame")
    with pytest.raises(UnknownNameError):
        model.hand_q("right", "fist")


def test_home_and_limits(model, profile):
    home = model.home_q()
    assert np.all(home >= model.lower) and np.all(home <= model.upper)
    for name, value in profile.home.items():
        assert home[model.index(name)] == value
    lo, hi = model.limits("r_elbow")
    assert (lo, hi) == profile.urdf_joints["r_elbow"][1:]


def test_frame_pose_forms_agree(model):
    q = model.random_q(np.random.default_rng(3))
    m = model.frame_pose(q, "r_grasp")
    se3 = model.frame_placement(q, "r_grasp")
    assert m.shape == (4, 4)
    assert np.allclose(m, se3.homogeneous)
    assert np.allclose(pin.SE3(m).rotation @ pin.SE3(m).rotation.T, np.eye(3))
