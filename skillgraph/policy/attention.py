"""Guided Self-attention (eq:GSNET): G = softmax(Q K^T / sqrt(d_k) + B) V.

Q comes from the spiking dense feature Q_A (a 1x1 conv to the key width, as the paper says), K and
V from the recurrent branch's output (1x1 convs of its normalised map), so each pixel's query
from the spiking branch picks what to read from the recurrent features. The tokens are the n = H*W
pixels of the stage; B is a learned relative position bias per head, indexed by the (dy, dx)
offset between two pixels (a (2H-1) x (2W-1) table per head, as in Swin), which is built for
the fixed feature size of the stage. The table is expanded to (heads, n, n) with ``unfold``
rather than by indexing: indexing's backward accumulates with scattered atomic adds, whose order
(and so the last bits of the gradient) varies from run to run, which would break bit-exact resume.

Inference (eval mode with gradients off, as under ``torch.inference_mode``) takes a faster path
that computes the same function: B does not depend on the input, so it is expanded once and
cached (rebuilding it, an unfold and two flips of an (n, n) table, cost more than the attention
itself at the first stage's n = 768); the scale and the bias are applied by the matrix product
(``baddbmm``) instead of two passes over the (n, n) scores; and the output is formed channel-major
(V A^T), so it needs no transpose copy before the output projection. The cache is keyed on the
table's storage and version counter, so an optimiser step, ``load_state_dict`` or ``.to()``
rebuilds it. Training, and any call with gradients on, runs the reference path below unchanged.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from skillgraph.policy.layers import inference_path


def relative_bias(table: Tensor, height: int, width: int) -> Tensor:
    """Expand a (heads, 2H-1, 2W-1) table to B (heads, n, n), B[i, j] = table[dy_ij, dx_ij].

    With dy = y_i - y_j + H - 1 and dx = x_i - x_j + W - 1 (the same as indexing the table with
    :func:`relative_index`, but with a deterministic backward).
    """
    heads = table.shape[0]
    crops = F.unfold(table.flip(-1, -2)[None], (height, width))    # (1, heads*n, n)
    n = height * width
    return crops.reshape(heads, n, n).flip(-1).transpose(1, 2)


def relative_index(height: int, width: int) -> Tensor:
    """(n, n) index into a (2H-1)(2W-1) table of the offset between pixels i and j."""
    ys, xs = torch.meshgrid(torch.arange(height), torch.arange(width), indexing="ij")
    ys, xs = ys.flatten(), xs.flatten()
    dy = ys[:, None] - ys[None, :] + height - 1
    dx = xs[:, None] - xs[None, :] + width - 1
    return dy * (2 * width - 1) + dx


class GuidedSelfAttention(nn.Module):
    """eq:GSNET; returns the attended map projected back to the recurrent width, (B, C, H, W).

    Args:
        query_channels: Channels of the query source (Q_A).
        channels: C, channels of the key/value source and of the output; also the attention
            width (d_k = C / heads).
        size: (H, W) of the stage (pixels).
        heads: Attention heads.
        rel_bias: Learn the relative position bias B (False: B = 0).

    """

    def __init__(self, query_channels: int, channels: int, size: tuple[int, int], heads: int = 1,
                 rel_bias: bool = True):
        super().__init__()
        self.heads, self.size = heads, size
        self.scale = (channels // heads) ** -0.5   # 1 / sqrt(d_k)
        self.query = nn.Conv2d(query_channels, channels, 1)
        self.key = nn.Conv2d(channels, channels, 1)
        self.value = nn.Conv2d(channels, channels, 1)
        self.proj = nn.Conv2d(channels, channels, 1)
        h, w = size
        if rel_bias:
            self.bias_table = nn.Parameter(torch.zeros(heads, 2 * h - 1, 2 * w - 1))
            nn.init.trunc_normal_(self.bias_table, std=0.02)
        else:
            self.bias_table = None
        # inference cache of position_bias(): (key, B); never saved (not a buffer)
        self._bias_cache: tuple[tuple, Tensor] | None = None

    def _heads(self, x: Tensor) -> Tensor:
        b, c, h, w = x.shape
        return x.reshape(b, self.heads, c // self.heads, h * w).transpose(2, 3)  # (B, h, n, d)

    def position_bias(self) -> Tensor | None:
        """B as (heads, n, n), or None."""
        if self.bias_table is None:
            return None
        return relative_bias(self.bias_table, *self.size)

    def cached_position_bias(self) -> Tensor | None:
        """B as a contiguous (heads, n, n) tensor, built once per value of the table.

        For inference only (no gradient flows to the table through it). Rebuilt when the table's
        storage, dtype, device or version counter (bumped by every in-place update: optimiser
        steps, ``load_state_dict``, ``copy_``) changes.
        """
        t = self.bias_table
        if t is None:
            return None
        key = (t.data_ptr(), t._version, t.dtype, t.device)
        if self._bias_cache is None or self._bias_cache[0] != key:
            # A normal tensor even when called under inference_mode, so the cache can also be
            # read later under plain no_grad.
            with torch.inference_mode(False), torch.no_grad():
                bias = relative_bias(t, *self.size).contiguous()
            self._bias_cache = (key, bias)
        return self._bias_cache[1]

    def forward(self, query_source: Tensor, kv_source: Tensor) -> Tensor:
        if inference_path(self):
            return self._forward_inference(query_source, kv_source)
        b, c, h, w = kv_source.shape
        q = self._heads(self.query(query_source))
        k = self._heads(self.key(kv_source))
        v = self._heads(self.value(kv_source))
        scores = (q @ k.transpose(-2, -1)) * self.scale        # (B, heads, n, n)
        bias = self.position_bias()
        if bias is not None:
            scores = scores + bias
        g = torch.softmax(scores, dim=-1) @ v
        return self.proj(g.transpose(2, 3).reshape(b, c, h, w))

    def _forward_inference(self, query_source: Tensor, kv_source: Tensor) -> Tensor:
        """Compute the reference path of :meth:`forward` without autograd (see the module)."""
        b, c, h, w = kv_source.shape
        n, bh = h * w, b * self.heads
        d = c // self.heads
        q = self.query(query_source).reshape(bh, d, n).transpose(1, 2)     # (B*heads, n, d)
        k = self.key(kv_source).reshape(bh, d, n)                            # K^T, (B*heads, d, n)
        v = self.value(kv_source).reshape(bh, d, n)                          # V^T
        bias = self.cached_position_bias()
        if bias is None:
            scores = torch.bmm(q, k).mul_(self.scale)
        else:
            if b > 1 and self.heads > 1:   # (heads, n, n) does not broadcast to (B*heads, n, n)
                bias = bias.repeat(b, 1, 1)
            scores = torch.baddbmm(bias, q, k, alpha=self.scale)   # scale * Q K^T + B
        attn = torch.softmax(scores, dim=-1)
        g = torch.bmm(v, attn.transpose(1, 2))                     # (A V)^T, (B*heads, d, n)
        return self.proj(g.reshape(b, c, h, w))
