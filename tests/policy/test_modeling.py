import pytest
import torch

from skillgraph.policy import RASNet, RASNetConfig, count_parameters, rasnet_loss

ABLATIONS = [
    {},
    {"use_adm": False},
    {"use_rope": False},
    {"rope_mode": "sum"},
    {"use_wkv": False},
    {"use_smb": False},
    {"use_cmb": False},
    {"use_smb": False, "use_cmb": False, "use_spiking_branch": False, "use_gsm": False},
    {"use_wkv": False, "wkv_fallback": "mean"},
    {"scan": "bidirectional"},
    {"use_spiking_branch": False},
    {"use_spike_neuron": False},
    {"gram_mode": "pixel"},
    {"use_gsm": False},
    {"use_gsm": False, "use_spiking_branch": False},
    {"gsm_rel_bias": False, "gsm_heads": 2},
    {"use_fusion": False},
    {"head_pool": "mean"},
    {"norm": "batch"},
    {"patch_size": 4},
]


@pytest.mark.parametrize("change", ABLATIONS, ids=lambda c: ",".join(f"{k}={v}" for k, v in
                                                                     c.items()) or "full")
def test_every_variant_builds_runs_and_creates_nothing_in_forward(tiny_config, change):
    cfg = tiny_config.model_copy(update=change)
    cfg = RASNetConfig.model_validate(cfg.model_dump())        # re-validate the combination
    model = RASNet(cfg)
    keys = {k: v.shape for k, v in model.state_dict().items()}
    modules = [n for n, _ in model.named_modules()]
    x = torch.randn(2, 3, cfg.image_height, cfg.image_width)
    y = model(x)
    assert y.shape == (2, cfg.output_dim) and torch.isfinite(y).all()
    model(x)
    assert {k: v.shape for k, v in model.state_dict().items()} == keys
    assert [n for n, _ in model.named_modules()] == modules


def test_ablation_flags_remove_their_parameters(tiny_config):
    full = set(RASNet(tiny_config).state_dict())
    assert any(".spatial.decay.local" in k for k in full)
    no_adm = set(RASNet(tiny_config.model_copy(update={"use_adm": False})).state_dict())
    assert not any(".spatial.decay.local" in k for k in no_adm)
    assert any(".spatial.decay.logit" in k for k in no_adm)
    no_branch = RASNet(tiny_config.model_copy(update={"use_spiking_branch": False})).state_dict()
    assert not any(".branch." in k for k in no_branch)
    no_neuron = set(RASNet(tiny_config.model_copy(update={"use_spike_neuron": False})).state_dict())
    assert not any(".neuron." in k for k in no_neuron) and any(".branch." in k for k in no_neuron)
    no_gsm = set(RASNet(tiny_config.model_copy(update={"use_gsm": False})).state_dict())
    assert not any(".gsm." in k for k in no_gsm)
    for flag, part in (("use_smb", ".spatial."), ("use_cmb", ".channel.")):
        keys = set(RASNet(tiny_config.model_copy(update={flag: False})).state_dict())
        assert not any(part in k for k in keys) and any(part in k for k in full)
    assert not any(k.startswith("fusion.") for k in
                   RASNet(tiny_config.model_copy(update={"use_fusion": False})).state_dict())


def test_every_parameter_gets_a_gradient(tiny_config):
    model = RASNet(tiny_config)
    x = torch.randn(3, 3, 64, 64)
    rasnet_loss(model(x), torch.randn(3, 6)).backward()
    dead = [n for n, p in model.named_parameters() if p.grad is None or not p.grad.abs().sum()]
    assert dead == []


def test_feature_shapes_follow_the_paper():
    cfg = RASNetConfig()
    model = RASNet(cfg)
    f = model.forward_features(torch.randn(1, 3, 96, 128))
    assert f.f0.shape == (1, 16, 24, 32)                # H/4 x W/4 after the stem
    assert f.f1.shape == (1, 32, 12, 16)
    assert f.f2.shape == (1, 64, 6, 8)
    assert f.f3.shape == (1, 96, 3, 4)


def test_default_model_is_a_few_megabytes():
    model = RASNet(RASNetConfig())
    n = count_parameters(model)
    size = sum(t.numel() * t.element_size() for t in model.state_dict().values())
    assert 2e5 < n < 2e6 and size < 8e6


def test_config_rejects_sizes_that_do_not_tile():
    with pytest.raises(ValueError, match="multiple of 32"):
        RASNetConfig(image_width=100)
    with pytest.raises(ValueError, match="divisible"):
        RASNetConfig(channels=(6, 32, 64, 96))
    with pytest.raises(ValueError, match="do not tile"):
        RASNetConfig(image_width=96, image_height=96, patch_size=64)


def test_relative_position_bias_matches_indexing():
    from skillgraph.policy.attention import relative_bias, relative_index

    h, w, heads = 4, 6, 2
    table = torch.randn(heads, 2 * h - 1, 2 * w - 1)
    flat = table.flatten(1).t()                                        # ((2h-1)(2w-1), heads)
    assert torch.equal(relative_bias(table, h, w), flat[relative_index(h, w)].permute(2, 0, 1))


def test_backward_is_bitwise_deterministic(tiny_config):
    x = torch.randn(2, 3, 64, 64)
    grads = []
    for _ in range(2):
        torch.manual_seed(0)
        model = RASNet(tiny_config)
        model(x).square().sum().backward()
        grads.append([p.grad.clone() for p in model.parameters()])
    assert all(torch.equal(a, b) for a, b in zip(*grads, strict=True))
