"""An optional learned detector: YOLOv8-seg (``ultralytics``), boxes and instance masks.

Not a dependency: ``pip install ultralytics`` and point at a weights file, e.g. a YOLOv8-seg
model fine-tuned on your objects (``yolov8n-seg.pt`` from Ultralytics knows COCO's ``bottle``
and ``cup``, not a Fanta). Nothing is downloaded: the file must exist. The rule-based planner
uses it when ``SKILLGRAPH_DETECTOR=yolo`` and ``SKILLGRAPH_YOLO_WEIGHTS=/path/to/weights.pt``
are set (or ``RuleBasedConfig(detector="yolo", yolo_weights=...)``); its class names are matched
to the vocabulary's names and aliases, and detections of other classes count as unnamed
obstacles.

Masks come from each instance's polygon in frame coordinates (``result.masks.xy``), filled at
the frame's own resolution, so the model's letterboxed input size never leaks into them.
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from skillgraph.errors import BackendError
from skillgraph.perception.detection import Detection


class YoloSegDetector:
    """Instance segmentation with an Ultralytics YOLO(v8)-seg model.

    Args:
        weights: a ``.pt`` (or exported) weights file of a segmentation model.
        confidence: detections scoring below this are dropped.
        device: torch device string (``cpu`` by default: the project's torch build).

    Raises:
        BackendError: ``ultralytics`` is not installed, the weights file is missing, or the
            model is not a segmentation model.
    """

    def __init__(self, weights: str | Path, confidence: float = 0.25, device: str = "cpu"):
        try:
            from ultralytics import YOLO
        except ImportError:
            raise BackendError(
                "the yolo detector needs the ultralytics package (pip install ultralytics); "
                "the default colour detector needs nothing"
            ) from None
        path = Path(weights)
        if not path.is_file() and path.suffix != ".yaml":  # a .yaml builds an untrained model
            raise BackendError(f"YOLO weights {path}: no such file (nothing is downloaded)")
        self.model = YOLO(str(path))
        task = getattr(self.model, "task", "segment")
        if task != "segment":
            raise BackendError(f"YOLO weights {path}: a {task!r} model; a segmentation one is needed")
        self.confidence, self.device = confidence, device

    def detect_all(self, rgb: np.ndarray) -> list[Detection]:
        """Every instance in the frame, best first: label (the model's class name), box, score,
        mask (bool, the frame's size)."""
        h, w = rgb.shape[:2]
        # ultralytics takes numpy images as BGR (OpenCV's order)
        result = self.model.predict(np.ascontiguousarray(rgb[..., ::-1]), conf=self.confidence,
                                    device=self.device, verbose=False)[0]
        return detections_from_result(result, (h, w))


def detections_from_result(result, shape: tuple[int, int]) -> list[Detection]:
    """Detections from one Ultralytics ``Results`` (boxes and masks of one image)."""
    h, w = shape
    boxes, masks = result.boxes, result.masks
    if boxes is None or len(boxes) == 0:
        return []
    xyxy = _numpy(boxes.xyxy)
    scores = _numpy(boxes.conf)
    classes = _numpy(boxes.cls).astype(int)
    polygons = masks.xy if masks is not None else [None] * len(xyxy)
    out = []
    for (x1, y1, x2, y2), score, cls, poly in zip(xyxy, scores, classes, polygons, strict=True):
        box = (int(np.clip(np.floor(x1), 0, w)), int(np.clip(np.floor(y1), 0, h)),
               int(np.clip(np.ceil(x2), 0, w)), int(np.clip(np.ceil(y2), 0, h)))
        if box[2] <= box[0] or box[3] <= box[1]:
            continue
        mask = np.zeros((h, w), np.uint8)
        if poly is not None and len(poly) >= 3:
            cv2.fillPoly(mask, [np.round(np.asarray(poly)).astype(np.int32)], 1)
        else:  # a detection without a mask: its box
            mask[box[1]:box[3], box[0]:box[2]] = 1
        if not mask.any():
            continue
        out.append(Detection(str(result.names[int(cls)]), box, float(score), mask > 0))
    return sorted(out, key=lambda d: -d.score)


def _numpy(x) -> np.ndarray:
    """A torch tensor (or anything array-like) as a numpy array."""
    return x.cpu().numpy() if hasattr(x, "cpu") else np.asarray(x)
