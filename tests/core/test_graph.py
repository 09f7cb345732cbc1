import json

import pytest

import skillgraph as sg
from skillgraph.render import draw_png, to_dot, tree


def test_valid_graph_leaves_the_declared_state(fanta_graph, fanta_state):
    final = fanta_graph.validate(fanta_state)
    assert sg.Delivered("fanta", "hand") in final
    assert sg.HandEmpty("right") in final
    assert sg.OnTable("fanta") not in final


def test_order_is_topological_and_deterministic():
    g = sg.SkillGraph()
    b = g.add("deliver", {"obj": "a"}, id="b")
    a = g.add("side_grasp", {"obj": "a"}, id="a")
    g.connect(a, b)
    assert g.order() == ["a", "b"]


@pytest.mark.parametrize(
    "build, node, message",
    [
        (lambda g: g.add("fly", {"obj": "fanta"}), "n0", "unknown skill 'fly'; available: deliver, handshake"),
        (lambda g: g.add("side_grasp", {"obj": 3}), "n0", "side_grasp.obj: Input should be a valid string"),
        (lambda g: g.add("side_grasp", {"obj": "fanta", "arm": "third"}), "n0", "side_grasp.arm"),
        (lambda g: g.add("side_grasp", {"thing": "fanta"}), "n0", "side_grasp takes (obj: str, arm: left|right)"),
        (lambda g: g.add("deliver", {"obj": "fanta"}), "n0", "precondition Holding(right, fanta) does not hold"),
        (lambda g: g.add("top_pinch", {"obj": "fanta"}), "n0", "precondition ShapeIs(fanta, thin_flat)"),
    ],
)
def test_validation_names_node_and_problem(build, node, message, fanta_state):
    g = sg.SkillGraph()
    build(g)
    with pytest.raises(sg.GraphValidationError) as e:
        g.validate(fanta_state)
    assert e.value.node == node
    assert message in str(e.value)


def test_cycle_is_rejected(fanta_state):
    g = sg.SkillGraph()
    a = g.add("side_grasp", {"obj": "fanta"})
    b = g.add("deliver", {"obj": "fanta"}, after=a)
    g.connect(b, a)
    with pytest.raises(sg.GraphValidationError, match="cycle: n0 -> n1 -> n0"):
        g.validate(fanta_state)


def test_empty_graph_is_rejected(fanta_state):
    with pytest.raises(sg.GraphValidationError, match="empty"):
        sg.SkillGraph().validate(fanta_state)


def test_a_node_is_valid_when_one_of_its_invocations_is(fanta_state):
    """The executor tries the skill, then its alternatives: validation asks that one holds."""
    g = sg.SkillGraph()
    g.add("top_pinch", {"obj": "fanta"}, alternatives=[("side_grasp", {"obj": "fanta"})])
    after = g.validate(fanta_state)
    assert sg.Holding("right", "fanta") in after  # the side grasp's effects carry on


def test_a_node_none_of_whose_invocations_holds_names_them_all(fanta_state):
    g = sg.SkillGraph()
    g.add("top_pinch", {"obj": "fanta"}, alternatives=[("lift_up", {"obj": "sprite"})])
    with pytest.raises(sg.GraphValidationError,
                       match=r"top_pinch.*ShapeIs.*nor for its alternatives: lift_up.*sprite"):
        g.validate(fanta_state)


def test_an_alternative_with_an_unknown_skill_is_rejected(fanta_state):
    g = sg.SkillGraph()
    g.add("side_grasp", {"obj": "fanta"}, alternatives=[("teleport", {"obj": "fanta"})])
    with pytest.raises(sg.GraphValidationError, match="unknown skill 'teleport'"):
        g.validate(fanta_state)


def test_second_delivery_needs_the_hand_back(fanta_state):
    """Two grasps in a row with one arm fail: the hand is not empty for the second."""
    state = fanta_state.apply([sg.OnTable("tissue"), sg.ShapeIs("tissue", "thin_flat"),
                               sg.ApproachClear("tissue", "top")], [])
    g = sg.SkillGraph()
    a = g.add("side_grasp", {"obj": "fanta"})
    g.add("top_pinch", {"obj": "tissue"}, after=a)
    with pytest.raises(sg.GraphValidationError, match="n1.*HandEmpty\\(right\\)"):
        g.validate(state)


def test_a_refusal_lists_the_state_of_what_the_skill_names_only(fanta_state):
    """A pour scene holds 30 water drops, three facts each; the message keeps to the skill's
    objects and arm."""
    state = fanta_state.apply([sg.Present(f"water_{i:03d}") for i in range(30)], [])
    g = sg.SkillGraph()
    g.add("deliver", {"obj": "fanta", "arm": "right"})
    with pytest.raises(sg.GraphValidationError) as err:
        g.validate(state)
    msg = str(err.value)
    assert "Holding(right, fanta)" in msg and "OnTable(fanta)" in msg
    assert "water_" not in msg


def test_json_round_trip(fanta_graph):
    text = fanta_graph.to_json()
    back = sg.SkillGraph.from_json(text)
    assert back == fanta_graph
    assert back.to_json() == text
    assert back.node("n0").alternatives[0].skill == "lift_up"
    assert [(e.kind, e.label) for e in back.edges()] == [("data", "obj")]  # data implies order


@pytest.mark.parametrize(
    "text, message",
    [
        ("{", "not valid JSON"),
        (json.dumps({"nodes": [{"id": "a"}]}), "nodes.0.skill: Field required"),
        (json.dumps({"nodes": [], "edges": [{"from": "a", "to": "b"}]}), "no node 'a'"),
        (json.dumps({"version": 7, "nodes": []}), "version"),
    ],
)
def test_malformed_json_is_a_graph_error(text, message):
    with pytest.raises(sg.GraphError, match=message):
        sg.SkillGraph.from_json(text, "g.json")


def test_required_state_is_what_a_dry_run_assumes(fanta_graph):
    need = fanta_graph.required_state()
    assert sg.Holding("right", "fanta") not in need  # made by n0, not needed from outside
    assert {sg.HandEmpty("right"), sg.Present("hand"), sg.ApproachClear("fanta", "top")} <= set(need)
    fanta_graph.validate(need)


def test_renderings(fanta_graph, tmp_path):
    text = tree(fanta_graph, {"n0": "✔"})
    assert text.splitlines() == [
        "✔ [n0] side_grasp(obj=fanta)  (else lift_up(obj=fanta))",
        "└── [n1] deliver(obj=fanta, to=hand)",
    ]
    dot = to_dot(fanta_graph)
    assert '"n0" -> "n1" [style=dashed, label="obj"];' in dot
    png = draw_png(fanta_graph, tmp_path / "g.png")
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_tree_shows_a_join_once():
    g = sg.SkillGraph()
    a = g.add("side_grasp", {"obj": "a"})
    b = g.add("side_grasp", {"obj": "b", "arm": "left"})
    c = g.add("deliver", {"obj": "a"}, after=[a, b])
    assert tree(g).count("deliver") == 1
    assert f"↑ {c}" in tree(g)
