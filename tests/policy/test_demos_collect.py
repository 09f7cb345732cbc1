"""Collection's on-disk format and resumability, with a stand-in for the simulator."""

import json

import numpy as np
import pytest
from demos_fakes import FakeRunner, arm_of

from skillgraph.demos import collect, load_demos
from skillgraph.demos.dataset import read_episode, read_manifest
from skillgraph.errors import UnknownNameError
from skillgraph.policy.errors import DatasetError


def run(tmp_path, episodes, runner, **kw):
    return collect("side_grasp", "humanoid", episodes, out_dir=tmp_path / "d",
                   run_episode=runner, **kw)


def test_format(tmp_path):
    res = run(tmp_path, 2, FakeRunner(fail={1}))
    root = tmp_path / "d"
    assert (res.new_ok, res.new_failed, res.card.episodes, res.card.failures) == (2, 1, 2, 1)
    assert sorted(p.name for p in (root / "episodes").iterdir()) == ["seed-000000", "seed-000002"]
    assert {p.name for p in (root / "episodes" / "seed-000002").iterdir()} == {
        "frame.png", "episode.json", "trajectory.safetensors"}
    m = read_manifest(root)
    assert [(r.seed, r.object, r.status) for r in m.seeds] == [
        (0, "fanta", "ok"), (1, "sprite", "failed"), (2, "fanta", "ok")]
    assert "slipped" in m.seeds[1].reason
    card = json.loads((root / "card.json").read_text())
    assert card["per_object"] == {"fanta": {"ok": 2, "failed": 0}, "sprite": {"ok": 0, "failed": 1}}
    assert card["seeds"] == [0, 2] and card["failed_seeds"] == [1]
    assert "| sprite | 0 | 1 |" in (root / "README.md").read_text()
    ep = read_episode(root, "seed-000002")
    assert ep.frame.dtype == np.uint8 and ep.frame.shape == (64, 64, 3)
    assert ep.q.shape == (5, 6) and ep.episode.arm == "right"
    assert not list(root.rglob("*.pkl")) and not list(root.rglob("*.npz"))


def test_resume_counts_add_up(tmp_path):
    first = FakeRunner(fail={1})
    run(tmp_path, 2, first)
    again = FakeRunner(fail={1, 4})
    res = run(tmp_path, 4, again)
    assert first.ran == [0, 1, 2] and again.ran == [3, 4, 5]  # kept and failed seeds skipped
    assert (res.skipped, res.new_ok, res.new_failed) == (3, 2, 1)
    assert (res.card.episodes, res.card.failures, res.complete) == (4, 2, True)
    seeds = [r.seed for r in read_manifest(tmp_path / "d").seeds]
    assert seeds == sorted(set(seeds)) == [0, 1, 2, 3, 4, 5]
    assert run(tmp_path, 4, FakeRunner()).new_ok == 0  # nothing left to do


def test_interrupt_leaves_no_half_episode(tmp_path):
    with pytest.raises(KeyboardInterrupt):
        run(tmp_path, 5, FakeRunner(interrupt_at=2))
    root = tmp_path / "d"
    assert [r.seed for r in read_manifest(root).seeds] == [0, 1]
    assert json.loads((root / "card.json").read_text())["episodes"] == 2  # card written anyway
    # a crash between the rename and the manifest update, and a temporary leftover
    (root / "episodes" / ".seed-000002.tmp-x").mkdir()
    run(tmp_path, 3, FakeRunner())
    assert not [p for p in (root / "episodes").iterdir() if p.name.startswith(".")]
    assert len(read_manifest(root).ok) == 3


def test_orphan_episode_is_adopted(tmp_path):
    run(tmp_path, 2, FakeRunner())
    root = tmp_path / "d"
    m = json.loads((root / "manifest.json").read_text())
    m["seeds"] = m["seeds"][:1]  # the manifest update of seed 1 was lost
    (root / "manifest.json").write_text(json.dumps(m))
    runner = FakeRunner()
    res = run(tmp_path, 2, runner)
    assert runner.ran == [] and res.card.seeds == [0, 1]


def test_refuses_other_datasets_and_folders(tmp_path):
    run(tmp_path, 1, FakeRunner())
    with pytest.raises(DatasetError, match="objects"):
        run(tmp_path, 1, FakeRunner(), objects=["fanta"])
    with pytest.raises(DatasetError, match="side_grasp"):
        collect("lift_up", "humanoid", 1, out_dir=tmp_path / "d", run_episode=FakeRunner())
    (tmp_path / "busy").mkdir()
    (tmp_path / "busy" / "notes.txt").write_text("mine")
    with pytest.raises(DatasetError, match="not empty"):
        collect("side_grasp", "humanoid", 1, out_dir=tmp_path / "busy", run_episode=FakeRunner())
    assert (tmp_path / "busy" / "notes.txt").read_text() == "mine"
    with pytest.raises(UnknownNameError, match="available: coke, fanta, spray, sprite"):
        run(tmp_path, 1, FakeRunner(), objects=["tissue"])
    with pytest.raises(UnknownNameError, match="unknown skill 'wave'"):
        collect("wave", "humanoid", 1, out_dir=tmp_path / "w", run_episode=FakeRunner())


