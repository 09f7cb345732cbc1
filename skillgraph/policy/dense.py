"""The parallel branch of a RASNet block: Spiking Dense Feature Extraction (eq:spacial, eq:psnl).

For an input F (B, C, H, W), n = H * W, c = C / r::

    F_k      = DenseBlock(F)                     (B, 4C, H, W)
    B_k, D_k = Linear(F_k)                       (B, c, n) each (a 1x1 conv, split in two)
    X_k      = B_k Ibar B_k^T                    Ibar = (1/n)(I_n - 1_n / n)
    U_k      = softmax(X_k) D_k
    Q_A      = C1x1(U_k) + A(F_k)                A: the adaptive spike neuron

The shapes in the paper do not line up (X_k is said to be n x n, but Ibar is n x n, which only
fits a (c, n) B_k and gives a c x c X_k; the text then transposes U_k back to n x c). Both
readings are here, chosen by ``gram_mode``:

* ``channel`` (default): B_k as (c, n), so X_k = B_k Ibar B_k^T is the c x c covariance of the
  channels over the pixels, and U_k = softmax(X_k) D_k is (c, n), reshaped to (c, H, W). Costs
  O(n c^2).
* ``pixel``: the n x n pixel Gram of the text, X = Bc^T Bc / c with Bc centred over pixels
  (dividing by c, not n, keeps the logits O(1)); U = D softmax(X)^T. Costs O(n^2 c).
"""

from __future__ import annotations

import torch
from torch import Tensor, nn

from skillgraph.policy.layers import make_norm
from skillgraph.policy.spiking import AdaptiveSpikeNeuron


class DenseBlock(nn.Module):
    """DenseNet-style block; (B, C, H, W) -> (B, (1 + layers) C, H, W), normalised.

    ``layers`` layers of norm-ReLU-Conv3x3 with growth C, each seeing the concatenation of the
    input and all earlier layers' outputs.
    """

    def __init__(self, channels: int, layers: int = 3, norm: str = "layer"):
        super().__init__()
        self.layers = nn.ModuleList(
            nn.Sequential(make_norm(norm, channels * (i + 1)), nn.ReLU(),
                          nn.Conv2d(channels * (i + 1), channels, 3, padding=1))
            for i in range(layers)
        )
        self.out_norm = make_norm(norm, channels * (layers + 1))

    def forward(self, x: Tensor) -> Tensor:
        feats = x
        for layer in self.layers:
            feats = torch.cat([feats, layer(feats)], dim=1)
        return self.out_norm(feats)


class GramAttention(nn.Module):
    """eq:spacial and U_k: centred Gram attention; returns C1x1(U_k), (B, out, H, W).

    Args:
        in_channels: Channels of F_k.
        reduced: c = C / r, channels of B_k and D_k.
        mode: ``channel`` or ``pixel`` (see the module docstring).

    """

    def __init__(self, in_channels: int, reduced: int, mode: str = "channel"):
        super().__init__()
        if mode not in ("channel", "pixel"):
            raise ValueError(f"gram mode must be 'channel' or 'pixel'; got {mode!r}")
        self.mode, self.reduced = mode, reduced
        self.proj = nn.Conv2d(in_channels, 2 * reduced, 1)   # the Linear producing B_k and D_k
        self.out = nn.Conv2d(reduced, in_channels, 1)

    def attention(self, fk: Tensor) -> Tensor:
        """U_k as a map, (B, c, H, W)."""
        b, _, h, w = fk.shape
        n = h * w
        bk, dk = self.proj(fk).flatten(2).chunk(2, dim=1)       # (B, c, n) each
        bc = bk - bk.mean(dim=2, keepdim=True)                  # B_k (I - 1/n): centred on pixels
        if self.mode == "channel":
            x = bc @ bc.transpose(1, 2) / n                     # (B, c, c) = B_k Ibar B_k^T
            u = torch.softmax(x, dim=-1) @ dk                   # (B, c, n)
        else:
            x = bc.transpose(1, 2) @ bc / self.reduced          # (B, n, n)
            u = dk @ torch.softmax(x, dim=-1).transpose(1, 2)   # (B, c, n)
        return u.reshape(b, self.reduced, h, w)

    def forward(self, fk: Tensor) -> Tensor:
        return self.out(self.attention(fk))


class SpikingDenseBranch(nn.Module):
    """Q_A = C1x1(U_k) + A(F_k) (eq:psnl), (B, (1 + dense_layers) C, H, W).

    Args:
        channels: C.
        dense_layers: Layers of the dense block (3 gives the paper's 4C).
        reduction: r.
        gram_mode: See :class:`GramAttention`.
        use_spike_neuron: False replaces A by the identity (ablation).
        norm: Norm of the dense block.
        neuron: Keyword arguments of :class:`AdaptiveSpikeNeuron` (timesteps, threshold, ...).

    """

    def __init__(self, channels: int, dense_layers: int = 3, reduction: int = 4,
                 gram_mode: str = "channel", use_spike_neuron: bool = True, norm: str = "layer",
                 **neuron):
        super().__init__()
        self.out_channels = channels * (dense_layers + 1)
        self.dense = DenseBlock(channels, dense_layers, norm)
        self.gram = GramAttention(self.out_channels, max(1, channels // reduction), gram_mode)
        self.neuron = AdaptiveSpikeNeuron(self.out_channels, **neuron) if use_spike_neuron \
            else None

    def forward(self, x: Tensor) -> Tensor:
        fk = self.dense(x)
        spiking = self.neuron.rate(fk) if self.neuron is not None else fk
        return self.gram(fk) + spiking
