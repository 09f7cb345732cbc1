"""One exception tree for everything a user can meet.

Every error carries the fields that explain it and a message that says what was expected, what was
got and what is available. ``exit_code`` gives the CLI a distinct non-zero status per kind.
"""

from __future__ import annotations

from collections.abc import Iterable


def _names(available: Iterable[str]) -> str:
    names = sorted(available)
    return ", ".join(names) if names else "(none)"


class SkillGraphError(Exception):
    """Root of every error skillgraph raises on purpose."""

    exit_code = 1
    # Raised before anything moves and no retry can change it (infeasible target, no
    # checkpoint): the executor records a refusal and goes to the node's alternatives.
    refusal = False


class RegistryError(SkillGraphError):
    """A registry lookup or registration failed."""

    exit_code = 3


class UnknownNameError(RegistryError, KeyError):
    """A name is not registered; the message lists the valid names."""

    def __init__(self, kind: str, name: str, available: Iterable[str]):
        self.kind, self.name, self.available = kind, name, sorted(available)
        super().__init__(f"unknown {kind} {name!r}; available: {_names(self.available)}")

    def __str__(self) -> str:  # KeyError would otherwise quote the message
        return self.args[0]


class DuplicateNameError(RegistryError):
    """Two things tried to register under one name."""

    def __init__(self, kind: str, name: str, existing: str, new: str):
        self.kind, self.name = kind, name
        super().__init__(f"{kind} {name!r} is registered twice: by {existing} and by {new}")


class ProfileError(SkillGraphError):
    """A robot profile is malformed: names the file, the field and what was got."""

    exit_code = 4

    def __init__(self, path: str, field: str, problem: str):
        self.path, self.field, self.problem = str(path), field, problem
        super().__init__(f"{self.path}: {field}: {problem}")


class GraphError(SkillGraphError):
    """A skill graph is malformed or cannot be read."""

    exit_code = 5


class GraphValidationError(GraphError):
    """A graph failed validation; names the node and what is wrong with it."""

    def __init__(self, node: str | None, problem: str):
        self.node, self.problem = node, problem
        where = f"node {node!r}: " if node is not None else ""
        super().__init__(f"{where}{problem}")


class PlanningError(SkillGraphError):
    """A planner could not turn the request into a graph."""

    exit_code = 6


class ObjectNotFoundError(PlanningError):
    """The requested object is not in view; the message says what is."""

    exit_code = 7

    def __init__(self, requested: str, visible: Iterable[str], note: str = ""):
        self.requested, self.visible, self.note = requested, sorted(visible), note
        super().__init__(f"no {requested!r} in view; I can see: {_names(self.visible)}"
                         + (f" ({note})" if note else ""))


class AmbiguousTargetError(PlanningError):
    """Several objects match the request; the message lists them."""

    exit_code = 8

    def __init__(self, requested: str, candidates: Iterable[str]):
        self.requested, self.candidates = requested, sorted(candidates)
        super().__init__(
            f"{requested!r} matches several objects: {_names(self.candidates)}; "
            "name one (or pass --pick NAME)"
        )


class InfeasibleError(SkillGraphError):
    """A target or path violates kinematic limits, reach or collision constraints."""

    exit_code = 9
    refusal = True

    def __init__(self, what: str, violations: Iterable[str]):
        self.what, self.violations = what, list(violations)
        super().__init__(f"{what} is infeasible: {'; '.join(self.violations)}")


class ExecutionError(SkillGraphError):
    """A graph could not be carried out on the world, even after retries and recovery."""

    exit_code = 10


class CheckpointError(SkillGraphError):
    """A checkpoint is missing, corrupt or does not fit the skill and robot."""

    exit_code = 11
    refusal = True


class BackendError(SkillGraphError):
    """An external backend (VLM endpoint, simulator) failed or is unavailable."""

    exit_code = 12
