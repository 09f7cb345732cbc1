"""RASNet's inference-only form: the reference network's function in fewer, cheaper CPU ops.

Batch-1 inference is a chain of small ops whose fixed costs (dispatch, allocation, copies
between layouts, torch's per-call conv set-up) outweigh their arithmetic. :class:`InferenceRASNet`
is built once from a trained :class:`~skillgraph.policy.modeling_rasnet.RASNet` (weights
rearranged up front) and evaluates the same function, differing only by float rounding (about
1e-6 relative: the order of the sums in a matrix product or a conv). What it does, and why:

* Pixel-major maps. Activations are (B, H, W, C) tensors (the memory of a channels-last NCHW
  map), so a pixel's channels are contiguous: LayerNorm over the channels is one kernel with no
  permute copies, and a 1x1 conv is one matrix product (``F.linear``) on the (pixels, C) view.
* 1x1 convs that read the same map are one product, split afterwards into views: the value,
  gate and key of the spatial mixing (with the key's pair-swapped rows, so RoPE is two
  multiply-adds), the attention's key and value, the Gram projection with the spike neuron's
  ``tau_in``.
* 3x3 convs run through oneDNN with weights packed once for it, ReLU fused where one follows
  (torch's own batch-1 CPU conv re-lays the weights and input on every call: 1.5-3x slower at
  these sizes). The stem's BatchNorm is folded into its conv. Without oneDNN, ``F.conv2d``.
* The WKV reads its tokens in patch order: the 1x1 convs are applied after the map is reordered
  into patches (one copy of the C-channel input instead of one per operand), and a token's
  vector is ordered (pixel in patch, channel), so the bonus u broadcasts without a repeat. The
  recurrence is :func:`~skillgraph.policy.wkv.wkv_scan`'s closed form with its range checks
  (:func:`~skillgraph.policy.wkv.wkv_inference`: the same arithmetic, less dispatch).
* Constants (the attention's position bias, RoPE tables in patch order, e^u, the fusion
  weights) are computed once.

Parts with no fast form here (batch norms inside the blocks, the ``pixel`` Gram, ablations of
the spatial mixing other than a static decay, no RoPE or a bidirectional scan) run their
reference module on the same map, so every configuration gives the reference's result.

:meth:`RASNet.forward <skillgraph.policy.modeling_rasnet.RASNet.forward>` uses it in eval mode
with gradients off (``layers.inference_path``), rebuilt whenever a weight changes; training
never sees it.
"""

from __future__ import annotations

from collections.abc import Callable

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from skillgraph.policy.attention import GuidedSelfAttention
from skillgraph.policy.dense import DenseBlock, SpikingDenseBranch
from skillgraph.policy.layers import LayerNorm2d, RoPE2d, Stem
from skillgraph.policy.mixing import AdaptiveDecay, ChannelMix, SpatialMix, StaticDecay
from skillgraph.policy.spiking import AdaptiveSpikeNeuron, lif_rate
from skillgraph.policy.wkv import wkv_inference

Map = Tensor          # (B, H, W, C), contiguous in C: a pixel-major feature map
MapFn = Callable[[Map], Map]


# --------------------------------------------------------------------------- layouts
def to_nchw(t: Map) -> Tensor:
    """(B, H, W, C) -> the (B, C, H, W) view of the same memory (channels-last)."""
    return t.permute(0, 3, 1, 2)


def to_map(x: Tensor) -> Map:
    """(B, C, H, W) in any memory layout -> (B, H, W, C), contiguous (a view if channels-last)."""
    return x.permute(0, 2, 3, 1).contiguous()


