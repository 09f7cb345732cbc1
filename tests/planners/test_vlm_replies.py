"""Parsing the VLM's replies and reading its settings (no server, no simulator)."""

import pytest
from skillgraph_planners.vlm_client import VLMSettings
from skillgraph_planners.vlm_prompt import BoxReply, PlanReply, VLMReplyError, parse_reply

from skillgraph import BackendError

CTX = {"skills": {"side_grasp", "lift_up", "deliver"}, "objects": {"fanta", "hand"}}


def test_a_fenced_plan_parses():
    text = 'Sure:\n```json\n{"reasoning": "r", "confidence": 0.7, "steps": [{"skill": "lift_up", "object": "fanta"}]}\n```'
    r = parse_reply(text, PlanReply, CTX, "plan")
    assert [(s.skill, s.object) for s in r.steps] == [("lift_up", "fanta")] and r.confidence == 0.7


@pytest.mark.parametrize(
    "text, message",
    [
        ('{"reasoning": "r", "confidence": 0.7, "steps": []}', "steps"),
        (
            '{"reasoning": "r", "confidence": 1.7, "steps": [{"skill": "lift_up", "object": "fanta"}]}',
            "confidence",
        ),
        ('{"reasoning": "r", "steps": [{"skill": "lift_up", "object": "fanta"}]}', "confidence"),
        (
            '{"confidence": 0.5, "steps": [{"skill": "yeet", "object": "fanta"}]}',
            "unknown skill 'yeet'",
        ),
    ],
)
def test_a_plan_that_does_not_fit_is_refused(text, message):
    with pytest.raises(VLMReplyError, match=message):
        parse_reply(text, PlanReply, CTX, "plan")


@pytest.mark.parametrize(
    "box, ok",
    [
        ([0, 0, 640, 480], True),
        ([10, 20, 30, 40], True),
        ([-1, 0, 10, 10], False),
        ([10, 10, 5, 20], False),
        ([0, 0, 641, 10], False),
    ],
)
def test_boxes_must_lie_in_the_image(box, ok):
    text = '{"box": %s}' % box
    if ok:
        assert parse_reply(text, BoxReply, {"size": (640, 480)}, "box").box == box
    else:
        with pytest.raises(VLMReplyError):
            parse_reply(text, BoxReply, {"size": (640, 480)}, "box")


def test_settings_from_the_environment_hide_the_key():
    s = VLMSettings.from_env(
        {
            "SKILLGRAPH_VLM_BASE_URL": "http://h/v1",
            "SKILLGRAPH_VLM_MODEL": "m",
            "SKILLGRAPH_VLM_API_KEY": "k-123-secret",
            "SKILLGRAPH_VLM_TIMEOUT_S": "3",
        }
    )
    assert s.endpoint == "http://h/v1/chat/completions" and s.timeout_s == 3 and s.configured
    assert "k-123-secret" not in repr(s) and "k-123-secret" not in str(s.model_dump())
    with pytest.raises(BackendError, match="SKILLGRAPH_VLM_TIMEOUT_S: .*got 'soon'"):
        VLMSettings.from_env({"SKILLGRAPH_VLM_TIMEOUT_S": "soon"})
    assert not VLMSettings.from_env({}).configured
