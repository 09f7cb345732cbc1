"""The ``rasnet`` policy adapter: checkpoint lookup, joint mapping, refusals (no simulator)."""

import itertools
from pathlib import Path

import numpy as np
import pytest
from demos_fakes import LEFT, PROFILE, RIGHT, make_policy, one_thread  # noqa: F401

from skillgraph.errors import CheckpointError, InfeasibleError
from skillgraph.policy.sim_policy import ENV_ROOTS, RASNetSimPolicy, find_checkpoint
from skillgraph.registry import skills
from skillgraph.world import Observation


class FakeModel:
    def __init__(self, names):
        self.names = names

    def index(self, joint):
        return self.names.index(joint)


class FakeWorld:
    """What the adapter reads of a SimWorld: profile, model, q_full, observe."""

    def __init__(self, profile=PROFILE):
        self.profile = profile
        self.model = FakeModel(["torso"] + RIGHT + LEFT + ["head"])
        rgb = np.random.default_rng(1).integers(0, 255, (48, 64, 3), dtype=np.uint8)
        self.obs = Observation(rgb=rgb, camera="head")

    def observe(self):
        return self.obs

    def q_full(self):
        return np.full(len(self.model.names), 0.25)


class RefuseFirst:
    """Refuses the first ``n`` configurations it is asked about, accepts the rest."""

    def __init__(self, n=1, why="r_palm hits sprite (5 mm deep)"):
        self.n, self.why, self.calls = n, why, []

    def __call__(self, arm, frame, target, q):
        self.calls.append(q.copy())
        return [self.why] if len(self.calls) <= self.n else []


class Check:
    def __init__(self, problems=()):
        self.problems, self.calls = list(problems), []

    def __call__(self, arm, frame, target, q):
        self.calls.append((arm, frame, target, q.copy()))
        return self.problems


def params(arm):
    return skills.get("side_grasp").params({"obj": "fanta", "arm": arm})


@pytest.mark.parametrize("arm", ["right", "left"])
def test_prediction_maps_to_the_arms_joints(arm):
    policy, world, check = make_policy(), FakeWorld(), Check()
    kp = RASNetSimPolicy({"side_grasp": policy}, gmm_mode="none").key_pose(
        skills.get("side_grasp"), params(arm), world, check)
    a_in = dict(zip(policy.joint_names, policy.predict_a_in(world.obs.rgb[None])[0],
                    strict=True))
    joints = RIGHT if arm == "right" else LEFT
    assert kp.arm == arm and kp.source == "rasnet"
    assert np.allclose(kp.q_arm, [a_in[j] for j in joints])
    ((c_arm, frame, target, q),) = check.calls
    assert (c_arm, frame, target) == (arm, None, None)
    names = world.model.names
    for j in names:  # the arm's joints from the prediction, every other joint as it was
        assert q[names.index(j)] == pytest.approx(a_in[j] if j in joints else 0.25)


def test_snap_returns_a_demonstrated_mean():
    policy = make_policy()
    kp = RASNetSimPolicy({"side_grasp": policy}, gmm_mode="snap").key_pose(
        skills.get("side_grasp"), params("right"), FakeWorld(), Check())
    means = policy.gmm.means[:, 6:]
    assert np.isclose(means, kp.q_arm).all(axis=1).any()


def test_a_refused_check_raises_with_its_reasons():
    with pytest.raises(InfeasibleError, match="r_index_distal hits sprite"):
        RASNetSimPolicy({"side_grasp": make_policy()}, search="none").key_pose(
            skills.get("side_grasp"), params("right"), FakeWorld(),
            Check(["r_index_distal hits sprite (4 mm deep)"]))


def test_mismatched_checkpoints_are_refused():
    sk = skills.get("side_grasp")
    with pytest.raises(CheckpointError, match="'desktop', expected 'side_grasp' on 'humanoid'"):
        RASNetSimPolicy({"side_grasp": make_policy(robot="desktop")}).key_pose(
            sk, params("right"), FakeWorld(), Check())
    with pytest.raises(CheckpointError, match="not the left arm's l_shoulder_pitch"):
        RASNetSimPolicy({"side_grasp": make_policy(joints=RIGHT)}).key_pose(
            sk, params("left"), FakeWorld(), Check())


