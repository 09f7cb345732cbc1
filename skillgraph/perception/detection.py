"""Detection: candidate regions of a named colour in an RGB frame (OpenCV only, no weights).

A :class:`ColourModel` is a set of HSV ranges. :class:`ColourDetector` thresholds the frame,
cleans the mask with morphology, and returns one :class:`Detection` per connected region large
enough to be an object, with its box, pixel mask and a score (the fraction of the box the colour
fills, times a size term).
"""

from __future__ import annotations

from typing import NamedTuple, Protocol

import cv2
import numpy as np
from pydantic import BaseModel, ConfigDict

Box = tuple[int, int, int, int]  # x1, y1, x2, y2 in pixels, exclusive end


class ColourModel(BaseModel):
    """HSV ranges (OpenCV scale: H 0-179, S and V 0-255) that together make one colour."""

    model_config = ConfigDict(frozen=True)
    name: str
    ranges: list[tuple[tuple[int, int, int], tuple[int, int, int]]]

    def mask(self, hsv: np.ndarray) -> np.ndarray:
        m = np.zeros(hsv.shape[:2], np.uint8)
        for lo, hi in self.ranges:
            m |= cv2.inRange(hsv, np.array(lo, np.uint8), np.array(hi, np.uint8))
        return m > 0


class Detection(NamedTuple):
    label: str
    box: Box
    score: float
    mask: np.ndarray  # bool HxW, the region in the whole frame


class Detector(Protocol):
    def detect(self, rgb: np.ndarray, colour: ColourModel, label: str) -> list[Detection]: ...


def iou(a: Box, b: Box) -> float:
    ix = max(0, min(a[2], b[2]) - max(a[0], b[0]))
    iy = max(0, min(a[3], b[3]) - max(a[1], b[1]))
    inter = ix * iy
    union = (a[2] - a[0]) * (a[3] - a[1]) + (b[2] - b[0]) * (b[3] - b[1]) - inter
    return inter / union if union > 0 else 0.0


def mask_iou(a: np.ndarray, b: np.ndarray) -> float:
    union = np.logical_or(a, b).sum()
    return float(np.logical_and(a, b).sum() / union) if union else 0.0


class ColourDetector:
    """Connected regions of one colour.

    Args:
        min_area_frac: smallest region kept, as a fraction of the frame's pixels.
        kernel_px: morphology kernel at 640 px width (scaled with the frame).
    """

    def __init__(self, min_area_frac: float = 4e-4, kernel_px: int = 3):
        self.min_area_frac, self.kernel_px = min_area_frac, kernel_px

    def detect(self, rgb: np.ndarray, colour: ColourModel, label: str) -> list[Detection]:
        hsv = cv2.cvtColor(rgb, cv2.COLOR_RGB2HSV)
        raw = colour.mask(hsv).astype(np.uint8)
        k = max(1, round(self.kernel_px * rgb.shape[1] / 640))
        kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * k + 1, 2 * k + 1))
        clean = cv2.morphologyEx(raw, cv2.MORPH_OPEN, kernel)
        clean = cv2.morphologyEx(clean, cv2.MORPH_CLOSE, kernel)
        n, labels, stats, _ = cv2.connectedComponentsWithStats(clean, connectivity=8)
        min_area = self.min_area_frac * rgb.shape[0] * rgb.shape[1]
        out = []
        for i in range(1, n):
            x, y, w, h, area = stats[i]
            if area < min_area:
                continue
            fill = area / float(w * h)
            size = min(1.0, area / (20 * min_area))
            out.append(Detection(label, (int(x), int(y), int(x + w), int(y + h)),
                                 float(0.5 * fill + 0.5 * size), labels == i))
        return sorted(out, key=lambda d: -d.score)


def attach_trim(rgb: np.ndarray, bodies: list[Detection], trim: ColourModel) -> list[Detection]:
    """Merge regions of colour ``trim`` into the bodies they touch (a can's silver lid and rims
    belong to the can). A trim region touching several bodies is split between them, each pixel
    going to the nearest body; regions far larger than the body (the background) are left out."""
    if not bodies:
        return bodies
    hsv = cv2.cvtColor(rgb, cv2.COLOR_RGB2HSV)
    t = trim.mask(hsv).astype(np.uint8)
    n, labels, stats, _ = cv2.connectedComponentsWithStats(t, connectivity=8)
    ring = np.ones((5, 5), np.uint8)
    grown = [cv2.dilate(b.mask.astype(np.uint8), ring) > 0 for b in bodies]
    dist = [cv2.distanceTransform((~b.mask).astype(np.uint8), cv2.DIST_L2, 3) for b in bodies]
    masks = [b.mask.copy() for b in bodies]
    for i in range(1, n):
        comp = labels == i
        touching = [k for k, g in enumerate(grown)
                    if (g & comp).any() and stats[i, cv2.CC_STAT_AREA] <= 3 * bodies[k].mask.sum()]
        if len(touching) == 1:
            masks[touching[0]] |= comp
        elif touching:
            nearest = np.argmin(np.stack([dist[k] for k in touching]), axis=0)
            for j, k in enumerate(touching):
                masks[k] |= comp & (nearest == j)
    out = []
    for b, m in zip(bodies, masks, strict=True):
        ys, xs = np.nonzero(m)
        out.append(b._replace(mask=m, box=(int(xs.min()), int(ys.min()), int(xs.max()) + 1, int(ys.max()) + 1)))
    return out
