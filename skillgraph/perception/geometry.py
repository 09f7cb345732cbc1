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
    corners: int  # vertices of the convex hull simplified to 3% of its perimeter (a square: 4)
    straightness: float  # longest edge of that simplified hull / sqrt(area): square ~1, disc ~0.45
    # metric, when a camera and the table height are known (NaN otherwise)
    foot_xy_m: tuple[float, float]
    width_m: float
    height_m: float  # apparent thickness above the table
    on_table: bool  # the lowest mask pixels meet the table inside its plane
    # how deep the mask's shadow on the table runs, over the base's width: about 1 or more for
    # a thing seen whole (a square slab ~1, a tall one more); well under 1 when only a strip of
    # it shows (the front of a mug whose top is dark), whose height reading is then no reading
    depth_ratio: float = float("nan")


def _largest(m: np.ndarray, contour: np.ndarray) -> np.ndarray:
    out = np.zeros_like(m)
    cv2.drawContours(out, [contour], -1, 1, thickness=-1)
    return (out > 0) & (m > 0)


def _nan3():
    return (float("nan"), float("nan"))


def describe(mask: np.ndarray, camera: PinholeCamera | None = None,
             table_z: float | None = None, ignore: np.ndarray | None = None) -> Descriptors:
    """Descriptors of the largest connected region of a boolean mask.

    Args:
        ignore: pixels (bool HxW) where the outline is not the object's own (another object in
            front of it): hull edges touching them do not count for ``straightness``.
    """
    full = mask.astype(np.uint8)
    x0, y0, w0, h0 = cv2.boundingRect(full)  # work on the mask's box: a frame is mostly empty
    if w0 == 0 or h0 == 0:
        raise ValueError("empty mask")
    m = full[y0:y0 + h0, x0:x0 + w0]
    contours, _ = cv2.findContours(m, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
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
    poly = cv2.approxPolyDP(hull, 0.03 * cv2.arcLength(hull, True), True).reshape(-1, 2)
    corners = len(poly)
    straightness = _straightness(poly, area, None if ignore is None else ignore[y0:y0 + h0, x0:x0 + w0])
    n_def = 0
    hull_idx = cv2.convexHull(c, returnPoints=False)
    if hull_idx is not None and len(hull_idx) > 3:
        try:
            d = cv2.convexityDefects(c, hull_idx)
        except cv2.error:
            d = None
        if d is not None:
            n_def = int((d.reshape(-1, 4)[:, 3] / 256.0 > 0.08 * np.hypot(w, h)).sum())
    circ = 4 * np.pi * area / perim**2
    nan = float("nan")
    foot, width_m, height_m, on_table, ratio = _nan3(), nan, nan, False, nan
    if camera is not None and table_z is not None:
        round_outline = circ >= _ROUND_CIRCULARITY and ell[1] >= _ROUND_ELLIPSE * ell[0] > 0
        foot, width_m, height_m, on_table, ratio = _metric(
            _largest(m, c), camera, table_z, (x0, y0), round_outline
        )
    return Descriptors(
        area_px=area, box=(x0 + x, y0 + y, x0 + x + w, y0 + y + h), aspect=h / max(w, 1),
        rect_size_px=(max(rw, rh), min(rw, rh)), rect_angle_deg=float(ang),
        ellipse_axes_px=ell, solidity=area / hull_area, extent=area / max(w * h, 1),
        circularity=circ, defects=n_def, corners=corners,
        straightness=straightness,
        foot_xy_m=foot, width_m=width_m, height_m=height_m, on_table=on_table, depth_ratio=ratio,
    )


class TopFace(NamedTuple):
    centre_xy_m: tuple[float, float]
    side_yaw_rad: float  # the direction of one of its sides (the others: +90 deg steps)
    size_m: tuple[float, float]  # (long, short) sides


def top_face(mask: np.ndarray, camera: PinholeCamera, plane_z: float) -> TopFace | None:
    """Return the smallest rectangle round a mask's pixels cast onto a horizontal plane.

    The plane is at ``plane_z`` (m, world): this is the pose of a flat object's top face where
    the mask is that face and ``plane_z`` its height (a plane at the wrong height gives the
    same shape, scaled about the camera's foot). None when fewer than 5 pixels' rays meet the
    plane ahead of the camera.
    """
    v, u = np.nonzero(mask)
    pts = _on_plane(camera, u, v, plane_z)
    if pts.shape[1] < 5:
        return None
    # in mm: minAreaRect works in float32 pixels-like units
    (cx, cy), (w, h), ang = cv2.minAreaRect((pts.T * 1000.0).astype(np.float32))
    return TopFace((cx / 1000.0, cy / 1000.0), float(np.radians(ang)),
                   (max(w, h) / 1000.0, min(w, h) / 1000.0))


def _on_plane(cam: PinholeCamera, u: np.ndarray, v: np.ndarray, z: float) -> np.ndarray:
    """Where the rays through pixels ``(u, v)`` meet the horizontal plane at ``z``: a 2xN array
    of xy (m), for the rays that meet it ahead of the camera only."""
    d = np.stack([(u + 0.5 - cam.cx) / cam.fx, (v + 0.5 - cam.cy) / cam.fy, np.ones(len(u))])
    d = cam.world_from_camera[:3, :3] @ d
    o = cam.origin
    ahead = d[2] * np.sign(z - o[2]) > 1e-6
    t = (z - o[2]) / d[2, ahead]
    return o[:2, None] + t * d[:2, ahead]


def _straightness(poly: np.ndarray, area: float, ignore: np.ndarray | None) -> float:
    """Longest edge of the simplified hull (px) over sqrt(area), skipping edges whose ends or middle
    lie in ``ignore`` (cut by something in front)."""
    best = 0.0
    for i in range(len(poly)):
        a, b = poly[i], poly[(i + 1) % len(poly)]
        if ignore is not None:
            mid = (a + b) // 2
            if any(ignore[min(p[1], ignore.shape[0] - 1), min(p[0], ignore.shape[1] - 1)] for p in (a, b, mid)):
                continue
        best = max(best, float(np.hypot(*(a - b))))
    return best / max(np.sqrt(area), 1.0)


def opening(rgb: np.ndarray, mask: np.ndarray, min_share: float = 0.15,
            min_contrast: float = 25.0) -> tuple[bool, str]:
    """Does the region show an opening at its top, as an open cup seen from above does?

    An opening is a bright closed rim (the lip, lit from above) around a darker interior (the
    inside wall in its own shade). The region's pixels are split in two by brightness (Otsu); the
    bright ones are the rim candidates, and what they enclose, filled from the outside, is the
    interior. A solid object's highlights are
    strips or spots that enclose nothing; a bottle's small mouth encloses a few pixels only.

    Returns:
        (hollow, why): the verdict and the numbers behind it, in words.

    """
    x0, y0, w0, h0 = cv2.boundingRect(mask.astype(np.uint8))
    if w0 < 6 or h0 < 6:
        return False, "too small to see an opening"
    m = mask[y0:y0 + h0, x0:x0 + w0]
    v = cv2.cvtColor(np.ascontiguousarray(rgb[y0:y0 + h0, x0:x0 + w0]), cv2.COLOR_RGB2HSV)[..., 2]
    vals = v[m].reshape(-1, 1)
    level, _ = cv2.threshold(vals, 0, 255, cv2.THRESH_BINARY + cv2.THRESH_OTSU)
    rim = (v > level) & m
    rim = cv2.morphologyEx(rim.astype(np.uint8), cv2.MORPH_CLOSE, np.ones((3, 3), np.uint8))
    padded = np.pad(rim, 1)
    flood = padded.copy()
    cv2.floodFill(flood, None, (0, 0), 2)
    inside = (flood[1:-1, 1:-1] == 0) & m
    share = inside.sum() / max(m.sum(), 1)
    if share < min_share:
        return False, f"no closed rim around a darker inside ({share:.0%} of the region enclosed)"
    contrast = float(v[rim > 0].mean() - v[inside].mean())
    if contrast < min_contrast:
        return False, f"enclosed region not darker than its rim (contrast {contrast:.0f})"
    return True, f"a bright rim encloses {share:.0%} of it, {contrast:.0f} levels darker: an opening"


def _metric(mask: np.ndarray, cam: PinholeCamera, table_z: float, offset: tuple[int, int] = (0, 0),
            round_outline: bool = False):
    """Footprint, width and height above the table from the mask's "shadow" on the table plane.

    Every mask pixel is cast onto the table plane along its ray. A flat object's shadow is its
    footprint; a tall one's is stretched away from the camera by its height. Across the viewing
    direction the near half of the shadow is as wide as the base (W); assuming the base is about
    as deep as it is wide (round cans, square tissues, roughly square crushed cans), the far top
    edge stands W/2 beyond the base's centre, and where its ray meets the table (the shadow's far
    end) gives the height by similar triangles. Only the silhouette is read, so the height is that
    of whatever casts the shadow's far end: a crushed can's top crease (about 3 cm up, bulging
    past its 4 cm lid) reads 1-3 cm under its top.
    """
    v, u = np.nonzero(mask)
    u, v = u + offset[0], v + offset[1]
    if len(u) < 4:
        return _nan3(), float("nan"), float("nan"), False, float("nan")
    o = cam.origin
    if o[2] <= table_z:
        return _nan3(), float("nan"), float("nan"), False, float("nan")
    pts = _on_plane(cam, u, v, table_z)
    if pts.shape[1] < 4:
        return _nan3(), float("nan"), float("nan"), False, float("nan")
    view = np.median(pts, axis=1) - o[:2]
    view /= max(np.linalg.norm(view), 1e-9)
    across = np.array([-view[1], view[0]])
    lat, dep = across @ pts, view @ (pts - o[:2, None])
    # percentiles, not extremes: a few stray pixels must not move the footprint
    order = np.argsort(dep)
    dep_s, lat_s = dep[order], lat[order]
    near, far_hit = _pct(dep_s, 0.5), _pct(dep_s, _FAR_PCT)
    # Fixed point: the nearest band of the shadow that is as deep as it is wide is the base. It
    # grows monotonically from a thin sliver, so the first fixed point is the base, not the
    # (wider, further) shadow of the top.
    depth = 0.005
    for _ in range(60):
        band = lat_s[:np.searchsorted(dep_s, near + depth, side="right")]
        if len(band) > 3:
            lo, hi = _pcts_unsorted(band, 1, 99)
        else:
            lo, hi = 0.0, 0.0
        width = float(hi - lo)
        if width <= depth + 1e-4:
            break
        depth = width
    far_top = near + width
    ratio = (far_hit - near) / max(width, 1e-6)
    cz = o[2] - table_z
    if far_top >= far_hit - _SHALLOW_MARGIN_M * width and width >= _WIDE_M:
        # The square base would reach (nearly) the far end of the shadow, leaving no room for any
        # height: the base is shallower than it is wide (a wall, seen along or across its thin
        # side). Read the height from the silhouette's sides instead (``_wall_base``).
        shallow = _wall_base(pts, o[:2])
        if shallow is not None:
            k, base_xy, width = shallow
            height = float(cz * (1.0 - 1.0 / k))
            return (float(base_xy[0]), float(base_xy[1])), width, height, True, ratio
    # the base lies within a few widths of the nearest point: look only there (see below)
    bound = near + 3 * width + 0.01
    nearby = order[:np.searchsorted(dep_s, bound, side="right")]
    centre = _base_centre(pts, o[:2], view, nearby, bound)
    # The far top edge: half the base's width beyond the base's centre, not a whole width beyond
    # the shadow's nearest point. The two agree for a prism standing on its base, but the nearest
    # point is where the lowest *outermost* part casts its shadow: a can's chamfered bottom, a
    # crushed can's lowest fold bulging 1 cm above the table, a round base's front sliver all put
    # it a few mm behind the base's front, and seen from above every mm the far top edge moves
    # out takes about cz / far_hit (1-2) mm off the height (see ``_FAR_PCT``).
    far_top = float(view @ (centre - o[:2])) + width / 2
    height = cz * (1.0 - far_top / far_hit) if far_hit > far_top else 0.0
    if round_outline and height < _BALL_MAX_READ_M:
        centre = _sphere_centre(pts, o[:2], view, cz)
    return (float(centre[0]), float(centre[1])), width, float(height), True, float(ratio)


# The shadow's far end: this percentile of its points along the view. The far end of a round top
# or a corner is a sliver of a few pixels; the 99.5th percentile cut 1-2 pixel rows off it (2-4 mm
# on the table), which near the robot, seen steeply from above, read 4-8 mm too low. The mask is
# its largest region (``describe``), so stray pixels apart from it are gone already.
_FAR_PCT = 99.9


# A ball: its outline in the image is a circle (a can's, a cup's are not, seen from above at an
# angle), and its shadow, a short ellipse, reads low (the square-base height is far below its top)
_ROUND_CIRCULARITY = 0.895
_ROUND_ELLIPSE = 0.93  # minor over major axis of the outline's ellipse
_BALL_MAX_READ_M = 0.03


def _sphere_centre(pts: np.ndarray, c: np.ndarray, view: np.ndarray, cz: float) -> np.ndarray:
    """Where a ball touching the table stands, from its shadow ``pts`` (2 x N) cast from the
    camera's foot ``c`` at height ``cz`` above the table.

    A ball of radius r touches the table under its centre; its shadow does not start r in front of
    that point, as a can's base does, but only r tan(a/2) (a: the ray's angle below the horizon),
    and ends r cot(b/2) behind it (b: the far ray's angle). The far end is read (the near one is
    the first to be hidden, by whatever stands in front), and r from the shadow's bearing width:
    the ball's sides, r either side of its centre, bound it.
    """
    rel = pts - c[:, None]
    rho = np.sort(np.hypot(rel[0], rel[1]))
    ang = np.sort(np.arctan2(view[0] * rel[1] - view[1] * rel[0], view @ rel))
    far = _pct(rho, 99.5)
    lo, hi = _pct(ang, 1), _pct(ang, 99)
    cot_half = 1.0 / np.tan(np.arctan2(cz, far) / 2)
    rc = far
    for _ in range(20):
        rc = far - (hi - lo) * rc / 2 * cot_half
    a = (lo + hi) / 2
    d = _turned(view, a)
    return c + d * rc


def _turned(v: np.ndarray, a: float) -> np.ndarray:
    """Unit vector ``v`` turned by ``a`` radians (counter-clockwise)."""
    return np.array([v[0] * np.cos(a) - v[1] * np.sin(a), v[1] * np.cos(a) + v[0] * np.sin(a)])


_NEAR_PCT = 0.02  # the base's nearest point: this percentile of the shadow's ray distances


def _base_centre(pts: np.ndarray, c: np.ndarray, view: np.ndarray, within: np.ndarray | None = None,
                 bound: float = np.inf) -> np.ndarray:
    """Centre (xy) of the base of the shadow ``pts`` (2 x N) cast from the camera's foot ``c``.

    Rays fan out from ``c``: a vertical side casts its shadow along one bearing, so measured in a
    fixed across-direction the shadow of a round can's sides widens with distance and the base
    reads too wide, hence its centre too far. Here the base is measured in bearings (scaled by
    the distance to the base's middle) and ray distances: the nearest band as deep as it is wide,
    its centre half its width beyond its nearest point. The nearest point is a low percentile:
    a round base's front is a sliver, so a coarse percentile lands behind it (a square's does not).
    """
    n = pts.shape[1]
    rel = pts - c[:, None]
    if within is not None and len(within) < n:
        # only the points nearer than ``within`` along the view can lie within that ray distance
        # (a ray distance is never shorter): the band below needs no others, as long as it stays
        # inside; percentiles keep their rank among all ``n``
        sub = rel[:, within]
    else:
        sub, within = rel, None
    rho = np.hypot(sub[0], sub[1])
    ang = np.arctan2(view[0] * sub[1] - view[1] * sub[0], view @ sub)  # bearing from the view
    order = np.argsort(rho)
    rho_s, ang_s = rho[order], ang[order]
    pos = (n - 1) * _NEAR_PCT / 100.0
    if within is not None and (int(pos) + 1 >= len(rho_s) or rho_s[int(pos) + 1] > bound):
        return _base_centre(pts, c, view)
    near = _pct_at(rho_s, pos)
    depth, lo, hi = 0.005, 0.0, 0.0
    for _ in range(60):
        if within is not None and near + depth > bound:
            return _base_centre(pts, c, view)
        band = ang_s[:np.searchsorted(rho_s, near + depth, side="right")]
        if len(band) > 3:
            lo, hi = _pcts_unsorted(band, 1, 99)
        width = float(hi - lo) * (near + depth / 2)
        if width <= depth + 1e-4:
            break
        depth = width
    a = (lo + hi) / 2
    d = _turned(view, a)
    return c + d * (near + width / 2)


# a square base whose far edge comes within this share of its width of the shadow's far end leaves
# too little room for the height: the base is taken to be shallower than wide (see ``_metric``)
_SHALLOW_MARGIN_M = 0.05
# narrower than this, a flat thing (a tissue) casts a shadow as deep as wide too; the sides' rays
# cannot tell its few millimetres from noise, so the square-base reading stands
_WIDE_M = 0.10
_SIDE_BAND_M = 0.003  # the shadow's side: points within this (m) of its outermost ray
_CELL_M = 0.004  # raster of the shadow on the table, to find the base inside it


def _wall_base(pts: np.ndarray, c: np.ndarray):
    """(k, base centre xy, base width) of an object with vertical sides from its shadow ``pts``
    (2 x N, table plane) cast from the camera's foot point ``c``; None when it cannot be read.

    Every point of the object at height z casts onto the table scaled about ``c`` by
    k(z) = cz / (cz - z). The outermost rays of the shadow (its two sides, seen from ``c``) graze
    the object's silhouette edges, which are vertical: along such a ray the shadow runs from the
    edge's foot (distance r) to its top (k r), so k is the ratio of the two. With k known, the base
    is the part of the shadow whose points, scaled by k, still fall in the shadow (the top is the
    base scaled by k): its centre is the footprint.
    """
    rel = pts - c[:, None]
    rho = np.hypot(rel[0], rel[1])
    if len(rho) < 20 or rho.min() < 1e-3:
        return None
    ang = np.arctan2(rel[1], rel[0])
    ang = ang - np.median(ang)
    ang = (ang + np.pi) % (2 * np.pi) - np.pi
    ks = []
    for side in (ang.argmin(), ang.argmax()):
        tol = _SIDE_BAND_M / max(rho[side], 1e-3)
        sel = np.abs(ang - ang[side]) <= tol
        if sel.sum() < 3:
            continue
        r = np.sort(rho[sel])
        ks.append(_pct(r, 97) / max(_pct(r, 3), 1e-3))
    if not ks:
        return None
    # a side whose ray runs along a face (not a vertical edge) reads the face's depth as height
    # too: the smaller ratio is the edge's
    k = float(np.clip(min(ks), 1.0, 5.0))
    lo = pts.min(axis=1) - 2 * _CELL_M
    shape = np.ceil((pts.max(axis=1) + 2 * _CELL_M - lo) / _CELL_M).astype(int) + 1
    if shape.prod() > 250_000:
        return None
    grid = np.zeros((shape[1], shape[0]), np.uint8)
    ij = ((pts - lo[:, None]) / _CELL_M).astype(int)
    grid[ij[1], ij[0]] = 1
    grid = cv2.morphologyEx(grid, cv2.MORPH_CLOSE, np.ones((3, 3), np.uint8))
    top = ((c[:, None] + k * rel - lo[:, None]) / _CELL_M).astype(int)
    inside = (top[0] >= 0) & (top[0] < shape[0]) & (top[1] >= 0) & (top[1] < shape[1])
    base = np.zeros(len(rho), bool)
    base[inside] = grid[top[1, inside], top[0, inside]] > 0
    if base.sum() < 10:
        return None
    b = pts[:, base]
    centre = b.mean(axis=1)
    view = centre - c
    view /= max(np.linalg.norm(view), 1e-9)
    lat = np.sort(np.array([-view[1], view[0]]) @ b)
    return k, centre, float(_pct(lat, 99) - _pct(lat, 1))


def _pct(sorted_values: np.ndarray, q: float) -> float:
    """Percentile ``q`` of already sorted values (linear interpolation, as numpy's default)."""
    return _pct_at(sorted_values, (len(sorted_values) - 1) * q / 100.0)


def _pcts_unsorted(values: np.ndarray, *qs: float) -> tuple[float, ...]:
    """Percentiles ``qs`` of unsorted values, exactly as :func:`_pct` of the sorted ones: only
    the ranks they interpolate between are put in place (a partial sort, linear time; the
    base-finding loops read two percentiles of a growing band up to 60 times)."""
    n = len(values)
    pos = [(n - 1) * q / 100.0 for q in qs]
    ranks = sorted({r for p in pos for r in (int(p), min(int(p) + 1, n - 1))})
    part = np.partition(values, ranks)
    out = []
    for p in pos:
        i, j = int(p), min(int(p) + 1, n - 1)
        out.append(float(part[i] + (part[j] - part[i]) * (p - i)))
    return tuple(out)


def _pct_at(sorted_values: np.ndarray, pos: float) -> float:
    """The value at fractional rank ``pos`` of already sorted values (linear interpolation)."""
    i = int(pos)
    j = min(i + 1, len(sorted_values) - 1)
    return float(sorted_values[i] + (sorted_values[j] - sorted_values[i]) * (pos - i))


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
    if h < 3.0 and d.straightness >= 0.85:
        r.append(f"low ({h:.1f} cm) with straight edges (longest edge {d.straightness:.2f} x the "
                 "square root of its area): a thin, flat object")
        # sure when well inside both limits: a folded tissue (18 mm) reads up to ~2.5 cm, and a
        # crushed can's rounded outline stays below 0.85 while a flat sheet's edges read >= 0.95
        sure = h < 2.5 and d.straightness >= 0.92
        return ShapeVerdict("thin_flat", r, 0.9 if sure else 0.7)
    if hollow and h < 14:
        r.append("an opening at the top: an open container")
        return ShapeVerdict("container", r, 0.8)
    if h >= 7 and (h > 1.2 * w and regular or h > w and d.solidity >= 0.9):
        r.append("taller than wide with a clean convex outline: an upright cylinder")
        return ShapeVerdict("cylindrical", r, 0.9)
    if not regular or h < 6:
        r.append("dented, irregular outline" if not regular else
                 f"low ({h:.1f} cm) with a rounded outline (longest edge {d.straightness:.2f} x the "
                 "square root of its area)")
        r.append("crushed or deformed")
        return ShapeVerdict("crushed", r, 0.85)
    r.append("matches no rule")
    return ShapeVerdict("unknown", r, 0.3)
