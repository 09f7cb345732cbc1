"""The scripted expert on seeded scenes: each skill's physical outcome, checked in the simulation.

Slow (each trial simulates several seconds); the figures over many seeds come from
``skillgraph bench expert``. Seeds were taken in order from the benchmark's range, none chosen.
"""

import itertools

import numpy as np
import pytest

from skillgraph.bench import CASES, case_graph, case_world, run_trial
from skillgraph.graph import SkillGraph
from skillgraph.predicates import ApproachClear
from skillgraph.registry import load_robot
from skillgraph.runtime import Executor, ExecutorConfig
from skillgraph.sim.expert import ExpertPolicy
from skillgraph.sim.predicates import Thresholds, approaches_at

CASE = {c.name: c for c in CASES}


def test_approaches_at_geometry():
    th = Thresholds()
    p = np.array([0.45, 0.0])
    assert approaches_at(p, [], th) == (True, True)
    assert approaches_at(p, [np.array([0.45, 0.2])], th) == (True, True)
    # 8 cm to the side: too close for a hand from the side, fine from above
    assert approaches_at(p, [np.array([0.45, 0.08])], th) == (False, True)
    # 12 cm away but between the object and the robot: in the side corridor
    assert approaches_at(p, [np.array([0.33, 0.0])], th) == (False, True)
    assert approaches_at(p, [np.array([0.47, 0.01])], th) == (False, False)
    # in the corridor but low (a 2 cm tissue): the hand passes over it; a can there blocks
    assert approaches_at(p, [np.array([0.33, 0.0, 0.02])], th) == (True, True)
    assert approaches_at(p, [np.array([0.33, 0.0, 0.12])], th) == (False, True)
    # low and right beside it: the side grasp closes above it; from the top it is in the way
    assert approaches_at(p, [np.array([0.45, 0.08, 0.02])], th) == (True, True)
    assert approaches_at(p, [np.array([0.47, 0.01, 0.02])], th) == (True, False)


def test_place_promises_a_graspable_object():
    """A pass from one hand to the other validates symbolically: place's effects are what the
    second grasp needs."""
    from skillgraph.predicates import HandEmpty, OnTable, Present, ShapeIs, State, Upright

    g = SkillGraph()
    a = g.add("side_grasp", {"obj": "fanta", "arm": "left"})
    b = g.add("place", {"obj": "fanta", "arm": "left", "toward": "right", "then": "side_grasp"},
              after=[a])
    c = g.add("side_grasp", {"obj": "fanta", "arm": "right"}, after=[b])
    g.add("deliver", {"obj": "fanta", "arm": "right"}, after=[c])
    state = State({HandEmpty("left"), HandEmpty("right"), OnTable("fanta"), Upright("fanta"),
                   ShapeIs("fanta", "cylindrical"), ApproachClear("fanta", "side"), Present("hand")})
    g.validate(state)


@pytest.mark.slow
@pytest.mark.sim
@pytest.mark.parametrize("seed", [1000, 1001, 1002])
def test_lift_up_lifts_the_squashed_can(seed):
    t = run_trial(CASE["lift_up/coke"], seed)
    assert t.ok, t.reason


