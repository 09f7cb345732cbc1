"""Benchmarks that print tables: the scripted expert's success, and the speed of each stage.

``skillgraph bench expert`` runs every (skill, object) pair the expert covers over seeded,
randomized scenes and counts physical successes (the executor verifies each skill's effects on
the live simulation: lifted >= 5 cm and held 1 s, delivered within 5 cm of the hand and released,
>= 80% of the water in the cup). ``skillgraph bench speed`` times planning, IK, smoothing,
simulation, rendering and a whole run, each beside a baseline measured in the same process.
"""

from __future__ import annotations

import time
from concurrent.futures import ProcessPoolExecutor
from typing import NamedTuple

import numpy as np


class Case(NamedTuple):
    """One (skill, object) pair: ``graph`` is the skill chain, the last node is the one scored."""

    name: str
    scene: str
    obj: str
    chain: tuple[str, ...]
    obstacle: bool = False  # an obstacle beside the object blocks its side approach


CASES: list[Case] = [
    Case("side_grasp/fanta", "bar", "fanta", ("side_grasp",)),
    Case("side_grasp/sprite", "bar", "sprite", ("side_grasp",)),
    Case("lift_up/coke", "bar", "coke", ("lift_up",)),
    Case("lift_up/fanta (side blocked)", "bar", "fanta", ("lift_up",), obstacle=True),
    Case("top_pinch/tissue", "bar", "tissue", ("top_pinch",)),
    Case("deliver/fanta", "bar", "fanta", ("side_grasp", "deliver")),
    Case("deliver/coke", "bar", "coke", ("lift_up", "deliver")),
    Case("deliver/tissue", "bar", "tissue", ("top_pinch", "deliver")),
    Case("pour/bottle", "pour", "bottle", ("side_grasp", "pour")),
    # zero-shot objects (no demonstrations): the coke upright here, the spray bottle
    Case("side_grasp/coke (upright)", "zero_shot", "coke", ("side_grasp",)),
    Case("side_grasp/spray", "zero_shot", "spray", ("side_grasp",)),
    # the side grasp's third zero-shot test: an offered hand, clasped and held for a second
    Case("handshake/hand", "handshake", "hand", ("handshake",)),
]


class Trial(NamedTuple):
    case: str
    seed: int
    ok: bool  # the scored (last) node succeeded
    prereq_ok: bool  # every node before it succeeded
    wall_s: float
    sim_s: float
    reason: str


def _graph(case: Case, arm: str, other_arm: bool = False):
    """The case's chain with one arm; ``other_arm``: the first node may fall back to the other
    arm (as the planner offers for objects in the middle strip both arms reach)."""
    from skillgraph.graph import SkillGraph

    g = SkillGraph()
    prev = None
    for i, skill in enumerate(case.chain):
        params = {"obj": case.obj, "arm": arm}
        if skill == "pour":
            params["into"] = "cup"
        alts = []
        if i == 0 and other_arm:
            alts = [(skill, {**params, "arm": "left" if arm == "right" else "right"})]
        prev = g.add(skill, params, alternatives=alts, after=[prev] if prev else [])
    return g


def case_world(case: Case, profile, seed: int, policy):
    """The case's seeded scene (with its obstacle, if any) as a SimWorld driven by ``policy``."""
    from skillgraph.sim.scene import scene_spec
    from skillgraph.sim.world import SimWorld

    spec = scene_spec(case.scene)
    if case.obstacle:
        spec = spec.with_obstacle(case.obj)
    return SimWorld(profile, spec, seed, policy=policy)


def case_graph(case: Case, world, across: bool = True):
    """The case's chain on the arm the planner would choose in ``world``: for a delivery, the
    recipient's arm where the object is within the planner's ``direct_reach_m`` of the middle
    (``across``), else the arm on the object's side and a pass (put down in the middle, taken by
    the recipient's arm), as the planner re-plans once a reach across is refused."""
    from skillgraph_planners.rule_based import RuleBasedConfig

    config = RuleBasedConfig()
    y = world.scene.pose(case.obj).position[1]
    arm = "right" if y <= 0 else "left"
    hand = world.human_hand()
    middle = abs(y) <= config.shared_reach_m  # the strip both arms reach
    direct = across and (config.direct_reach_m is None or abs(y) <= config.direct_reach_m)
    single = len(case.chain) == 1
    recipient = None
    if "deliver" in case.chain and hand is not None:
        recipient = "right" if world.scene.pose(hand).position[1] <= 0 else "left"
    if recipient is not None and (middle or direct):
        arm = recipient  # as the planner does
    if recipient is not None and arm != recipient:  # pass it over: put it down in the middle
        from skillgraph.graph import SkillGraph

        g = SkillGraph()
        first, *rest = case.chain
        prev = g.add(first, {"obj": case.obj, "arm": arm})
        from skillgraph.registry import skills

        approach = getattr(skills.get(first), "approach", "side")
        prev = g.add("place", {"obj": case.obj, "arm": arm, "region": "middle", "toward": recipient,
                               "approach": approach, "then": first}, after=[prev])
        prev = g.add(first, {"obj": case.obj, "arm": recipient}, after=[prev])
        for skill in rest:
            prev = g.add(skill, {"obj": case.obj, "arm": recipient}, after=[prev])
        return g
    return _graph(case, arm, other_arm=single and middle)


