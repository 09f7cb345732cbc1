"""One arm's checkpoint serving both arms through the humanoid's mirror symmetry."""

import numpy as np
import pytest
from demos_fakes import LEFT, PROFILE, RIGHT, make_policy, one_thread  # noqa: F401
from test_sim_policy import Check, FakeWorld, RefuseFirst, params

from skillgraph.demos.mirroring import check_mirror_symmetry
from skillgraph.policy.sim_policy import RASNetSimPolicy
from skillgraph.registry import skills


def mirrored_policy():
    p = make_policy(joints=RIGHT)
    p.meta = p.meta.model_copy(update={"mirrored_arms": {"left": LEFT}})
    return p


def test_the_humanoid_is_mirror_symmetric_and_a_shifted_camera_is_not():
    assert check_mirror_symmetry(PROFILE) is None
    cam = PROFILE.cameras["head"]
    off = cam.offset.model_copy(update={"position": (0.0, 0.04, 0.0)})
    moved = PROFILE.model_copy(update={"cameras": {"head": cam.model_copy(
        update={"offset": off})}})
    assert "off the plane y = 0" in check_mirror_symmetry(moved)
    turned = PROFILE.model_copy(update={"cameras": {"head": cam.model_copy(update={
        "offset": cam.offset.model_copy(update={"rpy": (-1.5707963267948966, 0.0, -1.3)})})}})
    assert "turned or rolled" in check_mirror_symmetry(turned)
    one = PROFILE.model_copy(update={"arms": {"right": PROFILE.arms["right"]}})
    assert check_mirror_symmetry(one) == "it has 1 arms, not two"   # --targets auto: arms


def test_mirror_predicts_on_the_flipped_frame():
    p = mirrored_policy()
    rgb = np.random.default_rng(3).integers(0, 255, (48, 64, 3), dtype=np.uint8)
    a = p.predict(rgb, mode="none", mirror=True).a_in
    assert np.allclose(a, p.predict(np.ascontiguousarray(rgb[:, ::-1]), mode="none").a_in)
    assert not np.allclose(a, p.predict(rgb, mode="none").a_in)
    assert p.joints_for(RIGHT) == (RIGHT, False) and p.joints_for(LEFT) == (LEFT, True)
    assert p.joints_for(["torso"]) is None


@pytest.mark.parametrize("arm", ["right", "left"])
def test_the_sim_policy_mirrors_for_the_other_arm(arm):
    p, world, check = mirrored_policy(), FakeWorld(), Check()
    kp = RASNetSimPolicy({"side_grasp": p}, gmm_mode="none").key_pose(
        skills.get("side_grasp"), params(arm), world, check)
    rgb = world.obs.rgb if arm == "right" else np.ascontiguousarray(world.obs.rgb[:, ::-1])
    assert np.allclose(kp.q_arm, p.predict_a_in(rgb[None])[0])
    ((_, _, _, q),) = check.calls
    joints = RIGHT if arm == "right" else LEFT
    names = world.model.names
    for j in names:   # the arm's joints from the prediction, every other joint as it was
        if j not in joints:
            assert q[names.index(j)] == pytest.approx(0.25)
    assert [q[names.index(j)] for j in joints] == pytest.approx(kp.q_arm)


class RealWorld:
    """The humanoid's kinematic model at home, a random frame: enough for the yaw search."""

    def __init__(self):
        from skillgraph.kinematics.model import RobotModel
        from skillgraph.world import Observation

        self.profile = PROFILE
        self.model = RobotModel(PROFILE)
        rgb = np.random.default_rng(1).integers(0, 255, (48, 64, 3), dtype=np.uint8)
        self.obs = Observation(rgb=rgb, camera="head")

    def observe(self):
        return self.obs

    def q_full(self):
        q = self.model.home_q()
        for j, v in zip(RIGHT, (-0.5, -0.4, 1.0, 1.4, -1.2, -1.1), strict=True):
            q[self.model.index(j)] = v      # an arm reaching forward, not at a limit
        return q


