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

import math
from typing import NamedTuple

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from skillgraph.policy.attention import GuidedSelfAttention
from skillgraph.policy.configuration_rasnet import NUM_STAGES, RASNetConfig
from skillgraph.policy.dense import SpikingDenseBranch
from skillgraph.policy.inference import InferenceRASNet
from skillgraph.policy.layers import Stem, inference_path, make_norm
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
            rope_base=cfg.rope_base, scan=cfg.scan) if cfg.use_smb else None
        self.channel = ChannelMix(c) if cfg.use_cmb else None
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
        s = x + self.spatial(self.norm1(x)) if self.spatial is not None else x
        r = s + self.channel(self.norm2(s)) if self.channel is not None else s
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
    """eq:ain: a_in = Linear(pool(C3x3(F_f))).

    ``pool`` (``RASNetConfig.head_pool``): ``flatten`` keeps the map's layout (one weight per
    position and channel), ``mean`` pools it away, ``softargmax`` turns each of the conv's
    channels into a keypoint: a softmax over the positions (learned temperature) and the
    expected (x, y) in [-1, 1] (a spatial soft-argmax, as in deep visuomotor policies). The
    linear layer then maps 2 x head_channels coordinates to the joints: where the object is,
    read the same way at every position, so it generalises to positions no demonstration had.
    """

    def __init__(self, in_channels: int, size: tuple[int, int], config: RASNetConfig,
                 extra_features: int = 0):
        super().__init__()
        self.conv = nn.Conv2d(in_channels, config.head_channels, 3, padding=1)
        self.pool = config.head_pool
        k = config.head_channels
        features = {"flatten": k * size[0] * size[1], "mean": k, "softargmax": 2 * k}[self.pool]
        if self.pool == "softargmax":
            h, w = size
            ys = torch.linspace(-1.0, 1.0, h)[:, None].expand(h, w).reshape(-1)
            xs = torch.linspace(-1.0, 1.0, w)[None, :].expand(h, w).reshape(-1)
            self.register_buffer("grid", torch.stack([xs, ys], dim=1).contiguous(),
                                 persistent=False)                                # (HW, 2)
            self.log_temperature = nn.Parameter(torch.zeros(()))
        self.features = features
        self.norm = (nn.BatchNorm1d(features + extra_features, affine=False)
                     if config.head_norm else None)
        self.dropout = nn.Dropout(config.head_dropout)
        self.linear = nn.Linear(features + extra_features, config.output_dim)

    def forward(self, f: Tensor, extra: Tensor | None = None) -> Tensor:
        """Map F_f (B, C, h, w) to a_in (B, output_dim).

        ``extra`` (B, E): features given to the linear layer as they are (not dropped out).
        """
        z = self.pool_features(self.conv(f))
        z = z if extra is None else torch.cat([z, extra], dim=1)
        if self.norm is not None:   # standardise first: dropout must not skew the statistics
            z = self.norm(z)
        k = self.features           # dropout on the pooled features only, never on extra
        z = torch.cat([self.dropout(z[:, :k]), z[:, k:]], dim=1) if extra is not None \
            else self.dropout(z)
        return self.linear(z)

    def pool_features(self, z: Tensor) -> Tensor:
        """Pool the conv's output (B, K, h, w) to the features (B, self.features)."""
        if self.pool == "flatten":
            return z.flatten(1)
        if self.pool == "mean":
            return z.mean(dim=(2, 3))
        attn = torch.softmax(z.flatten(2) * torch.exp(-self.log_temperature), dim=-1)
        return (attn @ self.grid).flatten(1)                   # (B, K, 2) -> (B, 2K)


class StageFeatures(NamedTuple):
    """The feature maps of one forward pass: F_0 (stem) and F_1..F_3 (stages)."""

    f0: Tensor
    f1: Tensor
    f2: Tensor
    f3: Tensor


