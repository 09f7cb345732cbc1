"""A synthetic stand-in for demonstrations: a coloured square whose position sets the joints.

Each frame is a textured grey background with one coloured square; the D-dimensional target is
a fixed linear function of the square's centre (x, y in [0, 1]) plus a small noise, so a policy
must locate the object in the image, as in the real task. Used by tests and benchmarks until the
scripted expert provides real demonstrations.
"""

from __future__ import annotations

import numpy as np

from skillgraph.policy.data import DemoDataset


def square_dataset(n: int = 40, width: int = 128, height: int = 96, dim: int = 6,
                   square: int | None = None, noise: float = 0.0, seed: int = 0,
                   regions: bool = False) -> DemoDataset:
    """Make ``n`` frames (height, width, 3) uint8 and (n, dim) targets in radians.

    Args:
        n: Samples.
        width: Frame width (pixels).
        height: Frame height (pixels).
        dim: Joints.
        square: Side of the square (pixels); default ``min(width, height) // 6``.
        noise: Std of Gaussian noise added to the targets (radians).
        seed: Everything random derives from it.
        regions: Also give each frame's target region (the square), for a target channel.

    """
    rng = np.random.default_rng(seed)
    side = square or max(4, min(width, height) // 6)
    mixing = rng.normal(0.0, 0.5, size=(3, dim))        # rows: x, y, bias
    frames = np.empty((n, height, width, 3), dtype=np.uint8)
    targets = np.empty((n, dim))
    boxes = np.zeros((n, height, width), np.float32)
    yy, xx = np.mgrid[0:height, 0:width]
    for i in range(n):
        base = 90 + 30 * np.sin(xx / 7.0 + rng.uniform(0, 6)) * np.cos(yy / 9.0)
        img = np.repeat(base[..., None], 3, axis=2) + rng.normal(0, 4, size=(height, width, 3))
        x0 = int(rng.integers(0, width - side))
        y0 = int(rng.integers(0, height - side))
        img[y0:y0 + side, x0:x0 + side] = (220, 60, 40)
        boxes[i, y0:y0 + side, x0:x0 + side] = 1.0
        frames[i] = np.clip(img, 0, 255).astype(np.uint8)
        cx, cy = (x0 + side / 2) / width, (y0 + side / 2) / height
        targets[i] = np.array([cx, cy, 1.0]) @ mixing + rng.normal(0, noise, size=dim)
    return DemoDataset(frames, targets, ids=tuple(f"ep{i:03d}" for i in range(n)),
                       regions=boxes if regions else None)