@pytest.mark.sim
@pytest.mark.parametrize("obj", ["coke", "fanta"])
def test_a_top_power_grasp_holds_the_can_toward_the_closed_thumb(obj):
    """The grasp frame of every lift_up candidate is set off from the can's axis so that the can
    lies toward the side of the palm the closed thumb's tip is on (mirrored between the hands):
    the squashed can 2 cm that way and 1 cm behind the frame, toward the wrist; a tall can,
    which the hand wraps round its top, 1 cm that way."""
    from types import SimpleNamespace

    from skillgraph.registry import skills
    from skillgraph.sim.motion import _with_posture
    from skillgraph.sim.world import SimWorld

    w = SimWorld(load_robot("humanoid"), "bar", 1004)
    try:
        skill, expert = skills.get("lift_up"), ExpertPolicy()
        tall = obj == "fanta"
        ahead = 0.0 if tall else expert.top_grasp_ahead_m
        thumbward = expert.tall_grasp_thumbward_m if tall else expert.top_grasp_thumbward_m
        assert thumbward > 0.005
        centre = np.array(w.scene.pose(obj).position)
        sides = {}
        for arm in ("right", "left"):
            side = sides[arm] = expert._thumb_side(w, arm, skill.posture)
            q = _with_posture(w, w.model.home_q(), arm, skill.posture)
            grasp = w.model.frame_pose(q, w.profile.arms[arm].ee_frame)
            thumb = np.linalg.inv(grasp) @ w.model.frame_pose(q, f"{arm[0]}_thumb_distal")[:, 3]
            assert np.sign(thumb[1]) == side          # the closed thumb's tip is on that side
            params = SimpleNamespace(obj=obj, arm=arm)
            for _, pose in itertools.islice(expert.grasp_candidates(skill, params, w), 60):
                x, y = pose[:3, 0], pose[:3, 1]   # toward the fingertips; across the palm
                off = ahead * x - side * thumbward * y
                np.testing.assert_allclose(pose[:2, 3] - centre[:2], off[:2], atol=1e-9)
                assert side * (centre - pose[:3, 3])[:2] @ y[:2] > 0.74 * thumbward  # rolled <= 30 deg
        assert sides == {"right": -1.0, "left": 1.0}
    finally:
        w.close()


@pytest.mark.slow
@pytest.mark.sim
def test_a_top_power_grasp_is_searched_again_centred_when_no_offset_pose_is_accepted():
    from types import SimpleNamespace

    from skillgraph.registry import skills
    from skillgraph.sim.world import SimWorld

    w = SimWorld(load_robot("humanoid"), "bar", 1004)
    try:
        skill, expert = skills.get("lift_up"), ExpertPolicy()
        centre = np.array(w.scene.pose("coke").position)
        arm = "right" if centre[1] <= 0 else "left"
        ee = w.profile.arms[arm].ee_frame

        def across(q_arm):  # the can's offset across the palm, at the key pose
            q = w.q_full()
            for j, v in zip(w.profile.arms[arm].joints, q_arm, strict=True):
                q[w.model.index(j)] = v
            pose = w.model.frame_pose(q, ee)
            return abs((centre - pose[:3, 3])[:2] @ pose[:2, 1])

        def centred_only(arm_, frame, target, q_key):
            q_arm = [q_key[w.model.index(j)] for j in w.profile.arms[arm].joints]
            return ["held off the palm's middle"] if across(q_arm) > 0.01 else []

        params = SimpleNamespace(obj="coke", arm=arm)
        assert across(expert.key_pose(skill, params, w, lambda *a: []).q_arm) > 0.015
        assert across(expert.key_pose(skill, params, w, centred_only).q_arm) < 0.003
        assert not expert._centred          # the next search starts held toward the thumb
    finally:
        w.close()


@pytest.mark.slow
@pytest.mark.sim
@pytest.mark.parametrize("seed", [1002, 1004])
def test_the_squashed_can_stays_in_the_hand_held_still_and_tipped(seed):
    """Lifted, held still for 3 s, then the palm tipped 34 deg about the wrist each way: with
    the can centred between the palm's edges the hand lost it in the hold (1004) or the first
    tip (1002)."""
    _held_still_and_tipped("lift_up/coke", seed, hold_s=3.0)


@pytest.mark.slow
@pytest.mark.sim
@pytest.mark.parametrize("seed", [1001, 1013])
def test_a_tall_can_taken_from_above_stays_in_the_hand_held_still_and_tipped(seed):
    """The same for the Fanta the hand wraps round its top, held 10 s first: centred, it crept
    out in the wrist's second (1013) or third (1001) tip."""
    _held_still_and_tipped("lift_up/fanta (side blocked)", seed, hold_s=10.0)


