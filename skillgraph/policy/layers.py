"""Small layers RASNet is built from: norms, squared ReLU, 2D RoPE, the stem (eq:stem)."""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import Tensor, nn


def inference_path(module: nn.Module) -> bool:
    """Whether ``module`` may take its inference-only fast path: eval mode, gradients off.

    Those paths compute the same function as the reference one training runs, without autograd
    (attention's cached bias, the spike neuron's direct rate, the stem's channels-last pool, and
    for a whole float32 CPU network ``RASNet.inference_form()``: :mod:`~.policy.inference`).
    """
    return not module.training and not torch.is_grad_enabled()


class SquaredReLU(nn.Module):
    """SReLU(x) = max(x, 0)^2."""

    def forward(self, x: Tensor) -> Tensor:
        return F.relu(x).square()


class LayerNorm2d(nn.LayerNorm):
    """LayerNorm over the channels of each pixel of a (B, C, H, W) map."""

    def forward(self, x: Tensor) -> Tensor:
        return super().forward(x.permute(0, 2, 3, 1)).permute(0, 3, 1, 2)


def make_norm(kind: str, channels: int) -> nn.Module:
    """``layer`` -> :class:`LayerNorm2d`, ``batch`` -> BatchNorm2d."""
    return {"layer": LayerNorm2d, "batch": nn.BatchNorm2d}[kind](channels)


class RoPE2d(nn.Module):
    """2D rotary position embedding on pairs of channels (eq:rope).

    Channel pair j = (2j, 2j+1) of the pixel at row x_h, column x_w is rotated by an angle:

    * ``sum`` (the paper): theta_j * (x_h + x_w), theta_j = base^(-2j/C), j in [0, C/2).
    * ``axial``: pairs j < C/4 by theta'_j x_h, the others by theta'_(j-C/4) x_w, with
      theta'_j = base^(-4j/C), so rows and columns are encoded separately.

    The angles depend only on the (fixed) feature size, so they are buffers built here, never in
    forward, and are not saved (``persistent=False``).

    Args:
        channels: C, even (a multiple of 4 for ``axial``).
        height, width: Feature size (pixels).
        mode: ``axial`` or ``sum``.
        base: The frequency base (10000 in the paper).

    """

    def __init__(self, channels: int, height: int, width: int, mode: str = "axial",
                 base: float = 10000.0):
        super().__init__()
        ys = torch.arange(height, dtype=torch.float64)[:, None].expand(height, width)
        xs = torch.arange(width, dtype=torch.float64)[None, :].expand(height, width)
        pairs = channels // 2
        if mode == "sum":
            theta = base ** (-2 * torch.arange(pairs, dtype=torch.float64) / channels)
            angle = theta[:, None, None] * (ys + xs)[None]
        elif mode == "axial":
            q = pairs // 2
            theta = base ** (-4 * torch.arange(q, dtype=torch.float64) / channels)
            angle = torch.cat([theta[:, None, None] * ys[None], theta[:, None, None] * xs[None]])
        else:
            raise ValueError(f"RoPE mode must be 'axial' or 'sum'; got {mode!r}")
        self.register_buffer("cos", angle.cos().float(), persistent=False)  # (C/2, H, W)
        self.register_buffer("sin", angle.sin().float(), persistent=False)

    def forward(self, x: Tensor) -> Tensor:
        """Rotate (B, C, H, W) -> (B, C, H, W)."""
        b, c, h, w = x.shape
        pairs = x.reshape(b, c // 2, 2, h, w)
        x0, x1 = pairs[:, :, 0], pairs[:, :, 1]
        r0 = x0 * self.cos - x1 * self.sin
        r1 = x0 * self.sin + x1 * self.cos
        return torch.stack([r0, r1], dim=2).reshape(b, c, h, w)


class Stem(nn.Module):
    """eq:stem: F_0 = MaxPool(SReLU(BN(Conv3x3(O)))), from H x W to H/4 x W/4.

    The paper gives the ops but not the strides; the /4 comes from a stride-2 conv and a
    stride-2 max-pool (3x3 window), as in a ResNet stem.
    """

    def __init__(self, out_channels: int, in_channels: int = 3):
        super().__init__()
        self.conv = nn.Conv2d(in_channels, out_channels, 3, stride=2, padding=1, bias=False)
        self.bn = nn.BatchNorm2d(out_channels)
        self.act = SquaredReLU()
        self.pool = nn.MaxPool2d(3, stride=2, padding=1)

    def forward(self, x: Tensor) -> Tensor:
        """(B, 3, H, W) normalised image -> F_0 (B, C, H/4, W/4)."""
        y = self.act(self.bn(self.conv(x)))
        if inference_path(self):
            # Inference: torch's CPU max-pool is about 3x faster on a channels-last map than on
            # an NCHW one (which goes through max_pool2d_with_indices); a max is exact, so the
            # result is the same, returned in the usual layout.
            y = y.contiguous(memory_format=torch.channels_last)
            return self.pool(y).contiguous()
        return self.pool(y)
