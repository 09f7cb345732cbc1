"""Target handling (mask, normalisation) and the input contract's extra channels."""

import dataclasses

import numpy as np
import pytest
import torch

from skillgraph.errors import CheckpointError
from skillgraph.policy import (
    ActionGMM,
    CheckpointMeta,
    DemoDataset,
    GroundingConfig,
    InputContract,
    PolicyInputError,
    RASNet,
    RASNetConfig,
    RASNetPolicy,
    TargetNormalisation,
    TrainConfig,
    load_checkpoint,
    rasnet_loss,
    train,
)
from skillgraph.policy.synthetic import square_dataset
from skillgraph.policy.training import split_indices, target_statistics

TINY = dict(image_width=64, image_height=64, channels=(8, 16, 16, 32), head_channels=8)
FAST = TrainConfig(epochs=2, batch_size=4, lr=2e-3, warmup_epochs=0, patience=0)


def test_constant_and_nearly_constant_joints_are_centred_not_scaled():
    rng = np.random.default_rng(0)
    t = np.stack([rng.normal(0.5, 0.3, 20),                 # a moving joint
                  np.full(20, 0.2),                          # constant (the idle arm at rest)
                  0.1 + rng.normal(0, 1e-5, 20)], axis=1)    # IK noise on a joint at rest
    mean, std = target_statistics(t, np.ones(t.shape, bool), min_std=1e-3)
    assert std[0] == pytest.approx(t[:, 0].std()) and std[1] == std[2] == 1.0
    assert mean == pytest.approx(t.mean(0))
    assert np.abs((t - mean) / std)[:, 1:].max() < 1e-4      # no blown-up noise


def test_statistics_count_only_demonstrated_values():
    t = np.array([[1.0, 0.0], [3.0, 0.0], [0.0, 5.0], [0.0, 7.0]])
    m = np.array([[1, 0], [1, 0], [0, 1], [0, 1]], bool)    # two "arms", one moving per row
    mean, std = target_statistics(t, m, min_std=1e-3)
    assert mean == pytest.approx([2.0, 6.0]) and std == pytest.approx([1.0, 1.0])
    mean, std = target_statistics(t, np.zeros_like(m), min_std=1e-3)  # never demonstrated
    assert mean == pytest.approx([0, 0]) and std == pytest.approx([1, 1])


def test_masked_loss_ignores_the_values_not_demonstrated():
    a, b = torch.zeros(2, 3), torch.tensor([[1.0, 100.0, 2.0], [3.0, 4.0, 100.0]])
    m = torch.tensor([[1, 0, 1], [1, 1, 0]], dtype=torch.bool)
    assert float(rasnet_loss(a, b, m)) == pytest.approx((1 + 4 + 9 + 16) / 4)
    assert float(rasnet_loss(a, b)) == pytest.approx(float((b ** 2).mean()))


def test_dataset_mask_and_regions_are_checked():
    ds = square_dataset(4, 32, 32, seed=0)
    with pytest.raises(PolicyInputError, match="dataset mask"):
        dataclasses.replace(ds, mask=np.ones((4, 5), bool))
    with pytest.raises(PolicyInputError, match="at least one demonstrated value"):
        dataclasses.replace(ds, mask=np.zeros((4, 6), bool))
    with pytest.raises(PolicyInputError, match="dataset regions"):
        dataclasses.replace(ds, regions=np.zeros((4, 16, 16)))
    assert DemoDataset(ds.frames, ds.targets).target_mask.all()