def test_saved_checkpoint_of_another_robot_is_refused(tmp_path):
    make_policy(robot="desktop").save(tmp_path / "ck")
    with pytest.raises(CheckpointError, match="is for robot 'desktop', expected 'humanoid'"):
        RASNetSimPolicy({"side_grasp": tmp_path / "ck"}).key_pose(
            skills.get("side_grasp"), params("right"), FakeWorld(), Check())


def test_lookup(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    sk = skills.get("side_grasp")
    monkeypatch.setenv(ENV_ROOTS, str(tmp_path / "mine"))
    import skillgraph.policy.sim_policy as sp

    shipped = sp.checkpoint_roots  # leave out the checkpoints shipped beside the skills
    monkeypatch.setattr(sp, "checkpoint_roots",
                        lambda skill: [r for r in shipped(skill) if tmp_path in r.parents])
    with pytest.raises(CheckpointError, match="train one with `skillgraph train side_grasp"):
        find_checkpoint(sk, "humanoid")
    make_policy(robot="desktop").save(tmp_path / "mine" / "side_grasp")
    with pytest.raises(CheckpointError, match="found only .*robot 'desktop'"):
        find_checkpoint(sk, "humanoid")
    assert find_checkpoint(sk, "desktop") == tmp_path / "mine" / "side_grasp"
    make_policy().save(tmp_path / "checkpoints" / "humanoid" / "side_grasp")  # ./checkpoints
    assert find_checkpoint(sk, "humanoid") == tmp_path / "checkpoints" / "humanoid" / "side_grasp"
    make_policy().save(tmp_path / "mine" / "humanoid" / "side_grasp")  # the env root comes first
    assert find_checkpoint(sk, "humanoid") == tmp_path / "mine" / "humanoid" / "side_grasp"


def test_registered_as_a_policy():
    from skillgraph.pipeline import policies

    assert policies.get("rasnet") is RASNetSimPolicy and RASNetSimPolicy.name == "rasnet"


def test_other_arms_are_known_and_the_target_is_grounded(monkeypatch):
    """Ground the target for a target-channel checkpoint; hand the idle arm's joints as known.

    The joints of the arm that does not move are given to the policy where they are now.
    """
    import torch

    import skillgraph.policy.grounding as grounding
    from skillgraph.policy import (
        ActionGMM,
        CheckpointMeta,
        GroundingConfig,
        InputContract,
        RASNet,
        RASNetConfig,
        RASNetPolicy,
        TargetNormalisation,
    )

    joints = LEFT + RIGHT
    cfg = RASNetConfig(image_width=32, image_height=32, channels=(8, 16, 16, 32),
                       head_channels=8, output_dim=12, target_channel="box")
    targets = np.random.default_rng(0).normal(0, 0.5, size=(12, 12))
    meta = CheckpointMeta(
        robot="humanoid", skill="side_grasp", joint_names=joints,
        input=InputContract(width=32, height=32, target="box", grounding=GroundingConfig()),
        model=cfg, target=TargetNormalisation(mean=[0.0] * 12, std=[1.0] * 12))
    torch.manual_seed(0)
    policy = RASNetPolicy(RASNet(cfg), ActionGMM(cfg.gmm).fit(targets), meta)
    asked = []

    def fake_region(rgb, obj, kind, config, observation=None, context=None, planner=None):
        asked.append((obj, kind, config))
        r = np.zeros(rgb.shape[:2], np.float32)
        r[10:20, 5:15] = 1.0
        return r

    monkeypatch.setattr(grounding, "target_region", fake_region)
    world = FakeWorld()
    sim = RASNetSimPolicy({"side_grasp": policy}, gmm_mode="snap")
    kp = sim.key_pose(skills.get("side_grasp"), params("right"), world, Check())
    assert asked == [("fanta", "box", GroundingConfig())]
    assert list(sim.last.a_star[:6]) == [0.25] * 6          # the left arm, as it is
    region = fake_region(world.obs.rgb, "fanta", "box", None)
    a_in = policy.predict_a_in(world.obs.rgb[None], region[None])[0]
    assert kp.q_arm.shape == (6,) and not np.allclose(kp.q_arm, a_in[6:])  # snapped

    def not_found(*a, **k):
        raise grounding.GroundingError("fanta", "rule_based", "nothing orange in the frame")

    monkeypatch.setattr(grounding, "target_region", not_found)
    with pytest.raises(InfeasibleError, match="nothing orange"):
        RASNetSimPolicy({"side_grasp": policy}).key_pose(
            skills.get("side_grasp"), params("left"), FakeWorld(), Check())


@pytest.mark.sim
def test_a_refused_top_grasp_is_turned_about_the_vertical_and_raised():
    """The search round a grasp from above keeps its grasp point's line: each alternative is
    the proposal's pinch frame turned about the vertical through it and raised, never lowered."""
    from skillgraph.registry import load_robot
    from skillgraph.sim.world import SimWorld

    world = SimWorld(load_robot("humanoid"), "bar", 0)
    try:
        arm = "right"
        spec = world.profile.arms[arm]
        frame = spec.grasp("top_pinch", "top").frame
        q = world.q_full()
        for j, v in zip(spec.joints, spec.ready[-1], strict=True):
            q[world.model.index(j)] = v
        before = world.model.frame_pose(q, frame)
        policy = RASNetSimPolicy({"top_pinch": make_policy()})
        seen = 0
        for deg, dz, _, q_alt in policy._turned(world, arm, list(spec.joints), q, frame,
                                                RASNetSimPolicy.HEIGHT_STEPS_TOP_M):
            after = world.model.frame_pose(q_alt, frame)
            assert dz >= 0.0
            np.testing.assert_allclose(after[:3, 3], before[:3, 3] + [0, 0, dz], atol=2e-3)
            a = np.radians(deg)
            rz = np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])
            np.testing.assert_allclose(after[:3, :3], rz @ before[:3, :3], atol=0.02)
            seen += 1
        assert seen >= 5
    finally:
        world.close()


