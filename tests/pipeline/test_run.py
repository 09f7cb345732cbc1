"""`skillgraph run` as a user meets it: seeded end-to-end runs and bad requests."""

import json
import pathlib
import subprocess
import sys

import pytest

pytestmark = pytest.mark.sim
ROOT = pathlib.Path(__file__).parents[2]


def sg(*args):
    return subprocess.run([sys.executable, "-m", "skillgraph.cli", *args], capture_output=True,
                          text=True, timeout=600, cwd=ROOT)


@pytest.mark.parametrize(
    "request_, code, message",
    [
        ("I want a unicorn", 7, "no 'unicorn' in view; I can see: coke, fanta, hand, sprite, tissue"),
        ("I want a can", 8, "'can' matches several objects: coke, fanta, sprite"),
    ],
)
def test_bad_requests_exit_before_moving(request_, code, message):
    r = sg("run", request_, "--seed", "0")
    assert r.returncode == code, r.stdout + r.stderr
    assert message in r.stderr
    assert "Traceback" not in r.stderr
    assert "attempt" not in r.stdout  # nothing was executed


def test_unreachable_target_is_refused_and_nothing_moves():
    scene = ROOT / "examples" / "scenes" / "fanta_out_of_reach.json"
    r = sg("run", "I want Fanta", "--scene", str(scene), "--json")
    assert r.returncode == 9, r.stdout + r.stderr
    assert "infeasible" in r.stderr and "fanta" in r.stderr
    assert "Traceback" not in r.stderr


def test_a_bad_scene_file_is_one_line(tmp_path):
    bad = tmp_path / "s.json"
    bad.write_text(json.dumps({"name": "x", "objects": [{"item": "fanta", "xy_m": "far"}]}))
    r = sg("plan", "I want Fanta", "--scene", str(bad))
    assert r.returncode == 1
    assert f"{bad}: objects.0.xy_m" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1


def test_plan_json_for_fanta():
    r = sg("plan", "I want Fanta", "--dry-run", "--json", "--seed", "1")
    assert r.returncode == 0, r.stderr
    plan = json.loads(r.stdout)
    skills = [n["skill"] for n in plan["graph"]["nodes"]]
    assert skills[-1] == "deliver" and skills[0] in ("side_grasp", "lift_up")
    assert [t["step"] for t in plan["trace"]][:3] == ["parse", "look", "ground"]


@pytest.mark.slow
def test_seeded_run_delivers_the_fanta(tmp_path):
    """The README's demo: seed 0. (The expert is not yet reliable over seeds; see README.)"""
    out = tmp_path / "rec"
    r = sg("run", "I want Fanta", "--seed", "0", "--json", "--record", str(out))
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    result = json.loads(r.stdout)
    assert result["report"]["outcome"] == "success"
    assert "Delivered(fanta, hand)" in result["report"]["final_state"]
    assert (out / "run.gif").is_file() and (out / "report.json").is_file()
    assert sorted(p.name for p in out.iterdir()) == [
        "frames", "graph.png", "observation.png", "plan.json", "report.json", "run.gif"]


@pytest.mark.slow
def test_two_deliveries_in_order_both_end_delivered():
    """Seed 0: the Fanta to the hand, which takes it, then the tissue to the same hand."""
    r = sg("run", "Give me the Fanta and then a tissue", "--seed", "0", "--json")
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    result = json.loads(r.stdout)
    nodes = [n["invocation"].split("(")[0] for n in result["report"]["nodes"]]
    assert nodes == ["side_grasp", "deliver", "top_pinch", "deliver"]
    final = result["report"]["final_state"]
    assert "Delivered(fanta, hand)" in final and "Delivered(tissue, hand)" in final


@pytest.mark.slow
def test_a_pass_past_a_tall_can_in_the_middle_finds_a_spot_further_right():
    """Seed 6: the Fanta on the left, the Sprite standing in the middle strip; the left forearm
    swept over it at every spot within 12 cm of the middle. Spots reach 18 cm to either side.
    The right arm's reach across comes first and is refused (nothing moves), then the pass."""
    r = sg("run", "I want Fanta", "--seed", "6", "--json")
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    result = json.loads(r.stdout)
    first, *rest = result["report"]["nodes"]
    assert "arm=right" in first["invocation"] and first["status"] == "failure"
    assert {a["status"] for a in first["attempts"]} == {"refused"}
    assert [n["invocation"].split("(")[0] for n in rest] == ["side_grasp", "place", "side_grasp",
                                                              "deliver"]
    assert "Delivered(fanta, hand)" in result["report"]["final_state"]


@pytest.mark.slow
def test_the_squashed_coke_in_the_middle_is_taken_with_the_thumb_resting_on_the_table():
    """Seed 1: the puck at (0.49, 0.02) m. Every palm-down pose the right hand reaches puts the
    open thumb 0.2-25 mm into the table, so the grasp was refused and the request failed. The
    second search lets the force-limited fingertips rest up to ``LiftUp.tip_rest_m`` deep."""
    r = sg("run", "Hand me the squashed Coke", "--seed", "1", "--json")
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    result = json.loads(r.stdout)
    chain = [n["invocation"].split("(")[0] for n in result["report"]["nodes"]]
    assert chain == ["lift_up", "deliver"]
    assert "Delivered(coke, hand)" in result["report"]["final_state"]