def test_masked_training_fits_the_moving_arm_and_reports_its_error(tmp_path):
    ds = square_dataset(24, 64, 64, dim=6, seed=1)
    arm = np.arange(24) % 2                                   # which "arm" moved
    targets = np.where(arm[:, None] == 0, np.c_[ds.targets[:, :3], np.full((24, 3), 0.1)],
                       np.c_[np.full((24, 3), 0.1), ds.targets[:, 3:]])
    mask = np.where(arm[:, None] == 0, [True] * 3 + [False] * 3, [False] * 3 + [True] * 3)
    ds = DemoDataset(ds.frames, targets, ids=ds.ids, mask=mask)
    r = train(ds, RASNetConfig(**TINY), tmp_path / "ck", robot="humanoid", skill="side_grasp",
              train_config=FAST, progress=False)
    m = r.policy.meta.metrics
    assert m["val_rmse_rad"] > 0 and m["val_rmse_all_rad"] > 0
    # normalisation over the demonstrated values of the training split only, not pulled
    # toward the idle arm's 0.1
    tr, _ = split_indices(24, FAST.val_fraction, FAST.seed)
    t, m = targets[tr], mask[tr]
    assert np.array(r.policy.meta.target.std) == pytest.approx(t.std(0, where=m))
    assert np.array(r.policy.meta.target.mean) == pytest.approx(t.mean(0, where=m))


def _target_policy(kind="mask", coords=False):
    cfg = RASNetConfig(**TINY, target_channel=kind, coord_channels=coords)
    targets = np.random.default_rng(0).normal(0, 0.5, size=(12, 6))
    meta = CheckpointMeta(
        robot="humanoid", skill="side_grasp", joint_names=[f"j{i}" for i in range(6)],
        input=InputContract(width=64, height=64, target=kind, grounding=GroundingConfig()),
        model=cfg, target=TargetNormalisation(mean=[0.0] * 6, std=[1.0] * 6))
    torch.manual_seed(0)
    return RASNetPolicy(RASNet(cfg), ActionGMM(cfg.gmm).fit(targets), meta)


def test_extra_channels_change_the_input_contract():
    x3 = torch.randn(2, 3, 64, 64)
    assert RASNet(RASNetConfig(**TINY))(x3).shape == (2, 6)
    coords = RASNet(RASNetConfig(**TINY, coord_channels=True))
    assert coords.stem.conv.in_channels == 5 and coords(x3).shape == (2, 6)   # added inside
    assert "coords" not in coords.state_dict()                                # not saved
    target = RASNet(RASNetConfig(**TINY, target_channel="mask"))
    assert RASNetConfig(**TINY, target_channel="box").input_channels == 4
    assert target(torch.randn(2, 4, 64, 64)).shape == (2, 6)
    with pytest.raises(ValueError, match=r"\(B, 4, H, W\)"):
        target(x3)


def test_a_target_channel_needs_a_grounding_and_a_matching_model():
    with pytest.raises(ValueError, match="needs a grounding"):
        InputContract(width=64, height=64, target="mask")
    with pytest.raises(ValueError, match="target_channel"):
        CheckpointMeta(robot="r", skill="s", joint_names=["a"],
                       input=InputContract(width=64, height=64, target="box",
                                           grounding=GroundingConfig()),
                       model=RASNetConfig(**TINY, output_dim=1),
                       target=TargetNormalisation(mean=[0.0], std=[1.0]))


def test_predict_with_a_target_region(tmp_path):
    policy = _target_policy("mask", coords=True)
    rgb = np.random.default_rng(1).integers(0, 255, (96, 128, 3), dtype=np.uint8)
    with pytest.raises(PolicyInputError, match="target channel"):
        policy.predict(rgb)
    box = (10, 20, 30, 50)
    mask = np.zeros((96, 128), bool)
    mask[20:50, 10:30] = True
    by_box = policy.predict(rgb, mode="none", target=box).a_in
    assert np.array_equal(by_box, policy.predict(rgb, mode="none", target=mask).a_in)
    other = policy.predict(rgb, mode="none", target=(90, 20, 110, 50)).a_in
    assert not np.allclose(by_box, other)                     # the region is an input
    # the contract survives the checkpoint round trip
    policy.save(tmp_path / "ck")
    back = load_checkpoint(tmp_path / "ck")
    assert back.contract.target == "mask" and back.contract.grounding == GroundingConfig()
    assert np.array_equal(back.predict(rgb, mode="none", target=box).a_in, by_box)
    plain = _target_policy("none")
    with pytest.raises(PolicyInputError, match="no target channel"):
        plain.predict_a_in(rgb[None], np.zeros((1, 96, 128)))


