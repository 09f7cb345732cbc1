"""RASNet: one RGB frame -> the target arm joint configuration a_in (radians, normalised).

Top-down (the paper's "Recursive Adaptive Spiking Network"; shapes for the default config in
``configuration_rasnet``)::

    F_0 = Stem(O)                                         eq:stem, H/4 x W/4
    for stage s = 1, 2, 3:
        x = block(block(x))                               two RASNet blocks
        F_s = Norm(Conv3x3/2(x))                          the paper's 3x3 down-sampling conv
    F_f = a1 C1x1(F_1) + a2 C1x1(Up(F_2)) + a3 Up(F_3)    fusion at F_1's size, F_3's width
    a_in = Linear(C3x3(F_f))                              eq:ain

A RASNet block on x (the paper leaves the wiring around its equations open; here pre-norm
residuals as in RWKV)::

    s = x + SpatialMix(N1(x))          F_S0 (eq:adm, eq:rope, eq:wkv, gate R_s)
    r = s + ChannelMix(N2(s))          F_C0 (eq:channel)
    q = SpikingDense(N3(x))            Q_A (eq:spacial, eq:psnl, eq:spike), from the block input
    out = r + GSM(q, N4(r))            eq:GSNET: Q from Q_A, K and V from the recurrent branch

With ``use_gsm=False`` the branches are merged as ``r + C1x1(q)``; with
``use_spiking_branch=False`` there is no q and the GSM (if on) is a self-attention on r.

Every layer is built in ``__init__`` from the config (sizes included: RoPE tables and position
biases depend on the fixed input contract); ``forward`` creates nothing.
"""

from __future__ import annotations

from typing import NamedTuple

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from skillgraph.policy.attention import GuidedSelfAttention
from skillgraph.policy.configuration_rasnet import NUM_STAGES, RASNetConfig
from skillgraph.policy.dense import SpikingDenseBranch
from skillgraph.policy.layers import Stem, make_norm
from skillgraph.policy.mixing import ChannelMix, SpatialMix


class RASNetBlock(nn.Module):
    """One RASNet block at width C and a fixed feature size; (B, C, H, W) -> (B, C, H, W)."""

    def __init__(self, config: RASNetConfig, stage: int):
        super().__init__()
        cfg = config
        c = cfg.channels[stage]
        size = cfg.stage_size(stage)
        self.norm1, self.norm2 = make_norm(cfg.norm, c), make_norm(cfg.norm, c)
        self.spatial = SpatialMix(
            c, size, cfg.patch_side(stage), use_adm=cfg.use_adm, use_rope=cfg.use_rope,
            use_wkv=cfg.use_wkv, fallback=cfg.wkv_fallback, rope_mode=cfg.rope_mode,
            rope_base=cfg.rope_base, scan=cfg.scan)
        self.channel = ChannelMix(c)
        self.branch = None
        if cfg.use_spiking_branch:
            self.norm3 = make_norm(cfg.norm, c)
            self.branch = SpikingDenseBranch(
                c, cfg.dense_layers, cfg.reduction, cfg.gram_mode, cfg.use_spike_neuron,
                cfg.norm, timesteps=cfg.spike_timesteps, threshold=cfg.spike_threshold,
                reset=cfg.spike_reset, tau_min=cfg.tau_min, tau_hidden=cfg.tau_hidden,
                alpha=cfg.surrogate_alpha,
                surrogate=cfg.surrogate, detach_reset=cfg.detach_reset)
        q_channels = self.branch.out_channels if self.branch is not None else c
        self.gsm = self.merge = None
        if cfg.use_gsm:
            self.norm4 = make_norm(cfg.norm, c)
            self.gsm = GuidedSelfAttention(q_channels, c, size, cfg.gsm_heads, cfg.gsm_rel_bias)
        elif self.branch is not None:
            self.merge = nn.Conv2d(q_channels, c, 1)

    def forward(self, x: Tensor) -> Tensor:
        s = x + self.spatial(self.norm1(x))
        r = s + self.channel(self.norm2(s))
        q = self.branch(self.norm3(x)) if self.branch is not None else None
        if self.gsm is not None:
            kv = self.norm4(r)
            return r + self.gsm(kv if q is None else q, kv)
        if self.merge is not None:
            return r + self.merge(q)
        return r


