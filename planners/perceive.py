"""What the rule-based planner sees: named objects by colour and contour, unknown ones as obstacles.

``look`` finds every vocabulary object in the frame (one colour model each, with trim such as a
can's silver lid merged in) and, besides them, every other coloured region on the table: things the
planner has no name for (a box, a mug, a block) are never targets, but they stand in the way of a
hand, so they count when the approaches are checked. ``approaches`` is that check.
"""

from __future__ import annotations

import cv2
import numpy as np
from pydantic import BaseModel, ConfigDict
from skillgraph_planners.vocabulary import Entry

from skillgraph.perception import ColourDetector, Detection, attach_trim, components, describe


class Seen(BaseModel):
    """One object found in the frame; ``entry`` is None for an object the vocabulary lacks."""

    model_config = ConfigDict(arbitrary_types_allowed=True)
    name: str
    entry: Entry | None
    box: tuple[int, int, int, int]
    score: float
    mask: np.ndarray
    foot_xy_m: tuple[float, float] | None = None  # where it stands on the table (see ``footprint``)
    height_m: float | None = None  # how tall it stands, measured with the footprint
    straightness: float | None = None  # its outline's longest straight edge (see ``describe``)
    depth_ratio: float | None = None  # its shadow's depth over its width (see ``describe``)
    foot_known: bool = False

    @property
    def recipient(self) -> bool:
        return self.entry is not None and self.entry.recipient


def footprint(s: Seen, obs) -> tuple[float, float] | None:
    """Where ``s`` stands on the table (m), measured on first use; None off the table."""
    if not s.foot_known:
        s.foot_xy_m, s.height_m, s.straightness, s.depth_ratio = (
            (None, None, None, None) if s.recipient else _foot(s.mask, obs)
        )
        s.foot_known = True
    return s.foot_xy_m


def passed_over(s: Seen, c: ApproachConfig) -> bool:
    """Is ``s`` low enough for the hand of a side grasp to pass over it (a tissue)?

    The height is read at the far edge of a square base (``describe``), which is the top only for
    a flat-topped slab: a dome, a ball or a crumpled can rises above that edge, and reads lower
    than it stands. So only a thing that reads low *and* has a straight-edged outline (a sheet, a
    slab) counts as low; a low reading with a rounded or ragged outline is not trusted.
    """
    return (
        s.height_m is not None
        and s.height_m < c.low_m
        and s.straightness is not None
        and s.straightness >= c.flat_straightness
    )


class LookConfig(BaseModel):
    unknown_min_saturation: int = 60  # coloured things; the table, floor and metal are grey
    unknown_min_value: int = 40
    unknown_margin_px: int = 4  # unknown regions start this far from every named colour
    split_hue_deg: float = 30.0  # a hue jump this large splits an unknown region in two
    merge_gap_px: int = 6  # pieces of one colour this close are one object
    # objects with trim (a can's lid): their own colour may show as little as this share of the
    # smallest area, as long as with the trim they reach it (a can behind a block shows its lid)
    trim_area_share: float = 0.05


def look(
    obs, vocabulary: list[Entry], detector: ColourDetector, config: LookConfig | None = None,
    learned=None,
) -> list[Seen]:
    """Every vocabulary object visible, then every unnamed coloured region (``object 1``, ...),
    each with its footprint on the table when the camera is calibrated.

    ``learned``: a learned instance segmenter (:class:`skillgraph.perception.yolo.YoloSegDetector`)
    that finds the named objects instead of the colour models (see ``_learned``).

    An object partly hidden behind another, or with a crumpled, speckled surface, shows as several
    pieces of its colour: pieces of one name closer than ``merge_gap_px`` are one object. An object
    with trim (a can's lid) may show little of its own colour: its pieces count from a quarter of
    the usual smallest area, as long as with the trim they reach it.
    """
    c = config or LookConfig()
    hsv = cv2.cvtColor(obs.rgb, cv2.COLOR_RGB2HSV)
    if learned is not None:
        out = _learned(obs.rgb, vocabulary, learned)
        return out + _unknown(hsv, [s.mask for s in out], detector, obs, c)
    frame = obs.rgb.shape[0] * obs.rgb.shape[1]
    min_area = detector.min_area_frac * frame
    raw = {e.colour.name: e.colour.mask(hsv) for e in vocabulary}
    found: list[tuple[Entry, Detection]] = []
    for e in vocabulary:
        frac = detector.min_area_frac * (c.trim_area_share if e.trim else 1.0)
        found += [
            (e, d) for d in detector.detect_mask(raw[e.colour.name], e.name, min_area_frac=frac)
        ]
    for trim in {e.trim.name: e.trim for e in vocabulary if e.trim}.values():
        idx = [
            i for i, (e, _) in enumerate(found) if e.trim is not None and e.trim.name == trim.name
        ]
        merged = attach_trim(obs.rgb, [found[i][1] for i in idx], trim, hsv=hsv)
        for i, d in zip(idx, merged, strict=True):
            found[i] = (found[i][0], d)
    found = [(e, d) for e, d in _merge_pieces(found, c.merge_gap_px) if d.mask.sum() >= min_area]
    out = [Seen(name=e.name, entry=e, box=d.box, score=d.score, mask=d.mask) for e, d in found]
    named = list(raw.values()) + [s.mask for s in out]
    out += _unknown(hsv, named, detector, obs, c)
    return out


