"""Training a checkpoint from a collected dataset (a stand-in for the simulator collects it)."""

import pytest
from demos_fakes import FakeRunner, one_thread  # noqa: F401

from skillgraph.demos import collect, train_skill
from skillgraph.errors import CheckpointError, UnknownNameError
from skillgraph.policy import RASNet, RASNetConfig, TrainConfig, load_checkpoint
from skillgraph.policy.errors import DatasetError

TINY = RASNetConfig(image_width=32, image_height=32, channels=(8, 16, 16, 32), head_channels=8)
FAST = TrainConfig(batch_size=4, lr=2e-3, warmup_epochs=0, patience=0)


@pytest.fixture(scope="module")
def data(tmp_path_factory):
    root = tmp_path_factory.mktemp("demos") / "side_grasp"
    collect("side_grasp", "humanoid", 9, out_dir=root, run_episode=FakeRunner(fail={5}))
    return root


def fit(data, out, **kw):
    kw = {"epochs": 2, "config": TINY, "train_config": FAST, "progress": False,
          "targets": "arms", **kw}
    return train_skill("side_grasp", "humanoid", data, out, **kw)


@pytest.fixture(scope="module")
def trained(data, tmp_path_factory):
    out = tmp_path_factory.mktemp("ck") / "side_grasp"
    return (out, *fit(data, out, demos=8))


def test_train_lowers_the_loss_and_saves_a_loadable_checkpoint(data, trained):
    out, res, d = trained
    assert res.epochs_run == 2 and res.history[-1].train_loss < res.history[0].train_loss
    policy = load_checkpoint(out, expect_skill="side_grasp", expect_robot="humanoid")
    assert policy.joint_names == d.joint_names and len(d.joint_names) == 12
    info = policy.meta.dataset
    assert info.n_samples == 8 and info.seeds == d.seeds == [0, 1, 2, 3, 4, 6, 7, 8]
    # a dataset outside the working directory: its absolute path
    assert info.source == data.resolve().as_posix() and info.hash.startswith("sha256:")
    assert policy.predict(d.dataset.frames[0]).a_star.shape == (12,)
    assert (out / "loss_curve.png").is_file() and not out.with_name(out.name + ".state").exists()


def test_a_dataset_under_the_working_directory_is_recorded_relative_to_it(data, tmp_path,
                                                                         monkeypatch):
    from skillgraph.demos.training import dataset_source

    monkeypatch.chdir(data.parent)
    rel = data.name
    assert dataset_source(data) == dataset_source(rel) == rel
    assert dataset_source(data / "episodes") == f"{rel}/episodes"
    assert dataset_source(data.parent) == "."
    assert dataset_source(tmp_path) == tmp_path.resolve().as_posix()  # elsewhere: absolute
    out = tmp_path / "ck"
    fit(rel, out, demos=4, epochs=1)
    source = load_checkpoint(out).meta.dataset.source
    assert source == rel and not source.startswith("/")


def test_existing_files_are_never_replaced_silently(data, trained, tmp_path):
    out = trained[0]
    before = (out / "model.safetensors").read_bytes()
    with pytest.raises(CheckpointError, match="--overwrite"):
        fit(data, out)
    assert (out / "model.safetensors").read_bytes() == before
    (tmp_path / "mine").mkdir()
    (tmp_path / "mine" / "notes.txt").write_text("keep")
    with pytest.raises(CheckpointError, match="no checkpoint"):
        fit(data, tmp_path / "mine", overwrite=True)
    assert (tmp_path / "mine" / "notes.txt").read_text() == "keep"


def test_bad_requests(data, tmp_path):
    with pytest.raises(UnknownNameError, match="unknown skill 'wave'"):
        train_skill("wave", data_dir=data)
    with pytest.raises(DatasetError, match="of 'side_grasp', not 'lift_up'"):
        train_skill("lift_up", "humanoid", data, tmp_path / "x", progress=False)
    with pytest.raises(DatasetError, match="no demonstration dataset"):
        fit(tmp_path / "none", tmp_path / "x")
    with pytest.raises(DatasetError, match="9 episodes, 40 asked"):
        fit(data, tmp_path / "x", demos=40)
    assert not (tmp_path / "x").exists()


def test_the_mask_marks_the_moving_arm(data):
    from skillgraph.demos.loading import load_demos

    d = load_demos(data)
    m = d.dataset.mask
    for e, row in zip(d.episodes, m, strict=True):
        assert [j for j, on in zip(d.joint_names, row, strict=True) if on] == \
            e.key_pose.joint_names
        # the values not demonstrated are the other arm as it was
        idle = [j for j, on in zip(d.joint_names, row, strict=True) if not on]
        assert all(e.key_config[j] == e.start_config[j] for j in idle)


