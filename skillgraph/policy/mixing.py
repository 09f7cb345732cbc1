"""The recurrent branch of a RASNet block: Spatial Mixing and Channel Mixing.

Spatial Mixing implements eq:adm, eq:rope and eq:wkv; Channel Mixing eq:channel.

Spatial Mixing, for an input F (B, C, H, W)::

    W   = sigmoid(C1x1(SReLU(C3x3(F))))          ADM: decay per pixel and channel, in [0, 1]
    K_s = RoPE(C1x1(F)),  V_s = C1x1(F)
    WKV = eq:wkv over the patches of (W, K_s, V_s), in raster order
    F_S = sigmoid(C1x1(F)) * WKV                 the gate R_s

A patch of side p (feature pixels) is one token whose vector holds all C channels of its p*p
pixels (see :func:`skillgraph.policy.wkv.patchify`); the bonus u in (0, 1) is learned per
channel and shared by the pixels of a patch.
"""

from __future__ import annotations

import torch
from torch import Tensor, nn

from skillgraph.policy.layers import RoPE2d, SquaredReLU
from skillgraph.policy.wkv import patchify, unpatchify, wkv_scan


class AdaptiveDecay(nn.Module):
    """ADM (eq:adm): content-adaptive decay W = sigmoid(C1x1(SReLU(C3x3(F)))), (B, C, H, W)."""

    def __init__(self, channels: int):
        super().__init__()
        self.local = nn.Conv2d(channels, channels, 3, padding=1)
        self.act = SquaredReLU()
        self.recalibrate = nn.Conv2d(channels, channels, 1)

    def forward(self, x: Tensor) -> Tensor:
        return torch.sigmoid(self.recalibrate(self.act(self.local(x))))


class StaticDecay(nn.Module):
    """Ablation of ADM: one learned decay per channel, W = sigmoid(w) in [0, 1], for all pixels."""

    def __init__(self, channels: int):
        super().__init__()
        self.logit = nn.Parameter(torch.zeros(channels))

    def forward(self, x: Tensor) -> Tensor:
        return torch.sigmoid(self.logit)[None, :, None, None].expand_as(x)


class SpatialMix(nn.Module):
    """Spatial Mixing Block; returns F_S0 = sigmoid(C1x1(F)) * WKV, (B, C, H, W).

    Args:
        channels: C.
        size: (H, W) of the features (pixels), for RoPE.
        patch: Token side p (feature pixels).
        use_adm, use_rope, use_wkv: Ablation switches; with ``use_wkv=False`` the decay, keys,
            RoPE and bonus are not built and WKV is replaced by ``fallback``.
        fallback: ``identity`` (WKV_i = v_i) or ``mean`` (every pixel gets the mean of V).
        rope_mode, rope_base: See :class:`RoPE2d`.
        scan: ``forward`` or ``bidirectional`` (mean of a forward and a reversed scan).

    """

    def __init__(self, channels: int, size: tuple[int, int], patch: int, *, use_adm: bool = True,
                 use_rope: bool = True, use_wkv: bool = True, fallback: str = "identity",
                 rope_mode: str = "axial", rope_base: float = 10000.0, scan: str = "forward"):
        super().__init__()
        self.channels, self.size, self.patch = channels, size, patch
        self.use_wkv, self.fallback, self.scan = use_wkv, fallback, scan
        self.value = nn.Conv2d(channels, channels, 1)
        self.gate = nn.Conv2d(channels, channels, 1)
        if use_wkv:
            self.decay = AdaptiveDecay(channels) if use_adm else StaticDecay(channels)
            self.key = nn.Conv2d(channels, channels, 1)
            self.rope = RoPE2d(channels, *size, mode=rope_mode, base=rope_base) if use_rope \
                else nn.Identity()
            self.bonus_logit = nn.Parameter(torch.zeros(channels))  # u = sigmoid(.) in (0, 1)

    def mix(self, x: Tensor) -> Tensor:
        """Compute the WKV (or its fallback) of ``x``, (B, C, H, W)."""
        v = self.value(x)
        if not self.use_wkv:
            if self.fallback == "identity":
                return v
            return v.mean(dim=(2, 3), keepdim=True).expand_as(v)
        b, c, h, w = x.shape
        p = self.patch
        wt = patchify(self.decay(x), p)
        kt = patchify(self.rope(self.key(x)), p)
        vt = patchify(v, p)
        u = torch.sigmoid(self.bonus_logit).repeat_interleave(p * p)
        y = wkv_scan(wt, kt, vt, u)
        if self.scan == "bidirectional":
            rev = wkv_scan(wt.flip(1), kt.flip(1), vt.flip(1), u).flip(1)
            y = 0.5 * (y + rev)
        return unpatchify(y, c, h, w, p)

    def forward(self, x: Tensor) -> Tensor:
        return torch.sigmoid(self.gate(x)) * self.mix(x)


class ChannelMix(nn.Module):
    """Channel Mixing Block (eq:channel): F_C = sigmoid(C1x1(F_S)) * SReLU(C3x3(F_S))."""

    def __init__(self, channels: int):
        super().__init__()
        self.gate = nn.Conv2d(channels, channels, 1)
        self.conv = nn.Conv2d(channels, channels, 3, padding=1)
        self.act = SquaredReLU()

    def forward(self, x: Tensor) -> Tensor:
        return torch.sigmoid(self.gate(x)) * self.act(self.conv(x))
