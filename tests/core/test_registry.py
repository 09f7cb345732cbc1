import pytest

import skillgraph as sg
from skillgraph.registry import Registry


class _Wave(sg.Skill):
    name = "wave_test"

    def preconditions(self, p):
        return []

    def effects(self, p):
        return sg.Effects()


def test_builtins_come_from_entry_points():
    assert {"side_grasp", "lift_up", "top_pinch", "pour", "deliver"} <= set(sg.skills.names())
    assert sg.skills.origin("side_grasp").startswith("entry point skillgraph_skills.")
    assert "humanoid" in sg.robots


def test_duplicate_name_raises():
    with pytest.raises(sg.DuplicateNameError, match="'side_grasp' is registered twice"):
        sg.skills.register("side_grasp", _Wave)


def test_miss_lists_the_valid_names():
    with pytest.raises(sg.UnknownNameError) as e:
        sg.skills.get("sidegrasp")
    assert "unknown skill 'sidegrasp'; available: deliver, handshake, lift_up, place, pour, put_in, side_grasp, top_pinch" in str(e.value)


def test_name_must_match_the_declaration():
    with pytest.raises(sg.RegistryError, match="declares name 'wave_test'"):
        sg.skills.register("wave", _Wave)


def test_register_and_unregister():
    sg.skills.register("wave_test", _Wave)
    try:
        assert isinstance(sg.skills.get("wave_test"), _Wave)
    finally:
        sg.skills.unregister("wave_test")
    assert "wave_test" not in sg.skills


def test_broken_plugin_is_skipped_and_reported(monkeypatch):
    class EP:
        name, value = "broken", "nowhere:thing"

        def load(self):
            raise ImportError("No module named 'nowhere'")

    class Good(EP):
        name, value = "fine", "somewhere:thing"

        def load(self):
            return 42

    monkeypatch.setattr("skillgraph.registry.entry_points", lambda group: [EP(), Good()])
    r = Registry("widget", "test.widgets")
    assert r.names() == ["fine"]
    assert "No module named 'nowhere'" in r.failures["broken"]


def test_unknown_robot_lists_names():
    with pytest.raises(sg.UnknownNameError, match="unknown robot 'r2d2'; available: .*humanoid"):
        sg.load_robot("r2d2")
