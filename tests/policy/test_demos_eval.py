"""Evaluation: refusals before anything is simulated, and how the rates are computed."""

import pytest
from demos_fakes import make_policy, one_thread  # noqa: F401

from skillgraph.demos import evaluate
from skillgraph.demos.evaluation import TrialResult, summarize
from skillgraph.errors import CheckpointError, UnknownNameError
from skillgraph.policy.errors import DatasetError


@pytest.fixture(scope="module")
def checkpoint(tmp_path_factory):
    path = tmp_path_factory.mktemp("ck") / "side_grasp"
    make_policy(seeds=list(range(10))).save(path)
    return path


def test_refuses_seeds_it_was_trained_on(checkpoint):
    with pytest.raises(DatasetError, match=r"seeds 5..7 overlap 3 of the 10 training seeds.*"
                                           r"--first-seed 10"):
        evaluate("side_grasp", trials=3, checkpoint=checkpoint, first_seed=5)


def test_refuses_unknown_training_seeds(tmp_path):
    make_policy(seeds=None).save(tmp_path / "ck")
    with pytest.raises(DatasetError, match="does not record its training seeds"):
        evaluate("side_grasp", trials=1, checkpoint=tmp_path / "ck")


def test_refuses_bad_requests(checkpoint, tmp_path):
    with pytest.raises(UnknownNameError, match="GMM mode 'soft'"):
        evaluate("side_grasp", checkpoint=checkpoint, gmm="soft")
    with pytest.raises(UnknownNameError, match="unknown skill 'wave'"):
        evaluate("wave", checkpoint=checkpoint)
    with pytest.raises(CheckpointError, match="checkpoint is for skill 'side_grasp'"):
        evaluate("lift_up", checkpoint=checkpoint)
    with pytest.raises(CheckpointError, match="no checkpoint at"):
        evaluate("side_grasp", checkpoint=tmp_path / "none")


def test_cli_error_is_one_line(checkpoint, monkeypatch, capsys):
    from skillgraph import cli

    monkeypatch.setattr("sys.argv", ["skillgraph", "eval", "side_grasp", "--checkpoint",
                                     str(checkpoint), "--first-seed", "0", "--trials", "2"])
    with pytest.raises(SystemExit) as e:
        cli.main()
    err = capsys.readouterr().err
    assert e.value.code == DatasetError.exit_code
    assert "overlap" in err and "Traceback" not in err


def trial(obj, selected, executed, prereq=True, skipped=False):
    return TrialResult(obj, 0, skipped, [], selected, prereq, executed,
                       "" if executed else "slipped", "", 0.0)


def test_rates():
    rows = summarize([trial("fanta", True, True), trial("fanta", True, False),
                      trial("fanta", False, True), trial("fanta", True, False, prereq=False),
                      trial("fanta", False, False, skipped=True), trial("sprite", True, True)])
    fanta, sprite = rows
    assert (fanta.trials, fanta.skipped, fanta.selected, fanta.scored, fanta.executed) == (
        4, 1, 3, 3, 2)
    assert fanta.acc_s == 0.75 and fanta.acc_t == pytest.approx(2 / 3)
    assert fanta.acc == pytest.approx(0.5) and fanta.top_failure == "slipped"
    assert (sprite.acc_s, sprite.acc_t, sprite.acc) == (1.0, 1.0, 1.0)


def test_selection_is_scored_against_the_chain_the_scene_runs():
    """Score Acc_s against the pass over where the scene needs one.

    A delivery whose object is on the other side from the recipient is passed over (place,
    then the other hand's grasp), as the planner plans it; Acc_s compares with that chain.
    """
    from skillgraph.demos.evaluation import scene_chain
    from skillgraph.graph import SkillGraph

    g = SkillGraph()
    a = g.add("side_grasp", {"obj": "fanta", "arm": "left"})
    b = g.add("place", {"obj": "fanta", "arm": "left", "region": "middle", "toward": "right",
                        "approach": "side", "then": "side_grasp"}, after=[a])
    c = g.add("side_grasp", {"obj": "fanta", "arm": "right"}, after=[b])
    g.add("deliver", {"obj": "fanta", "arm": "right"}, after=[c])
    assert scene_chain(g) == ["side_grasp", "place", "side_grasp", "deliver"]
    plain = SkillGraph()
    plain.add("deliver", {"obj": "fanta", "arm": "right"},
              after=[plain.add("side_grasp", {"obj": "fanta", "arm": "right"})])
    assert scene_chain(plain) == ["side_grasp", "deliver"]
