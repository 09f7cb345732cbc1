"""Collect -> train -> eval on the simulator, a couple of episodes (slow)."""

import numpy as np
import pytest
from demos_fakes import one_thread  # noqa: F401

from skillgraph.demos import collect, evaluate, load_demos, train_skill
from skillgraph.demos.dataset import read_episode, read_manifest
from skillgraph.policy import RASNetConfig, TrainConfig

pytestmark = [pytest.mark.slow, pytest.mark.sim]


@pytest.fixture(scope="module")
def demos(tmp_path_factory):
    root = tmp_path_factory.mktemp("demos") / "side_grasp"
    first = collect("side_grasp", "humanoid", 1, out_dir=root, max_seeds=4)
    again = collect("side_grasp", "humanoid", 2, out_dir=root, max_seeds=4)
    return root, first, again


def test_collect_records_and_resumes(demos):
    root, first, again = demos
    assert first.card.episodes == 1 and again.card.episodes == 2
    assert again.skipped == first.new_ok + first.new_failed
    m = read_manifest(root)
    assert len({r.seed for r in m.seeds}) == len(m.seeds)
    for rec in m.ok:
        ep = read_episode(root, rec.episode)
        e = ep.episode
        assert ep.frame.shape == (480, 640, 3) and e.frame_size == (640, 480)
        assert e.object == ("fanta", "sprite")[e.seed % 2] and e.chain == ["side_grasp"]
        assert [e.key_config[j] for j in e.key_pose.joint_names] == e.key_pose.q_rad
        assert ep.q.shape == (e.trajectory_steps, 12) and ep.t[0] == 0.0
        assert np.ptp(ep.q[:, :6], axis=0).max() > 0.3  # the arm moved
        # it got to the key pose on the way (within the position controller's tracking)
        assert np.abs(ep.q[:, :6] - np.array(e.key_pose.q_rad)).max(axis=1).min() < 0.05


def test_train_then_eval(demos, tmp_path):
    root = demos[0]
    cfg = RASNetConfig(image_width=64, image_height=64, channels=(8, 16, 16, 32), head_channels=8)
    res, d = train_skill("side_grasp", "humanoid", root, tmp_path / "ck", epochs=1, config=cfg,
                         train_config=TrainConfig(batch_size=2), progress=False)
    assert res.policy.meta.dataset.seeds == d.seeds == load_demos(root).seeds
    ev = evaluate("side_grasp", trials=1, objects=["fanta"], checkpoint=tmp_path / "ck")
    (row,) = ev.rows
    assert ev.seeds == [100_000] and row.object == "fanta"
    assert row.trials + row.skipped == 1 and 0.0 <= (row.acc if row.trials else 0.0) <= 1.0


def test_ablate_trains_each_variant_once_and_tabulates(demos, tmp_path):
    import json
    import shutil

    from skillgraph.demos.ablation import ablate
    from skillgraph.policy import load_checkpoint

    root = tmp_path / "demos"
    shutil.copytree(demos[0], root)
    collect("side_grasp", "humanoid", 3, out_dir=root, max_seeds=4)   # 2 to train, 1 to validate
    kw = dict(trials=1, objects=["fanta"], demos=3, epochs=1, data=root, progress=False)
    rows = ablate("side_grasp", "humanoid", tmp_path / "abl", ["full", "gmm_snap", "rope"], **kw)
    assert [r.variant for r in rows] == ["full", "gmm_snap", "rope"]
    assert rows[0].checkpoint == rows[1].checkpoint != rows[2].checkpoint
    assert load_checkpoint(tmp_path / "abl" / "rope").meta.model.use_rope is False
    assert load_checkpoint(tmp_path / "abl" / "full").meta.model.centroid_prior is True
    saved = json.loads((tmp_path / "abl" / "ablation.json").read_text())
    assert [r["variant"] for r in saved["rows"]] == ["full", "gmm_snap", "rope"]
    weights = tmp_path / "abl" / "rope" / "model.safetensors"
    stamp = weights.stat().st_mtime_ns
    ablate("side_grasp", "humanoid", tmp_path / "abl", ["rope"], **kw)      # reused, not retrained
    assert weights.stat().st_mtime_ns == stamp
