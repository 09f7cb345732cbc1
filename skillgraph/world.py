"""Worlds the executor runs on, and the behaviour lifecycle skills execute through.

A :class:`Behaviour` follows py_trees' lifecycle: a light constructor, ``setup()`` for heavy
resources (checkpoints, IK models), ``initialise()`` before each attempt, a non-blocking
``update() -> Status`` ticked until it leaves RUNNING, and ``terminate(status)``. It always says in
words what it is doing (``feedback_message``).

A :class:`World` reads predicates from whatever it wraps (a simulator, a robot, or for
:class:`SymbolicWorld` a set of facts) and makes the behaviour that carries out a skill there.
"""

from __future__ import annotations

import enum
from abc import ABC, abstractmethod
from collections.abc import Callable, Hashable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from skillgraph.predicates import Literal_, Predicate, State
from skillgraph.skill import Skill, SkillParams


class Status(enum.Enum):
    INVALID = "invalid"
    RUNNING = "running"
    SUCCESS = "success"
    FAILURE = "failure"


class Behaviour(ABC):
    """One execution of one skill invocation on one world."""

    def __init__(self, skill: Skill, params: SkillParams):
        self.skill, self.params = skill, params
        self.status = Status.INVALID
        self.feedback_message = "not started"

    def setup(self) -> None:
        """Acquire heavy resources once (models, checkpoints)."""

    def initialise(self) -> None:
        """Prepare one attempt."""

    @abstractmethod
    def update(self) -> Status:
        """Advance the behaviour by one tick; never block for long."""

    def terminate(self, status: Status) -> None:
        """Clean up after an attempt ended with ``status``."""

    def tick(self) -> Status:
        if self.status != Status.RUNNING:
            self.initialise()
        self.status = self.update()
        return self.status


@dataclass
class Observation:
    """What a planner sees: a camera frame and whatever else the world can tell it."""

    rgb: np.ndarray | None = None  # HxWx3 uint8
    camera: str | None = None  # which of the robot's cameras took it
    # Calibration the robot knows about itself: a perception.PinholeCamera for this frame (its pose
    # from forward kinematics) and the table surface height (m) from the profile's workspace.
    camera_model: Any = None
    table_z: float | None = None
    meta: dict[str, Any] = field(default_factory=dict)


class World(ABC):
    """The interface the executor runs a graph against."""

    @abstractmethod
    def state(self) -> State:
        """The current symbolic state, read live."""

    def holds(self, lit: Literal_) -> bool:
        return self.state().holds(lit)

    @abstractmethod
    def behaviour(self, skill: Skill, params: SkillParams) -> Behaviour:
        """A behaviour that carries out ``skill`` with ``params`` in this world."""

    def observe(self) -> Observation:
        return Observation()

    def fingerprint(self) -> Hashable | None:
        """A key equal for two moments the world is in the same physical state (the robot's
        joints, every object's pose), or None where it cannot tell. The executor does not run
        again an invocation refused from a state with the same key: a refusal is decided
        before moving, from that state alone, so it would be refused again."""
        return None

    def recover(self) -> list[str]:
        """After a node failed, before the world is observed again for a re-plan: put the
        robot where it can see and start over (a simulated or real robot: empty arms home).
        Returns what it did, one line each (nothing by default)."""
        return []

    def close(self) -> None:
        """Release resources."""


class ApplyEffects(Behaviour):
    """Succeeds after ``ticks`` ticks and applies the skill's declared effects to a SymbolicWorld."""

    def __init__(self, skill: Skill, params: SkillParams, world: SymbolicWorld, ticks: int = 1):
        super().__init__(skill, params)
        self.world, self.ticks, self._n = world, ticks, 0

    def initialise(self) -> None:
        self._n = 0
        self.feedback_message = f"{self.skill.describe(self.params)}: starting"

    def update(self) -> Status:
        self._n += 1
        if self._n < self.ticks:
            self.feedback_message = f"{self.skill.describe(self.params)}: tick {self._n}/{self.ticks}"
            return Status.RUNNING
        if self.world.fail_next(self.skill.name):
            self.feedback_message = f"{self.skill.describe(self.params)}: failed (scripted)"
            return Status.FAILURE
        eff = self.skill.effects(self.params)
        self.world.facts = self.world.facts.apply(eff.add, eff.delete)
        self.feedback_message = f"{self.skill.describe(self.params)}: done"
        return Status.SUCCESS


class SymbolicWorld(World):
    """A world of facts: skills succeed by applying their declared effects.

    For dry runs and tests. ``failures`` scripts failures: ``{"side_grasp": 1}`` makes the first
    attempt of side_grasp fail; ``on_fail`` may then change the facts (e.g. a blocked approach).
    """

    def __init__(
        self,
        facts: State | list[Predicate] = (),
        failures: dict[str, int] | None = None,
        on_fail: Callable[[SymbolicWorld, str], None] | None = None,
    ):
        self.facts = facts if isinstance(facts, State) else State(facts)
        self.failures = dict(failures or {})
        self.on_fail = on_fail

    def fail_next(self, skill_name: str) -> bool:
        if self.failures.get(skill_name, 0) > 0:
            self.failures[skill_name] -= 1
            if self.on_fail:
                self.on_fail(self, skill_name)
            return True
        return False

    def state(self) -> State:
        return self.facts

    def fingerprint(self) -> Hashable:
        return self.facts  # the facts are all there is

    def behaviour(self, skill: Skill, params: SkillParams) -> Behaviour:
        return ApplyEffects(skill, params, self)