class RASNet(nn.Module):
    """The network; ``forward`` maps (B, C, H, W) normalised inputs to (B, output_dim).

    C is ``config.input_channels``: the RGB image, plus the target channel when
    ``config.target_channel`` is not ``none``. CoordConv channels, if on, are added inside.
    """

    def __init__(self, config: RASNetConfig):
        super().__init__()
        self.config = config
        self.stem = Stem(config.channels[0], config.input_channels + 2 * config.coord_channels)
        if config.coord_channels:
            h, w = config.image_height, config.image_width
            ys = torch.linspace(-1.0, 1.0, h)[:, None].expand(h, w)
            xs = torch.linspace(-1.0, 1.0, w)[None, :].expand(h, w)
            self.register_buffer("coords", torch.stack([xs, ys])[None].contiguous(),
                                 persistent=False)                         # (1, 2, H, W)
        else:
            self.coords = None
        self.stages = nn.ModuleList(RASNetStage(config, s) for s in range(NUM_STAGES))
        if config.use_fusion:
            self.fusion = MultiScaleFusion(config.channels)
            head_size = config.stage_size(1)          # F_1's size
        else:
            self.fusion = None
            head_size = config.stage_size(NUM_STAGES - 1)
            head_size = (head_size[0] // 2, head_size[1] // 2)   # F_3's size
        self.head_size = head_size
        n_extra = config.extra_features
        self.head = ActionHead(config.channels[3] + (config.head_target == "map"), head_size,
                               config, extra_features=n_extra)
        self.prior = None
        if config.centroid_prior:
            # Fitted in closed form by training (fit_centroid_prior), never by the optimiser;
            # the head starts at zero so the first prediction is the fit's.
            self.prior = nn.Linear(n_extra, config.output_dim)
            for lin in (self.prior, self.head.linear):
                nn.init.zeros_(lin.weight)
                nn.init.zeros_(lin.bias)
            self.prior.requires_grad_(False)
        if config.head_target == "centroid":
            h, w = config.image_height, config.image_width
            ys = torch.linspace(-1.0, 1.0, h)[:, None].expand(h, w).reshape(-1)
            xs = torch.linspace(-1.0, 1.0, w)[None, :].expand(h, w).reshape(-1)
            self.register_buffer("input_grid", torch.stack([xs, ys], dim=1).contiguous(),
                                 persistent=False)                              # (HW, 2)
        # inference_form()'s cache: (tensors, their key, InferenceRASNet); never saved
        self._inference: tuple[list, list, InferenceRASNet] | None = None

    def check_input(self, x: Tensor) -> None:
        """Raise ValueError unless ``x`` is (B, config.input_channels, H, W)."""
        c = self.config.input_channels
        if x.ndim != 4 or x.shape[1] != c:
            raise ValueError(f"RASNet takes (B, {c}, H, W) input (RGB"
                             + (f" + the {self.config.target_channel} target channel"
                                if c > 3 else "") + f"); got {tuple(x.shape)}")

    def forward_features(self, x: Tensor) -> StageFeatures:
        """Input (B, config.input_channels, H, W) -> F_0..F_3."""
        self.check_input(x)
        if self.coords is not None:
            x = torch.cat([x, self.coords.expand(x.shape[0], -1, -1, -1)], dim=1)
        f0 = self.stem(x)
        f1 = self.stages[0](f0)
        f2 = self.stages[1](f1)
        f3 = self.stages[2](f2)
        return StageFeatures(f0, f1, f2, f3)

    def forward_head(self, feats: StageFeatures, target: Tensor | None = None,
                     state: Tensor | None = None) -> Tensor:
        """F_1..F_3 (and the target channel, the joints now, as the config has them) -> a_in."""
        fused = self.fusion(feats.f1, feats.f2, feats.f3) if self.fusion is not None else feats.f3
        fused, extra = self.head_inputs(fused, target, state)
        out = self.head(fused, extra)
        return out if self.prior is None else out + self.prior(extra)

    def head_inputs(self, fused: Tensor, target: Tensor | None, state: Tensor | None = None
                    ) -> tuple[Tensor, Tensor | None]:
        """F_f, the target channel and the state -> the head's map and extra features (or None)."""
        mode, extra = self.config.head_target, None
        if mode != "none" and target is None:
            raise ValueError("head_target: forward_head needs the input's target channel")
        if mode == "map":   # area-resize: the fraction of each head cell the target covers
            fused = torch.cat([fused, F.adaptive_avg_pool2d(target, self.head_size)], dim=1)
        elif mode == "centroid":
            extra = self.centroid_features(target)
        if self.config.state_input:
            self.check_state(state, fused.shape[0])
            extra = state.to(fused.dtype) if extra is None else torch.cat(
                [extra, state.to(extra.dtype)], dim=1)
        return fused, extra

    def check_state(self, state: Tensor | None, batch: int) -> None:
        """Raise ValueError unless ``state`` is (batch, output_dim) (a ``state_input`` net)."""
        d = self.config.output_dim
        if state is None:
            raise ValueError(f"this RASNet takes the state (its {d} joints as they are now, "
                             "state_input): forward(x, state)")
        if state.ndim != 2 or tuple(state.shape) != (batch, d):
            raise ValueError(f"state must be ({batch}, {d}); got {tuple(state.shape)}")

    def centroid_features(self, target: Tensor) -> Tensor:
        """(B, 1, H, W) target channel -> (B, E): its moments and the anchor's monomials."""
        extra = target_moments(target, self.input_grid)
        if self.config.centroid_anchor == "base":  # x, the region's bottom, the spread in x
            extra = torch.stack([extra[:, 0], extra[:, 1] + math.sqrt(3.0) * extra[:, 3],
                                 extra[:, 2]], dim=1)
        if self.config.centroid_degree > 1:
            extra = torch.cat([extra, centroid_monomials(extra[:, :2],
                                                         self.config.centroid_degree)], 1)
        return extra

    def forward(self, x: Tensor, state: Tensor | None = None) -> Tensor:
        """(B, input_channels, H, W) [and, with ``state_input``, (B, output_dim)] -> a_in."""
        if state is not None and not self.config.state_input:
            raise ValueError("this RASNet takes no state (state_input is off)")
        if inference_path(self) and self._cpu_float32(x):
            return self.inference_form()(x, state)
        target = x[:, 3:4] if self.config.head_target != "none" else None
        return self.forward_head(self.forward_features(x), target, state)

    def __getstate__(self) -> dict:
        # The inference form's cache (oneDNN-packed weights, which have no storage to copy) is
        # neither deep-copied nor pickled: a copy builds its own on first use.
        return {**super().__getstate__(), "_inference": None}

    def _cpu_float32(self, x: Tensor) -> bool:
        """Whether the inference form (a float32 CPU optimisation) applies to ``x``."""
        w = self.stem.conv.weight
        return x.dtype == w.dtype == torch.float32 and x.device.type == w.device.type == "cpu"

    def inference_form(self) -> InferenceRASNet:
        """Return the network's inference-only form (:mod:`skillgraph.policy.inference`), cached.

        Built on first use and rebuilt when a weight or buffer changes: the cache is keyed on
        each tensor's storage and version counter (bumped by optimiser steps,
        ``load_state_dict``, ``copy_``), as the attention's bias cache is. The tensors are
        listed once (walking the modules costs more than the check).
        """
        cache = self._inference
        tensors = cache[0] if cache is not None else [*self.parameters(), *self.buffers()]
        key = [(t.data_ptr(), t._version) for t in tensors]
        if cache is None or cache[1] != key:
            with torch.inference_mode(False), torch.no_grad():   # plain tensors, as in attention
                self._inference = cache = (tensors, key, InferenceRASNet(self))
        return cache[2]


def centroid_monomials(xy: Tensor, degree: int) -> Tensor:
    """(B, 2) centroid -> (B, n) its monomials x^a y^b with 2 <= a + b <= ``degree``."""
    x, y = xy[:, 0], xy[:, 1]
    terms = [x ** (d - b) * y ** b for d in range(2, degree + 1) for b in range(d + 1)]
    return torch.stack(terms, dim=1) if terms else xy[:, :0]


def target_moments(target: Tensor, grid: Tensor) -> Tensor:
    """(B, 1, H, W) region in [0, 1] -> (B, 4): mean x, mean y, std x, std y in [-1, 1] units.

    An empty region gives the centre and zero spread.
    """
    w = target.flatten(1)                                        # (B, HW)
    mass = w.sum(dim=1, keepdim=True)
    p = w / mass.clamp_min(1e-6)
    mean = p @ grid                                              # (B, 2)
    var = (p @ grid.square() - mean.square()).clamp_min(0.0)
    return torch.cat([mean, var.sqrt()], dim=1)


def rasnet_loss(a_in: Tensor, a_ground: Tensor, mask: Tensor | None = None) -> Tensor:
    """eq:loss: the mean squared error between predicted and demonstrated joint targets.

    With ``mask`` (same shape, bool), the mean runs over the demonstrated values only (a
    two-arm target's moving arm); without it, over every value, as in the paper.
    """
    if mask is None:
        return F.mse_loss(a_in, a_ground)
    m = mask.to(a_in.dtype)
    return ((a_in - a_ground).square() * m).sum() / m.sum().clamp_min(1.0)


def count_parameters(model: nn.Module) -> int:
    """Count the trainable parameters."""
    return sum(p.numel() for p in model.parameters() if p.requires_grad)
