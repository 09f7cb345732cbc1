"""Demonstration datasets for the policy: frames, joint targets, the input contract's resize.

A dataset is N head-camera frames taken just before the skill starts, (N, H, W, 3) uint8 RGB,
and the demonstrated key-pose joint configuration of each, (N, D) radians.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass

import cv2
import numpy as np
import torch
from torch import Tensor

from skillgraph.policy.errors import PolicyInputError


@dataclass(frozen=True)
class DemoDataset:
    """Frames and joint targets of N demonstrations of one skill on one robot.

    Attributes:
        frames: (N, H, W, 3) uint8, RGB, any resolution (resized to the input contract).
        targets: (N, D) float, radians.
        ids: Optional per-sample names (episode ids), length N.

    """

    frames: np.ndarray
    targets: np.ndarray
    ids: tuple[str, ...] | None = None

    def __post_init__(self) -> None:
        f, t = self.frames, self.targets
        if not (isinstance(f, np.ndarray) and f.ndim == 4 and f.shape[-1] == 3
                and f.dtype == np.uint8):
            raise PolicyInputError("dataset frames", "a (N, H, W, 3) uint8 array",
                                   _describe(f))
        if not (isinstance(t, np.ndarray) and t.ndim == 2 and t.shape[0] == f.shape[0]):
            raise PolicyInputError("dataset targets", f"a ({f.shape[0]}, D) array", _describe(t))
        if not np.isfinite(t).all():
            raise PolicyInputError("dataset targets", "finite values", "NaN or inf")
        if self.ids is not None:
            object.__setattr__(self, "ids", tuple(str(i) for i in self.ids))
            if len(self.ids) != f.shape[0]:
                raise PolicyInputError("dataset ids", f"{f.shape[0]} ids", f"{len(self.ids)}")

    def __len__(self) -> int:
        return self.frames.shape[0]

    @property
    def dim(self) -> int:
        return self.targets.shape[1]


def _describe(a: object) -> str:
    if isinstance(a, np.ndarray):
        return f"{a.dtype} array of shape {a.shape}"
    return type(a).__name__


def check_frame(rgb: np.ndarray) -> np.ndarray:
    """Raise :class:`PolicyInputError` unless ``rgb`` is one (H, W, 3) uint8 frame."""
    if not (isinstance(rgb, np.ndarray) and rgb.ndim == 3 and rgb.shape[-1] == 3
            and rgb.dtype == np.uint8):
        raise PolicyInputError("frame", "an (H, W, 3) uint8 RGB array", _describe(rgb))
    return rgb


def check_frames(frames: np.ndarray) -> np.ndarray:
    """Raise :class:`PolicyInputError` unless ``frames`` is an (N, H, W, 3) uint8 batch."""
    if not (isinstance(frames, np.ndarray) and frames.ndim == 4 and frames.shape[-1] == 3
            and frames.dtype == np.uint8):
        raise PolicyInputError("frames", "an (N, H, W, 3) uint8 RGB array", _describe(frames))
    return frames


def resize_frames(frames: np.ndarray, width: int, height: int) -> np.ndarray:
    """Resize (N, H, W, 3) uint8 frames to (N, height, width, 3) with OpenCV.

    INTER_AREA when shrinking (it averages, so small objects do not alias away), INTER_LINEAR
    when enlarging; the same function serves training and :meth:`RASNetPolicy.predict`.
    """
    n, h, w, _ = frames.shape
    if (h, w) == (height, width):
        return np.ascontiguousarray(frames)
    interp = cv2.INTER_AREA if (h >= height and w >= width) else cv2.INTER_LINEAR
    out = np.empty((n, height, width, 3), dtype=np.uint8)
    for i in range(n):
        out[i] = cv2.resize(frames[i], (width, height), interpolation=interp)
    return out


def frames_to_tensor(frames: np.ndarray) -> Tensor:
    """(N, H, W, 3) uint8 -> (N, 3, H, W) float32 in [0, 1]."""
    return torch.from_numpy(np.ascontiguousarray(frames)).permute(0, 3, 1, 2).float() / 255.0


def normalise(x: Tensor, mean: tuple[float, ...], std: tuple[float, ...]) -> Tensor:
    """Per-channel (x - mean) / std of (N, 3, H, W) images in [0, 1]."""
    m = torch.tensor(mean, dtype=x.dtype).view(1, -1, 1, 1)
    s = torch.tensor(std, dtype=x.dtype).view(1, -1, 1, 1)
    return (x - m) / s


def dataset_hash(dataset: DemoDataset) -> str:
    """Hash the frames, targets (float64) and ids with sha256: the data provenance."""
    h = hashlib.sha256()
    h.update(repr(dataset.frames.shape).encode())
    h.update(np.ascontiguousarray(dataset.frames).tobytes())
    h.update(np.ascontiguousarray(dataset.targets, dtype=np.float64).tobytes())
    if dataset.ids is not None:
        h.update("\0".join(dataset.ids).encode())
    return "sha256:" + h.hexdigest()