@pytest.mark.sim
def test_a_refused_pour_is_turned_about_the_cup_with_the_bottle_upright():
    """The search round a pouring pose: the proposal made upright first, then the hand turned
    about the cup's vertical axis at the proposal's distance from it and raised; the held
    bottle's axis vertical in every one (the motion then tips it toward the cup)."""
    from skillgraph.registry import load_robot
    from skillgraph.sim.expert import ExpertPolicy
    from skillgraph.sim.motion import mouth_in_hand
    from skillgraph.sim.world import SimWorld

    world = SimWorld(load_robot("humanoid"), "pour", 1000)
    try:
        skill = skills.get("pour")
        arm = "right" if world.scene.pose("bottle").position[1] <= 0 else "left"
        p = skill.params({"obj": "bottle", "into": "cup", "arm": arm})
        ee = world.profile.arms[arm].ee_frame
        expert = ExpertPolicy()
        # a proposal: the demonstrator's first pouring pose, its wrist rolled 0.15 rad off
        _, target = next(expert.pour_candidates(skill, p, world))
        res = expert.ik(world, arm).solve(target, world.q_full())
        assert res.converged
        q = res.q.copy()
        q[world.model.index(world.profile.arms[arm].joints[-1])] += 0.15
        axis = mouth_in_hand(world, arm, "bottle")
        axis /= np.linalg.norm(axis)
        cup = np.array(world.scene.pose("cup").position)
        hand0 = world.model.frame_pose(q, ee)[:3, 3]
        seen = []
        for deg, dz, _, q_alt in RASNetSimPolicy()._poured(world, arm, q, p):
            t = world.model.frame_pose(q_alt, ee)
            np.testing.assert_allclose(t[:3, :3] @ axis, [0.0, 0.0, 1.0], atol=2e-3)
            a = np.radians(deg)
            rz = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
            np.testing.assert_allclose(t[:2, 3], cup[:2] + rz @ (hand0[:2] - cup[:2]), atol=2e-3)
            assert t[2, 3] == pytest.approx(hand0[2] + dz, abs=2e-3)
            seen.append((deg, dz))
        assert seen[0] == (0.0, 0.0) and len({d for d, _ in seen}) >= 5
        # the policy's search stops at the first one the motion's check accepts
        check = RefuseFirst(3, "tilt of 60 deg unreachable")
        policy = make_policy(joints=list(world.profile.arms[arm].joints), skill="pour")
        base = [q[world.model.index(j)] for j in world.profile.arms[arm].joints]
        policy.meta = policy.meta.model_copy(update={"target": policy.meta.target.model_copy(
            update={"mean": base, "std": [1e-4] * 6})})
        policy._mean, policy._std = np.asarray(base), np.full(6, 1e-4)
        kp = RASNetSimPolicy({"pour": policy}, gmm_mode="none").key_pose(skill, p, world, check)
        assert len(check.calls) == 4
        assert (kp.info["yaw_turned_deg"], kp.info["raised_m"]) == seen[2]
    finally:
        world.close()


