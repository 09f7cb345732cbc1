"""Which scenes demonstrate (and test) a skill: the benchmark's cases, looked up by skill + object.

A case (:data:`skillgraph.bench.CASES`) fixes the scene, the object and the chain of skills run
before the one demonstrated (``deliver`` needs the object in hand first). Collection and
evaluation pick the case of each requested object; the default objects follow the paper.
"""

from __future__ import annotations

from skillgraph.bench import CASES, Case
from skillgraph.errors import UnknownNameError

# The paper's objects per skill (fanta and sprite side grasps, the squashed coke lifted, the
# tissue pinched, the fanta delivered, the bottle poured).
DEFAULT_OBJECTS: dict[str, tuple[str, ...]] = {
    "side_grasp": ("fanta", "sprite"),
    "lift_up": ("coke",),
    "top_pinch": ("tissue",),
    "deliver": ("fanta",),
    "pour": ("bottle",),
}


def objects_for(skill: str) -> list[str]:
    """Every object some case demonstrates ``skill`` on."""
    return list(dict.fromkeys(c.obj for c in CASES if c.chain[-1] == skill))


def case_for(skill: str, obj: str) -> Case:
    """Find the case demonstrating ``skill`` on ``obj``: the plain one, else one with an obstacle.

    Raises:
        UnknownNameError: no case demonstrates ``skill`` on ``obj``; lists the objects that do.

    """
    found = [c for c in CASES if c.chain[-1] == skill and c.obj == obj]
    if not found:
        raise UnknownNameError(f"object for {skill}", obj, objects_for(skill))
    return min(found, key=lambda c: c.obstacle)


def cases_for(skill: str, objects: list[str] | None = None) -> list[Case]:
    """List the cases of ``objects`` (default: :data:`DEFAULT_OBJECTS`, else all there are).

    Raises:
        UnknownNameError: for a skill no case covers, or an object it has no case for.

    """
    available = objects_for(skill)
    if not available:
        raise UnknownNameError("skill with demonstration scenes", skill,
                               {c.chain[-1] for c in CASES})
    objects = list(objects or DEFAULT_OBJECTS.get(skill, available))
    return [case_for(skill, o) for o in dict.fromkeys(objects)]
