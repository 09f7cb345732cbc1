"""Planners: instruction + observation + context -> Plan (graph, reasoning trace, confidence).

A planner is a plugin with one narrow method, :meth:`Planner.plan`. :class:`FallbackPlanner`
chains planners and records in the trace why it fell back. When the executor needs a new graph
after a failure, it calls ``plan`` again with ``context.failed`` set and ``context.state`` read from
the world, so planners can recover from where execution stopped.
"""

from __future__ import annotations

import time
from abc import ABC, abstractmethod
from typing import Any, NamedTuple

from pydantic import BaseModel, ConfigDict, Field

from skillgraph.errors import PlanningError
from skillgraph.graph import Invocation, SkillGraph
from skillgraph.predicates import State
from skillgraph.world import Observation


class TraceStep(BaseModel):
    """One step of a planner's reasoning, e.g. ("ground", "fanta at [312, 188, 366, 290]")."""

    step: str
    detail: str
    data: dict[str, Any] = {}


class Failure(BaseModel):
    """What went wrong at a node, handed back to the planner when asking for a new graph."""

    node: str
    invocation: Invocation
    reason: str
    refused: bool = False  # refused before anything moved (infeasible), not tried and failed


class PlanningContext(BaseModel):
    """What a planner may use besides the instruction and the frame."""

    model_config = ConfigDict(arbitrary_types_allowed=True)
    robot: Any = None  # RobotProfile, when planning for a robot
    state: State = Field(default_factory=State)
    failed: list[Failure] = []  # set when re-planning after failures
    done: list[Invocation] = []  # nodes already carried out, when re-planning
    pick: str | None = None  # which candidate to choose when the request is ambiguous
    options: dict[str, Any] = {}


class Percept(NamedTuple):
    """What a planner perceived of one object: its box and mask in the frame, and its shape."""

    name: str
    box: tuple[int, int, int, int]  # x1, y1, x2, y2 in pixels, exclusive end
    mask: Any  # bool HxW numpy array, or None when the planner made no mask
    shape: str | None = None
    foot_xy_m: tuple[float, float] | None = None  # where it stands on the table (world xy), if measured


class Plan(BaseModel):
    """A planner's answer. ``graph`` has not yet been validated against a state.

    ``timings`` holds the seconds each stage took (parse, look, ground, segment, ...);
    ``percepts`` the objects the planner grounded, by name, with their masks: kept in memory for
    evaluation and drawing, never serialized.
    """

    model_config = ConfigDict(arbitrary_types_allowed=True)
    graph: SkillGraph
    trace: list[TraceStep] = []
    confidence: float = Field(default=1.0, ge=0.0, le=1.0)
    planner: str = ""
    target: str | None = None  # the grounded object, when there is one
    seconds: float = 0.0
    timings: dict[str, float] = {}
    percepts: dict[str, Percept] = Field(default_factory=dict, exclude=True)

    def to_dict(self) -> dict[str, Any]:
        return {
            "planner": self.planner,
            "confidence": self.confidence,
            "target": self.target,
            "seconds": self.seconds,
            "timings": self.timings,
            "graph": self.graph.to_dict(),
            "trace": [t.model_dump() for t in self.trace],
        }


class Planner(ABC):
    """Instruction + observation + context -> Plan."""

    name: str = "planner"

    @abstractmethod
    def plan(self, instruction: str, observation: Observation, context: PlanningContext) -> Plan:
        """Build a plan, or raise a PlanningError subclass saying why not."""


class GraphFilePlanner(Planner):
    """Replays a graph from a JSON file: drives dry runs without perception."""

    name = "graph_file"

    def __init__(self, path: str):
        self.path = path

    def plan(self, instruction: str, observation: Observation, context: PlanningContext) -> Plan:
        g = SkillGraph.load(self.path)
        return Plan(
            graph=g,
            planner=self.name,
            trace=[TraceStep(step="load", detail=f"graph read from {self.path} ({len(g)} nodes)")],
        )


class FallbackPlanner(Planner):
    """Tries planners in order; the first plan wins, and the trace says why earlier ones failed.

    Only ``fallback_on`` errors fall through (by default every PlanningError except a request that
    named nothing visible or was ambiguous: those are answers, not failures of the planner).
    """

    name = "fallback"

    def __init__(self, planners: list[Planner], fallback_on: tuple[type[Exception], ...] = (PlanningError,),
                 final: tuple[type[Exception], ...] = ()):
        if not planners:
            raise PlanningError("FallbackPlanner needs at least one planner")
        self.planners, self.fallback_on, self.final = planners, fallback_on, final

    def plan(self, instruction: str, observation: Observation, context: PlanningContext) -> Plan:
        notes: list[TraceStep] = []
        last: Exception | None = None
        for p in self.planners:
            t0 = time.perf_counter()
            try:
                plan = p.plan(instruction, observation, context)
            except self.final:
                raise
            except self.fallback_on as e:
                last = e
                notes.append(TraceStep(step="fallback", detail=f"{p.name} failed: {e}; trying the next planner"))
                continue
            plan.trace = notes + plan.trace
            plan.seconds = plan.seconds or time.perf_counter() - t0
            return plan
        assert last is not None
        raise last
