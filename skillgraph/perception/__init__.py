"""Perception: detection, segmentation and geometric descriptors, on OpenCV alone."""

from skillgraph.perception.camera_model import PinholeCamera
from skillgraph.perception.detection import (
    ColourDetector,
    ColourModel,
    Detection,
    attach_trim,
    components,
    fill_holes,
    iou,
    mask_iou,
)
from skillgraph.perception.geometry import (
    SHAPES,
    Descriptors,
    ShapeVerdict,
    classify,
    describe,
    opening,
)
from skillgraph.perception.segmentation import GrabCutSegmenter

__all__ = [
    "SHAPES", "ColourDetector", "ColourModel", "Descriptors", "Detection", "GrabCutSegmenter",
    "PinholeCamera", "ShapeVerdict", "attach_trim", "classify", "components", "fill_holes", "describe", "iou", "mask_iou", "opening",
]