def _pinned(policy, q_arm):
    """``policy`` made to propose ``q_arm`` whatever it sees (its output's scale near zero)."""
    policy.meta = policy.meta.model_copy(update={"target": policy.meta.target.model_copy(
        update={"mean": list(q_arm), "std": [1e-4] * len(q_arm)})})
    policy._mean, policy._std = np.asarray(q_arm), np.full(len(q_arm), 1e-4)
    return policy


def _expert_grasp(world, name: str, obj: str):
    """``(skill, params, arm, joints, q)``: the demonstrator's ``name`` grasp of ``obj`` in
    ``world`` with the arm on the object's side, its key configuration set in ``q``."""
    from skillgraph.sim.expert import ExpertPolicy

    skill = skills.get(name)
    arm = "right" if world.scene.pose(obj).position[1] <= 0 else "left"
    p = skill.params({"obj": obj, "arm": arm})
    joints = list(world.profile.arms[arm].joints)
    kp = ExpertPolicy().key_pose(skill, p, world, lambda *a: [])
    q = world.q_full()
    for j, v in zip(joints, kp.q_arm, strict=True):
        q[world.model.index(j)] = v
    return skill, p, arm, joints, q


@pytest.mark.sim
def test_a_low_tilted_side_grasp_off_the_axis_is_put_on_the_skills_constraints():
    """The projection of a side grasp: a proposal 3 cm low, 2.5 cm off the can's axis and
    tilted 12 degrees comes back with its approach level, the thumb's axis vertical and the
    grasp frame at ``side_grasp_height`` of the object as the camera measures it; on the
    measured axis (``project="axis"``) or where the proposal put it across the table
    (``"level"``); ``"none"`` executes the proposal as it is."""
    from skillgraph.kinematics.ik import Target
    from skillgraph.perception.geometry import describe
    from skillgraph.policy.grounding import ground
    from skillgraph.registry import load_robot
    from skillgraph.sim.expert import side_grasp_height
    from skillgraph.sim.world import SimWorld

    world = SimWorld(load_robot("humanoid"), "bar", 0)
    try:
        skill, p, arm, joints, q = _expert_grasp(world, "side_grasp", "fanta")
        frame = world.profile.arms[arm].grasp("side_grasp", "side").frame
        low = world.model.frame_pose(q, frame)
        a = np.radians(12.0)
        tilt = np.array([[1, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]])
        low[:3, :3] = low[:3, :3] @ tilt
        low[2, 3] -= 0.03
        low[:2, 3] += (0.015, -0.02)
        policy = RASNetSimPolicy()
        res = policy._arm_ik(world, arm, frame).solve(Target.pose(low), q)
        assert res.converged
        low = world.model.frame_pose(res.q, frame)
        assert abs(low[2, 2]) > 0.15                      # the proposal's approach is tilted

        obs = world.observe()
        _, mask = ground(obs.rgb, "fanta", observation=obs)
        seen = describe(mask, obs.camera_model, obs.table_z)
        want_z = side_grasp_height(world.profile, arm, obs.table_z, obs.table_z + seen.height_m)
        axis = np.array(world.scene.pose("fanta").position[:2])
        heading = lambda t: np.arctan2(t[1, 2], t[0, 2])  # noqa: E731
        out_q = {}
        for on_axis, want_xy in ((False, low[:2, 3]), (True, np.array(seen.foot_xy_m))):
            q_out, moved = policy._projected_side(world, arm, res.q, "fanta", obs,
                                                  on_axis=on_axis)
            out = world.model.frame_pose(q_out, frame)
            assert abs(out[2, 2]) < 0.02 and abs(abs(out[2, 1]) - 1.0) < 2e-4
            assert np.sign(out[2, 1]) == np.sign(low[2, 1])   # the thumb stays on its side
            assert abs(out[2, 3] - want_z) < 2e-3
            np.testing.assert_allclose(moved, out[:3, 3] - low[:3, 3], atol=2e-3)
            np.testing.assert_allclose(out[:2, 3], want_xy, atol=2e-3)
            assert abs(heading(out) - heading(low)) < np.radians(1.0)
            out_q["axis" if on_axis else "level"] = [q_out[world.model.index(j)] for j in joints]
        assert np.linalg.norm(np.array(seen.foot_xy_m) - axis) < 0.01  # the camera's axis

        # through key_pose: a network pinned to the low proposal
        q_low = [res.q[world.model.index(j)] for j in joints]
        for project, want in (("none", q_low), ("level", out_q["level"]),
                              ("axis", out_q["axis"])):
            net = _pinned(make_policy(joints=joints), q_low)
            kp = RASNetSimPolicy({"side_grasp": net}, gmm_mode="none", project=project
                                 ).key_pose(skill, p, world, lambda *a: [])
            np.testing.assert_allclose(kp.q_arm, want, atol=5e-3)
            assert (kp.info["projected_m"] is None) == (project == "none")
    finally:
        world.close()