def patch_order(t: Map, p: int) -> Tensor:
    """(B, H, W, C) -> (B, L, p*p, C): WKV tokens (p x p patches, raster order), one copy."""
    b, h, w, c = t.shape
    if p == 1:
        return t.reshape(b, h * w, 1, c)
    t = t.reshape(b, h // p, p, w // p, p, c).transpose(2, 3)
    return t.reshape(b, (h // p) * (w // p), p * p, c)


def pixel_order(t: Tensor, h: int, w: int) -> Tensor:
    """Inverse of :func:`patch_order` as a view: (B, L, p*p, C) -> (B, H/p, p, W/p, p, C)."""
    b, _, pp, c = t.shape
    p = int(round(pp ** 0.5))
    return t.reshape(b, h // p, w // p, p, p, c).transpose(2, 3)


def reference(module: nn.Module) -> Callable[..., Map]:
    """Run a reference (NCHW) module on pixel-major maps: its fallback here."""
    def run(*maps: Map) -> Map:
        return to_map(module(*(to_nchw(t) for t in maps)))
    return run


# --------------------------------------------------------------------------- layers
class PackedConv:
    """A Conv2d on pixel-major maps, weights packed once for oneDNN; optional fused ReLU.

    ``scale``/``shift`` (per output channel) fold a following affine map (an eval-mode
    BatchNorm) into the weights and bias.
    """

    def __init__(self, conv: nn.Conv2d, input_size: tuple[int, int], *, relu: bool = False,
                 scale: Tensor | None = None, shift: Tensor | None = None):
        w = conv.weight.detach().float()
        b = conv.bias.detach().float() if conv.bias is not None else w.new_zeros(w.shape[0])
        if scale is not None:
            w, b = w * scale[:, None, None, None], b * scale + shift
        self.stride, self.padding = list(conv.stride), list(conv.padding)
        self.dilation, self.groups = list(conv.dilation), conv.groups
        self.relu, self.weight, self.bias = relu, w.contiguous(), b.contiguous()
        self.packed = None
        if torch.backends.mkldnn.is_available():
            try:
                self.packed = torch._C._nn.mkldnn_reorder_conv2d_weight(
                    self.weight.to_mkldnn(), self.padding, self.stride, self.dilation,
                    self.groups, [1, w.shape[1], *input_size])
                self._onednn(torch.zeros(1, *input_size, w.shape[1]))   # fails here, not later
            except (RuntimeError, AttributeError):
                self.packed = None

    def _onednn(self, t: Map) -> Map:
        return torch.ops.mkldnn._convolution_pointwise(
            to_nchw(t), self.packed, self.bias, self.padding, self.stride, self.dilation,
            self.groups, "relu" if self.relu else "none", [], "").permute(0, 2, 3, 1).contiguous()

    def __call__(self, t: Map) -> Map:
        if self.packed is not None:
            return self._onednn(t)
        y = F.conv2d(to_nchw(t), self.weight, self.bias, self.stride, self.padding,
                     self.dilation, self.groups)
        return to_map(F.relu(y) if self.relu else y)


class Linear:
    """Several 1x1 convs that read the same map, as one matrix product on its pixels.

    ``__call__`` returns (..., sum of the convs' outputs): their results side by side, in the
    order given (slice them; the slices are views).
    """

    def __init__(self, *convs: nn.Conv2d, weight: Tensor | None = None,
                 bias: Tensor | None = None):
        ws = [c.weight.detach().float().flatten(1) for c in convs]
        bs = [c.bias.detach().float() if c.bias is not None else w.new_zeros(w.shape[0])
              for c, w in zip(convs, ws, strict=True)]
        self.weight = (torch.cat(ws) if weight is None else weight).contiguous()
        self.bias = (torch.cat(bs) if bias is None else bias).contiguous()

    def __call__(self, t: Tensor) -> Tensor:
        return F.linear(t, self.weight, self.bias)


def make_norm_fn(norm: nn.Module) -> MapFn:
    """Return a block norm for pixel-major maps: LayerNorm2d as one kernel, others as they are."""
    if isinstance(norm, LayerNorm2d):
        shape, w, b, eps = norm.normalized_shape, norm.weight, norm.bias, norm.eps
        w = w.detach() if w is not None else None
        b = b.detach() if b is not None else None
        return lambda t: F.layer_norm(t, shape, w, b, eps)
    return reference(norm)


def pair_swap(weight: Tensor) -> Tensor:
    """Rows (2j, 2j+1) -> (2j+1, 2j): the key conv's outputs with each RoPE pair swapped."""
    c = weight.shape[0]
    return weight.reshape(c // 2, 2, *weight.shape[1:]).flip(1).reshape(weight.shape)


def rope_tables(rope: RoPE2d, p: int) -> tuple[Tensor, Tensor]:
    """RoPE as ``k cos' + swap(k) sin'`` in patch order: (L, p*p, C) tables cos' and sin'.

    Channel 2j gets ``k_2j cos - k_2j+1 sin``, channel 2j+1 ``k_2j+1 cos + k_2j sin``.
    """
    cos, sin = rope.cos.permute(1, 2, 0), rope.sin.permute(1, 2, 0)     # (H, W, C/2)
    cos2 = cos.repeat_interleave(2, dim=-1)
    sin2 = torch.stack([-sin, sin], dim=-1).flatten(-2)
    return (patch_order(cos2[None], p)[0].contiguous(),
            patch_order(sin2[None], p)[0].contiguous())


# --------------------------------------------------------------------------- block parts
class FastSpatialMix:
    """SpatialMix on pixel-major maps, with the block's residual (see :meth:`residual`)."""

    def __init__(self, mix: SpatialMix):
        self.patch, self.size, self.c = mix.patch, mix.size, mix.channels
        c = self.c
        self.rope = isinstance(mix.rope, RoPE2d)
        key_rows = [mix.key.weight.detach().flatten(1)]
        key_bias = [mix.key.bias.detach()]
        if self.rope:
            key_rows.append(pair_swap(key_rows[0]))
            key_bias.append(pair_swap(key_bias[0]))
            self.cos, self.sin = rope_tables(mix.rope, self.patch)
        self.proj = Linear(weight=torch.cat([mix.value.weight.detach().flatten(1),
                                             mix.gate.weight.detach().flatten(1), *key_rows]),
                           bias=torch.cat([mix.value.bias.detach(), mix.gate.bias.detach(),
                                           *key_bias]))
        self.adaptive = isinstance(mix.decay, AdaptiveDecay)
        if self.adaptive:
            self.local = PackedConv(mix.decay.local, mix.size, relu=True)
            self.recalibrate = Linear(mix.decay.recalibrate)
        else:
            self.static_decay = torch.sigmoid(mix.decay.logit.detach())
        self.u = torch.sigmoid(mix.bonus_logit.detach())
        self.bonus = torch.exp(self.u)                              # e^u
        self.split = (c, 2 * c, 3 * c)

    def decay(self, n1: Map, shape: torch.Size) -> Tensor:
        """W in patch order (B, L, p*p, C)."""
        if not self.adaptive:
            return self.static_decay.expand(shape)
        h = patch_order(self.local(n1).square_(), self.patch)     # SReLU(C3x3(F)) in patches
        return torch.sigmoid_(self.recalibrate(h))

    def residual(self, x: Map, n1: Map) -> Map:
        """Return x + F_S0 for the block input x and n1 = N1(x), F_S0 formed in patch order."""
        proj = self.proj(patch_order(n1, self.patch))             # (B, L, p*p, 3C or 4C)
        c, (s1, s2, s3) = self.c, self.split
        v, g, k = proj[..., :c], proj[..., s1:s2], proj[..., s2:s3]
        if self.rope:
            k = torch.addcmul(k * self.cos, proj[..., s3:], self.sin)
        y = pixel_order(wkv_inference(self.decay(n1, v.shape), k, v, self.u, self.bonus),
                        *self.size)
        # unary ops on a strided slice are several times slower: copy the gate first
        gate = pixel_order(torch.sigmoid_(g.contiguous()), *self.size)
        out = torch.empty_like(x)                 # x + gate * WKV back in pixel order, one pass
        torch.addcmul(x.reshape(y.shape), y, gate, out=out.reshape(y.shape))
        return out


class FastChannelMix:
    """ChannelMix: sigmoid(C1x1(F)) * SReLU(C3x3(F)) on pixel-major maps."""

    def __init__(self, mix: ChannelMix, size: tuple[int, int]):
        self.gate = Linear(mix.gate)
        self.conv = PackedConv(mix.conv, size, relu=True)

    def __call__(self, n2: Map) -> Map:
        return self.conv(n2).square_().mul_(torch.sigmoid_(self.gate(n2)))


class FastDenseBlock:
    """DenseBlock on pixel-major maps: each layer norm -> ReLU -> packed 3x3 conv, concatenated."""

    def __init__(self, dense: DenseBlock, size: tuple[int, int]):
        self.layers = [(make_norm_fn(layer[0]), PackedConv(layer[2], size))
                       for layer in dense.layers]
        self.out_norm = make_norm_fn(dense.out_norm)

    def __call__(self, x: Map) -> Map:
        feats = x
        for norm, conv in self.layers:
            feats = torch.cat([feats, conv(norm(feats).relu_())], dim=-1)
        return self.out_norm(feats)


def folded_time_constant(neuron: AdaptiveSpikeNeuron) -> tuple[Tensor, Tensor]:
    """Return the neuron's tau logits as one 1x1 conv: (T, 4C) weight and (T,) bias.

    ``mean_channels(tau_mix(R(tau_in(x))))`` is linear in x (two 1x1 convs and a mean), so it
    is one conv: the mean of tau_mix's rows applied to each timestep's group of tau_in rows.
    Folded in float64, so the only change is the rounding of one product instead of three.
    """
    t, m = neuron.timesteps, neuron.tau_hidden
    w_in = neuron.tau_in.weight.detach().double().reshape(t, m, -1)
    b_in = neuron.tau_in.bias.detach().double().reshape(t, m)
    w_mix = neuron.tau_mix.weight.detach().double().flatten(1).mean(dim=0)      # (m,)
    b_mix = neuron.tau_mix.bias.detach().double().mean()
    weight = torch.einsum("m,tmc->tc", w_mix, w_in)
    return weight.float(), (b_in @ w_mix + b_mix).float()


class FastSpikingBranch:
    """Q_A = C1x1(U_k) + A(F_k) on pixel-major maps (the ``channel`` Gram).

    One product gives B_k, D_k and the neuron's tau logits (:func:`folded_time_constant`);
    the Gram is formed from the (pixels, c) views (X = B_c^T B_c / n, U^T = D^T softmax(X)^T),
    and the neuron's rate is :func:`~skillgraph.policy.spiking.lif_rate` with the decay
    broadcast over the channels.
    """

    def __init__(self, branch: SpikingDenseBranch, size: tuple[int, int]):
        self.dense = FastDenseBlock(branch.dense, size)
        gram, neuron = branch.gram, branch.neuron
        self.reduced = gram.reduced
        proj_w, proj_b = gram.proj.weight.detach().flatten(1), gram.proj.bias.detach()
        if neuron is not None:
            tau_w, tau_b = folded_time_constant(neuron)
            proj_w, proj_b = torch.cat([proj_w, tau_w]), torch.cat([proj_b, tau_b])
        self.proj = Linear(weight=proj_w, bias=proj_b)
        self.out = Linear(gram.out)
        self.neuron = neuron

    def rate(self, fk: Map, z: Tensor) -> Map:
        """A(F_k) from the tau logits z (B, H, W, T), a strided slice (copied: see the gate)."""
        n = self.neuron
        decay = torch.exp(-1.0 / (n.tau_min + F.softplus(z.contiguous())))   # (B, H, W, T)
        return lif_rate(fk, decay.permute(3, 0, 1, 2).unsqueeze(-1), n.threshold, n.reset)

    def __call__(self, n3: Map) -> Map:
        fk = self.dense(n3)
        b, h, w, _ = fk.shape
        c = self.reduced
        proj = self.proj(fk)
        bk, dk = proj[..., :c].reshape(b, h * w, c), proj[..., c:2 * c].reshape(b, h * w, c)
        bc = bk - bk.mean(dim=1, keepdim=True)
        x = torch.bmm(bc.transpose(1, 2), bc).div_(h * w)                 # (B, c, c)
        u = torch.bmm(dk, torch.softmax(x, dim=-1).transpose(1, 2))      # U_k^T, (B, n, c)
        q = self.out(u).reshape(b, h, w, -1)
        return q.add_(self.rate(fk, proj[..., 2 * c:]) if self.neuron is not None else fk)


# Query rows per chunk of the attention: a chunk's (rows, n) scores stay in the core's L2 cache
# between the product, the softmax and the product with V (the first stage's whole (768, 768)
# map, 2.4 MB, makes three round trips through memory otherwise).
ATTENTION_CHUNK = 128


def attend(q: Tensor, kt: Tensor, v: Tensor, bias: Tensor | None, scale: float,
           chunk: int) -> Tensor:
    """softmax(scale q k^T + bias) v, (B, n, d), computed ``chunk`` query rows at a time.

    Each row's scores, softmax and output are those of the whole product (the rows are
    independent); ``kt`` is k^T (B, d, n).
    """
    n = q.shape[1]
    out = []
    for r in range(0, n, chunk):
        rows = slice(r, min(r + chunk, n))
        if bias is None:
            scores = torch.bmm(q[:, rows], kt).mul_(scale)
        else:
            scores = torch.baddbmm(bias[:, rows], q[:, rows], kt, alpha=scale)
        out.append(torch.bmm(torch.softmax(scores, dim=-1), v))
    return out[0] if len(out) == 1 else torch.cat(out, dim=1)


class FastAttention:
    """GuidedSelfAttention on pixel-major maps: one product for K and V, the bias cached."""

    def __init__(self, gsm: GuidedSelfAttention):
        self.gsm, self.heads, self.scale = gsm, gsm.heads, gsm.scale
        self.query, self.kv, self.proj = Linear(gsm.query), Linear(gsm.key, gsm.value), \
            Linear(gsm.proj)
        self.bias = gsm.cached_position_bias()
        self.chunk = ATTENTION_CHUNK

    def _heads(self, t: Tensor) -> Tensor:
        """(B, n, C) -> (B*heads, n, d)."""
        if self.heads == 1:
            return t
        b, n, c = t.shape
        return t.reshape(b, n, self.heads, c // self.heads).transpose(1, 2).reshape(
            b * self.heads, n, c // self.heads)

    def __call__(self, query_source: Map, kv_source: Map) -> Map:
        b, h, w, c = kv_source.shape
        n = h * w
        q = self._heads(self.query(query_source).reshape(b, n, c))
        kv = self.kv(kv_source).reshape(b, n, 2 * c)
        k, v = self._heads(kv[..., :c]), self._heads(kv[..., c:])
        bias = self.bias
        if bias is not None and b > 1 and self.heads > 1:
            bias = bias.repeat(b, 1, 1)
        g = attend(q, k.transpose(1, 2), v, bias, self.scale, self.chunk)  # (B*heads, n, d)
        if self.heads > 1:
            g = g.reshape(b, self.heads, n, c // self.heads).transpose(1, 2)
        return self.proj(g.reshape(b, h, w, c))


class FoldedAttention:
    """Single-head GuidedSelfAttention with its key and value convs folded away.

    With one head, ``q_i . k_j = (Wk^T q_i) . kv_j + q_i . b_k`` and the last term is the same
    for every key j, which the softmax ignores; and since each row of the attention sums to
    one, ``A (Wv kv + b_v) = Wv (A kv) + b_v``. So the query conv absorbs ``scale Wk^T`` and
    the output conv absorbs ``Wv``: the attention reads the normalised map itself, and two 1x1
    convs (and their products) disappear. The folds are computed in float64.
    """

    def __init__(self, gsm: GuidedSelfAttention):
        def w(conv: nn.Conv2d) -> Tensor:
            return conv.weight.detach().double().flatten(1)

        def b(conv: nn.Conv2d) -> Tensor:
            return conv.bias.detach().double()

        key_t = w(gsm.key).T * gsm.scale
        self.query = Linear(weight=(key_t @ w(gsm.query)).float(),
                            bias=(key_t @ b(gsm.query)).float())
        self.out = Linear(weight=(w(gsm.proj) @ w(gsm.value)).float(),
                          bias=(w(gsm.proj) @ b(gsm.value) + b(gsm.proj)).float())
        self.bias = gsm.cached_position_bias()
        self.chunk = ATTENTION_CHUNK

    def __call__(self, query_source: Map, kv_source: Map) -> Map:
        b, h, w, c = kv_source.shape
        q = self.query(query_source).reshape(b, h * w, c)
        kv = kv_source.reshape(b, h * w, c)
        g = attend(q, kv.transpose(1, 2), kv, self.bias, 1.0, self.chunk)  # A kv, (B, n, C)
        return self.out(g.reshape(b, h, w, c))


# --------------------------------------------------------------------------- network
def folded_readout(net: nn.Module) -> Linear:
    """Return the head's eval-mode readout as one linear layer on [pooled features, extra].

    In eval mode the head's BatchNorm1d is a fixed affine map and its dropout the identity, so
    ``linear(norm(z))`` is one linear map of z = [pooled, extra]: the norm's scale and shift are
    folded into the weights (in float64). The centroid prior stays a separate product, so a
    head still at zero (before training) gives exactly the prior's fit, as the reference does.
    """
    head = net.head
    weight = head.linear.weight.detach().double()
    bias = head.linear.bias.detach().double()
    norm = head.norm
    if norm is not None:
        scale = torch.rsqrt(norm.running_var.double() + norm.eps)
        shift = -norm.running_mean.double() * scale
        if norm.affine:
            scale, shift = scale * norm.weight.detach().double(), \
                shift * norm.weight.detach().double() + norm.bias.detach().double()
        weight, bias = weight * scale, bias + weight @ shift
    return Linear(weight=weight.float(), bias=bias.float())


def _spatial_supported(mix: SpatialMix) -> bool:
    return (mix.use_wkv and mix.scan == "forward"
            and isinstance(mix.decay, AdaptiveDecay | StaticDecay)
            and isinstance(mix.rope, RoPE2d | nn.Identity))


class FastBlock:
    """A RASNetBlock on pixel-major maps (see ``modeling_rasnet.RASNetBlock.forward``)."""

    def __init__(self, block: nn.Module, size: tuple[int, int]):
        self.size = size
        sp, ch, br = block.spatial, block.channel, block.branch
        self.norm1 = make_norm_fn(block.norm1) if sp is not None else None
        self.norm2 = make_norm_fn(block.norm2) if ch is not None else None
        self.norm3 = make_norm_fn(block.norm3) if br is not None else None
        self.norm4 = make_norm_fn(block.norm4) if block.gsm is not None else None
        self.spatial_patches = sp is not None and _spatial_supported(sp)
        self.spatial = (FastSpatialMix(sp) if self.spatial_patches
                        else reference(sp) if sp is not None else None)
        self.channel = FastChannelMix(ch, size) if ch is not None else None
        self.branch = None
        if br is not None:
            self.branch = (FastSpikingBranch(br, size) if br.gram.mode == "channel"
                           else reference(br))
        self.gsm = None
        if block.gsm is not None:
            self.gsm = (FoldedAttention(block.gsm) if block.gsm.heads == 1
                        else FastAttention(block.gsm))
        self.merge = Linear(block.merge) if block.merge is not None else None

    def _spatial_residual(self, x: Map) -> Map:
        if self.spatial is None:
            return x
        if self.spatial_patches:
            return self.spatial.residual(x, self.norm1(x))
        return x + self.spatial(self.norm1(x))

    def __call__(self, x: Map) -> Map:
        # the residual adds go in place into the branch outputs (fresh tensors): no new maps
        s = self._spatial_residual(x)
        r = self.channel(self.norm2(s)).add_(s) if self.channel is not None else s
        q = self.branch(self.norm3(x)) if self.branch is not None else None
        if self.gsm is not None:
            kv = self.norm4(r)
            return self.gsm(kv if q is None else q, kv).add_(r)
        if self.merge is not None:
            return self.merge(q).add_(r)
        return r


class InferenceRASNet:
    """The inference-only form of a RASNet (see the module); call it like the network.

    Built from the network's current weights: rebuild it when they change
    (:meth:`RASNet.forward <skillgraph.policy.modeling_rasnet.RASNet.forward>` does).
    """

    def __init__(self, net: nn.Module):
        cfg = self.config = net.config
        self.net = net
        stem: Stem = net.stem
        bn = stem.bn
        scale = bn.weight.detach() / torch.sqrt(bn.running_var + bn.eps)
        shift = bn.bias.detach() - bn.running_mean * scale
        h, w = cfg.image_height, cfg.image_width
        self.stem_conv = PackedConv(stem.conv, (h, w), relu=True, scale=scale, shift=shift)
        self.stem_pool = stem.pool
        self.stages = []
        for s, stage in enumerate(net.stages):
            size = cfg.stage_size(s)
            self.stages.append(([FastBlock(b, size) for b in stage.blocks],
                                PackedConv(stage.down, size), make_norm_fn(stage.norm)))
        self.fusion = None
        if net.fusion is not None:
            a = net.fusion.alpha.detach()
            p1, p2 = net.fusion.proj1, net.fusion.proj2
            self.fusion = (Linear(weight=a[0] * p1.weight.detach().flatten(1),
                                  bias=a[0] * p1.bias.detach()),
                           Linear(weight=a[1] * p2.weight.detach().flatten(1),
                                  bias=a[1] * p2.bias.detach()), float(a[2]))
        self.head_conv = PackedConv(net.head.conv, net.head_size)
        self.readout = folded_readout(net)

    def features(self, x: Tensor) -> list[Map]:
        """Input (B, C, H, W) -> F_1, F_2, F_3 as pixel-major maps."""
        net = self.net
        if net.coords is not None:
            x = torch.cat([x, net.coords.expand(x.shape[0], -1, -1, -1)], dim=1)
        y = self.stem_conv(to_map(x)).square_()                  # SReLU(BN(Conv3x3(O)))
        t = to_map(self.stem_pool(to_nchw(y)))                   # channels-last max-pool
        feats = []
        for blocks, down, norm in self.stages:
            for block in blocks:
                t = block(t)
            t = norm(down(t))
            feats.append(t)
        return feats

    def fuse(self, f1: Map, f2: Map, f3: Map) -> Map:
        """MultiScaleFusion with the a_i folded into the 1x1 convs."""
        proj1, proj2, a3 = self.fusion
        size = f1.shape[1:3]

        def up(t: Map) -> Tensor:
            return to_map(F.interpolate(to_nchw(t), size=size, mode="bilinear",
                                        align_corners=False))
        return proj1(f1).add_(proj2(up(f2))).add_(up(f3), alpha=a3)

    def head(self, fused: Map, target: Tensor | None, state: Tensor | None = None) -> Tensor:
        """ActionHead (and the centroid prior) on F_f: conv, pool, one linear layer."""
        net = self.net
        fused, extra = net.head_inputs(to_nchw(fused), target, state)
        z = net.head.pool_features(to_nchw(self.head_conv(to_map(fused))))
        out = self.readout(z if extra is None else torch.cat([z, extra], dim=1))
        return out if net.prior is None else out + net.prior(extra)

    def __call__(self, x: Tensor, state: Tensor | None = None) -> Tensor:
        self.net.check_input(x)
        if self.config.state_input:   # before the network's work, as the reference path fails
            self.net.check_state(state, x.shape[0])
        f1, f2, f3 = self.features(x)
        fused = self.fuse(f1, f2, f3) if self.fusion is not None else f3
        return self.head(fused, x[:, 3:4] if self.config.head_target != "none" else None,
                         state)
