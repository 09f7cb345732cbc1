"""The inference fast paths compute the same function as the reference path.

The fast paths run in eval mode with gradients off; training, and every call with gradients on,
runs the reference path. The whole network's fast path is ``RASNet.inference_form()``
(:mod:`skillgraph.policy.inference`).
"""

import copy
import io
from pathlib import Path

import numpy as np
import pytest
import torch

import skillgraph.policy.inference as inference
from skillgraph.policy import RASNet, RASNetConfig
from skillgraph.policy.attention import GuidedSelfAttention, relative_bias
from skillgraph.policy.layers import Stem
from skillgraph.policy.policy import torch_threads
from skillgraph.policy.spiking import AdaptiveSpikeNeuron, lif, lif_rate

SHIPPED = sorted(p.parent for p in
                 (Path(__file__).parents[2] / "skills" / "checkpoints").glob("*/*/config.json"))


def _reference(module, *args):
    """Run the reference path: eval mode with gradients on (the fast paths need both off)."""
    with torch.enable_grad():
        return module(*args).detach()


@pytest.mark.parametrize(("heads", "batch", "rel_bias"),
                         [(1, 1, True), (1, 3, True), (2, 3, True), (4, 1, True), (2, 2, False)])
def test_attention_fast_path_matches_reference(heads, batch, rel_bias):
    m = GuidedSelfAttention(24, 16, (6, 8), heads, rel_bias).eval()
    if rel_bias:
        with torch.no_grad():
            m.bias_table.normal_()    # a bias that matters, not the 0.02 initialisation
    q, kv = torch.randn(batch, 24, 6, 8), torch.randn(batch, 16, 6, 8)
    ref = _reference(m, q, kv)
    with torch.inference_mode():
        fast = m(q, kv)
    with torch.no_grad():
        fast2 = m(q, kv)              # the cache built under inference_mode, read under no_grad
    assert torch.allclose(fast, ref, atol=1e-5, rtol=0)
    assert torch.allclose(fast2, ref, atol=1e-5, rtol=0)


def test_bias_cache_follows_the_table_and_training_ignores_it():
    m = GuidedSelfAttention(8, 8, (4, 6)).eval()
    with torch.no_grad():
        first = m.cached_position_bias().clone()
        assert m.cached_position_bias() is m.cached_position_bias()   # built once
        m.bias_table.add_(1.0)                                          # an optimiser step
        assert torch.equal(m.cached_position_bias(), first + 1.0)
    state = {k: torch.randn_like(v) for k, v in m.state_dict().items()}
    m.load_state_dict(state)                                            # a checkpoint
    with torch.no_grad():
        assert torch.equal(m.cached_position_bias(), relative_bias(state["bias_table"], 4, 6))
    assert "_bias_cache" not in "".join(m.state_dict())               # nothing saved
    # gradients reach the table in train mode and in eval mode with gradients on
    for train in (True, False):
        m.train(train)
        m.zero_grad()
        m(torch.randn(2, 8, 4, 6), torch.randn(2, 8, 4, 6)).square().sum().backward()
        assert m.bias_table.grad.abs().sum() > 0


@pytest.mark.parametrize("steps", [1, 3, 4, 5])
@pytest.mark.parametrize("reset", [0.0, 0.3, -0.5])
def test_lif_rate_is_exactly_the_mean_spike_rate(steps, reset):
    g = torch.Generator().manual_seed(steps)
    x = torch.randn(3, 8, 7, 9, generator=g) * 2
    decay = torch.rand(steps, 3, 1, 7, 9, generator=g)
    ref = lif(x.expand(steps, *x.shape), decay, threshold=1.0, reset=reset).mean(0)
    assert torch.equal(lif_rate(x, decay, 1.0, reset), ref)
    n = AdaptiveSpikeNeuron(8, timesteps=steps, reset=reset).eval()
    with torch.inference_mode():
        fast = n.rate(x)
    assert torch.equal(fast, _reference(lambda t: n(t).rate, x))


