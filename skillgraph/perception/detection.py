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

    The colour mask is first closed (specks of another colour inside a painted or crumpled surface
    belong to it), then opened (isolated stray pixels do not); each region's holes are filled,
    since an object seen from outside has none (a can's drinking hole, a printed mark).

    Args:
        min_area_frac: smallest region kept, as a fraction of the frame's pixels.
        kernel_px: closing kernel at 640 px width (scaled with the frame).
        open_px: opening kernel at 640 px width.

    """

    def __init__(self, min_area_frac: float = 4e-4, kernel_px: int = 2, open_px: int = 1):
        self.min_area_frac, self.kernel_px, self.open_px = min_area_frac, kernel_px, open_px

    def detect(self, rgb: np.ndarray, colour: ColourModel, label: str,
               hsv: np.ndarray | None = None, min_area_frac: float | None = None) -> list[Detection]:
        """Regions of ``colour`` in ``rgb`` (pass ``hsv``, its HSV image, to skip converting)."""
        hsv = cv2.cvtColor(rgb, cv2.COLOR_RGB2HSV) if hsv is None else hsv
        return self.detect_mask(colour.mask(hsv), label, min_area_frac)

    def detect_mask(self, colour_mask: np.ndarray, label: str,
                    min_area_frac: float | None = None) -> list[Detection]:
        """Regions of an already thresholded colour mask (bool HxW)."""
        raw = colour_mask.astype(np.uint8)
        rgb = raw  # only its shape is used below
        scale = rgb.shape[1] / 640
        k, ko = max(1, round(self.kernel_px * scale)), max(1, round(self.open_px * scale))
        full_min = self.min_area_frac * rgb.shape[0] * rgb.shape[1]
        min_area = (self.min_area_frac if min_area_frac is None else min_area_frac) * rgb.shape[0] * rgb.shape[1]
        out = []
        # Work inside the colour's bounding box (plus the kernels' reach): frames are mostly empty.
        x0, y0, w0, h0 = _grown_rect(raw, 2 * (k + ko) + 1)
        if w0 == 0:
            return out
        sub = raw[y0:y0 + h0, x0:x0 + w0]
        clean = cv2.morphologyEx(sub, cv2.MORPH_CLOSE, _disc(k))
        clean = cv2.morphologyEx(clean, cv2.MORPH_OPEN, _disc(ko))
        n, labels, stats, _ = cv2.connectedComponentsWithStats(clean, connectivity=8)
        for i in range(1, n):
            x, y, w, h, area = stats[i]
            if area < min_area:
                continue
            mask = np.zeros(raw.shape, bool)
            mask[y0 + y:y0 + y + h, x0 + x:x0 + x + w] = fill_holes(labels[y:y + h, x:x + w] == i)
            fill = area / float(w * h)
            size = min(1.0, area / (20 * full_min))
            out.append(Detection(label, (int(x0 + x), int(y0 + y), int(x0 + x + w), int(y0 + y + h)),
                                 float(0.5 * fill + 0.5 * size), mask))
        return sorted(out, key=lambda d: -d.score)


def _grown_rect(mask: np.ndarray, margin: int) -> tuple[int, int, int, int]:
    """Bounding rectangle (x, y, w, h) of a mask's pixels, grown by ``margin`` within the frame."""
    x, y, w, h = cv2.boundingRect(mask)
    if w == 0:
        return 0, 0, 0, 0
    x1, y1 = max(0, x - margin), max(0, y - margin)
    x2, y2 = min(mask.shape[1], x + w + margin), min(mask.shape[0], y + h + margin)
    return x1, y1, x2 - x1, y2 - y1


def _disc(r: int) -> np.ndarray:
    return cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * r + 1, 2 * r + 1))


def components(mask: np.ndarray):
    """ConnectedComponentsWithStats on the mask's bounding box; labels for the whole frame."""
    x0, y0, w0, h0 = _grown_rect(mask, 1)
    labels = np.zeros(mask.shape, np.int32)
    if w0 == 0:
        return 1, labels, np.zeros((1, 5), int), None
    n, sub, stats, cents = cv2.connectedComponentsWithStats(mask[y0:y0 + h0, x0:x0 + w0], connectivity=8)
    labels[y0:y0 + h0, x0:x0 + w0] = sub
    stats = stats.copy()
    stats[:, 0] += x0
    stats[:, 1] += y0
    return n, labels, stats, cents


def fill_holes(mask: np.ndarray) -> np.ndarray:
    """The mask with every hole (background not connected to its border) filled."""
    padded = np.pad(mask.astype(np.uint8), 1)
    cv2.floodFill(padded, None, (0, 0), 2)
    return (padded[1:-1, 1:-1] != 2)


def attach_trim(rgb: np.ndarray, bodies: list[Detection], trim: ColourModel,
                hsv: np.ndarray | None = None, reach_px: int = 40) -> list[Detection]:
    """Merge regions of colour ``trim`` into the bodies they touch (a can's silver lid and rims
    belong to the can). A trim region touching several bodies is split between them, each pixel
    going to the nearest body; regions far larger than the body (the background) are left out.
    Only trim within ``reach_px`` of the bodies is looked at.
    """
    if not bodies:
        return bodies
    union = np.logical_or.reduce([b.mask for b in bodies]).astype(np.uint8)
    x0, y0, w0, h0 = _grown_rect(union, reach_px)
    win = (slice(y0, y0 + h0), slice(x0, x0 + w0))
    hsv = cv2.cvtColor(np.ascontiguousarray(rgb[win]), cv2.COLOR_RGB2HSV) if hsv is None else hsv[win]
    t = trim.mask(hsv).astype(np.uint8)
    body = [b.mask[win] for b in bodies]
    n, labels, stats, _ = cv2.connectedComponentsWithStats(t, connectivity=8)
    ring = np.ones((5, 5), np.uint8)
    grown = [cv2.dilate(m.astype(np.uint8), ring) > 0 for m in body]
    dist: dict[int, np.ndarray] = {}  # distance to each body, computed only when needed

    def dist_to(k: int) -> np.ndarray:
        if k not in dist:
            dist[k] = cv2.distanceTransform((~body[k]).astype(np.uint8), cv2.DIST_L2, 3)
        return dist[k]

    masks = [m.copy() for m in body]
    areas = [int(m.sum()) for m in body]
    frame_cap = 0.01 * rgb.shape[0] * rgb.shape[1]  # a lid is never 1% of the frame; a backdrop is
    for i in range(1, n):
        x, y, w, h, area = stats[i]
        box = (slice(y, y + h), slice(x, x + w))  # the component's own box: the rest is not it
        comp = labels[box] == i
        touching = [k for k, g in enumerate(grown)
                    if area <= max(3 * areas[k], frame_cap) and (g[box] & comp).any()]
        if len(touching) == 1:
            masks[touching[0]][box] |= comp
        elif touching:
            nearest = np.argmin(np.stack([dist_to(k)[box] for k in touching]), axis=0)
            for j, k in enumerate(touching):
                masks[k][box] |= comp & (nearest == j)
    out = []
    for b, m in zip(bodies, masks, strict=True):
        m = fill_holes(m)
        full = np.zeros(b.mask.shape, bool)
        full[win] = m
        x, y, w, h = cv2.boundingRect(m.astype(np.uint8))
        out.append(b._replace(mask=full, box=(x0 + x, y0 + y, x0 + x + w, y0 + y + h)))
    return out