def _held_still_and_tipped(case_name: str, seed: int, hold_s: float) -> None:
    from skillgraph.predicates import Holding

    case = CASE[case_name]
    profile = load_robot("humanoid")
    w = case_world(case, profile, seed, ExpertPolicy())
    try:
        report = Executor(ExecutorConfig(max_attempts=1, max_replans=0), robot=profile).run(
            case_graph(case, w), w)
        assert report.ok, report.reason
        (arm,) = [p.arm for p in w.state() if isinstance(p, Holding)]
        joints = profile.arms[arm].joints
        for wrist_pitch, seconds in ((0.0, hold_s), (0.6, 1.5), (-0.6, 1.5), (-0.6, 1.5), (0.6, 1.5)):
            q0 = w.robot.q_array(joints)
            goal = q0 + np.r_[0, 0, 0, 0, 0, wrist_pitch]
            n = round(seconds * profile.control_rate_hz)
            for k in range(1, n + 1):
                w.robot.command(dict(zip(joints, q0 + (goal - q0) * k / n, strict=True)))
                w.step(1)
            assert Holding(arm, case.obj) in w.state(), (wrist_pitch, seconds)
    finally:
        w.close()


@pytest.mark.slow
@pytest.mark.sim
def test_top_pinch_lifts_the_tissue():
    """Seed 1008 (one scene of the benchmark's range, a regression check, not a rate): the tips
    close digit by digit and the tissue comes up between thumb and index."""
    t = run_trial(CASE["top_pinch/tissue"], 1008)
    assert t.ok, t.reason


@pytest.mark.slow
@pytest.mark.sim
def test_lift_up_takes_a_can_whose_side_is_blocked():
    t = run_trial(CASE["lift_up/fanta (side blocked)"], 1000)
    assert t.ok, t.reason


@pytest.mark.slow
@pytest.mark.sim
def test_pour_fills_the_cup():
    """Seed 1001: a regression check of one scene, not a rate (the rate is the benchmark's, in
    the README). Before the bottle kept its shoulder and neck and the mouth led the cup, it
    spilled (24 of 30 drops needed)."""
    t = run_trial(CASE["pour/bottle"], 1001)
    assert t.ok, t.reason


@pytest.mark.sim
def test_the_bench_reaches_across_first_and_passes_once_that_is_refused():
    """deliver/fanta seed 1004 (the Fanta on the left): the right arm's chain first; once its
    first node is refused before anything moved, the pass."""
    from skillgraph.bench import _refused_first
    from skillgraph.runtime import AttemptReport, NodeReport, RunReport

    case = CASE["deliver/fanta"]
    world = case_world(case, load_robot("humanoid"), 1004, ExpertPolicy())
    try:
        direct = case_graph(case, world)
        passed = case_graph(case, world, across=False)
    finally:
        world.close()
    assert [(direct.node(n).skill, direct.node(n).params["arm"]) for n in direct.order()] == [
        ("side_grasp", "right"), ("deliver", "right")]
    arms = [passed.node(n).params["arm"] for n in passed.order()]
    assert arms == ["left", "left", "right", "right"]
    refused = AttemptReport(invocation="side_grasp(obj=fanta, arm=right)", status="refused",
                            seconds=0.1, reason="infeasible")
    moved = refused.model_copy(update={"status": "failure"})
    report = RunReport(outcome="failure", nodes=[NodeReport(
        id="n0", invocation=refused.invocation, status="failure", attempts=[refused])])
    assert _refused_first(report)
    report.nodes[0].attempts.append(moved)
    assert not _refused_first(report)


def test_a_request_that_crashes_is_a_failed_run_with_its_reason(monkeypatch):
    """One seed's bug fails that run (the row names it) instead of ending the benchmark."""
    import skillgraph.pipeline
    from skillgraph.bench import run_one_request

    def crash(opts):
        raise IndexError("list index out of range")

    monkeypatch.setattr(skillgraph.pipeline, "run_request", crash)
    r = run_one_request("I want Fanta", 3, robot="desktop")
    assert (r.seed, r.ok, r.plan) == (3, False, "")
    assert r.reason == "crashed: IndexError: list index out of range"