def test_a_refused_side_grasp_is_turned_about_the_predicted_object_axis():
    from skillgraph.errors import InfeasibleError

    world = RealWorld()
    home = world.q_full()
    p = make_policy(joints=RIGHT)
    # the network's proposal: the reaching arm (as the normalisation's mean, std tiny)
    p.meta = p.meta.model_copy(update={"target": p.meta.target.model_copy(update={
        "mean": [home[world.model.index(j)] for j in RIGHT], "std": [1e-4] * 6})})
    p._mean, p._std = np.asarray(p.meta.target.mean), np.asarray(p.meta.target.std)
    ee = PROFILE.arms["right"].ee_frame
    sim = RASNetSimPolicy({"side_grasp": p}, gmm_mode="none")
    # at each turn: raised, lowered, then drawn 1 cm back along the approach (shallower)
    for refused, (deg, dz, back) in ((1, (0.0, 0.015, 0.0)), (3, (0.0, 0.0, 0.01)),
                                     (4, (-15.0, 0.0, 0.0))):
        check = RefuseFirst(refused)
        kp = sim.key_pose(skills.get("side_grasp"), params("right"), world, check)
        assert len(check.calls) == refused + 1
        assert (kp.info["yaw_turned_deg"], kp.info["raised_m"], kp.info["drawn_back_m"]) == (
            deg, dz, back)
        t0 = world.model.frame_pose(check.calls[0], ee)
        t1 = world.model.frame_pose(check.calls[-1], ee)
        want = t0[:3, 3] + [0, 0, dz] - back * np.r_[t1[:2, 2], 0.0]
        assert np.allclose(t1[:3, 3], want, atol=2e-3)  # same grasp point, or 1 cm back
        yaw = np.degrees(np.arctan2(t1[1, 2], t1[0, 2]) - np.arctan2(t0[1, 2], t0[0, 2]))
        assert yaw == pytest.approx(deg, abs=0.5)
        assert np.allclose([check.calls[-1][world.model.index(j)] for j in RIGHT], kp.q_arm)
    check = RefuseFirst(10**6)      # everything refused: the proposal's reasons
    with pytest.raises(InfeasibleError, match="r_palm hits sprite"):
        sim.key_pose(skills.get("side_grasp"), params("right"), world, check)
    # the proposal, then those of the turns out to 120 deg x 4 steps that IK reaches, at
    # most MAX_CHECKED in all (beyond the 45 deg of 7 yaws x 3 steps)
    assert 1 + 20 < len(check.calls) <= RASNetSimPolicy.MAX_CHECKED
    z0 = world.model.frame_pose(check.calls[0], ee)[:3, 2]
    for q in check.calls[1:]:
        z = world.model.frame_pose(q, ee)[:3, 2]
        turn = np.degrees(np.arctan2(z[1], z[0]) - np.arctan2(z0[1], z0[0]))
        assert abs((turn + 180) % 360 - 180) <= 120.5
    with pytest.raises(InfeasibleError, match="r_palm hits sprite"):   # search none
        RASNetSimPolicy({"side_grasp": p}, gmm_mode="none", search="none").key_pose(
            skills.get("side_grasp"), params("right"), world, RefuseFirst())


@pytest.mark.parametrize("labels", ["nominal", "executed"])
def test_mirrored_targets_keep_the_labels_asked_for(tmp_path, labels):
    """Mirrored into one arm, the targets are still the nominal poses when those were asked
    for (they were the executed ones: the humanoid's nominal-label training learned the
    demonstrator's thumb-down turns, validation RMSE 0.70 rad)."""
    from demos_fakes import POOL, FakeRunner

    from skillgraph.demos import collect
    from skillgraph.demos.loading import load_demos
    from skillgraph.demos.mirroring import mirror_demos

    collect("side_grasp", "humanoid", 6, out_dir=tmp_path, run_episode=FakeRunner(nominal_shift=0.2))
    d = load_demos(tmp_path, labels=labels)
    m, _ = mirror_demos(d, PROFILE)
    shift = 0.2 if labels == "nominal" else 0.0
    for i, seed in enumerate(d.seeds):
        assert m.dataset.targets[i] == pytest.approx(POOL.targets[seed] + shift)


def test_a_refused_delivery_is_turned_about_the_vertical_keeping_the_held_object_upright():
    world = RealWorld()
    home = world.q_full()
    p = make_policy(joints=RIGHT, skill="deliver")
    p.meta = p.meta.model_copy(update={"target": p.meta.target.model_copy(update={
        "mean": [home[world.model.index(j)] for j in RIGHT], "std": [1e-4] * 6})})
    p._mean, p._std = np.asarray(p.meta.target.mean), np.asarray(p.meta.target.std)
    ee = PROFILE.arms["right"].ee_frame
    deliver = skills.get("deliver")
    sim = RASNetSimPolicy({"deliver": p}, gmm_mode="none")
    check = RefuseFirst(3)
    kp = sim.key_pose(deliver, deliver.params({"obj": "fanta", "arm": "right"}), world, check)
    assert (kp.info["yaw_turned_deg"], kp.info["raised_m"]) == (-15.0, 0.0)
    t0 = world.model.frame_pose(check.calls[0], ee)
    t1 = world.model.frame_pose(check.calls[-1], ee)
    assert np.allclose(t1[:3, 3], t0[:3, 3], atol=2e-3)          # the hand where it was put
    up = t0[:3, :3].T @ [0.0, 0.0, 1.0]                           # the held object's axis
    assert np.allclose(t1[:3, :3] @ up, [0.0, 0.0, 1.0], atol=2e-3)
    assert not np.allclose(t1[:3, :3], t0[:3, :3], atol=0.05)     # turned all the same
