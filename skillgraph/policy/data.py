"""Demonstration datasets for the policy: frames, joint targets, the input contract's resize.

A dataset is N head-camera frames taken just before the skill starts, (N, H, W, 3) uint8 RGB,
and the demonstrated key-pose joint configuration of each, (N, D) radians. Optionally:

* ``mask`` (N, D) bool: which target values the demonstration actually set. A two-arm dataset's
  target holds both arms, but only the moving arm's joints are demonstrated; the other arm's are
  "as it was" and are known, not predicted, at inference (``RASNetPolicy.predict(known=...)``).
  Training (``TrainConfig.masked_loss``) fits and normalises only the set values.
* ``regions`` (N, H, W) float in [0, 1]: where the skill's target object is in each frame (the
  grounding's box or mask at the frame's resolution), for a policy whose input contract has a
  target channel (``RASNetConfig.target_channel``).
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
        mask: Optional (N, D) bool, True where the target value was demonstrated (default: all).
        regions: Optional (N, H, W) float32 in [0, 1], the target object's region per frame.
        states: Optional (N, D) float, radians: the targets' joints as they were when the skill
            started (the input of a ``state_input`` model).

    """

    frames: np.ndarray
    targets: np.ndarray
    ids: tuple[str, ...] | None = None
    mask: np.ndarray | None = None
    regions: np.ndarray | None = None
    states: np.ndarray | None = None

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
        if self.mask is not None:
            m = self.mask
            if not (isinstance(m, np.ndarray) and m.shape == t.shape):
                raise PolicyInputError("dataset mask", f"a {t.shape} bool array", _describe(m))
            m = m.astype(bool)
            if not m.any(axis=1).all():
                raise PolicyInputError("dataset mask", "at least one demonstrated value per "
                                       "sample", f"none in sample {int(np.argmin(m.any(1)))}")
            object.__setattr__(self, "mask", m)
        if self.regions is not None:
            r = self.regions
            if not (isinstance(r, np.ndarray) and r.shape == f.shape[:3]):
                raise PolicyInputError("dataset regions", f"a {f.shape[:3]} array in [0, 1]",
                                       _describe(r))
            object.__setattr__(self, "regions", np.clip(r.astype(np.float32), 0.0, 1.0))
        if self.states is not None:
            st = self.states
            if not (isinstance(st, np.ndarray) and st.shape == t.shape):
                raise PolicyInputError("dataset states", f"a {t.shape} array (the targets' "
                                       "joints at the start)", _describe(st))
            if not np.isfinite(st).all():
                raise PolicyInputError("dataset states", "finite values", "NaN or inf")

    def __len__(self) -> int:
        return self.frames.shape[0]

    @property
    def dim(self) -> int:
        return self.targets.shape[1]

    @property
    def target_mask(self) -> np.ndarray:
        """(N, D) bool: the mask, or all True when there is none."""
        return self.mask if self.mask is not None else np.ones(self.targets.shape, bool)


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


def resize_regions(regions: np.ndarray, width: int, height: int) -> np.ndarray:
    """Resize (N, H, W) float region maps to (N, height, width) float32 in [0, 1].

    INTER_AREA when shrinking, so a region smaller than a pixel of the contract still shows
    as a fraction (a soft occupancy); INTER_LINEAR when enlarging.
    """
    n, h, w = regions.shape
    r = np.ascontiguousarray(regions, dtype=np.float32)
    if (h, w) == (height, width):
        return r
    interp = cv2.INTER_AREA if (h >= height and w >= width) else cv2.INTER_LINEAR
    out = np.empty((n, height, width), dtype=np.float32)
    for i in range(n):
        out[i] = cv2.resize(r[i], (width, height), interpolation=interp)
    return np.clip(out, 0.0, 1.0)


def region_map(box=None, mask=None, kind: str = "mask", shape: tuple[int, int] | None = None
               ) -> np.ndarray:
    """Rasterise a target's box and/or mask, at the frame's (H, W), into a float32 map.

    ``kind="box"`` fills the box (x1, y1, x2, y2, exclusive end); ``kind="mask"`` uses the
    mask, or the filled box when there is no mask.
    """
    if kind == "mask" and mask is not None:
        m = np.asarray(mask)
        if m.ndim != 2 or (shape is not None and m.shape != tuple(shape)):
            raise PolicyInputError("target mask", f"an {shape} array", _describe(m))
        return m.astype(np.float32)
    if box is None or shape is None:
        raise PolicyInputError("target", "a box (and the frame's shape) or a mask", "neither")
    out = np.zeros(shape, np.float32)
    x1, y1, x2, y2 = (int(round(v)) for v in box)
    out[max(0, y1):max(0, y2), max(0, x1):max(0, x2)] = 1.0
    return out


def box_region_resized(box, shape: tuple[int, int], width: int, height: int
                       ) -> np.ndarray | None:
    """Return the contract-size channel of a filled box without its full-size map, or None.

    Equal, bit for bit, to ``resize_regions(region_map(box, None, "box", shape)[None], width,
    height)[0]`` when the frame (``shape``, H x W) is an integer multiple of the contract in
    each direction: OpenCV's INTER_AREA is then a plain mean over the blocks, i.e. the count of
    box pixels in each block (from the box's overlap with the block's rows and columns) times
    float32(1 / block area), which is what it computes. None otherwise (use the map). Saves
    building and resizing an (H, W) float map per prediction (~0.2-0.4 ms at 640 x 480).
    """
    h, w = shape
    if h < height or w < width or h % height or w % width:
        return None
    fy, fx = h // height, w // width
    x1, y1, x2, y2 = (max(0, int(round(v))) for v in box)          # as region_map rasterises
    x2, y2 = min(x2, w), min(y2, h)
    starts_y, starts_x = np.arange(height) * fy, np.arange(width) * fx
    rows = np.clip(np.minimum(starts_y + fy, y2) - np.maximum(starts_y, y1), 0, None)
    cols = np.clip(np.minimum(starts_x + fx, x2) - np.maximum(starts_x, x1), 0, None)
    count = (rows[:, None] * cols[None, :]).astype(np.float32)
    if (fy, fx) == (1, 1):
        return count                            # resize_regions returns the map as it is
    return np.clip(count * np.float32(1.0 / (fx * fy)), 0.0, 1.0)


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
    if dataset.mask is not None and not dataset.mask.all():  # an all-True mask is no mask
        h.update(b"mask" + np.packbits(dataset.mask).tobytes())
    if dataset.regions is not None:
        h.update(b"regions" + np.ascontiguousarray(dataset.regions, dtype=np.float32).tobytes())
    if dataset.states is not None:
        h.update(b"states" + np.ascontiguousarray(dataset.states, dtype=np.float64).tobytes())
    return "sha256:" + h.hexdigest()
