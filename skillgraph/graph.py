"""The skill graph: skill invocations as nodes, order and data dependencies as edges (networkx).

A node binds a registered skill to parameters and may carry alternatives (e.g. ``lift_up`` when
``side_grasp`` is refused). ``validate`` replays the declared effects along the execution order
from an initial state, so a graph whose preconditions cannot be met is rejected before anything
moves, naming the node and the predicate.
"""

from __future__ import annotations

import json
from collections.abc import Iterable
from pathlib import Path
from typing import Any, Literal

import networkx as nx
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from skillgraph.errors import GraphError, GraphValidationError, UnknownNameError
from skillgraph.predicates import Not, State

EdgeKind = Literal["order", "data"]


class Invocation(BaseModel):
    """A skill bound to raw parameters (validated against the skill by ``SkillGraph.validate``)."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    skill: str
    params: dict[str, Any] = {}

    def __str__(self) -> str:
        args = ", ".join(f"{k}={v}" for k, v in self.params.items())
        return f"{self.skill}({args})"


class NodeSpec(Invocation):
    id: str
    alternatives: list[Invocation] = []


class EdgeSpec(BaseModel):
    model_config = ConfigDict(extra="forbid", populate_by_name=True)
    src: str = Field(alias="from")
    dst: str = Field(alias="to")
    kind: EdgeKind = "order"
    label: str = ""


class GraphFile(BaseModel):
    """The JSON form of a graph (``version`` 1)."""

    model_config = ConfigDict(extra="forbid")
    version: Literal[1] = 1
    nodes: list[NodeSpec]
    edges: list[EdgeSpec] = []


class SkillGraph:
    """A directed acyclic graph of skill invocations."""

    def __init__(self) -> None:
        self.g = nx.DiGraph()
        self._count = 0

    # --- building ------------------------------------------------------------------------------

    def add(
        self,
        skill: str,
        params: dict[str, Any] | None = None,
        *,
        after: Iterable[str] | str = (),
        alternatives: Iterable[Invocation | tuple[str, dict]] = (),
        id: str | None = None,
        data: dict[str, str] | None = None,
    ) -> str:
        """Add a node and return its id.

        Args:
            after: nodes that must run before this one (order edges).
            alternatives: invocations to try instead if this one is refused or fails.
            data: ``{upstream_node: label}`` for data dependencies (e.g. the object it hands over).
        """
        node_id = id or f"n{self._count}"
        if node_id in self.g:
            raise GraphError(f"node id {node_id!r} is used twice")
        alts = [a if isinstance(a, Invocation) else Invocation(skill=a[0], params=a[1]) for a in alternatives]
        inv = NodeSpec(id=node_id, skill=skill, params=dict(params or {}), alternatives=alts)
        self.g.add_node(node_id, inv=inv, index=self._count)
        self._count += 1
        for u in [after] if isinstance(after, str) else after:
            self.connect(u, node_id, "order")
        for u, label in (data or {}).items():
            self.connect(u, node_id, "data", label)
        return node_id

    def connect(self, src: str, dst: str, kind: EdgeKind = "order", label: str = "") -> None:
        for n in (src, dst):
            if n not in self.g:
                raise GraphError(f"edge {src}->{dst}: no node {n!r}; nodes: {', '.join(self.g)}")
        # A data dependency implies order, so one edge per pair: "data" is never downgraded.
        if self.g.has_edge(src, dst) and self.g.edges[src, dst]["kind"] == "data" and kind == "order":
            return
        self.g.add_edge(src, dst, kind=kind, label=label)

    # --- reading -------------------------------------------------------------------------------

    def __len__(self) -> int:
        return self.g.number_of_nodes()

    def __contains__(self, node_id: object) -> bool:
        return node_id in self.g

    def node(self, node_id: str) -> NodeSpec:
        if node_id not in self.g:
            raise UnknownNameError("node", node_id, self.g.nodes)
        return self.g.nodes[node_id]["inv"]

    def nodes(self) -> list[NodeSpec]:
        return [self.node(n) for n in self.order()]

    def edges(self) -> list[EdgeSpec]:
        return [
            EdgeSpec(src=u, dst=v, kind=d["kind"], label=d.get("label", ""))
            for u, v, d in sorted(self.g.edges(data=True), key=lambda e: (self._idx(e[0]), self._idx(e[1])))
        ]

    def _idx(self, n: str) -> int:
        return self.g.nodes[n]["index"]

    def order(self) -> list[str]:
        """The execution order: topological, ties broken by insertion order (deterministic)."""
        try:
            return list(nx.lexicographical_topological_sort(self.g, key=self._idx))
        except nx.NetworkXUnfeasible:
            cycle = nx.find_cycle(self.g)
            path = " -> ".join([u for u, _ in cycle] + [cycle[0][0]])
            raise GraphValidationError(cycle[0][0], f"the graph has a cycle: {path}") from None

    def successors(self, node_id: str) -> list[str]:
        return sorted(self.g.successors(node_id), key=self._idx)

    def predecessors(self, node_id: str) -> list[str]:
        return sorted(self.g.predecessors(node_id), key=self._idx)

    # --- validation ----------------------------------------------------------------------------

    def validate(self, initial: State, skills=None, robot=None) -> State:
        """Check the graph symbolically and return the state it should leave.

        Rejects unknown skills, parameters of the wrong type, cycles, skills the robot lacks the
        capabilities for, and any node none of whose invocations (the skill, then its
        alternatives, in order) has its preconditions met by the initial state and the effects
        of the nodes before it. The state goes on with the effects of the first that has: the
        executor refuses the others before anything moves and runs that one (a perceived
        "side clear" the live state contradicts then falls to the planner's lift_up, instead of
        the whole request being refused).

        Raises:
            GraphValidationError: naming the node and the problem.
        """
        if skills is None:
            from skillgraph.registry import skills
        if len(self) == 0:
            raise GraphValidationError(None, "the graph is empty")
        state = initial
        for node_id in self.order():
            inv = self.node(node_id)
            bound = [self._bind(node_id, inv, skills, robot)]  # bad names and params: always
            bound += [self._bind(node_id, alt, skills, robot) for alt in inv.alternatives]
            chosen, why = None, []
            for skill, p in bound:
                missing = [lit for lit in skill.preconditions(p) if not state.holds(lit)]
                if not missing:
                    chosen = (skill, p)
                    break
                why.append(f"{skill.describe(p)}: precondition {missing[0]} does not hold")
            if chosen is None:
                alts = f" (nor for its alternatives: {'; '.join(why[1:])})" if len(why) > 1 else ""
                # the facts about what the skill names (its objects and arm): a scene with
                # water lists 30 drops three facts each, which buried the one that mattered
                named = {str(v) for _, p in bound for v in p.model_dump().values()}
                about = [str(f) for f in state if named & set(f.args)]
                raise GraphValidationError(
                    node_id,
                    f"{why[0]} before it runs{alts} (state of {', '.join(sorted(named))}: "
                    f"{', '.join(about) or 'nothing'})",
                )
            eff = chosen[0].effects(chosen[1])
            state = state.apply(eff.add, eff.delete)
        return state

    @staticmethod
    def _bind(node_id: str, inv: Invocation, skills, robot):
        if inv.skill not in skills:
            raise GraphValidationError(
                node_id, f"unknown skill {inv.skill!r}; available: {', '.join(skills.names())}"
            )
        skill = skills.get(inv.skill)
        p = skill.params(inv.params, node=node_id)
        if robot is not None:
            if skill.posture and not any(skill.posture in h.postures for h in robot.hands.values()):
                raise GraphValidationError(
                    node_id,
                    f"{inv.skill} needs hand posture {skill.posture!r}, which no hand of robot "
                    f"{robot.name!r} defines (postures: "
                    f"{', '.join(sorted({k for h in robot.hands.values() for k in h.postures}))})",
                )
            lacking = sorted(set(skill.requires) - set(robot.capabilities))
            if lacking:
                raise GraphValidationError(
                    node_id,
                    f"{inv.skill} needs {', '.join(lacking)}, which robot {robot.name!r} lacks "
                    f"(it has: {', '.join(robot.capabilities) or 'none'})",
                )
        return skill, p

    def required_state(self, skills=None) -> State:
        """The facts the graph needs from outside: positive preconditions no earlier node makes true.

        A dry run with no known world assumes exactly these.
        """
        if skills is None:
            from skillgraph.registry import skills
        needed: set = set()
        state = State()
        for node_id in self.order():
            inv = self.node(node_id)
            for alt in [*inv.alternatives, inv]:
                skill, p = self._bind(node_id, alt, skills, None)
                for lit in skill.preconditions(p):
                    if not isinstance(lit, Not) and not state.holds(lit):
                        needed.add(lit)
                        state = state.apply([lit], [])
            eff = skill.effects(p)
            state = state.apply(eff.add, eff.delete)
        return State(needed)

    # --- serialization -------------------------------------------------------------------------

    def to_dict(self) -> dict[str, Any]:
        f = GraphFile(nodes=[self.node(n) for n in sorted(self.g, key=self._idx)], edges=self.edges())
        return f.model_dump(by_alias=True, exclude_defaults=False)

    def to_json(self, indent: int | None = 2) -> str:
        return json.dumps(self.to_dict(), indent=indent)

    @classmethod
    def from_dict(cls, data: Any, source: str = "graph") -> SkillGraph:
        try:
            f = GraphFile.model_validate(data)
        except ValidationError as e:
            err = e.errors()[0]
            where = ".".join(str(x) for x in err["loc"])
            raise GraphError(f"{source}: {where}: {err['msg']} (got {err.get('input')!r})") from None
        g = cls()
        for n in f.nodes:
            g.add(n.skill, n.params, alternatives=n.alternatives, id=n.id)
        for e in f.edges:
            g.connect(e.src, e.dst, e.kind, e.label)
        g._count = max(g._count, len(f.nodes))
        return g

    @classmethod
    def from_json(cls, text: str, source: str = "graph") -> SkillGraph:
        try:
            data = json.loads(text)
        except json.JSONDecodeError as e:
            raise GraphError(f"{source}: not valid JSON: {e}") from None
        return cls.from_dict(data, source)

    @classmethod
    def load(cls, path: str | Path) -> SkillGraph:
        path = Path(path)
        if not path.is_file():
            raise GraphError(f"{path}: no such graph file")
        return cls.from_json(path.read_text(), str(path))

    def __eq__(self, other: object) -> bool:
        return isinstance(other, SkillGraph) and self.to_dict() == other.to_dict()

    def __repr__(self) -> str:
        return f"SkillGraph({' -> '.join(str(self.node(n)) for n in self.order())})"
