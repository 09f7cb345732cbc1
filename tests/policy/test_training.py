import json

import numpy as np
import pytest
import torch
from safetensors.torch import load_file

from skillgraph.errors import CheckpointError
from skillgraph.policy import (
    AugmentConfig,
    DemoDataset,
    PolicyInputError,
    RASNetConfig,
    TrainConfig,
    load_checkpoint,
    photometric_augment,
    train,
)
from skillgraph.policy.synthetic import square_dataset
from skillgraph.policy.training import lr_at, split_indices


class Interrupt(Exception):
    pass


def test_training_learns_the_synthetic_task(tmp_path, tiny_config):
    ds = square_dataset(48, 64, 64, seed=1)
    tc = TrainConfig(epochs=6, batch_size=4, lr=2e-3, warmup_epochs=1, patience=0)
    r = train(ds, tiny_config, tmp_path / "ck", robot="humanoid", skill="side_grasp",
              train_config=tc, progress=False)
    # losses are MSE of targets normalised to unit variance: 1.0 = always predicting the mean
    assert r.best_val_loss < 0.5
    assert r.history[-1].train_loss < r.history[0].train_loss
    assert r.epochs_run == 6 and not r.stopped_early
    meta = json.loads((tmp_path / "ck" / "config.json").read_text())
    assert meta["dataset"]["n_train"] == 38 and meta["dataset"]["n_val"] == 10
    assert len(meta["dataset"]["val_ids"]) == 10
    assert meta["metrics"]["best_val_loss"] == pytest.approx(r.best_val_loss)
    assert len(meta["target"]["std"]) == 6 and meta["training"]["epochs"] == 6
    assert (tmp_path / "ck" / "loss_curve.png").read_bytes()[:4] == b"\x89PNG"
    assert not (tmp_path / "ck.state").exists()                          # cleaned after success
    # the checkpoint reproduces the returned policy
    back = load_checkpoint(tmp_path / "ck", expect_skill="side_grasp")
    assert np.array_equal(back.predict_a_in(ds.frames[:4]), r.policy.predict_a_in(ds.frames[:4]))


def test_resume_gives_the_same_weights(tmp_path, tiny_config):
    ds = square_dataset(16, 64, 64, seed=2)
    tc = TrainConfig(epochs=3, batch_size=4, warmup_epochs=1, patience=0)
    kw = dict(robot="humanoid", skill="side_grasp", train_config=tc, progress=False)
    full = train(ds, tiny_config, tmp_path / "a", **kw)

    def stop_after_first(rec):
        if rec.epoch == 1:
            raise Interrupt

    with pytest.raises(Interrupt):
        train(ds, tiny_config, tmp_path / "b", on_epoch_end=stop_after_first, **kw)
    assert (tmp_path / "b.state" / "training_state.json").is_file()
    assert not (tmp_path / "b").exists()
    resumed = train(ds, tiny_config, tmp_path / "b", **kw)
    assert resumed.epochs_run == 3 and [h.epoch for h in resumed.history] == [1, 2, 3]
    assert [h.train_loss for h in resumed.history] == [h.train_loss for h in full.history]
    wa = load_file(str(tmp_path / "a" / "model.safetensors"))
    wb = load_file(str(tmp_path / "b" / "model.safetensors"))
    assert wa.keys() == wb.keys() and all(torch.equal(wa[k], wb[k]) for k in wa)


def test_resume_refuses_other_data(tmp_path, tiny_config):
    ds = square_dataset(8, 64, 64, seed=2)
    tc = TrainConfig(epochs=2, batch_size=4, patience=0)
    kw = dict(robot="r", skill="s", train_config=tc, progress=False)

    def stop(rec):
        raise Interrupt

    with pytest.raises(Interrupt):
        train(ds, tiny_config, tmp_path / "c", on_epoch_end=stop, **kw)
    other = square_dataset(8, 64, 64, seed=3)
    with pytest.raises(CheckpointError, match="another dataset"):
        train(other, tiny_config, tmp_path / "c", **kw)


def test_early_stopping(tmp_path, tiny_config):
    ds = square_dataset(8, 64, 64, seed=2)
    tc = TrainConfig(epochs=20, batch_size=8, patience=2, min_delta=10.0)
    r = train(ds, tiny_config, tmp_path / "d", robot="r", skill="s", train_config=tc,
              progress=False)
    assert r.stopped_early and r.epochs_run == 3 and r.best_epoch == 1


def test_dataset_is_checked(tmp_path, tiny_config):
    with pytest.raises(PolicyInputError, match="uint8"):
        DemoDataset(np.zeros((2, 8, 8, 3), np.float32), np.zeros((2, 6)))
    with pytest.raises(PolicyInputError, match="6 joints"):
        train(DemoDataset(np.zeros((2, 8, 8, 3), np.uint8), np.zeros((2, 5))), tiny_config,
              tmp_path / "e", robot="r", skill="s", progress=False)


def test_split_and_schedule():
    tr, va = split_indices(40, 0.2, seed=0)
    assert len(va) == 8 and sorted(np.concatenate([tr, va]).tolist()) == list(range(40))
    assert np.array_equal(split_indices(40, 0.2, seed=0)[1], va)
    tc = TrainConfig(epochs=10, warmup_epochs=2, lr=1.0, min_lr_ratio=0.1)
    lrs = [lr_at(e, tc) for e in range(10)]
    assert lrs[0] < lrs[1] < lrs[2] == 1.0 and lrs[-1] == pytest.approx(0.1)


def test_augmentation_is_photometric_only():
    ds = square_dataset(4, 64, 64, seed=0)
    x = torch.from_numpy(ds.frames).permute(0, 3, 1, 2).float() / 255
    cfg = AugmentConfig(noise_std=0.0)
    y = photometric_augment(x, cfg, torch.Generator().manual_seed(0))
    assert y.shape == x.shape and 0 <= y.min() and y.max() <= 1
    assert not torch.allclose(x, y)
    # the red square is still exactly where it was: same pixels stand out from the background
    red_x = (x[:, 0] - x[:, 1]) > 0.3
    red_y = (y[:, 0] - y[:, 1]) > 0.2
    assert torch.equal(red_x, red_y)
    again = photometric_augment(x, cfg, torch.Generator().manual_seed(0))
    assert torch.equal(y, again)                                         # seeded
    assert torch.equal(photometric_augment(x, AugmentConfig(enabled=False), None), x)


@pytest.mark.slow
def test_default_model_learns_the_synthetic_task(tmp_path):
    ds = square_dataset(40, 128, 96, seed=0)
    tc = TrainConfig(epochs=40, batch_size=8, patience=0)
    r = train(ds, RASNetConfig(), tmp_path / "ck", robot="humanoid", skill="side_grasp",
              train_config=tc, progress=False)
    assert r.best_val_loss < 0.25
    assert r.policy.meta.metrics["val_rmse_rad"] < 0.3