def test_stem_fast_pool_is_exact():
    stem = Stem(16, 4).eval()
    x = torch.randn(2, 4, 96, 128)
    with torch.inference_mode():
        fast = stem(x)
    assert fast.is_contiguous() and torch.equal(fast, _reference(stem, x))


BOX = {"target_channel": "box"}
VARIANTS = [
    {}, {"gsm_heads": 2, "head_pool": "softargmax"}, {"use_spiking_branch": False},
    {"gsm_rel_bias": False}, {"use_smb": False}, {"use_cmb": False}, {"use_gsm": False},
    {"use_gsm": False, "use_spiking_branch": False}, {"use_adm": False}, {"use_rope": False},
    {"use_wkv": False}, {"use_wkv": False, "wkv_fallback": "mean"}, {"scan": "bidirectional"},
    {"norm": "batch"}, {"gram_mode": "pixel"}, {"use_spike_neuron": False},
    {"spike_reset": 0.3}, {"rope_mode": "sum"}, {"head_pool": "flatten"}, {"head_pool": "mean"},
    {"coord_channels": True}, {"use_fusion": False}, {"head_norm": True},
    {**BOX, "head_target": "map"},
    {**BOX, "head_target": "centroid", "head_pool": "softargmax", "head_norm": True,
     "centroid_prior": True},
]


def _random_statistics(model: RASNet) -> RASNet:
    """Give the norms running statistics and the prior weights, so folding them is tested."""
    with torch.no_grad():
        for m in model.modules():
            if isinstance(m, torch.nn.BatchNorm2d | torch.nn.BatchNorm1d):
                m.running_mean.normal_()
                m.running_var.uniform_(0.5, 2.0)
        if model.prior is not None:
            model.prior.weight.normal_()
            model.head.linear.weight.normal_()
    return model


@pytest.mark.parametrize("changes", VARIANTS, ids=lambda c: ",".join(f"{k}={v}" for k, v in
                                                                     c.items()) or "default")
def test_model_fast_path_matches_reference(tiny_config, changes):
    """Every configuration, at batch 3 and batch 1, gives the reference's a_in."""
    cfg = RASNetConfig.model_validate({**tiny_config.model_dump(), **changes})
    model = _random_statistics(RASNet(cfg)).eval()
    x = torch.randn(3, cfg.input_channels, cfg.image_height, cfg.image_width)
    if cfg.input_channels > 3:
        x[:, 3] = (torch.rand(3, cfg.image_height, cfg.image_width) > 0.7).float()
    ref = _reference(model, x)
    with torch.inference_mode():
        fast = model(x)
        one = torch.cat([model(x[i:i + 1]) for i in range(3)])
    scale = max(1.0, ref.abs().max().item())
    assert torch.allclose(fast, ref, atol=1e-5 * scale, rtol=0)
    assert torch.allclose(one, ref, atol=1e-5 * scale, rtol=0)


def test_inference_form_follows_the_weights_and_training_ignores_it(tiny_config):
    model = RASNet(tiny_config).eval()
    x = torch.randn(2, 3, tiny_config.image_height, tiny_config.image_width)
    with torch.inference_mode():
        form = model.inference_form()
        assert model.inference_form() is form                     # built once
        model(x)
    opt = torch.optim.SGD(model.parameters(), lr=0.1)
    for train in (True, False):         # gradients in train mode and in eval mode with grad on
        model.train(train)
        opt.zero_grad()
        model(x).square().sum().backward()
        assert all(p.grad is not None for p in model.stages[0].parameters())
        opt.step()                                                  # an in-place update
    model.eval()
    with torch.inference_mode():
        assert model.inference_form() is not form                 # rebuilt after the step
        assert torch.allclose(model(x), _reference(model, x), atol=1e-5)
    state = {k: v + 0.01 * torch.randn_like(v) if v.is_floating_point() else v
             for k, v in model.state_dict().items()}
    model.load_state_dict(state)                                   # a checkpoint
    with torch.no_grad():
        assert torch.allclose(model(x), _reference(model, x), atol=1e-5)
    assert not any("inference" in k for k in model.state_dict())  # nothing saved
    copied = copy.deepcopy(model)                                  # the cache is not copied
    torch.save(model, io.BytesIO())
    with torch.inference_mode():
        assert copied._inference is None and torch.equal(copied(x), model(x))


