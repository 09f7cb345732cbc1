"""The VLM planner against a real HTTP server on loopback that replays recorded replies."""

from __future__ import annotations

import json
import logging

import pytest
from skillgraph_planners.rule_based import RuleBasedPlanner
from skillgraph_planners.vlm import VLMConfig, VLMPlanner
from skillgraph_planners.vlm_client import ChatClient, VLMSettings, VLMUnavailable
from skillgraph_planners.vlm_prompt import VLMReplyError

from skillgraph import FallbackPlanner, PlanningContext, planners, skills
from skillgraph.perception import mask_iou

pytestmark = pytest.mark.sim  # the frame is rendered in PyBullet

KEY = "sk-test-5up3r-s3cret-key"


def _planner(server, timeout_s=5.0, retries=0, **kw):
    settings = VLMSettings(
        base_url=server.base_url,
        model="qwen-vl-test",
        api_key=KEY,
        timeout_s=timeout_s,
        max_retries=retries,
        backoff_s=0.0,
    )
    vlm = VLMPlanner(VLMConfig(settings=settings, **kw))
    return FallbackPlanner([vlm, RuleBasedPlanner()], fallback_on=(VLMUnavailable, VLMReplyError))


def _target(scene, name):
    return next(t for t in scene.targets if t.name == name)


def _box(scene, name) -> dict:
    return {"content": json.dumps({"box": list(_target(scene, name).box)})}


def _steps(*steps, confidence=0.85) -> dict:
    return {
        "content": "Let me think.\n```json\n"
        + json.dumps(
            {
                "reasoning": "the can is an upright cylinder, its side is clear",
                "confidence": confidence,
                "steps": [dict(zip(("skill", "object", "target"), s, strict=False)) for s in steps],
            }
        )
        + "\n```"
    }


def test_good_replies_make_the_graph(chat_server, bar_scene):
    chat_server.replies = [
        _box(bar_scene, "fanta"),
        _box(bar_scene, "hand"),
        _steps(("side_grasp", "fanta"), ("deliver", "fanta", "hand")),
    ]
    plan = _planner(chat_server).plan("I want Fanta", bar_scene.observation, PlanningContext())
    assert plan.planner == "vlm"
    assert [(n.skill, n.params.get("obj"), n.params.get("to")) for n in plan.graph.nodes()] == [
        ("side_grasp", "fanta", None),
        ("deliver", "fanta", "hand"),
    ]
    assert plan.confidence == pytest.approx(0.85)
    # our own segmentation of the VLM's box matches the ground truth
    assert mask_iou(plan.percepts["fanta"].mask, _target(bar_scene, "fanta").mask) > 0.85
    # the protocol: three calls, the key as a bearer token, the frame as a data URL, C in call 2
    assert len(chat_server.requests) == 3
    req = chat_server.requests[-1]
    assert req["path"] == "/v1/chat/completions" and req["body"]["model"] == "qwen-vl-test"
    assert req["headers"]["Authorization"] == f"Bearer {KEY}"
    msgs = req["body"]["messages"]
    count = "one two three four five six seven eight nine ten".split()[len(skills.names()) - 1]
    assert f"a robot with {count} skills" in msgs[0]["content"] and "640x480" in msgs[0]["content"]
    assert all(f"(name: {n})" in msgs[0]["content"] for n in skills.names())
    assert sum(m["role"] == "assistant" for m in msgs) == 20  # the in-context examples
    query = msgs[-1]["content"]
    assert query[1]["image_url"]["url"].startswith("data:image/jpeg;base64,")
    assert "fanta: box" in query[0]["text"] and "geometric prior: cylindrical" in query[0]["text"]
    steps = [t.step for t in plan.trace]
    assert steps[:2] == ["parse", "look"] and "vlm_box" in steps and "vlm_plan" in steps


def test_the_vlm_picks_lift_up_for_the_crushed_can(chat_server, bar_scene):
    chat_server.replies = [_box(bar_scene, "coke"), _steps(("lift_up", "coke"))]
    plan = _planner(chat_server).plan("Pick up the coke", bar_scene.observation, PlanningContext())
    assert plan.planner == "vlm" and [n.skill for n in plan.graph.nodes()] == ["lift_up"]
    query = chat_server.requests[-1]["body"]["messages"][-1]["content"][0]["text"]
    assert "geometric prior: crushed" in query


def test_semantic_ablation_sends_no_shape_information(chat_server, bar_scene):
    chat_server.replies = [_box(bar_scene, "coke"), _steps(("side_grasp", "coke"))]
    plan = _planner(chat_server, geometry=False).plan(
        "Pick up the coke", bar_scene.observation, PlanningContext()
    )
    query = chat_server.requests[-1]["body"]["messages"][-1]["content"][0]["text"]
    assert "geometric prior" not in query and "coke: box" in query
    assert [n.skill for n in plan.graph.nodes()] == ["side_grasp"]