def test_load_demos_targets_cover_both_arms(tmp_path):
    run(tmp_path, 4, FakeRunner())
    d = load_demos(tmp_path / "d", skill="side_grasp", robot="humanoid")
    assert d.seeds == [0, 1, 2, 3] and d.dataset.frames.shape == (4, 64, 64, 3)
    assert d.joint_names[:6] == [f"l_{n}" for n in (
        "shoulder_pitch", "shoulder_roll", "shoulder_yaw", "elbow", "wrist_roll", "wrist_pitch")]
    assert len(d.joint_names) == 12 and d.dataset.ids[0] == "seed-000000"
    from demos_fakes import POOL
    for i, s in enumerate(d.seeds):
        moved = slice(0, 6) if arm_of(s) == "left" else slice(6, 12)
        assert np.allclose(d.dataset.targets[i, moved], POOL.targets[s])
    assert load_demos(tmp_path / "d", limit=2).seeds == [0, 1]
    with pytest.raises(DatasetError, match="4 episodes, 9 asked"):
        load_demos(tmp_path / "d", limit=9)
    with pytest.raises(DatasetError, match="no demonstration dataset"):
        load_demos(tmp_path / "nothing")


def test_load_demos_labels(tmp_path):
    from demos_fakes import POOL

    run(tmp_path, 4, FakeRunner(nominal_shift=0.25))
    root = tmp_path / "d"
    executed = load_demos(root, labels="executed")
    for labels in ("nominal", "auto"):  # auto: every episode has its nominal pose
        d = load_demos(root, labels=labels)
        assert d.labels == "nominal"
        moved = d.dataset.mask
        assert np.allclose(d.dataset.targets[moved], executed.dataset.targets[moved] + 0.25)
        assert np.allclose(d.dataset.targets[~moved], executed.dataset.targets[~moved])
        for i, s in enumerate(d.seeds):
            assert np.allclose(d.dataset.targets[i][moved[i]], POOL.targets[s] + 0.25)
    assert executed.labels == "executed"

    run(tmp_path / "old", 3, FakeRunner(nominal_shift=0.25, no_nominal={1}))
    old = tmp_path / "old" / "d"
    assert load_demos(old).labels == load_demos(old, labels="auto").labels == "executed"
    with pytest.raises(DatasetError, match="seed 1 has no nominal pose"):
        load_demos(old, labels="nominal")
    with pytest.raises(UnknownNameError, match="unknown label form 'clean'"):
        load_demos(old, labels="clean")


def test_seed_budget(tmp_path):
    res = run(tmp_path, 3, FakeRunner(fail={0, 1, 2, 3}), max_seeds=2)
    assert (res.new_failed, res.card.episodes, res.complete) == (2, 0, False)
    res = run(tmp_path, 1, FakeRunner(fail={2, 3}))
    assert res.skipped == 2 and res.card.seeds == [4] and res.complete


@pytest.mark.parametrize("args, code, message", [
    (["collect", "wave"], 3, "unknown skill 'wave'"),
    (["collect", "side_grasp", "--objects", "fanta,tissue"], 3, "available: coke, fanta, spray, sprite"),
    (["train", "side_grasp", "--data", "{tmp}/none"], 15, "no demonstration dataset"),
    (["eval", "side_grasp", "--gmm", "soft"], 3, "unknown GMM mode 'soft'"),
    (["train", "side_grasp", "--input", "rgb", "--centroid-prior"], 2,
     "centroid_prior needs head_target centroid (with --input rgb)"),
    (["train", "side_grasp", "--centroid-anchor", "top"], 2, "Input should be 'mean' or 'base'"),
])
def test_cli_errors_are_one_line(args, code, message, tmp_path, monkeypatch, capsys):
    from skillgraph import cli

    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr("sys.argv", ["skillgraph", *[a.format(tmp=tmp_path) for a in args]])
    with pytest.raises(SystemExit) as e:
        cli.main()
    err = capsys.readouterr().err
    assert e.value.code == code and message in err and "Traceback" not in err
    assert not (tmp_path / "demos").exists()  # nothing written on a refused request
