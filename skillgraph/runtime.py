"""The executor: runs a validated skill graph on a world, verifies every node, recovers.

For each node in execution order: check its preconditions on the live state, run its behaviour to
completion, verify its effects on the live state. A failed attempt is retried up to
``max_attempts``; a refused or exhausted node falls to its alternatives; when those fail too, the
planner is asked for a new graph from the current state (recovery at the failed node, not a
restart). Everything lands in a :class:`RunReport`.

A refusal is remembered with the world's :meth:`~skillgraph.world.World.fingerprint`: a
re-plan that offers the same invocation from the same state is answered from the memo, not
searched again ("Hand me the squashed Coke" seed 12: a refused delivery, offered again by
both re-plans with nothing moved, searched for 8 min each time).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Literal

from pydantic import BaseModel, Field

from skillgraph.errors import ExecutionError, SkillGraphError
from skillgraph.graph import Invocation, SkillGraph
from skillgraph.planning import Failure, Planner, PlanningContext
from skillgraph.predicates import Not
from skillgraph.world import Status, World


class ExecutorConfig(BaseModel):
    max_attempts: int = Field(default=2, ge=1)  # per invocation: the first try plus retries
    max_replans: int = Field(default=2, ge=0)  # new graphs asked of the planner per run
    max_ticks: int = Field(default=200_000, ge=1)  # per attempt, a guard against a stuck behaviour


class AttemptReport(BaseModel):
    invocation: str
    status: Literal["success", "failure", "refused"]
    seconds: float
    reason: str = ""
    feedback: str = ""


class NodeReport(BaseModel):
    id: str
    invocation: str  # what finally ran (an alternative, when the primary failed)
    status: Literal["success", "failure", "skipped"]
    attempts: list[AttemptReport] = []
    seconds: float = 0.0
    reason: str = ""


class RunReport(BaseModel):
    outcome: Literal["success", "failure"]
    nodes: list[NodeReport] = []
    replans: int = 0
    reason: str = ""
    seconds: float = 0.0
    final_state: list[str] = []
    timings: dict[str, float] = {}  # per stage, seconds (filled by the caller: observe, plan, ...)
    extra: dict = {}

    @property
    def ok(self) -> bool:
        return self.outcome == "success"


Event = Callable[[str], None]


class Executor:
    """Runs graphs on worlds. ``on_event`` receives one line per thing worth telling a user."""

    def __init__(self, config: ExecutorConfig | None = None, skills=None, robot=None,
                 on_event: Event | None = None):
        if skills is None:
            from skillgraph.registry import skills
        self.config, self.skills, self.robot = config or ExecutorConfig(), skills, robot
        self.on_event = on_event or (lambda s: None)
        self._refused: dict[tuple, str] = {}  # (invocation, world fingerprint) -> why

    def run(self, graph: SkillGraph, world: World, planner: Planner | None = None,
            instruction: str = "", context: PlanningContext | None = None) -> RunReport:
        t_start = time.perf_counter()
        graph.validate(world.state(), self.skills, self.robot)
        self._refused = {}  # a memo per run: another world may hold another policy
        report = RunReport(outcome="success")
        done: list[Invocation] = []
        failures: list[Failure] = []
        queue = graph.order()
        while queue:
            node_id = queue.pop(0)
            node = graph.node(node_id)
            nrep, ran, tried = self._run_node(node_id, node, world)
            report.nodes.append(nrep)
            if ran is not None:
                done.append(ran)
                # a failure is evidence about the object where it was: once a node has moved
                # it (picked it up, put it down), what failed there no longer rules a skill
                # or an arm out (a pass leaves it where the refused arm reaches; a puck
                # dropped near the human's hand may be picked up again there)
                moved = ran.params.get("obj")
                if moved is not None:
                    failures = [f for f in failures if f.invocation.params.get("obj") != moved]
                continue
            # every way the node had, each with why it failed: a re-plan that only heard of the
            # first one chose a refused alternative again (tissue seed 14)
            failures.extend(Failure(node=node_id, invocation=inv, reason=why, refused=refused)
                            for inv, why, refused in tried)
            if planner is None or report.replans >= self.config.max_replans:
                why = "no planner to recover with" if planner is None else (
                    f"gave up after {report.replans} re-plans")
                return self._finish(report, world, t_start, queue, graph,
                                    f"node {node_id} failed: {nrep.reason}; {why}")
            report.replans += 1
            for line in world.recover():
                self.on_event(line)
            self.on_event(f"re-planning from the current state after {node_id} failed ({nrep.reason})")
            ctx = (context or PlanningContext()).model_copy(
                update={"state": world.state(), "failed": list(failures), "done": list(done)})
            try:
                plan = planner.plan(instruction, world.observe(), ctx)
                plan.graph.validate(world.state(), self.skills, self.robot)
            except SkillGraphError as e:
                return self._finish(report, world, t_start, queue, graph,
                                    f"node {node_id} failed ({nrep.reason}) and re-planning failed: {e}")
            graph, queue = plan.graph, plan.graph.order()
            self.on_event(f"new graph: {plan.graph!r}")
        return self._finish(report, world, t_start, [], graph, "")

    def _finish(self, report: RunReport, world: World, t0: float, queue: list[str],
                graph: SkillGraph, reason: str) -> RunReport:
        for n in queue:
            report.nodes.append(NodeReport(id=n, invocation=str(graph.node(n)), status="skipped",
                                           reason="not reached"))
        report.outcome = "failure" if reason else "success"
        report.reason = reason
        report.seconds = time.perf_counter() - t0
        report.final_state = [str(p) for p in world.state()]
        return report

    def _run_node(self, node_id: str, node, world: World
                  ) -> tuple[NodeReport, Invocation | None, list[tuple[Invocation, str, bool]]]:
        """Run a node's invocation, then its alternatives; return the report, what succeeded and
        what failed before it (each with its last reason and whether it was refused before
        moving)."""
        t0 = time.perf_counter()
        ran, tried = None, []
        nrep = NodeReport(id=node_id, invocation=str(Invocation(skill=node.skill, params=node.params)),
                          status="failure")
        for inv in [Invocation(skill=node.skill, params=node.params), *node.alternatives]:
            ok = self._run_invocation(node_id, inv, world, nrep)
            nrep.invocation = str(inv)
            if ok:
                nrep.status, nrep.reason, ran = "success", "", inv
                break
            nrep.reason = nrep.attempts[-1].reason
            tried.append((inv, nrep.reason, nrep.attempts[-1].status == "refused"))
        nrep.seconds = time.perf_counter() - t0
        return nrep, ran, tried

    def _run_invocation(self, node_id: str, inv: Invocation, world: World, nrep: NodeReport) -> bool:
        skill = self.skills.get(inv.skill)
        params = skill.params(inv.params, node=node_id)
        name = skill.describe(params)
        behaviour = None
        memo = self._memo_key(inv, world)
        if memo in self._refused:
            why = self._refused[memo]
            nrep.attempts.append(AttemptReport(invocation=str(inv), status="refused", seconds=0.0,
                                               reason=why))
            self.on_event(f"{node_id} {name}: refused, as from this same state before: {why}")
            return False
        for attempt in range(1, self.config.max_attempts + 1):
            t0 = time.perf_counter()
            missing = [lit for lit in skill.preconditions(params) if not world.holds(lit)]
            if missing:
                nrep.attempts.append(AttemptReport(
                    invocation=str(inv), status="refused", seconds=time.perf_counter() - t0,
                    reason=f"precondition {missing[0]} is false in the world"))
                self.on_event(f"{node_id} {name}: refused, {missing[0]} is false")
                return False
            try:
                if behaviour is None:
                    behaviour = world.behaviour(skill, params)
                    behaviour.setup()
                status = self._tick(behaviour)
            except SkillGraphError as e:
                if e.refusal:  # refused before moving: retrying cannot help
                    memo = self._memo_key(inv, world)  # the state it was refused from
                    if memo is not None:
                        self._refused[memo] = str(e)
                    nrep.attempts.append(AttemptReport(invocation=str(inv), status="refused",
                                                       seconds=time.perf_counter() - t0, reason=str(e)))
                    self.on_event(f"{node_id} {name}: refused, {e}")
                    return False
                status, behaviour.feedback_message = Status.FAILURE, str(e)
            reason = ""
            if status == Status.SUCCESS:
                reason = self._unverified(skill, params, world)
                status = Status.FAILURE if reason else status
            else:
                reason = behaviour.feedback_message or "the behaviour failed"
            ok = status == Status.SUCCESS
            nrep.attempts.append(AttemptReport(
                invocation=str(inv), status="success" if ok else "failure",
                seconds=time.perf_counter() - t0, reason=reason, feedback=behaviour.feedback_message))
            self.on_event(f"{node_id} {name}: attempt {attempt} " + ("succeeded" if ok else f"failed, {reason}"))
            if ok:
                return True
        return False

    @staticmethod
    def _memo_key(inv: Invocation, world: World) -> tuple | None:
        key = world.fingerprint()
        return None if key is None else (str(inv), key)

    def _tick(self, behaviour) -> Status:
        status = Status.RUNNING
        behaviour.status = Status.INVALID
        for _ in range(self.config.max_ticks):
            status = behaviour.tick()
            if status != Status.RUNNING:
                break
        else:
            behaviour.feedback_message = f"still running after {self.config.max_ticks} ticks"
            status = Status.FAILURE
        behaviour.terminate(status)
        return status

    @staticmethod
    def _unverified(skill, params, world: World) -> str:
        eff = skill.effects(params)
        for p in eff.add:
            if not world.holds(p):
                return f"effect {p} was not observed after the skill"
        for p in eff.delete:
            if not world.holds(Not(p)):
                return f"{p} still holds after the skill"
        return ""


def run_graph(graph: SkillGraph, world: World, **kw) -> RunReport:
    """Shorthand: ``Executor(**kw).run(graph, world)``; raises ExecutionError on failure."""
    report = Executor(**kw).run(graph, world)
    if not report.ok:
        raise ExecutionError(report.reason)
    return report
