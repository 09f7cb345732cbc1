import torch

from skillgraph.policy.spiking import AdaptiveSpikeNeuron, lif, spike


def test_forward_is_heaviside_of_membrane():
    x = torch.tensor([-1.0, -1e-6, 0.0, 0.3, 2.0])
    assert torch.equal(spike(x), torch.tensor([0.0, 0.0, 1.0, 1.0, 1.0]))


def test_backward_uses_surrogate():
    x = torch.linspace(-2, 2, 9, requires_grad=True)
    spike(x, alpha=4.0).sum().backward()
    s = torch.sigmoid(4.0 * x.detach())
    assert torch.allclose(x.grad, 4.0 * s * (1 - s))
    assert (x.grad > 0).all()
    x2 = torch.linspace(-2, 2, 9, requires_grad=True)
    spike(x2, 2.0, "atan").sum().backward()
    assert (x2.grad > 0).all() and x2.grad.argmax() == 4   # peaks at the threshold


def test_lif_integrates_fires_and_resets():
    """Constant input 0.6, threshold 1, decay 0.5, reset 0 -> V: .6, .9, 1.05 (spike), .6 ..."""
    current = torch.full((5, 1), 0.6)
    decay = torch.full((5, 1), 0.5)
    spikes = lif(current, decay, threshold=1.0, reset=0.0)
    assert spikes.flatten().tolist() == [0.0, 0.0, 1.0, 0.0, 0.0]
    assert set(spikes.unique().tolist()) <= {0.0, 1.0}


def test_neuron_binary_rate_tau_adapts_and_gradients_flow():
    torch.manual_seed(0)
    n = AdaptiveSpikeNeuron(8, timesteps=4)
    x = (torch.randn(2, 8, 5, 5) * 2).requires_grad_()
    out = n(x)
    assert set(out.spikes.unique().tolist()) <= {0.0, 1.0}
    assert torch.allclose(out.rate, out.spikes.mean(0))
    assert out.tau.shape == (4, 2, 1, 5, 5) and (out.tau > n.tau_min).all()
    tau_other = n.time_constant(torch.randn(2, 8, 5, 5) * 2)
    assert not torch.allclose(out.tau, tau_other)            # tau depends on the input
    out.rate.sum().backward()
    assert x.grad.abs().sum() > 0                            # through the surrogate
    assert n.tau_in.weight.grad.abs().sum() > 0              # tau is learned through the loss