@pytest.mark.parametrize(
    "replies, reason",
    [
        ([{"content": '{"box": [300, 200, 350'}], "box reply is not valid JSON"),
        ([{"content": "The Fanta is in the middle of the table."}], "box reply is not JSON"),
        ([{"content": '{"box": [600, 400, 700, 500]}'}], "outside the 640x480 image"),
        ([{"content": '{"box": null}'}], "sees no 'fanta'"),
        ("good boxes", "unknown skill 'grab_firmly'"),
        ("good boxes", "object 'sprite' is not one of the grounded objects"),
    ],
)
def test_bad_replies_fall_back_to_the_rules_with_the_reason(
    chat_server, bar_scene, replies, reason
):
    if replies == "good boxes":
        bad = ("grab_firmly", "fanta") if "grab_firmly" in reason else ("side_grasp", "sprite")
        replies = [
            _box(bar_scene, "fanta"),
            _box(bar_scene, "hand"),
            _steps(bad, ("deliver", "fanta", "hand")),
        ]
    chat_server.replies = replies
    plan = _planner(chat_server).plan("I want Fanta", bar_scene.observation, PlanningContext())
    assert plan.planner == "rule_based"
    assert plan.trace[0].step == "fallback" and reason in plan.trace[0].detail
    # the graph is the rule-based planner's own, from the geometry: never a default from the reply
    rules = RuleBasedPlanner().plan("I want Fanta", bar_scene.observation, PlanningContext())
    assert plan.graph == rules.graph


def test_a_timeout_is_retried_then_falls_back(chat_server, bar_scene):
    chat_server.replies = [
        {"sleep": 0.6, **_box(bar_scene, "fanta")},
        {"sleep": 0.6, **_box(bar_scene, "fanta")},
    ]
    plan = _planner(chat_server, timeout_s=0.2, retries=1).plan(
        "I want Fanta", bar_scene.observation, PlanningContext()
    )
    assert len(chat_server.requests) == 2  # one try and one retry, then no more
    assert plan.planner == "rule_based"
    assert (
        "no answer within 0.2 s" in plan.trace[0].detail and "after 2 tries" in plan.trace[0].detail
    )


def test_a_refused_key_is_not_retried(chat_server, bar_scene):
    chat_server.replies = [{"status": 401, "body": "invalid key"}]
    plan = _planner(chat_server, retries=3).plan(
        "I want Fanta", bar_scene.observation, PlanningContext()
    )
    assert len(chat_server.requests) == 1 and "HTTP 401" in plan.trace[0].detail


def test_the_key_never_shows(chat_server, bar_scene, caplog, capsys):
    caplog.set_level(logging.DEBUG)
    # the server echoes the key back in an error body, then answers properly
    chat_server.replies = [
        {"status": 503, "body": f"overloaded; your key {KEY} is fine"},
        _box(bar_scene, "fanta"),
        _box(bar_scene, "hand"),
        _steps(("side_grasp", "fanta"), ("deliver", "fanta", "hand")),
    ]
    planner = _planner(chat_server, retries=1)
    ok = planner.plan("I want Fanta", bar_scene.observation, PlanningContext())
    chat_server.replies = [{"status": 500, "body": KEY}] * 2
    failed = planner.plan("I want Fanta", bar_scene.observation, PlanningContext())
    assert failed.planner == "rule_based" and "***" in failed.trace[0].detail
    texts = [
        json.dumps(ok.to_dict()),
        json.dumps(failed.to_dict()),
        repr(planner.planners[0]),
        repr(planner.planners[0].config),
        str(planner.planners[0].config.model_dump()),
        caplog.text,
        capsys.readouterr().out,
    ]
    assert all(KEY not in t for t in texts)
    with pytest.raises(VLMUnavailable) as e:
        ChatClient(
            VLMSettings(
                base_url="http://127.0.0.1:9/v1",
                model="m",
                api_key=KEY,
                timeout_s=0.5,
                max_retries=0,
            )
        ).chat([])
    assert KEY not in str(e.value)


def test_registered_vlm_planner_falls_back_when_unconfigured(bar_scene, monkeypatch):
    for var in ("SKILLGRAPH_VLM_BASE_URL", "SKILLGRAPH_VLM_MODEL", "SKILLGRAPH_VLM_API_KEY"):
        monkeypatch.delenv(var, raising=False)
    plan = planners.get("vlm")().plan("I want Fanta", bar_scene.observation, PlanningContext())
    assert plan.planner == "rule_based" and "no VLM endpoint is configured" in plan.trace[0].detail