def test_float64_models_keep_the_reference_inference(tiny_config):
    """The inference form is a float32 CPU optimisation: other dtypes run the modules."""
    model = RASNet(tiny_config).double().eval()
    x = torch.randn(2, 3, tiny_config.image_height, tiny_config.image_width, dtype=torch.float64)
    with torch.inference_mode():
        out = model(x)
    assert out.dtype == torch.float64 and model._inference is None
    assert torch.allclose(out, _reference(model, x), atol=1e-10)


def test_packed_convs_fall_back_to_torch(tiny_config, monkeypatch):
    """Without oneDNN the inference form runs F.conv2d and gives the same result."""
    model = RASNet(tiny_config).eval()
    x = torch.randn(2, 3, tiny_config.image_height, tiny_config.image_width)
    with torch.inference_mode():
        packed = model.inference_form()
        assert packed.stem_conv.packed is not None or not torch.backends.mkldnn.is_available()
        monkeypatch.setattr(torch.backends.mkldnn, "is_available", lambda: False)
        plain = inference.InferenceRASNet(model)
        assert plain.stem_conv.packed is None
        assert torch.allclose(plain(x), packed(x), atol=1e-5)


@pytest.mark.parametrize("bias", [True, False])
def test_chunked_attention_is_the_whole_attention(bias):
    g = torch.Generator().manual_seed(0)
    q, kt, v = (torch.randn(2, 70, 8, generator=g), torch.randn(2, 8, 70, generator=g),
                torch.randn(2, 70, 8, generator=g))
    b = torch.randn(1, 70, 70, generator=g) if bias else None
    whole = torch.softmax(0.3 * q @ kt + (b if bias else 0), dim=-1) @ v
    for chunk in (16, 64, 70, 128):
        assert torch.allclose(inference.attend(q, kt, v, b, 0.3, chunk), whole, atol=1e-6)


@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: f"{p.parent.name}/{p.name}")
def test_shipped_checkpoint_fast_path_matches_reference(path):
    """A trained model (large biases, spikes near threshold) gives the same a_in both ways."""
    from skillgraph.policy.checkpoint import load_checkpoint

    policy = load_checkpoint(path)
    rng = np.random.default_rng(0)
    frames = rng.integers(0, 256, (3, 240, 320, 3), dtype=np.uint8)
    regions = np.zeros((3, 240, 320), np.float32)
    for i in range(3):
        regions[i, 60 + 20 * i:120 + 20 * i, 100 + 40 * i:160 + 40 * i] = 1.0
    x = policy.preprocess(frames, regions)
    # a checkpoint with the state input (the deliver's) gets joints near its demonstrations'
    states = (policy._mean + 0.3 * rng.standard_normal((3, len(policy._mean)))
              if policy.needs_state else None)
    s = None if states is None else torch.from_numpy(states).float()
    ref = _reference(policy.model, x, s)
    with torch.inference_mode():
        fast = torch.cat([policy.model(x[i:i + 1], None if s is None else s[i:i + 1])
                          for i in range(3)])
    # within 1e-5 rad: the reference itself differs by ~1e-6 between 1 and 2 threads or batch 1
    # and batch 3 (float sums in another order); the inference form by up to ~4e-6 rad
    std = torch.from_numpy(policy._std).float()
    assert ((fast - ref) * std).abs().max() <= 1e-5
    a_in = policy.predict_a_in(frames, regions, states)
    assert np.abs(a_in - (ref.double().numpy() * policy._std + policy._mean)).max() <= 1e-5


def test_torch_threads_restores_the_setting():
    before = torch.get_num_threads()
    with torch_threads(before + 1):
        assert torch.get_num_threads() == before + 1
    assert torch.get_num_threads() == before
    with torch_threads(None):
        assert torch.get_num_threads() == before