def test_an_unknown_projection_is_refused_by_name():
    from skillgraph.errors import UnknownNameError

    with pytest.raises(UnknownNameError, match="projection"):
        RASNetSimPolicy(project="levelled")


@pytest.mark.parametrize("folder", sorted(
    p.parent for p in (Path(__file__).parents[2] / "skills" / "checkpoints").glob("*/*/config.json")))
def test_every_shipped_checkpoint_loads_for_its_robot_and_covers_its_arms(folder, monkeypatch,
                                                                          tmp_path):
    from skillgraph.policy.checkpoint import load_checkpoint
    from skillgraph.registry import load_robot

    robot, name = folder.parent.name, folder.name
    monkeypatch.chdir(tmp_path)  # no ./checkpoints: the shipped one is found
    monkeypatch.delenv(ENV_ROOTS, raising=False)
    policy = load_checkpoint(folder, expect_skill=name, expect_robot=robot)
    assert find_checkpoint(skills.get(name), robot) == folder.resolve()
    profile = load_robot(robot)
    for arm in profile.arms.values():
        assert policy.joints_for(list(arm.joints)) is not None
    assert policy.meta.dataset.seeds and (folder / "model.safetensors").stat().st_size < 8e6


def test_the_target_channel_shows_the_skills_target_param(monkeypatch):
    """A delivery's learned pose is set by where the recipient is: its target channel shows
    the hand (``Deliver.target_param = "to"``), a grasp's the object it takes."""
    import skillgraph.policy.grounding as grounding

    class Needs:
        needs_target = True
        skill = "deliver"
        contract = type("C", (), {"target": "box", "grounding": None})()

    seen = []
    monkeypatch.setattr(grounding, "target_region",
                        lambda rgb, obj, *a, **k: seen.append(obj) or np.zeros((4, 4)))
    world = FakeWorld()
    deliver, grasp, pour = skills.get("deliver"), skills.get("side_grasp"), skills.get("pour")
    RASNetSimPolicy._target(Needs(), deliver, deliver.params({"obj": "fanta", "to": "hand"}),
                            world.obs, world)
    RASNetSimPolicy._target(Needs(), grasp, grasp.params({"obj": "fanta"}), world.obs, world)
    # a pour's pose follows the cup it pours into, not the bottle in hand
    RASNetSimPolicy._target(Needs(), pour, pour.params({"obj": "bottle", "into": "cup"}),
                            world.obs, world)
    assert seen == ["hand", "fanta", "cup"]


