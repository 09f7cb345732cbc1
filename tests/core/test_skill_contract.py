"""Contract tests over every registered skill: what any skill, built-in or a user's, must satisfy."""

import pytest

import skillgraph as sg
from skillgraph.predicates import Not, Predicate

SKILLS = sg.skills.names()


def _example_params(skill):
    """Fill required string fields with placeholder object names."""
    raw = {}
    for name, field in skill.Params.model_fields.items():
        if field.is_required():
            raw[name] = f"obj_{name}"
    return skill.params(raw)


@pytest.mark.parametrize("name", SKILLS)
def test_declares_what_a_skill_must(name):
    s = sg.skills.get(name)
    assert s.name == name
    assert issubclass(s.Params, sg.SkillParams)
    assert isinstance(s.motion, str) and s.motion
    assert s.description, f"{name} has no description"


@pytest.mark.parametrize("name", SKILLS)
def test_conditions_are_typed_predicates(name):
    s = sg.skills.get(name)
    p = _example_params(s)
    pre = s.preconditions(p)
    eff = s.effects(p)
    assert pre and all(isinstance(lit, (Predicate, Not)) for lit in pre)
    assert eff.add and all(isinstance(x, Predicate) for x in [*eff.add, *eff.delete])
    assert not set(eff.add) & set(eff.delete)


@pytest.mark.parametrize("name", SKILLS)
def test_runs_alone_from_its_own_preconditions(name):
    """A one-node graph validates on exactly its preconditions and executes symbolically."""
    s = sg.skills.get(name)
    p = _example_params(s)
    g = sg.SkillGraph()
    g.add(name, p.model_dump())
    state = g.required_state()
    final = g.validate(state)
    report = sg.Executor().run(g, sg.SymbolicWorld(state))
    assert report.ok
    assert set(s.effects(p).add) <= set(final)


@pytest.mark.parametrize("name", SKILLS)
def test_rejects_unknown_params(name):
    s = sg.skills.get(name)
    with pytest.raises(sg.GraphValidationError, match="Extra inputs"):
        s.params({**_example_params(s).model_dump(), "bogus": 1})