def _refused_first(report) -> bool:
    """Whether the run stopped at its first node with every attempt refused (nothing moved)."""
    first = report.nodes[0] if report.nodes else None
    return (first is not None and first.status != "success" and bool(first.attempts)
            and all(a.status == "refused" for a in first.attempts))


def execute_case(case: Case, world, executor, graph=None):
    """Run ``graph`` (default: :func:`case_graph`) in ``world``; a reach across refused before
    anything moved is run again as a pass, the planner's re-plan. Returns the last report."""
    g = case_graph(case, world) if graph is None else graph
    report = executor.run(g, world)
    if _refused_first(report):
        passed = case_graph(case, world, across=False)
        arms = [n.params.get("arm") for n in g.nodes()]
        if [n.params.get("arm") for n in passed.nodes()] != arms:
            report = executor.run(passed, world)
    return report


def run_trial(case: Case, seed: int, robot: str = "humanoid") -> Trial:
    """One seeded trial of one case, in this process."""
    from skillgraph.registry import load_robot
    from skillgraph.runtime import Executor, ExecutorConfig
    from skillgraph.sim.expert import ExpertPolicy

    profile = load_robot(robot)
    t0 = time.perf_counter()
    world = case_world(case, profile, seed, ExpertPolicy())
    try:
        report = execute_case(case, world, Executor(ExecutorConfig(max_attempts=1, max_replans=0),
                                                    robot=profile))
        ok = report.nodes[-1].status == "success"
        pre = all(n.status == "success" for n in report.nodes[:-1])
        return Trial(case.name, seed, ok, pre, time.perf_counter() - t0, world.client.time_s,
                     report.reason)
    except Exception as e:  # a crash is a failed trial, with its reason
        return Trial(case.name, seed, False, False, time.perf_counter() - t0, 0.0,
                     f"{type(e).__name__}: {e}")
    finally:
        world.close()


def _run(args):
    return run_trial(*args)


def bench_expert(cases: list[Case], trials: int, first_seed: int = 1000, workers: int = 2,
                 robot: str = "humanoid", progress=None) -> list[Trial]:
    """Every case over seeds ``first_seed .. first_seed + trials - 1``."""
    jobs = [(c, first_seed + k, robot) for c in cases for k in range(trials)]
    out: list[Trial] = []
    if workers <= 1:
        for j in jobs:
            out.append(run_trial(*j))
            if progress:
                progress(out[-1])
        return out
    with ProcessPoolExecutor(workers) as pool:
        for t in pool.map(_run, jobs, chunksize=1):
            out.append(t)
            if progress:
                progress(t)
    return out


def summarize(trials: list[Trial]) -> list[dict]:
    rows = []
    for name in dict.fromkeys(t.case for t in trials):
        ts = [t for t in trials if t.case == name]
        scored = [t for t in ts if t.prereq_ok]
        ok = sum(t.ok for t in scored)
        reasons: dict[str, int] = {}
        for t in ts:
            if not t.ok:
                key = t.reason.split(";")[0][:90]
                reasons[key] = reasons.get(key, 0) + 1
        rows.append({
            "case": name, "trials": len(ts), "scored": len(scored), "success": ok,
            "rate": ok / len(scored) if scored else float("nan"),
            "wall_s": float(np.mean([t.wall_s for t in ts])),
            "top_failure": max(reasons, key=reasons.get) if reasons else "",
        })
    return rows


