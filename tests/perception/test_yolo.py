"""The optional YOLOv8-seg detector: its results become detections, it fails cleanly without
ultralytics or weights, and the planner plans from what a learned segmenter finds."""

import importlib.util
from types import SimpleNamespace

import numpy as np
import pytest

from skillgraph.errors import BackendError
from skillgraph.perception import Detection
from skillgraph.perception.yolo import YoloSegDetector, detections_from_result

HAS_ULTRALYTICS = importlib.util.find_spec("ultralytics") is not None


def _result(xyxy, conf, cls, polygons, names):
    """The parts of an Ultralytics ``Results`` the detector reads (arrays, as .cpu().numpy())."""
    boxes = SimpleNamespace(xyxy=np.array(xyxy, float), conf=np.array(conf, float),
                            cls=np.array(cls, float))
    return SimpleNamespace(boxes=_Boxes(boxes), masks=SimpleNamespace(xy=polygons), names=names)


class _Boxes:
    def __init__(self, b):
        self.xyxy, self.conf, self.cls = b.xyxy, b.conf, b.cls

    def __len__(self):
        return len(self.xyxy)


def test_results_become_frame_sized_detections_best_first():
    square = [[10, 10], [30, 10], [30, 30], [10, 30]]
    edge = [[90, 50], [120, 50], [120, 70], [90, 70]]  # runs off the 100 px wide frame
    res = _result([[10, 10, 30, 30], [90, 50, 120, 70], [5, 5, 5, 9]], [0.4, 0.9, 0.8], [0, 1, 0],
                  [square, edge, [[5, 5], [5, 9], [5, 7]]], {0: "fanta", 1: "cup"})
    out = detections_from_result(res, (80, 100))
    assert [d.label for d in out] == ["cup", "fanta"]  # best first; the zero-width box dropped
    cup, fanta = out
    assert cup.box == (90, 50, 100, 70)  # clipped to the frame
    assert fanta.mask.shape == (80, 100) and fanta.mask.dtype == bool
    assert fanta.mask[20, 20] and not fanta.mask[40, 40]
    assert abs(int(fanta.mask.sum()) - 21 * 21) <= 21  # the filled polygon, edges included


def test_no_instances_no_detections():
    res = SimpleNamespace(boxes=_Boxes(SimpleNamespace(xyxy=np.zeros((0, 4)), conf=np.zeros(0),
                                                       cls=np.zeros(0))), masks=None, names={})
    assert detections_from_result(res, (48, 64)) == []


@pytest.mark.skipif(HAS_ULTRALYTICS, reason="ultralytics is installed here")
def test_without_ultralytics_the_backend_says_what_to_install():
    with pytest.raises(BackendError, match=r"needs the ultralytics package \(pip install ultralytics\)"):
        YoloSegDetector("weights.pt")


@pytest.mark.skipif(not HAS_ULTRALYTICS, reason="ultralytics not installed (optional)")
def test_missing_weights_are_not_downloaded(tmp_path):
    with pytest.raises(BackendError, match="no such file"):
        YoloSegDetector(tmp_path / "nope.pt")


@pytest.mark.skipif(not HAS_ULTRALYTICS, reason="ultralytics not installed (optional)")
def test_an_untrained_model_runs_on_a_frame():
    """yolov8n-seg.yaml builds the architecture without weights (no download): the real
    predict path, whatever it finds."""
    det = YoloSegDetector("yolov8n-seg.yaml", confidence=0.0)
    out = det.detect_all(np.zeros((96, 128, 3), np.uint8))
    assert all(isinstance(d, Detection) and d.mask.shape == (96, 128) for d in out)