class RASNetStage(nn.Module):
    """``blocks_per_stage`` blocks at channels[s], then a 3x3 stride-2 conv to channels[s + 1]."""

    def __init__(self, config: RASNetConfig, stage: int):
        super().__init__()
        c_in, c_out = config.channels[stage], config.channels[stage + 1]
        self.blocks = nn.Sequential(*(RASNetBlock(config, stage)
                                      for _ in range(config.blocks_per_stage)))
        self.down = nn.Conv2d(c_in, c_out, 3, stride=2, padding=1)
        self.norm = make_norm(config.norm, c_out)

    def forward(self, x: Tensor) -> Tensor:
        return self.norm(self.down(self.blocks(x)))


class MultiScaleFusion(nn.Module):
    """F_f = a1 C1x1(F_1) + a2 C1x1(Up(F_2)) + a3 Up(F_3).

    Up is bilinear to F_1's size, the 1x1 convs map F_1 and F_2 to F_3's width, and the a_i are
    learned scalars (initially 1/3).
    """

    def __init__(self, channels: tuple[int, int, int, int]):
        super().__init__()
        self.proj1 = nn.Conv2d(channels[1], channels[3], 1)
        self.proj2 = nn.Conv2d(channels[2], channels[3], 1)
        self.alpha = nn.Parameter(torch.full((3,), 1.0 / 3.0))

    def forward(self, f1: Tensor, f2: Tensor, f3: Tensor) -> Tensor:
        size = f1.shape[-2:]
        up2 = F.interpolate(f2, size=size, mode="bilinear", align_corners=False)
        up3 = F.interpolate(f3, size=size, mode="bilinear", align_corners=False)
        a = self.alpha
        return a[0] * self.proj1(f1) + a[1] * self.proj2(up2) + a[2] * up3


class ActionHead(nn.Module):
    """eq:ain: a_in = Linear(C3x3(F_f)); ``flatten`` keeps the map's layout, ``mean`` pools it."""

    def __init__(self, in_channels: int, size: tuple[int, int], config: RASNetConfig):
        super().__init__()
        self.conv = nn.Conv2d(in_channels, config.head_channels, 3, padding=1)
        self.pool = config.head_pool
        features = config.head_channels * (size[0] * size[1] if self.pool == "flatten" else 1)
        self.dropout = nn.Dropout(config.head_dropout)
        self.linear = nn.Linear(features, config.output_dim)

    def forward(self, f: Tensor) -> Tensor:
        z = self.conv(f)
        z = z.flatten(1) if self.pool == "flatten" else z.mean(dim=(2, 3))
        return self.linear(self.dropout(z))


class StageFeatures(NamedTuple):
    """The feature maps of one forward pass: F_0 (stem) and F_1..F_3 (stages)."""

    f0: Tensor
    f1: Tensor
    f2: Tensor
    f3: Tensor


class RASNet(nn.Module):
    """The network; ``forward`` maps (B, 3, H, W) normalised images to (B, output_dim)."""

    def __init__(self, config: RASNetConfig):
        super().__init__()
        self.config = config
        self.stem = Stem(config.channels[0])
        self.stages = nn.ModuleList(RASNetStage(config, s) for s in range(NUM_STAGES))
        if config.use_fusion:
            self.fusion = MultiScaleFusion(config.channels)
            head_size = config.stage_size(1)          # F_1's size
        else:
            self.fusion = None
            head_size = config.stage_size(NUM_STAGES - 1)
            head_size = (head_size[0] // 2, head_size[1] // 2)   # F_3's size
        self.head = ActionHead(config.channels[3], head_size, config)

    def forward_features(self, x: Tensor) -> StageFeatures:
        """Image (B, 3, H, W) -> F_0..F_3."""
        f0 = self.stem(x)
        f1 = self.stages[0](f0)
        f2 = self.stages[1](f1)
        f3 = self.stages[2](f2)
        return StageFeatures(f0, f1, f2, f3)

    def forward_head(self, feats: StageFeatures) -> Tensor:
        """F_1..F_3 -> a_in (B, output_dim)."""
        fused = self.fusion(feats.f1, feats.f2, feats.f3) if self.fusion is not None else feats.f3
        return self.head(fused)

    def forward(self, x: Tensor) -> Tensor:
        return self.forward_head(self.forward_features(x))


def rasnet_loss(a_in: Tensor, a_ground: Tensor) -> Tensor:
    """eq:loss: the mean squared error between predicted and demonstrated joint targets."""
    return F.mse_loss(a_in, a_ground)


def count_parameters(model: nn.Module) -> int:
    """Count the trainable parameters."""
    return sum(p.numel() for p in model.parameters() if p.requires_grad)