def bench_speed(repeats: int = 5, robot: str = "humanoid") -> list[dict]:
    """Per-stage timings, each with a baseline measured in the same process."""
    from skillgraph.kinematics.ik import ArmIK, Target
    from skillgraph.kinematics.smoothing import smooth
    from skillgraph.planning import PlanningContext
    from skillgraph.registry import load_robot, planners
    from skillgraph.sim.client import SimClient
    from skillgraph.sim.world import SimWorld

    profile = load_robot(robot)
    rows = []

    def timed(fn, n=repeats):
        ts = []
        for _ in range(n):
            t = time.perf_counter()
            fn()
            ts.append(time.perf_counter() - t)
        return float(np.median(ts))

    planner = planners.get("rule_based")()
    plans = []
    for seed in range(1, 10):  # planning time depends on the scene: the median over several
        w = SimWorld(profile, "bar", seed)
        obs = w.observe()
        plans.append(timed(lambda obs=obs: planner.plan("I want Fanta", obs, PlanningContext())))
        w.close()
    world = SimWorld(profile, "bar", 0)
    obs = world.observe()
    plans.append(timed(lambda: planner.plan("I want Fanta", obs, PlanningContext())))
    plan_s = float(np.median(plans))
    render_s = timed(lambda: world.observe())
    render_small = timed(lambda: world.observe((320, 240)))
    rows.append({"stage": "plan 'I want Fanta' (rule-based, 640x480, 10 bar scenes)", "seconds": plan_s,
                 "baseline": "render 640x480", "baseline_s": render_s})
    rows.append({"stage": "render 320x240", "seconds": render_small, "baseline": "render 640x480",
                 "baseline_s": render_s})
    model = world.model
    ik = ArmIK(model, "right")
    rng = np.random.default_rng(0)
    qs = [model.random_q(rng, ik.joints, model.home_q()) for _ in range(20)]
    targets = [Target.pose(model.frame_pose(q, ik.ee_frame)) for q in qs]
    ik_s = timed(lambda: [ik.solve(t, model.home_q()) for t in targets]) / len(targets)
    fk_s = timed(lambda: [model.frame_pose(q, ik.ee_frame) for q in qs]) / len(qs)
    rows.append({"stage": "IK solve (placo, random reachable pose)", "seconds": ik_s,
                 "baseline": "forward kinematics", "baseline_s": fk_s})
    joints = list(ik.joints)
    a = model.home_q()[model.indices(joints)]
    sm_s = timed(lambda: smooth(profile, joints, [a, a + 0.8, a - 0.3]))
    rows.append({"stage": "ruckig smoothing (2 segments, 6 joints)", "seconds": sm_s,
                 "baseline": "IK solve", "baseline_s": ik_s})
    n = 240
    step_s = timed(lambda: world.client.step(n)) / n
    with SimClient() as empty:
        empty_s = timed(lambda: empty.step(n)) / n
    rows.append({"stage": "simulation step (robot + bar scene)", "seconds": step_s,
                 "baseline": "empty world step", "baseline_s": empty_s,
                 "note": f"{1 / step_s:.0f} steps/s"})
    world.close()
    return rows


# The end-to-end requests: planned from the pixels, executed by the expert.
REQUESTS: tuple[str, ...] = ("I want Fanta", "I want Sprite", "Give me a tissue",
                             "Hand me the squashed Coke")


class RequestRun(NamedTuple):
    request: str
    seed: int
    ok: bool
    plan: str  # the skill chain, or "" if planning refused
    wall_s: float
    reason: str


def run_one_request(request: str, seed: int, robot: str = "humanoid", scene: str = "bar") -> RequestRun:
    """``skillgraph run REQUEST --seed SEED --scene SCENE`` in this process: success = every node
    succeeded."""
    from skillgraph.errors import SkillGraphError
    from skillgraph.pipeline import RunOptions, run_request

    t0 = time.perf_counter()
    try:
        res = run_request(RunOptions(instruction=request, seed=seed, robot=robot, scene=scene))
    except SkillGraphError as e:
        return RequestRun(request, seed, False, "", time.perf_counter() - t0, str(e))
    except Exception as e:  # a crash fails its run, with its reason, as run_trial does: one
        # seed's bug must not take down a benchmark of many (the row says which seed)
        return RequestRun(request, seed, False, "", time.perf_counter() - t0,
                          f"crashed: {type(e).__name__}: {e}")
    chain = " -> ".join(n.invocation.split("(")[0] for n in res.report.nodes)
    return RequestRun(request, seed, res.report.ok, chain, time.perf_counter() - t0,
                      res.report.reason)


def _run_request(args):
    return run_one_request(*args)


def bench_requests(requests, seeds, workers: int = 2, robot: str = "humanoid",
                   progress=None, scene: str = "bar") -> list[RequestRun]:
    """Every request over every seed (the README's ``run`` command, in worker processes)."""
    jobs = [(r, s, robot, scene) for r in requests for s in seeds]
    out: list[RequestRun] = []
    if workers <= 1:
        for j in jobs:
            out.append(run_one_request(*j))
            if progress:
                progress(out[-1])
        return out
    with ProcessPoolExecutor(workers) as pool:
        for r in pool.map(_run_request, jobs, chunksize=1):
            out.append(r)
            if progress:
                progress(r)
    return out


def bench_run(request: str = "I want Fanta", seeds: range = range(3), robot: str = "humanoid") -> dict:
    """Wall time of whole runs (observe -> report), against the simulated time they cover."""
    from skillgraph.pipeline import RunOptions, run_request
    from skillgraph.errors import SkillGraphError

    walls, sims, oks = [], [], 0
    for s in seeds:
        t = time.perf_counter()
        try:
            r = run_request(RunOptions(instruction=request, seed=s, robot=robot))
            oks += r.report.ok
            sims.append(r.report.extra.get("sim_seconds", 0.0))
        except SkillGraphError:
            sims.append(float("nan"))
        walls.append(time.perf_counter() - t)
    return {"stage": f"run {request!r}", "seconds": float(np.median(walls)),
            "baseline": "simulated time", "baseline_s": float(np.nanmedian(sims)),
            "note": f"{oks}/{len(list(seeds))} succeeded"}
