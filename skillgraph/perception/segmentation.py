"""Segmentation: a box (and optionally a colour prior) -> the object's pixel mask.

The default is OpenCV's GrabCut initialised from the box, with the colour prior's pixels marked
as probable foreground, so a box from any detector (the colour detector, a VLM) becomes a mask.
"""

from __future__ import annotations

from typing import Protocol

import cv2
import numpy as np

from skillgraph.perception.detection import Box


class Segmenter(Protocol):
    def segment(self, rgb: np.ndarray, box: Box, prior: np.ndarray | None = None) -> np.ndarray: ...


class GrabCutSegmenter:
    """GrabCut in a margin around the box; returns a bool mask of the whole frame.

    Args:
        iterations: GrabCut iterations (each ~ a few ms on a 100 px crop).
        margin: context kept around the box, as a fraction of its size.

    """

    def __init__(self, iterations: int = 3, margin: float = 0.25):
        self.iterations, self.margin = iterations, margin

    def segment(self, rgb: np.ndarray, box: Box, prior: np.ndarray | None = None) -> np.ndarray:
        h_img, w_img = rgb.shape[:2]
        x1, y1, x2, y2 = box
        mx, my = int((x2 - x1) * self.margin) + 2, int((y2 - y1) * self.margin) + 2
        cx1, cy1 = max(0, x1 - mx), max(0, y1 - my)
        cx2, cy2 = min(w_img, x2 + mx), min(h_img, y2 + my)
        crop = np.ascontiguousarray(rgb[cy1:cy2, cx1:cx2, ::-1])  # GrabCut wants BGR
        gc = np.full(crop.shape[:2], cv2.GC_BGD, np.uint8)
        gc[y1 - cy1:y2 - cy1, x1 - cx1:x2 - cx1] = cv2.GC_PR_BGD
        if prior is not None:
            p = prior[cy1:cy2, cx1:cx2]
            gc[p & (gc == cv2.GC_PR_BGD)] = cv2.GC_PR_FGD
            core = cv2.erode(p.astype(np.uint8), np.ones((3, 3), np.uint8)) > 0
            gc[core & (gc != cv2.GC_BGD)] = cv2.GC_FGD
        else:
            inner = gc[y1 - cy1:y2 - cy1, x1 - cx1:x2 - cx1]
            ih, iw = inner.shape
            inner[ih // 4: 3 * ih // 4, iw // 4: 3 * iw // 4] = cv2.GC_PR_FGD
        full = np.zeros((h_img, w_img), bool)
        if (gc == cv2.GC_FGD).sum() + (gc == cv2.GC_PR_FGD).sum() == 0:
            return full
        bgd, fgd = np.zeros((1, 65), np.float64), np.zeros((1, 65), np.float64)
        try:
            cv2.grabCut(crop, gc, None, bgd, fgd, self.iterations, cv2.GC_INIT_WITH_MASK)
        except cv2.error:  # degenerate crop (one colour): keep the prior
            return prior.copy() if prior is not None else full
        fg = (gc == cv2.GC_FGD) | (gc == cv2.GC_PR_FGD)
        full[cy1:cy2, cx1:cx2] = fg
        return full
