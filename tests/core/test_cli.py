"""The CLI as a user meets it: exit codes, one-line errors, no tracebacks, JSON output."""

import json
import subprocess
import sys

import pytest


def sg(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "skillgraph.cli", *args], capture_output=True,
                          text=True, cwd=cwd, timeout=120)


@pytest.fixture
def graph_file(tmp_path, fanta_graph):
    p = tmp_path / "g.json"
    p.write_text(fanta_graph.to_json())
    return p


def test_skills_json_lists_the_builtins():
    r = sg("skills", "--json")
    assert r.returncode == 0, r.stderr
    names = {s["name"] for s in json.loads(r.stdout)["skills"]}
    assert {"side_grasp", "lift_up", "top_pinch", "pour", "deliver"} <= names


def test_dry_run_from_a_graph_file(graph_file):
    r = sg("run", "I want Fanta", "--dry-run", "--graph", str(graph_file), "--json")
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["report"]["outcome"] == "success"
    assert ["Delivered", "fanta", "hand"] in out["final_state"]


def test_plan_prints_the_tree(graph_file):
    r = sg("plan", "I want Fanta", "--graph", str(graph_file))
    assert r.returncode == 0, r.stderr
    assert "[n0] side_grasp(obj=fanta)" in r.stdout


@pytest.mark.parametrize(
    "args, code, message",
    [
        (["run", "x", "--dry-run", "--graph", "/nonexistent.json"], 5, "no such graph file"),
        (["robots", "show", "r2d2"], 3, "unknown robot 'r2d2'"),
        (["no-such-command"], 2, "No such command"),
    ],
)
def test_errors_are_one_line_with_distinct_codes(args, code, message):
    r = sg(*args)
    assert r.returncode == code
    assert message in r.stderr
    assert "Traceback" not in r.stderr


def test_invalid_graph_file_exit_code(tmp_path):
    p = tmp_path / "bad.json"
    p.write_text(json.dumps({"nodes": [{"id": "a", "skill": "deliver", "params": {"obj": "fanta"}}]}))
    state = tmp_path / "s.json"
    state.write_text(json.dumps([["HandEmpty", "right"]]))
    r = sg("run", "x", "--dry-run", "--graph", str(p), "--state", str(state))
    assert r.returncode == 5
    assert "node 'a': deliver(obj=fanta, to=hand, arm=right): precondition Holding(right, fanta)" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1


def test_a_user_skill_on_the_search_path_shows_in_skills(tmp_path):
    import os
    import pathlib

    example = pathlib.Path(__file__).parents[2] / "examples" / "01_declare_a_skill.py"
    r = subprocess.run([sys.executable, "-m", "skillgraph.cli", "skills", "--json"], capture_output=True,
                       text=True, env={**os.environ, "SKILLGRAPH_PLUGINS": str(example)}, timeout=120)
    assert r.returncode == 0, r.stderr
    shake = [s for s in json.loads(r.stdout)["skills"] if s["name"] == "shake"]
    assert shake and shake[0]["params"] == {"obj": "str", "arm": "left|right", "times": "int"}