@pytest.mark.sim
def test_the_search_hands_the_check_only_postures_clear_of_the_body_and_the_scene():
    """The turns round a refused side grasp are solved by IK that restarts while the arm's
    posture collides (the demonstrator's ``accept``): every one the check is given is clear,
    where the IK from the proposal alone gives colliding ones too."""
    import itertools

    from skillgraph.registry import load_robot
    from skillgraph.sim.world import SimWorld

    world = SimWorld(load_robot("humanoid"), "bar", 0)
    try:
        skill, p, arm, joints, q = _expert_grasp(world, "side_grasp", "fanta")
        frame = world.profile.arms[arm].grasp("side_grasp", "side").frame
        policy = RASNetSimPolicy()
        accept = policy._clear(skill, p, world)
        n = RASNetSimPolicy.MAX_CHECKED
        plain = [c[-1] for c in itertools.islice(
            policy._turned(world, arm, joints, q, frame), n)]
        clear = [c[-1] for c in itertools.islice(
            policy._turned(world, arm, joints, q, frame, accept=accept, back=0.01), n)]
        assert len(clear) >= 10
        assert all(accept[0](c) for c in clear)
        assert not all(accept[0](c) for c in plain)
    finally:
        world.close()


@pytest.mark.sim
def test_a_power_grasp_from_above_off_the_object_is_moved_over_it_as_the_camera_sees_it():
    """The projection of a power grasp from above: a proposal 2.5 cm off across the table
    comes back over the object's axis where the demonstrator puts it (toward the fingertips
    and the thumb), at the proposal's height and rotation; ``project="none"`` and ``"level"``
    leave it as it is."""
    from skillgraph.kinematics.ik import Target
    from skillgraph.perception.geometry import describe
    from skillgraph.policy.grounding import ground
    from skillgraph.registry import load_robot
    from skillgraph.sim.expert import ExpertPolicy
    from skillgraph.sim.world import SimWorld

    name, obj = "lift_up", "coke"
    world = SimWorld(load_robot("humanoid"), "bar", 0)
    try:
        skill, p, arm, joints, q = _expert_grasp(world, name, obj)
        frame = world.profile.arms[arm].ee_frame
        expert = ExpertPolicy()
        off = world.model.frame_pose(q, frame)
        off[:2, 3] += (0.02, -0.015)
        policy = RASNetSimPolicy()
        res = policy._arm_ik(world, arm, frame).solve(Target.pose(off), q)
        assert res.converged
        off = world.model.frame_pose(res.q, frame)

        obs = world.observe()
        _, mask = ground(obs.rgb, obj, observation=obs)
        foot = np.array(describe(mask, obs.camera_model, obs.table_z).foot_xy_m)
        assert np.linalg.norm(foot - world.scene.pose(obj).position[:2]) < 0.01
        # the demonstrator's offsets, in the hand's own axes
        side = expert.top_grasp_thumbward_m * expert._thumb_side(world, arm, skill.posture)
        assert side != 0.0
        want = foot + (off[:3, 0] * expert.top_grasp_ahead_m - off[:3, 1] * side)[:2]
        q_out, moved = policy._projected_top(world, arm, res.q, skill, obj, obs)
        out = world.model.frame_pose(q_out, frame)
        np.testing.assert_allclose(out[:2, 3], want, atol=2e-3)
        assert abs(out[2, 3] - off[2, 3]) < 2e-3
        np.testing.assert_allclose(out[:3, :3], off[:3, :3], atol=0.01)
        np.testing.assert_allclose(moved, out[:3, 3] - off[:3, 3], atol=2e-3)

        q_off = [res.q[world.model.index(j)] for j in joints]
        for project in ("none", "level", "axis"):
            net = _pinned(make_policy(joints=joints, skill=name), q_off)
            kp = RASNetSimPolicy({name: net}, gmm_mode="none", project=project
                                 ).key_pose(skill, p, world, lambda *a: [])
            want_q = ([q_out[world.model.index(j)] for j in joints] if project == "axis"
                      else q_off)
            np.testing.assert_allclose(kp.q_arm, want_q, atol=5e-3)
    finally:
        world.close()


