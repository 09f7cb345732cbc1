"""Geometric descriptors of a segmented object, and the shape category they imply.

Image-space descriptors (area, aspect ratio, rotated rectangle, ellipse, solidity, extent,
circularity, convexity defects) come from the mask's outer contour. With a calibrated camera and the
table plane, metric ones follow: where the object stands, how wide and how tall it is. Shape rules
read mostly the metric ones, because a can far away and a can close by have different pixels but
the same height.
"""

from __future__ import annotations

from typing import NamedTuple

import cv2
import numpy as np

from skillgraph.perception.camera_model import PinholeCamera

SHAPES = ("cylindrical", "crushed", "thin_flat", "hand", "container", "unknown")


class Descriptors(NamedTuple):
    area_px: float
    box: tuple[int, int, int, int]  # x1, y1, x2, y2 (inclusive-exclusive)
    aspect: float  # box height / width
    rect_size_px: tuple[float, float]  # rotated rectangle (long, short side)
    rect_angle_deg: float
    ellipse_axes_px: tuple[float, float]  # (major, minor); (0, 0) when too few points
    solidity: float  # area / convex hull area
    extent: float  # area / box area
    circularity: float  # 4 pi area / perimeter^2
    defects: int  # convexity defects deeper than 8% of the box diagonal
    # metric, when a camera and the table height are known (NaN otherwise)
    foot_xy_m: tuple[float, float]
    width_m: float
    height_m: float  # apparent thickness above the table
    on_table: bool  # the lowest mask pixels meet the table inside its plane


def _largest(m: np.ndarray, contour: np.ndarray) -> np.ndarray:
    out = np.zeros_like(m)
    cv2.drawContours(out, [contour], -1, 1, thickness=-1)
    return (out > 0) & (m > 0)


def _nan3():
    return (float("nan"), float("nan"))


