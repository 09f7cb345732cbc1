"""Perception: detection, segmentation and geometric descriptors, on OpenCV alone."""

from skillgraph.perception.camera_model import PinholeCamera
from skillgraph.perception.detection import (
    ColourDetector,
    ColourModel,
    Detection,
    attach_trim,
    iou,
    mask_iou,
)
from skillgraph.perception.geometry import SHAPES, Descriptors, ShapeVerdict, classify, describe
from skillgraph.perception.segmentation import GrabCutSegmenter

__all__ = [
    "SHAPES", "ColourDetector", "ColourModel", "Descriptors", "Detection", "GrabCutSegmenter",
    "PinholeCamera", "ShapeVerdict", "attach_trim", "classify", "describe", "iou", "mask_iou",
]