@pytest.mark.sim
def test_a_pinch_off_the_tissue_is_put_on_its_top_face_as_the_camera_sees_it(monkeypatch):
    """The projection of a pinch from above: a proposal 2.5 cm off the tissue and turned 25 deg
    comes back over the face's centre as the camera measures it, at the demonstrator's pinch
    height, the fingers' axis level and along a side (or 15 or 30 deg off it); a refused
    pinch is followed by the next on the same face; ``project="none"`` checks the proposal
    as it is; a pinch skill that declares no thickness is not projected."""
    from skillgraph.kinematics.ik import Target
    from skillgraph.registry import load_robot
    from skillgraph.sim.expert import ExpertPolicy
    from skillgraph.sim.world import SimWorld

    world = SimWorld(load_robot("humanoid"), "bar", 0)
    try:
        skill, p, arm, joints, q = _expert_grasp(world, "top_pinch", "tissue")
        frame = world.profile.arms[arm].grasp("top_pinch", "top").frame
        off = world.model.frame_pose(q, frame)
        a = np.radians(-25.0)
        turn = np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])
        off[:3, :3] = turn @ off[:3, :3]
        off[:2, 3] += (0.02, -0.015)
        policy = RASNetSimPolicy()
        res = policy._arm_ik(world, arm, frame).solve(Target.pose(off), q)
        assert res.converged
        off = world.model.frame_pose(res.q, frame)

        tissue = world.scene.pose("tissue").matrix()
        side = np.arctan2(tissue[1, 0], tissue[0, 0])
        table_z = world.profile.workspace.table_height_m
        lowest = ExpertPolicy.pinch_heights_m[0]
        yaw = lambda t: np.arctan2(t[1, 0], t[0, 0])  # noqa: E731  (the fingers' axis)

        def on_the_face(q_out, dz):
            out = world.model.frame_pose(q_out, frame)
            assert np.linalg.norm(out[:2, 3] - tissue[:2, 3]) < 0.004
            assert abs(out[2, 3] - (table_z + lowest + dz)) < 1.5e-3
            assert abs(out[2, 0]) < 0.02 and out[2, 2] < -np.cos(np.radians(21))  # palm down
            rel = np.degrees(np.remainder(yaw(out) - side + np.pi / 4, np.pi / 2) - np.pi / 4)
            assert min(abs(rel - k) for k in (0, 15, -15, 30, -30)) < 1.0
            return out

        obs = world.observe()
        pinches = list(itertools.islice(policy._pinches(world, arm, res.q, skill, p, obs), 3))
        assert len(pinches) == 3
        for deg, dz, back, q_out in pinches:
            out = on_the_face(q_out, dz)
            assert back == 0.0
            assert abs(np.degrees(np.remainder(yaw(out) - yaw(off) + np.pi, 2 * np.pi) - np.pi)
                       - deg) < 1.0

        q_off = [res.q[world.model.index(j)] for j in joints]
        for project in ("none", "axis"):
            net = _pinned(make_policy(joints=joints, skill="top_pinch"), q_off)
            kp = RASNetSimPolicy({"top_pinch": net}, gmm_mode="none", project=project
                                 ).key_pose(skill, p, world, lambda *a: [])
            want = (q_off if project == "none"
                    else [pinches[0][3][world.model.index(j)] for j in joints])
            np.testing.assert_allclose(kp.q_arm, want, atol=5e-3)
            assert (kp.info["projected_m"] is None) == (project == "none")

        # refused twice: the third pinch on the face is the one taken
        net = _pinned(make_policy(joints=joints, skill="top_pinch"), q_off)
        check = RefuseFirst(2)
        kp = RASNetSimPolicy({"top_pinch": net}, gmm_mode="none").key_pose(skill, p, world,
                                                                           check)
        assert len(check.calls) == 3
        q_kp = world.q_full()
        for j, v in zip(joints, kp.q_arm, strict=True):
            q_kp[world.model.index(j)] = v
        on_the_face(q_kp, kp.info["raised_m"])

        monkeypatch.setattr(type(skill), "thickness_m", None)
        assert list(policy._pinches(world, arm, res.q, skill, p, obs)) == []
    finally:
        world.close()
