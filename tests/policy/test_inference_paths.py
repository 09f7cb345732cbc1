"""The inference fast paths compute the same function as the reference path.

The fast paths run in eval mode with gradients off; training, and every call with gradients on,
runs the reference path.
"""

from pathlib import Path

import numpy as np
import pytest
import torch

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


@pytest.mark.parametrize("changes", [{}, {"gsm_heads": 2, "head_pool": "softargmax"},
                                     {"use_spiking_branch": False}, {"gsm_rel_bias": False}])
def test_model_fast_path_matches_reference(tiny_config, changes):
    cfg = RASNetConfig.model_validate({**tiny_config.model_dump(), **changes})
    model = RASNet(cfg).eval()
    x = torch.randn(3, 3, cfg.image_height, cfg.image_width)
    ref = _reference(model, x)
    with torch.inference_mode():
        fast = model(x)
    assert torch.allclose(fast, ref, atol=1e-5, rtol=0)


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
    ref = _reference(policy.model, x)
    with torch.inference_mode():
        fast = torch.cat([policy.model(x[i:i + 1]) for i in range(3)])
    # 1e-5 relative: the old code itself differs by ~1e-6 between 1 and 2 threads or batch 1
    # and batch 3 (float sums in another order)
    assert torch.allclose(fast, ref, atol=1e-5, rtol=1e-5)
    a_in = policy.predict_a_in(frames, regions)
    assert np.allclose(a_in, ref.double().numpy() * policy._std + policy._mean, atol=1e-5)


def test_torch_threads_restores_the_setting():
    before = torch.get_num_threads()
    with torch_threads(before + 1):
        assert torch.get_num_threads() == before + 1
    assert torch.get_num_threads() == before
    with torch_threads(None):
        assert torch.get_num_threads() == before
