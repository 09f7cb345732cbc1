"""The centroid prior: a frozen closed-form ridge fit on the target's centroid under the head."""

import numpy as np
import pytest
import torch

from skillgraph.policy import RASNet, RASNetConfig, TrainConfig, load_checkpoint, train
from skillgraph.policy.data import resize_regions
from skillgraph.policy.synthetic import square_dataset
from skillgraph.policy.training import _param_groups, fit_centroid_prior

TINY = dict(image_width=64, image_height=64, channels=(8, 16, 16, 32), head_channels=8,
            target_channel="box", head_pool="softargmax", head_target="centroid",
            head_norm=True, centroid_degree=2, centroid_prior=True)


def _regions(d) -> torch.Tensor:
    return torch.from_numpy(resize_regions(d.regions, 64, 64))[:, None]


def test_prior_needs_the_centroid_head():
    with pytest.raises(ValueError, match="centroid_prior needs head_target centroid"):
        RASNetConfig(**{**TINY, "head_target": "map"})


def test_the_fit_predicts_joints_that_are_a_function_of_the_centroid():
    # square_dataset's joints are linear in the square's centre: the fit recovers them on
    # squares it has not seen, and before any training the network predicts exactly the fit
    d = square_dataset(n=60, width=64, height=64, dim=4, seed=3, regions=True)
    model = RASNet(RASNetConfig(**TINY, output_dim=4)).eval()
    y = torch.from_numpy(d.targets).float()
    r = _regions(d)
    fit_centroid_prior(model, r[:40], y[:40], ridge=1e-6)
    x = torch.cat([torch.randn(20, 3, 64, 64), r[40:]], dim=1)
    with torch.no_grad():
        pred = model(x)
    assert (pred - y[40:]).abs().max() < 1e-3
    assert torch.equal(pred, model.prior(model.centroid_features(r[40:])))


def test_each_arm_is_fitted_on_its_own_samples():
    # joints 0-1 demonstrated on the first half, 2-3 on the second; the other half's values
    # are garbage the fit must not see
    d = square_dataset(n=40, width=64, height=64, dim=4, seed=5, regions=True)
    y = torch.from_numpy(d.targets).float()
    mask = torch.zeros(40, 4, dtype=torch.bool)
    mask[:20, :2] = mask[20:, 2:] = True
    garbage = torch.where(mask, y, torch.full_like(y, 50.0))
    model = RASNet(RASNetConfig(**TINY, output_dim=4)).eval()
    fit_centroid_prior(model, _regions(d), garbage, mask, ridge=1e-6)
    with torch.no_grad():
        pred = model.prior(model.centroid_features(_regions(d)))
    assert (pred[mask] - y[mask]).abs().max() < 1e-3


def test_training_leaves_the_prior_as_fitted_and_the_checkpoint_round_trips(tmp_path):
    d = square_dataset(n=24, width=64, height=64, dim=6, seed=1, regions=True)
    cfg = RASNetConfig(**TINY)
    assert not any(p is q for g in _param_groups(RASNet(cfg), TrainConfig())
                   for p in g["params"] for q in RASNet(cfg).prior.parameters())
    tcfg = TrainConfig(epochs=2, batch_size=4, lr=2e-3, warmup_epochs=0, patience=0,
                       val_fraction=0.25)
    res = train(d, cfg, tmp_path / "ck", robot="r", skill="s", train_config=tcfg,
                progress=False)
    model = res.policy.model
    # refit on the same training split and normalisation: identical weights
    tr = np.sort(np.setdiff1d(np.arange(24), [d.ids.index(i) for i in
                                             res.policy.meta.dataset.val_ids]))
    norm = res.policy.meta.target
    y = torch.from_numpy((d.targets[tr] - norm.mean) / np.asarray(norm.std)).float()
    fresh = RASNet(cfg)
    fit_centroid_prior(fresh, _regions(d)[tr], y, ridge=tcfg.prior_ridge)
    assert torch.allclose(model.prior.weight, fresh.prior.weight, atol=1e-6)
    assert model.head.linear.weight.abs().sum() > 0          # the head did learn
    loaded = load_checkpoint(tmp_path / "ck")
    x = torch.cat([torch.randn(3, 3, 64, 64), _regions(d)[:3]], dim=1)
    with torch.no_grad():
        assert torch.equal(loaded.model.eval()(x), model.eval()(x))


def test_batchnorm_never_trains_on_a_batch_of_one(tmp_path):
    # 9 training samples in batches of 4 would leave one alone; a single one is refused
    d = square_dataset(n=12, width=64, height=64, dim=6, seed=2, regions=True)
    tcfg = TrainConfig(epochs=1, batch_size=4, warmup_epochs=0, patience=0, val_fraction=0.25)
    res = train(d, RASNetConfig(**TINY), tmp_path / "ck", robot="r", skill="s",
                train_config=tcfg, progress=False)
    assert res.epochs_run == 1
    from skillgraph.policy import PolicyInputError

    one = square_dataset(n=2, width=64, height=64, dim=6, seed=2, regions=True)
    with pytest.raises(PolicyInputError, match="at least 2 samples"):
        train(one, RASNetConfig(**TINY), tmp_path / "ck1", robot="r", skill="s",
              train_config=tcfg, progress=False)
    assert not (tmp_path / "ck1").exists()


def test_the_base_anchor_places_objects_of_any_height_where_they_stand():
    """Two upright boxes on the same spot, one twice as tall: the base features agree.

    The centroid ones do not (the taller one's centre is higher in the frame).
    """
    def region(top: int) -> torch.Tensor:
        r = torch.zeros(1, 1, 64, 64)
        r[..., top:48, 20:30] = 1.0
        return r

    short, tall = region(32), region(16)
    base = RASNet(RASNetConfig(**{**TINY, "centroid_anchor": "base"}, output_dim=4))
    mean = RASNet(RASNetConfig(**TINY, output_dim=4))
    fb = base.centroid_features(torch.cat([short, tall]))
    fm = mean.centroid_features(torch.cat([short, tall]))
    assert fb.shape[1] == fm.shape[1] - 1  # no spread in y
    # the bottom to within the half-pixel a discrete rectangle's sqrt(3) std is off by
    assert (fb[0] - fb[1]).abs().max() < 2.0 / 64
    assert (fm[0, 1] - fm[1, 1]).abs() > 0.2
