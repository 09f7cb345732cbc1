import pytest
from skillgraph_planners.request import parse
from skillgraph_planners.vocabulary import match


@pytest.mark.parametrize(
    "text, goal, targets",
    [
        ("I want Fanta", "deliver", ["fanta"]),
        ("i want a sprite please", "deliver", ["sprite"]),
        ("Give me a tissue", "deliver", ["tissue"]),
        ("Hand me the squashed Coke", "deliver", ["squashed coke"]),
        ("Could you please bring me a Sprite?", "deliver", ["sprite"]),
        ("Give me the Fanta and then a tissue", "deliver", ["fanta", "tissue"]),
        ("Pour water into the cup", "pour", ["water"]),
    ],
)
def test_parse(text, goal, targets):
    r = parse(text)
    assert (r.goal, r.targets) == (goal, targets)


def test_parse_rejects_empty():
    with pytest.raises(ValueError, match="no object named"):
        parse("please")


@pytest.mark.parametrize(
    "phrase, names",
    [
        ("fanta", ["fanta"]),
        ("orange can", ["fanta"]),
        ("squashed coke", ["coke"]),
        ("coca-cola", ["coke"]),
        ("can", ["fanta", "sprite", "coke"]),
        ("drink", ["fanta", "sprite", "coke"]),
        ("unicorn", []),
        ("napkin", ["tissue"]),
    ],
)
def test_vocabulary(phrase, names):
    assert [e.name for e in match(phrase)] == names