def _learned(rgb: np.ndarray, vocabulary: list[Entry], model) -> list[Seen]:
    """The learned segmenter's instances: a class name the vocabulary knows (by name or alias,
    e.g. COCO's ``cup``) is that object; any other class is a thing with no name here, an
    obstacle like an unnamed coloured region, called by its class (``laptop``, ``laptop 2``)."""
    from skillgraph_planners.vocabulary import match

    out: list[Seen] = []
    for d in model.detect_all(rgb):
        label = d.label.replace("_", " ").lower()
        entry = next((e for e in vocabulary if e.name == label), None)
        if entry is None:
            entry = next(iter(match(label, vocabulary)), None) if label.strip() else None
        if entry is not None:
            name = entry.name
        else:
            taken = sum(s.entry is None and s.name.split(" ")[0] == label.split(" ")[0] for s in out)
            name = label if taken == 0 else f"{label} {taken + 1}"
        out.append(Seen(name=name, entry=entry, box=d.box, score=d.score, mask=d.mask))
    return out


def _merge_pieces(
    found: list[tuple[Entry, Detection]], gap_px: int
) -> list[tuple[Entry, Detection]]:
    """Pieces of one name within ``gap_px`` of each other, as one detection each."""
    out = []
    for name in dict.fromkeys(e.name for e, _ in found):
        group = [(e, d) for e, d in found if e.name == name]
        if len(group) == 1:
            out += group
            continue
        union = np.logical_or.reduce([d.mask for _, d in group]).astype(np.uint8)
        k = 2 * (gap_px // 2) + 1
        n, labels, _, _ = components(cv2.dilate(union, np.ones((k, k), np.uint8)))
        for lab in range(1, n):
            parts = [d for _, d in group if labels[d.mask].max() == lab]
            if not parts:
                continue
            mask = np.logical_or.reduce([d.mask for d in parts])
            x, y, w, h = cv2.boundingRect(mask.astype(np.uint8))
            box = (x, y, x + w, y + h)
            out.append((group[0][0], Detection(name, box, max(d.score for d in parts), mask)))
    return out


def _foot(mask: np.ndarray, obs):
    """(foot xy, height, straightness, depth ratio) of a mask; Nones off the table."""
    if obs.camera_model is None or obs.table_z is None:
        return None, None, None, None
    desc = describe(mask, obs.camera_model, obs.table_z)
    if not desc.on_table:
        return None, None, None, None
    return desc.foot_xy_m, desc.height_m, desc.straightness, desc.depth_ratio


def _unknown(
    hsv: np.ndarray, known: list[np.ndarray], detector: ColourDetector, obs, c: LookConfig
) -> list[Seen]:
    coloured = (hsv[..., 1] >= c.unknown_min_saturation) & (hsv[..., 2] >= c.unknown_min_value)
    if known:
        taken = np.zeros(hsv.shape[:2], np.uint8)
        for m in known:  # in place: reducing the list would stack copies of every mask first
            taken |= m.view(np.uint8) if m.dtype == bool else (m > 0).view(np.uint8)
        k = 2 * c.unknown_margin_px + 1
        taken = cv2.dilate(taken, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (k, k))) > 0
        coloured &= ~taken
    coloured &= ~hue_edges(hsv, c.split_hue_deg)  # two touching things of different colours
    kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (5, 5))
    clean = cv2.morphologyEx(coloured.astype(np.uint8), cv2.MORPH_OPEN, kernel)
    n, labels, stats, _ = components(clean)
    min_area = detector.min_area_frac * hsv.shape[0] * hsv.shape[1]
    out = []
    for i in range(1, n):
        x, y, w, h, area = stats[i]
        if area < min_area:
            continue
        mask = labels == i
        out.append(
            Seen(
                name=f"object {len(out) + 1}",
                entry=None,
                box=(int(x), int(y), int(x + w), int(y + h)),
                score=0.0,
                mask=mask,
            )
        )
    return out


