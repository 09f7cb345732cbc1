"""ResNet-18 regressor: the speed baseline of the policy benchmark, untrained.

The architecture is the standard ResNet-18 of He et al. 2016 ("Deep Residual Learning for Image
Recognition", CVPR; the 18-layer column of its Table 1), written here in torch alone because
torchvision is not available: a 7x7/2 convolution to 64 channels, BatchNorm, ReLU and a 3x3/2
max-pool; four stages of two BasicBlocks (two 3x3 convolutions with BatchNorm, identity shortcut,
a 1x1/2 convolution with BatchNorm as the shortcut where the width or stride changes) at 64, 128,
256 and 512 channels, strides 1, 2, 2, 2; a global average pool and one linear layer. Only the
input channels and the head's width differ from the ImageNet model. With 3 input channels the
convolution and BatchNorm trunk has 11,176,512 parameters (torchvision's ``resnet18`` without its
``fc``); the head adds ``512 * out + out``.

It is never trained or shipped: :mod:`skillgraph.policy.benchmark` runs it on the same input as a
RASNet checkpoint (same channels, size and output dimension) in the same process, so the policy's
inference rate has a familiar yardstick on the same machine.
"""

from __future__ import annotations

import torch
from torch import Tensor, nn


class BasicBlock(nn.Module):
    """Two 3x3 convolutions with BatchNorm and a residual shortcut (expansion 1)."""

    def __init__(self, c_in: int, c_out: int, stride: int = 1):
        super().__init__()
        self.conv1 = nn.Conv2d(c_in, c_out, 3, stride=stride, padding=1, bias=False)
        self.bn1 = nn.BatchNorm2d(c_out)
        self.conv2 = nn.Conv2d(c_out, c_out, 3, padding=1, bias=False)
        self.bn2 = nn.BatchNorm2d(c_out)
        self.relu = nn.ReLU(inplace=True)
        self.downsample = None
        if stride != 1 or c_in != c_out:
            self.downsample = nn.Sequential(nn.Conv2d(c_in, c_out, 1, stride=stride, bias=False),
                                            nn.BatchNorm2d(c_out))

    def forward(self, x: Tensor) -> Tensor:
        out = self.relu(self.bn1(self.conv1(x)))
        out = self.bn2(self.conv2(out))
        identity = x if self.downsample is None else self.downsample(x)
        return self.relu(out + identity)


class ResNet18Regressor(nn.Module):
    """ResNet-18 (BasicBlock, [2, 2, 2, 2], widths 64-128-256-512) with a linear regression head.

    Args:
        out_dim: Output width (the checkpoint's joint count).
        in_channels: Input channels (3 for RGB; 4 with a target channel).

    Maps (B, in_channels, H, W) to (B, out_dim) for any H, W (global average pool); at least
    32 x 32 keeps every stage non-empty.

    """

    LAYERS = (2, 2, 2, 2)
    WIDTHS = (64, 128, 256, 512)

    def __init__(self, out_dim: int, in_channels: int = 3):
        super().__init__()
        self.conv1 = nn.Conv2d(in_channels, 64, 7, stride=2, padding=3, bias=False)
        self.bn1 = nn.BatchNorm2d(64)
        self.relu = nn.ReLU(inplace=True)
        self.maxpool = nn.MaxPool2d(3, stride=2, padding=1)
        stages, c_in = [], 64
        for i, (n, width) in enumerate(zip(self.LAYERS, self.WIDTHS, strict=True)):
            blocks = [BasicBlock(c_in, width, stride=1 if i == 0 else 2)]
            blocks += [BasicBlock(width, width) for _ in range(n - 1)]
            stages.append(nn.Sequential(*blocks))
            c_in = width
        self.layer1, self.layer2, self.layer3, self.layer4 = stages
        self.avgpool = nn.AdaptiveAvgPool2d(1)
        self.fc = nn.Linear(512, out_dim)
        for m in self.modules():   # the initialisation of the reference implementation
            if isinstance(m, nn.Conv2d):
                nn.init.kaiming_normal_(m.weight, mode="fan_out", nonlinearity="relu")
            elif isinstance(m, nn.BatchNorm2d):
                nn.init.ones_(m.weight)
                nn.init.zeros_(m.bias)

    def forward(self, x: Tensor) -> Tensor:
        x = self.maxpool(self.relu(self.bn1(self.conv1(x))))
        x = self.layer4(self.layer3(self.layer2(self.layer1(x))))
        return self.fc(torch.flatten(self.avgpool(x), 1))
