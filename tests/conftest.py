import pytest

import skillgraph as sg


@pytest.fixture
def fanta_state() -> sg.State:
    """A table with an upright Fanta can, both approaches clear, the human hand held out."""
    return sg.State([
        sg.HandEmpty("right"), sg.HandEmpty("left"), sg.OnTable("fanta"), sg.Upright("fanta"),
        sg.ShapeIs("fanta", "cylindrical"), sg.ApproachClear("fanta", "side"),
        sg.ApproachClear("fanta", "top"), sg.Present("hand"),
    ])


@pytest.fixture
def fanta_graph() -> sg.SkillGraph:
    g = sg.SkillGraph()
    grasp = g.add("side_grasp", {"obj": "fanta"}, alternatives=[("lift_up", {"obj": "fanta"})])
    g.add("deliver", {"obj": "fanta", "to": "hand"}, after=grasp, data={grasp: "obj"})
    return g