def test_a_target_channel_needs_the_object_in_the_frames(data, tmp_path):
    # the fake frames hold a red square, no Fanta: the grounding finds nothing
    cfg = TINY.model_copy(update={"target_channel": "mask"})
    with pytest.raises(DatasetError, match="fanta"):
        fit(data, tmp_path / "t", demos=8, config=cfg)


def test_frames_whose_object_is_not_found_are_left_out_up_to_a_quarter(data, monkeypatch):
    import numpy as np

    from skillgraph.demos.loading import load_demos
    from skillgraph.demos.training import with_regions
    from skillgraph.policy import grounding

    d = load_demos(data, limit=8)
    frames = d.dataset.frames

    def found_except(*unseen):
        calls = iter(range(len(frames)))   # frames are grounded in order

        def region(rgb, obj, kind, *a, **kw):
            i = next(calls)
            assert np.array_equal(rgb, frames[i])
            if d.seeds[i] in unseen:
                raise grounding.GroundingError(obj, "rule_based", "no 'fanta' in view")
            return np.full(rgb.shape[:2], i / 10, np.float32)
        return region

    monkeypatch.setattr(grounding, "target_region", found_except(3))
    with pytest.warns(UserWarning, match="seed 3 left out: the rule_based planner does not find the .* in view"):
        kept = with_regions(d, "box")
    assert kept.seeds == [s for s in d.seeds if s != 3] and len(kept.dataset) == 7
    # each kept sample keeps its own frame, target and region
    for k, s in enumerate(kept.seeds):
        i = d.seeds.index(s)
        assert np.array_equal(kept.dataset.frames[k], frames[i])
        assert np.array_equal(kept.dataset.targets[k], d.dataset.targets[i])
        assert kept.dataset.regions[k].max() == np.float32(i / 10) and kept.episodes[k].seed == s
    monkeypatch.setattr(grounding, "target_region", found_except(1, 3, 6))
    with pytest.raises(DatasetError, match="found the skill's object in only 5 of 8 frames"):
        with_regions(d, "box")


def test_input_presets():
    from skillgraph.demos.training import preset

    model, training = preset()
    assert model.target_channel == "box" and model.head_target == "centroid"
    assert model.centroid_prior and RASNet(model).prior is not None
    assert training.head_lr_scale > 1 and training.masked_loss
    rgb, _ = preset("rgb")
    assert rgb == RASNetConfig()
    with pytest.raises(UnknownNameError, match="input preset"):
        preset("depth")


def test_mirrored_targets_are_one_arms_joints_from_every_episode(data, tmp_path):
    import numpy as np

    from skillgraph.demos.loading import load_demos

    out = tmp_path / "m"
    res, d = fit(data, out, demos=8, targets="auto")   # the humanoid is mirror symmetric
    raw = load_demos(data, limit=8)
    canon = max(("left", "right"), key=[e.arm for e in raw.episodes].count)
    policy = load_checkpoint(out)
    assert policy.joint_names == d.joint_names == [
        j for j in raw.joint_names if j[0] == canon[0]]
    other = "left" if canon == "right" else "right"
    assert list(policy.meta.mirrored_arms) == [other]
    assert d.dataset.mask is None and d.dataset.dim == 6
    for i, e in enumerate(raw.episodes):
        flipped = e.arm != canon
        assert np.array_equal(d.dataset.frames[i], raw.dataset.frames[i][:, ::-1] if flipped
                              else raw.dataset.frames[i])
        assert d.dataset.targets[i].tolist() == e.key_pose.q_rad
    assert policy.gmm.dim == 6
    with pytest.raises(UnknownNameError, match="target form"):
        fit(data, tmp_path / "y", targets="both")


def test_the_checkpoint_records_which_key_poses_it_learned(data, trained, tmp_path):
    assert load_checkpoint(trained[0]).meta.dataset.labels == "executed"  # none recorded
    nominal = tmp_path / "nominal"
    collect("side_grasp", "humanoid", 4, out_dir=nominal, run_episode=FakeRunner(nominal_shift=0.2))
    _, d = fit(nominal, tmp_path / "ck", epochs=1)
    assert d.labels == "nominal" and load_checkpoint(tmp_path / "ck").meta.dataset.labels == "nominal"
    _, d = fit(nominal, tmp_path / "ck2", epochs=1, labels="executed")
    assert d.labels == load_checkpoint(tmp_path / "ck2").meta.dataset.labels == "executed"
