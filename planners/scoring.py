"""Scoring every registered skill against what was perceived: geometric fit and feasibility.

A skill is a candidate for picking up ``obj`` when its declared effects give ``Holding(arm, obj)``.
It is *feasible* when every precondition holds in the perceived state (the shape, the clear
approaches, an empty hand). Its *fit* is how specific it is to the object: the share of its
preconditions that are about the object (a side grasp that asks for an upright cylinder with a
clear side fits a can better than a lift that asks only for a clear top). The score is the fit,
weighted by the confidence of the shape verdict for the skills that ask for a shape: when the shape
is uncertain (the object is partly hidden), a skill that does not depend on it wins. Infeasible
skills score 0 and say what is unmet.
"""

from __future__ import annotations

from typing import NamedTuple

from skillgraph import Holding, ShapeIs, SkillGraphError, State, skills


class SkillScore(NamedTuple):
    skill: str
    score: float  # 0 when infeasible or not applicable
    feasible: bool
    why: str  # what fits, or what is unmet, in words
    applicable: bool = True  # False: the skill does not pick objects up at all

    def line(self) -> str:
        return f"{self.skill} {self.score:.2f} ({self.why})"


def score_skills(
    obj: str, arm: str, facts: State, confidence: float, excluded: set[str] = frozenset()
) -> list[SkillScore]:
    """Every registered skill scored for picking up ``obj`` with ``arm``, best first."""
    out = []
    for name in skills.names():
        skill = skills.get(name)
        try:
            p = skill.params({"obj": obj, "arm": arm})
        except SkillGraphError:
            out.append(SkillScore(name, 0.0, False, "needs more than an object and an arm", False))
            continue
        if Holding(arm, obj) not in skill.effects(p).add:
            out.append(SkillScore(name, 0.0, False, "does not pick the object up", False))
            continue
        if name in excluded:
            out.append(SkillScore(name, 0.0, False, "already failed on this object"))
            continue
        pre = list(skill.preconditions(p))
        unmet = [str(lit) for lit in pre if not facts.holds(lit)]
        if unmet:
            out.append(SkillScore(name, 0.0, False, "unmet: " + ", ".join(unmet)))
            continue
        about = [lit for lit in pre if obj in getattr(lit, "args", ())]
        fit = len(about) / (len(about) + 1)
        shaped = any(isinstance(lit, ShapeIs) for lit in about)
        weight = confidence if shaped else 1.0
        out.append(
            SkillScore(
                name,
                weight * fit,
                True,
                f"fit {fit:.2f}"
                + (f" x shape confidence {confidence:.2f}" if shaped else "")
                + "; holds: "
                + ", ".join(map(str, about)),
            )
        )
    return sorted(out, key=lambda s: (not s.feasible, -s.score, s.skill))