def test_known_joints_are_kept_and_refined_around():
    policy = _target_policy("box")
    rgb = np.zeros((64, 64, 3), np.uint8)
    known = {"j3": 0.25, "j4": -0.5, "j5": 1.0}
    p = policy.predict(rgb, mode="snap", target=(5, 5, 20, 20), known=known)
    assert list(p.a_star[3:]) == list(p.a_in[3:]) == [0.25, -0.5, 1.0]
    with pytest.raises(PolicyInputError, match="known joints"):
        policy.predict(rgb, target=(5, 5, 20, 20), known={"elbow": 0.0})


def test_training_with_a_target_channel(tmp_path):
    ds = square_dataset(16, 64, 64, seed=2, regions=True)
    cfg = RASNetConfig(**TINY, target_channel="box")
    with pytest.raises(PolicyInputError, match="dataset regions"):
        train(dataclasses.replace(ds, regions=None), cfg, tmp_path / "x", robot="humanoid",
              skill="side_grasp", train_config=FAST, progress=False)
    r = train(ds, cfg, tmp_path / "ck", robot="humanoid", skill="side_grasp",
              train_config=FAST, progress=False)
    back = load_checkpoint(tmp_path / "ck")
    assert back.contract.target == "box" and back.contract.grounding is not None
    assert np.array_equal(back.predict_a_in(ds.frames[:3], ds.regions[:3]),
                          r.policy.predict_a_in(ds.frames[:3], ds.regions[:3]))


def test_grounding_failure_is_one_clear_error():
    from skillgraph.policy.grounding import GroundingError, ground

    grey = np.full((96, 128, 3), 128, np.uint8)
    with pytest.raises(GroundingError, match="fanta"):
        ground(grey, "fanta")
    assert issubclass(GroundingError, PolicyInputError) and not issubclass(
        GroundingError, CheckpointError)


def test_keypoint_head_and_target_skips():
    from skillgraph.policy.modeling_rasnet import target_moments
    from skillgraph.policy.training import _param_groups

    with pytest.raises(ValueError, match="head_target needs a target channel"):
        RASNetConfig(**TINY, head_target="centroid")
    x = torch.randn(3, 4, 64, 64)
    for head_target in ("none", "map", "centroid"):
        cfg = RASNetConfig(**TINY, target_channel="mask", head_pool="softargmax",
                           head_target=head_target, head_norm=True, head_dropout=0.5)
        model = RASNet(cfg)
        assert model(x).shape == (3, 6)
        model.eval()
        assert model(x[:1]).shape == (1, 6)
    # the centroid and spread of a box, in [-1, 1] units
    grid = RASNet(cfg).input_grid
    r = torch.zeros(1, 1, 64, 64)
    r[..., :32, 32:] = 1.0                        # top right quarter
    mx, my, sx, sy = target_moments(r, grid)[0].tolist()
    assert mx == pytest.approx(0.5, abs=0.02) and my == pytest.approx(-0.5, abs=0.02)
    assert sx == pytest.approx(sy, abs=1e-5) and 0.25 < sx < 0.32
    groups = _param_groups(RASNet(cfg), TrainConfig(head_lr_scale=10))
    assert [g["lr_scale"] for g in groups] == [1.0, 10.0]
    assert sum(p.numel() for p in groups[1]["params"]) == sum(
        p.numel() for p in RASNet(cfg).head.parameters())


def test_centroid_monomials_reach_the_head():
    from skillgraph.policy.modeling_rasnet import centroid_monomials

    xy = torch.tensor([[2.0, 3.0], [-1.0, 0.5]])
    assert centroid_monomials(xy, 2).tolist() == [[4.0, 6.0, 9.0], [1.0, -0.5, 0.25]]
    assert centroid_monomials(xy, 3)[0].tolist() == [4, 6, 9, 8, 12, 18, 27]
    assert centroid_monomials(xy, 1).shape == (2, 0)
    x = torch.randn(2, 4, 64, 64)
    for degree, extra in ((1, 4), (2, 7), (3, 11)):
        cfg = RASNetConfig(**TINY, target_channel="box", head_pool="softargmax",
                           head_target="centroid", centroid_degree=degree, head_norm=True)
        model = RASNet(cfg)
        assert model.head.linear.in_features == model.head.features + extra
        assert model(x).shape == (2, 6)
