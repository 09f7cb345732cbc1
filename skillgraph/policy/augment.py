"""Photometric augmentation that keeps the pixel-to-joint mapping.

The target joint configuration depends on WHERE the object is in the head-camera frame (the
camera is fixed to the robot), so nothing here moves pixels: no flips, crops, shifts, rotations
or scales, which would pair a moved object with the unmoved target. Only the colours change:
brightness, contrast, saturation, hue and sensor noise, drawn per image from a seeded generator.
"""

from __future__ import annotations

import math

import torch
from pydantic import BaseModel, ConfigDict, Field
from torch import Tensor

# RGB <-> YIQ: hue is a rotation of the (I, Q) chroma plane.
_RGB2YIQ = torch.tensor([[0.299, 0.587, 0.114], [0.596, -0.274, -0.322], [0.211, -0.523, 0.312]])
_YIQ2RGB = torch.linalg.inv(_RGB2YIQ)
_LUMA = torch.tensor([0.299, 0.587, 0.114])


class AugmentConfig(BaseModel):
    """Strength of each photometric jitter (0 turns it off)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    enabled: bool = True
    brightness: float = Field(0.2, ge=0, lt=1, description="gain drawn from 1 +- this")
    contrast: float = Field(0.2, ge=0, lt=1, description="contrast factor 1 +- this")
    saturation: float = Field(0.2, ge=0, lt=1, description="saturation factor 1 +- this")
    hue: float = Field(0.03, ge=0, le=0.5, description="hue rotation +- this, in turns")
    noise_std: float = Field(0.01, ge=0, description="Gaussian pixel noise (intensity in [0, 1])")


def _luma(x: Tensor) -> Tensor:
    """Per-pixel luminance of (B, 3, H, W) RGB, (B, 1, H, W)."""
    return torch.einsum("bchw,c->bhw", x, _LUMA.to(x))[:, None]


def _uniform(n: int, spread: float, generator: torch.Generator) -> Tensor:
    return 1.0 + (torch.rand(n, generator=generator) * 2 - 1) * spread


def photometric_augment(x: Tensor, config: AugmentConfig, generator: torch.Generator) -> Tensor:
    """Jitter a batch of images.

    Args:
        x: (B, 3, H, W) RGB in [0, 1].
        config: Strengths.
        generator: The seeded source of every random draw (its state is saved for resume).

    Returns:
        (B, 3, H, W) in [0, 1]; pixel positions unchanged.

    """
    if not config.enabled:
        return x
    b = x.shape[0]
    view = (b, 1, 1, 1)
    if config.brightness:
        x = x * _uniform(b, config.brightness, generator).view(view)
    if config.contrast:
        mean = _luma(x).mean(dim=(2, 3), keepdim=True)
        x = mean + (x - mean) * _uniform(b, config.contrast, generator).view(view)
    if config.saturation:
        luma = _luma(x)
        x = luma + (x - luma) * _uniform(b, config.saturation, generator).view(view)
    if config.hue:
        angle = (torch.rand(b, generator=generator) * 2 - 1) * config.hue * 2 * math.pi
        cos, sin = angle.cos(), angle.sin()
        rot = torch.zeros(b, 3, 3)
        rot[:, 0, 0] = 1
        rot[:, 1, 1], rot[:, 1, 2], rot[:, 2, 1], rot[:, 2, 2] = cos, -sin, sin, cos
        m = _YIQ2RGB[None] @ rot @ _RGB2YIQ[None]                    # (B, 3, 3)
        x = torch.einsum("bij,bjhw->bihw", m.to(x), x)
    if config.noise_std:
        x = x + torch.randn(x.shape, generator=generator) * config.noise_std
    return x.clamp(0.0, 1.0)
