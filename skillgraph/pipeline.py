"""One request end to end: observe -> plan -> check -> execute -> verify -> report.

This is what ``skillgraph run`` drives; it is also the Python entry point::

    from skillgraph.pipeline import RunOptions, run_request
    result = run_request(RunOptions(instruction="I want Fanta", seed=3))
    assert result.report.ok
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from pathlib import Path

from pydantic import BaseModel, ConfigDict

from skillgraph import registry
from skillgraph.errors import ExecutionError, InfeasibleError, SkillGraphError
from skillgraph.planning import Plan, PlanningContext
from skillgraph.runtime import Executor, ExecutorConfig, RunReport

policies = registry.Registry("policy", "skillgraph.policies")


class RunOptions(BaseModel):
    model_config = ConfigDict(extra="forbid")
    instruction: str
    robot: str = "humanoid"  # a registered name or a path to profile.toml
    scene: str = "bar"
    seed: int = 0
    planner: str = "rule_based"
    policy: str = "expert"
    pick: str | None = None  # which candidate, when the request is ambiguous
    gui: bool = False
    record: Path | None = None  # folder for frames, a GIF, the plan and the report
    max_replans: int = 2


class RunResult(BaseModel):
    model_config = ConfigDict(arbitrary_types_allowed=True)
    options: RunOptions
    plan: Plan
    report: RunReport

    def to_dict(self) -> dict:
        return {"options": self.options.model_dump(mode="json"), "plan": self.plan.to_dict(),
                "report": self.report.model_dump(mode="json")}


Event = Callable[[str], None]


def run_request(opts: RunOptions, on_event: Event | None = None,
                on_plan: Callable[[Plan], None] | None = None) -> RunResult:
    """Run one request in simulation and return the plan and the report.

    Raises:
        ObjectNotFoundError, AmbiguousTargetError, PlanningError: the request cannot be planned
            (nothing has moved).
        InfeasibleError: every way to do a step was refused as infeasible before moving.
        ExecutionError: the graph ran but its goal was not reached.
    """
    from skillgraph.sim.world import SimWorld

    say = on_event or (lambda s: None)
    if opts.record is not None and Path(opts.record).exists() and any(Path(opts.record).iterdir()):
        raise SkillGraphError(f"--record folder {opts.record} exists and is not empty; name a new one")
    timings: dict[str, float] = {}
    t = time.perf_counter()
    robot = registry.load_robot(opts.robot)
    planner = registry.planners.get(opts.planner)()
    policy = policies.get(opts.policy)()
    frames: list = []
    world = SimWorld(robot, opts.scene, opts.seed, policy=policy, gui=opts.gui,
                     on_frame=frames.append if opts.record else None)
    timings["setup"] = time.perf_counter() - t
    try:
        t = time.perf_counter()
        obs = world.observe()
        timings["observe"] = time.perf_counter() - t
        t = time.perf_counter()
        ctx = PlanningContext(robot=robot, state=_robot_state(world), pick=opts.pick)
        plan = planner.plan(opts.instruction, obs, ctx)
        timings["plan"] = time.perf_counter() - t
        if on_plan:
            on_plan(plan)
        t = time.perf_counter()
        expected = plan.graph.validate(world.state(), registry.skills, robot)
        timings["check"] = time.perf_counter() - t
        t = time.perf_counter()
        executor = Executor(ExecutorConfig(max_replans=opts.max_replans), robot=robot, on_event=say)
        report = executor.run(plan.graph, world, planner=planner, instruction=opts.instruction,
                              context=ctx)
        timings["execute"] = time.perf_counter() - t
        t = time.perf_counter()
        missing = _goal_missing(plan, expected, world) if report.ok else []
        timings["verify"] = time.perf_counter() - t
        if missing:
            report.outcome, report.reason = "failure", "goal not reached: " + ", ".join(missing)
        report.timings = timings
        report.extra["sim_seconds"] = world.client.time_s
        result = RunResult(options=opts, plan=plan, report=report)
        if opts.record:
            _record(opts.record, result, frames, obs.rgb)
        if not report.ok:
            _raise_for(report)
        return result
    finally:
        world.close()


def plan_request(opts: RunOptions):
    """Observe and plan only: returns (plan, the state the graph should leave). Nothing moves."""
    from skillgraph.sim.world import SimWorld

    robot = registry.load_robot(opts.robot)
    planner = registry.planners.get(opts.planner)()
    world = SimWorld(robot, opts.scene, opts.seed)
    try:
        t = time.perf_counter()
        plan = planner.plan(opts.instruction, world.observe(),
                            PlanningContext(robot=robot, state=_robot_state(world), pick=opts.pick))
        plan.seconds = time.perf_counter() - t
        final = plan.graph.validate(world.state(), registry.skills, robot)
        return plan, final
    finally:
        world.close()


def _robot_state(world):
    """What the robot knows about itself before planning: which hands are empty."""
    from skillgraph.predicates import HandEmpty, State

    return State(p for p in world.state() if isinstance(p, HandEmpty))


def _goal_missing(plan: Plan, expected, world) -> list[str]:
    """Lasting results the graph promised (deliveries, pours) that do not hold in the world."""
    from skillgraph.predicates import Delivered, Inside, Poured, Shaken

    live = world.state()
    goals = [p for p in expected if isinstance(p, (Delivered, Poured, Inside, Shaken))]
    return [str(p) for p in goals if p not in live]


def _raise_for(report: RunReport) -> None:
    refusals = [a for n in report.nodes for a in n.attempts if a.status == "refused"]
    moved = any(a.status != "refused" for n in report.nodes for a in n.attempts)
    if refusals and not moved:
        raise InfeasibleError("the request", [f"{a.invocation}: {a.reason}" for a in refusals[-2:]])
    raise ExecutionError(report.reason)


def _record(folder: Path, result: RunResult, frames: list, first) -> None:
    """Frames as PNG, an animated GIF, the plan and the report; written to a temp dir, then moved."""
    import shutil
    import tempfile

    import cv2
    import imageio.v2 as imageio

    folder = Path(folder)
    folder.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=".record-", dir=folder.parent))
    try:
        cv2.imwrite(str(tmp / "observation.png"), first[:, :, ::-1])
        (tmp / "frames").mkdir()
        for i, f in enumerate(frames):
            cv2.imwrite(str(tmp / "frames" / f"{i:04d}.png"), f[:, :, ::-1])
        if frames:
            imageio.mimsave(tmp / "run.gif", frames[::2], duration=0.2, loop=0)
        (tmp / "plan.json").write_text(json.dumps(result.plan.to_dict(), indent=2, default=str))
        (tmp / "report.json").write_text(json.dumps(result.to_dict()["report"], indent=2, default=str))
        from skillgraph.render import draw_png

        draw_png(result.plan.graph, tmp / "graph.png", title=result.options.instruction)
        if folder.exists():  # empty (checked before the run)
            folder.rmdir()
        tmp.rename(folder)
    except Exception:
        shutil.rmtree(tmp, ignore_errors=True)
        raise


__all__ = ["RunOptions", "RunResult", "plan_request", "policies", "run_request"]