def hue_edges(hsv: np.ndarray, min_deg: float) -> np.ndarray:
    """Pixels where the hue jumps by more than ``min_deg`` to the next pixel right or below: the
    seam between two touching things of different colours (a ball seen just behind a block). One
    object's shading changes its brightness, not its hue, so it has no such seam."""
    h = np.ascontiguousarray(hsv[..., 0])  # OpenCV hue: 0..179, two degrees a step
    step = min_deg / 2.0
    out = np.zeros(h.shape, bool)
    for a, b, sl in ((h[:, 1:], h[:, :-1], np.s_[:, 1:]), (h[1:, :], h[:-1, :], np.s_[1:, :])):
        d = cv2.absdiff(a, b)  # uint8, 0..179: the jump round the hue circle is min(d, 180 - d)
        out[sl] |= (d > step) & (d < 180 - step)
    return out


def base_hidden(mask: np.ndarray, zone: np.ndarray | None) -> float:
    """Share of the mask's columns whose lowest pixel lies in ``zone`` (next to something in front
    of it): on a table seen from above, the lowest pixels are the base, unless they are hidden."""
    if zone is None:
        return 0.0
    m = mask.astype(bool)
    cols = np.flatnonzero(m.any(axis=0))
    if len(cols) == 0:
        return 0.0
    rows = m.shape[0] - 1 - np.argmax(m[::-1, cols], axis=0)  # the lowest pixel of each column
    below = np.minimum(rows + 2, m.shape[0] - 1)  # just under it: the occluder's edge
    return float(np.mean(zone[below, cols] | zone[rows, cols]))


def _box_gap(a, b) -> float:
    dx = max(0, max(a[0], b[0]) - min(a[2], b[2]))
    dy = max(0, max(a[1], b[1]) - min(a[3], b[3]))
    return float(np.hypot(dx, dy))


def occluders(
    target: Seen, seen: list[Seen], gap_px: int = 6, min_share: float = 0.15
) -> list[str]:
    """Objects in front of ``target`` along a good part of its outline: they hide part of it.

    In front means nearer the camera: on a table seen from above, the lower an object's lowest
    pixel, the nearer it stands. ``min_share`` of the target's outline must lie within ``gap_px``
    of the other object (unnamed regions keep a margin from named colours, hence the gap).
    """
    x1, y1, x2, y2 = target.box
    ys, xs = slice(max(0, y1 - gap_px), y2 + gap_px), slice(max(0, x1 - gap_px), x2 + gap_px)
    m = target.mask[ys, xs].astype(np.uint8)
    edge = (m - cv2.erode(m, np.ones((3, 3), np.uint8))) > 0
    k = 2 * gap_px + 1
    out = []
    for s in seen:
        if s is target or s.name == target.name or s.box[3] < target.box[3]:
            continue
        near = cv2.dilate(s.mask[ys, xs].astype(np.uint8), np.ones((k, k), np.uint8)) > 0
        if (edge & near).sum() >= min_share * max(edge.sum(), 1):
            out.append(s.name)
    return out


class ApproachConfig(BaseModel):
    side_clearance_m: float = 0.10  # free radius around a target the wrapping fingers need
    corridor_half_width_m: float = 0.07  # the hand's path from the robot side
    corridor_length_m: float = 0.16
    top_clearance_m: float = 0.05  # free radius a top-down grasp needs
    # lower than this, a thing beside the target or in the corridor is passed over by a side grasp
    # (a tissue): the hand closes at the target's mid-height, well above it
    low_m: float = 0.035
    flat_straightness: float = 0.85  # ... if its outline is straight-edged (see ``passed_over``)
    near_px: int = 250  # objects further than this in the image are not measured


def approaches(
    target: Seen, foot: tuple[float, float] | None, seen: list[Seen], c: ApproachConfig, obs
) -> tuple[bool, bool, str]:
    """(side clear, top clear, why): is anything within reach of the fingers beside the target
    (standing at ``foot``), or in the corridor the hand comes along from the robot. A low, flat
    thing (``passed_over``) blocks neither side test: the hand is above it; it still blocks the top.
    """
    if foot is None:
        return True, True, "no footprint on the table: approaches assumed clear"
    p = np.array(foot)
    toward_robot = -p / max(np.linalg.norm(p), 1e-9)
    side_block, top_block = [], []
    for s in seen:
        if s is target or s.recipient or _box_gap(s.box, target.box) > c.near_px:
            continue
        other = footprint(s, obs)
        if other is None:
            continue
        q = np.array(other) - p
        dist = float(np.linalg.norm(q))
        along = float(q @ toward_robot)
        across = abs(float(q[0] * toward_robot[1] - q[1] * toward_robot[0]))
        in_corridor = 0 < along < c.corridor_length_m and across < c.corridor_half_width_m
        if (dist < c.side_clearance_m or in_corridor) and not passed_over(s, c):
            side_block.append(f"{s.name} {dist * 100:.0f} cm away")
        if dist < c.top_clearance_m:
            top_block.append(s.name)
    why = "side " + ("blocked by " + ", ".join(side_block) if side_block else "clear")
    why += "; top " + ("blocked by " + ", ".join(top_block) if top_block else "clear")
    return not side_block, not top_block, why