@pytest.mark.slow
@pytest.mark.sim
def test_left_object_is_passed_to_the_right_hand_and_delivered():
    """Seed 1004 puts the Fanta on the left: grasp left, put it down in the middle, grasp right,
    deliver (the pass, as after a refused reach across); the can stands upright between the two
    grasps."""
    case = CASE["deliver/fanta"]
    profile = load_robot("humanoid")
    world = case_world(case, profile, 1004, ExpertPolicy())
    try:
        direct = case_graph(case, world)  # what the bench tries first: the right arm across
        assert direct.node(direct.order()[0]).params["arm"] == "right"
        g = case_graph(case, world, across=False)
        assert [g.node(n).skill for n in g.order()] == ["side_grasp", "place", "side_grasp", "deliver"]
        report = Executor(ExecutorConfig(max_attempts=1, max_replans=0), robot=profile).run(g, world)
        assert all(n.status == "success" for n in report.nodes), report.reason
        hand = np.array(world.scene.pose("hand").position)
        assert np.linalg.norm(np.array(world.scene.pose("fanta").position)[:2] - hand[:2]) < 0.08
    finally:
        world.close()


def test_the_nominal_grasp_is_the_first_candidate_whatever_is_in_the_way():
    from types import SimpleNamespace

    from skillgraph.registry import skills
    from skillgraph.sim.scene import scene_spec
    from skillgraph.sim.world import SimWorld

    # a wall in front of the can: the demonstrator turns away from it, its nominal (clutter-
    # free) grasp, the learned policy's training target, stays the comfortable first candidate
    w = SimWorld(load_robot("humanoid"), scene_spec("bar").with_obstacle("fanta"), 3)
    try:
        arm = "right" if w.scene.pose("fanta").position[1] <= 0 else "left"
        params = SimpleNamespace(obj="fanta", arm=arm)
        skill, expert = skills.get("side_grasp"), ExpertPolicy()
        first = next(iter(expert.grasp_candidates(skill, params, w)))[1]
        nominal = expert.nominal_key_pose(skill, params, w)
        q = w.q_full()
        for j, v in zip(w.profile.arms[arm].joints, nominal.q_arm, strict=True):
            q[w.model.index(j)] = v
        got = w.model.frame_pose(q, w.profile.arms[arm].ee_frame)
        assert np.linalg.norm(got[:3, 3] - first[:3, 3]) < 0.002
        assert np.degrees(np.arccos(np.clip((np.trace(got[:3, :3].T @ first[:3, :3]) - 1) / 2,
                                            -1, 1))) < 1.0
        taken = expert.key_pose(skill, params, w, lambda *a: [])
        assert np.abs(taken.q_arm - nominal.q_arm).max() > 0.1  # it did turn away
    finally:
        w.close()


@pytest.mark.parametrize(("seed", "arm"), [(7, "right"), (16, "left")])
def test_the_nominal_grasp_stays_on_the_hanging_arms_ik_branch(seed, arm):
    """Straight from the arm as it is before any restart: on these seeds the first candidate's
    restarts had landed on another branch (shoulder roll +0.4, wrist roll +1.2 rad, where the
    other 38 of the 40 humanoid demonstrations have -0.2..-0.7 and -0.9..-1.3), a label no
    regressor fits beside its neighbours."""
    from types import SimpleNamespace

    from skillgraph.registry import skills
    from skillgraph.sim.world import SimWorld

    w = SimWorld(load_robot("humanoid"), "bar", seed)
    try:
        params = SimpleNamespace(obj="fanta", arm=arm)
        skill, expert = skills.get("side_grasp"), ExpertPolicy()
        q = dict(zip(w.profile.arms[arm].joints, expert.nominal_key_pose(skill, params, w).q_arm,
                     strict=True))
        side = arm[0]
        assert -0.8 < q[f"{side}_shoulder_roll"] < -0.1 and -1.5 < q[f"{side}_wrist_roll"] < -0.8
    finally:
        w.close()