def describe(mask: np.ndarray, camera: PinholeCamera | None = None,
             table_z: float | None = None) -> Descriptors:
    """Descriptors of the largest connected region of a boolean mask."""
    m = mask.astype(np.uint8)
    contours, _ = cv2.findContours(m, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    if not contours:
        raise ValueError("empty mask")
    c = max(contours, key=cv2.contourArea)
    area = float(max(cv2.contourArea(c), m.sum() if len(contours) == 1 else cv2.contourArea(c)))
    x, y, w, h = cv2.boundingRect(c)
    (_, _), (rw, rh), ang = cv2.minAreaRect(c)
    hull = cv2.convexHull(c)
    hull_area = max(cv2.contourArea(hull), 1.0)
    perim = max(cv2.arcLength(c, True), 1.0)
    ell = (0.0, 0.0)
    if len(c) >= 5:
        (_, _), axes, _ = cv2.fitEllipse(c)
        ell = (max(axes), min(axes))
    n_def = 0
    hull_idx = cv2.convexHull(c, returnPoints=False)
    if hull_idx is not None and len(hull_idx) > 3:
        try:
            d = cv2.convexityDefects(c, hull_idx)
        except cv2.error:
            d = None
        if d is not None:
            n_def = int((d.reshape(-1, 4)[:, 3] / 256.0 > 0.08 * np.hypot(w, h)).sum())
    foot, width_m, height_m, on_table = _nan3(), float("nan"), float("nan"), False
    if camera is not None and table_z is not None:
        foot, width_m, height_m, on_table = _metric(_largest(m, c), camera, table_z)
    return Descriptors(
        area_px=area, box=(x, y, x + w, y + h), aspect=h / max(w, 1),
        rect_size_px=(max(rw, rh), min(rw, rh)), rect_angle_deg=float(ang),
        ellipse_axes_px=ell, solidity=area / hull_area, extent=area / max(w * h, 1),
        circularity=4 * np.pi * area / perim**2, defects=n_def,
        foot_xy_m=foot, width_m=width_m, height_m=height_m, on_table=on_table,
    )


def _metric(mask: np.ndarray, cam: PinholeCamera, table_z: float):
    """Footprint, width and height above the table from the mask's "shadow" on the table plane.

    Every mask pixel is cast onto the table plane along its ray. A flat object's shadow is its
    footprint; a tall one's is stretched away from the camera by its height. Across the viewing
    direction the near half of the shadow is as wide as the base (W); assuming the base is about
    as deep as it is wide (round cans, square tissues, roughly square crushed cans), the far top
    edge stands W beyond the nearest point, and where its ray meets the table (the shadow's far
    end) gives the height by similar triangles.
    """
    v, u = np.nonzero(mask)
    if len(u) < 4:
        return _nan3(), float("nan"), float("nan"), False
    d = np.stack([(u + 0.5 - cam.cx) / cam.fx, (v + 0.5 - cam.cy) / cam.fy, np.ones(len(u))])
    d = cam.world_from_camera[:3, :3] @ d
    o = cam.origin
    ahead = d[2] < -1e-6
    if ahead.sum() < 4 or o[2] <= table_z:
        return _nan3(), float("nan"), float("nan"), False
    t = (table_z - o[2]) / d[2, ahead]
    pts = o[:2, None] + t * d[:2, ahead]
    view = np.median(pts, axis=1) - o[:2]
    view /= max(np.linalg.norm(view), 1e-9)
    across = np.array([-view[1], view[0]])
    lat, dep = across @ pts, view @ (pts - o[:2, None])
    # percentiles, not extremes: a few stray pixels must not move the footprint
    near, far_hit = np.percentile(dep, 0.5), np.percentile(dep, 99.5)
    # Fixed point: the nearest band of the shadow that is as deep as it is wide is the base. It
    # grows monotonically from a thin sliver, so the first fixed point is the base, not the
    # (wider, further) shadow of the top.
    depth = 0.005
    for _ in range(60):
        band = lat[dep <= near + depth]
        lo, hi = (np.percentile(band, 1), np.percentile(band, 99)) if len(band) > 3 else (0.0, 0.0)
        width = float(hi - lo)
        if width <= depth + 1e-4:
            break
        depth = width
    far_top = near + width
    height = (o[2] - table_z) * (1.0 - far_top / far_hit) if far_hit > far_top else 0.0
    mid = across * (lo + hi) / 2  # lateral centre of the base
    centre = o[:2] + view * (near + width / 2) + (mid - across * (across @ o[:2]))
    return (float(centre[0]), float(centre[1])), width, float(height), True


class ShapeVerdict(NamedTuple):
    shape: str
    reasons: list[str]
    confidence: float


def classify(d: Descriptors, skin_like: bool = False, hollow: bool = False) -> ShapeVerdict:
    """Shape category from descriptors, with the rules that fired, in words.

    Args:
        skin_like: the region's colour is skin (a hand is recognised by colour and fingers).
        hollow: the region's top shows an opening (a darker interior), as a cup does.
    """
    r: list[str] = []
    if skin_like and (d.defects >= 2 or not d.on_table or d.solidity < 0.85):
        r.append(f"skin-coloured with {d.defects} finger gaps, solidity {d.solidity:.2f}")
        return ShapeVerdict("hand", r, 0.9)
    if not np.isfinite(d.height_m):
        r.append("no metric geometry (no camera model); judging from the image only")
        if d.aspect > 1.2 and d.solidity > 0.85:
            return ShapeVerdict("cylindrical", r + [f"tall silhouette, aspect {d.aspect:.2f}"], 0.5)
        return ShapeVerdict("unknown", r, 0.2)
    h, w = d.height_m * 100, d.width_m * 100
    r.append(f"stands {h:.1f} cm tall and {w:.1f} cm wide on the table, solidity {d.solidity:.2f}")
    regular = d.solidity >= 0.96
    if h < 1.5 and regular:
        r.append("thinner than 1.5 cm with a clean outline: a thin, flat object")
        return ShapeVerdict("thin_flat", r, 0.9 if h < 1.0 else 0.7)
    if hollow and h < 14:
        r.append("an opening at the top: an open container")
        return ShapeVerdict("container", r, 0.8)
    if h >= 7 and h > 1.2 * w and regular:
        r.append("taller than wide with a clean convex outline: an upright cylinder")
        return ShapeVerdict("cylindrical", r, 0.9)
    if not regular or h < 6:
        r.append("dented, irregular outline" if not regular else "low and lying")
        r.append("crushed or deformed")
        return ShapeVerdict("crushed", r, 0.85 if not regular else 0.6)
    r.append("matches no rule")
    return ShapeVerdict("unknown", r, 0.3)
