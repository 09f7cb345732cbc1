"""The mesh of a drink can crushed axially (stomped flat from the top): an upright, crumpled puck.

The can stands on its bottom as authored (axis along +z): a flat silver standing ring and domed
bottom, a red wall folded into a stack of irregular accordion creases that bulge out past the rims
(lobed, dented and wavy, so neither the outline from above nor the silhouette from the side is a
clean circle or rectangle; the paint is scratched to bare metal on a few sharp ridges), and a
silver rim and recessed, pushed-in lid on top, slightly tilted, with the dark opened drinking hole.
The standing ring is planar, so the convex hull (the collision shape) rests flat and does not roll.

The shape is fixed by ``seed``; by construction its height is exactly ``height_m`` and its larger
extent in plan exactly ``width_m``.
"""

from __future__ import annotations

import numpy as np

from skillgraph.sim._mesh import Mesh, flat_mesh, merge

N_AROUND = 48  # vertices around each ring
_TWO_PI = 2 * np.pi


def crushed_can_mesh(
    radius_m: float,
    height_m: float,
    width_m: float,
    seed: int,
    body_colour: int,
    metal_colour: int,
    mouth_colour: int,
    n_colours: int,
) -> tuple[Mesh, np.ndarray]:
    """Build the axially crushed can.

    Args:
        radius_m: radius of the can before crushing (m); sets the rims, the lid and the folds.
        height_m: height of the crushed can standing upright (m).
        width_m: larger extent of the crushed can in plan, x or y (m).
        seed: the folds, lobes, dents, tilt and scratches.
        body_colour: palette index of the painted wall.
        metal_colour: palette index of the bare rims, lid, bottom and scratched creases.
        mouth_colour: palette index of the opened drinking hole in the lid.
        n_colours: palette size.

    Returns:
        ``(mesh, points)``: the flat-shaded visual mesh centred on its bounding box, and the
        (N, 3) surface points (m) whose convex hull is the collision shape.

    """
    rng = np.random.default_rng(seed)
    th = np.linspace(0.0, _TWO_PI, N_AROUND, endpoint=False)
    alternate = np.where(np.arange(N_AROUND) % 2 == 0, 1.0, -1.0)  # zig-zag along a crease
    r0 = radius_m
    rows_r: list[np.ndarray] = []
    rows_z: list[np.ndarray] = []
    bands: list[int] = []  # bands[i]: colour between row i and row i + 1

    def ring(r: float | np.ndarray, z: float | np.ndarray, band: int | None) -> None:
        rows_r.append(np.broadcast_to(r, th.shape).astype(float))
        rows_z.append(np.broadcast_to(z, th.shape).astype(float))
        if band is not None:
            bands.append(band)

    # The bottom: a planar standing ring and the chime above it, bare metal.
    ring(0.78 * r0, 0.0, metal_colour)
    ring(0.93 * r0 * (1 + _wobble(rng, th, 0.01)), 0.0035, metal_colour)

    # The wall: creases alternately bulging out (ridges) and folded in (valleys), unevenly spaced,
    # each lobed, bulging more on one side than the other, wavy in height and jagged; a soft,
    # crumpled fold between every two creases. The stack leans: the top is lower on one side.
    n_ridges = int(rng.integers(3, 5))
    n_seg = 2 * n_ridges
    z0, z1 = 0.006, 0.034
    gaps = rng.uniform(0.7, 1.3, n_seg)
    zc = z0 + (z1 - z0) * np.concatenate([[0.0], np.cumsum(gaps)]) / gaps.sum()
    lobes = [(m, rng.uniform(0, _TWO_PI)) for m in (2, 3, 5)]
    tilt = rng.uniform(0.0015, 0.0028) * (1 + np.cos(th - rng.uniform(0, _TWO_PI)))
    wave = _wobble(rng, th, 0.0008, 1, 3)
    creases_r, creases_z = [], []
    for c in range(n_seg + 1):
        if c in (0, n_seg):  # where the wall meets the bottom chime and the neck
            rc = r0 * (0.99 + _wobble(rng, th, 0.015))
            dz = _wobble(rng, th, 0.0004)
        else:
            ridge = c % 2 == 1
            side = 1 + rng.uniform(0.3, 0.6) * np.cos(th - rng.uniform(0, _TWO_PI))
            side = side + rng.uniform(0.1, 0.3) * np.cos(2 * th + rng.uniform(0, _TWO_PI))
            shape = sum(
                a * np.cos(m * th + p + rng.normal(0, 0.5))
                for (m, p), a in zip(lobes, (0.015, 0.030, 0.015), strict=True)
            )
            jag = alternate * rng.uniform(0.0, 0.03 if ridge else 0.015, N_AROUND)
            if ridge:
                rc = r0 * (1 + rng.uniform(0.11, 0.16) * side + shape + jag)
            else:
                rc = r0 * (1 - rng.uniform(0.03, 0.07) * side + 0.5 * shape + jag)
            dz = wave + _wobble(rng, th, 0.0005, 1, 3)
            dz = dz + alternate * rng.uniform(0.0, 0.0006 if ridge else 0.0003, N_AROUND)
        creases_r.append(rc)
        creases_z.append(zc[c] + dz - tilt * c / n_seg)
    ridge_rows = []
    for c in range(n_seg + 1):
        if c % 2 == 1:
            ridge_rows.append(len(rows_r))
        ring(creases_r[c], creases_z[c], body_colour)
        if c < n_seg:  # a soft, crumpled fold halfway to the next crease
            crumple = _wobble(rng, th, 0.02, 4, 10) - alternate * rng.uniform(0, 0.012, N_AROUND)
            mid_r = (creases_r[c] + creases_r[c + 1]) / 2 * (1 + crumple)
            ring(mid_r, (creases_z[c] + creases_z[c + 1]) / 2, body_colour)
    n_wall = 2 * n_seg + 1

    # The top: the painted neck, then the bare rim (its top edge, then its inner edge).
    top = 0.040 - tilt + _wobble(rng, th, 0.0003)
    ring(0.88 * r0, top - 0.0035, metal_colour)
    ring(0.85 * r0, top, metal_colour)
    ring(0.80 * r0, top - 0.0015, None)

    r, z = np.array(rows_r), np.array(rows_z)  # (n_rows, N_AROUND)
    r = _dents(rng, r, z, th, first=2, last=2 + n_wall)
    x, y = r * np.cos(th), r * np.sin(th)
    shear = rng.uniform(0.0015, 0.0025) * np.array([np.cos(a := rng.uniform(0, 6.3)), np.sin(a)])
    lift = np.clip((z - z0) / (z1 - z0), 0.0, 1.0)  # the upper folds slid sideways a little
    x, y = x + shear[0] * lift, y + shear[1] * lift
    pts = np.stack([x, y, z], axis=-1)
    pts[..., :2] *= width_m / np.ptp(pts[..., :2].reshape(-1, 2), axis=0).max()
    pts[..., 2] *= height_m / np.ptp(pts[..., 2])
    pts -= (pts.reshape(-1, 3).min(0) + pts.reshape(-1, 3).max(0)) / 2
    flat = pts.reshape(-1, 3)

    # Face colours, band by band; the paint is scratched off here and there on the sharp ridges.
    colours = np.repeat(np.array(bands)[:, None, None], N_AROUND, axis=1).repeat(2, axis=2)
    for row in ridge_rows:
        for band in (row - 1, row):
            colours[band][rng.random((N_AROUND, 2)) < 0.06] = metal_colour
    parts = [flat_mesh(flat, _band_faces(len(pts)), colours.reshape(-1), n_colours)]
    dome = np.array([*pts[0, :, :2].mean(axis=0), pts[0, :, 2].mean() + 0.18 * height_m])
    parts.append(_fan(pts[0], dome, up=False, colour=metal_colour, n_colours=n_colours))
    lid_ring = pts[-1]  # the lid is pushed in off-centre, so its facets catch the light unevenly
    push = 0.004 * np.array([np.cos(a := rng.uniform(0, _TWO_PI)), np.sin(a), 0.0])
    lid_centre = np.array([*lid_ring[:, :2].mean(axis=0), lid_ring[:, 2].mean() - 0.0025]) + push
    parts.append(_fan(lid_ring, lid_centre, up=True, colour=metal_colour, n_colours=n_colours))
    parts.append(_mouth(lid_ring, lid_centre, rng.uniform(0, _TWO_PI), mouth_colour, n_colours))
    mesh = merge(parts)
    if _signed_volume(mesh) < 0:  # wound inside-out: flip every face
        mesh = mesh._replace(indices=mesh.indices[:, ::-1], normals=-mesh.normals)
    return mesh, flat


def _mouth(ring: np.ndarray, centre: np.ndarray, angle: float, colour: int, n_colours: int) -> Mesh:
    """Paint the opened drinking hole: a dark patch 0.4 mm above the lid fan, toward ``angle``."""
    k = ring.shape[0]
    a = np.linspace(angle - 0.32, angle + 0.32, 8)  # around the lid
    f = np.linspace(0.50, 0.85, 3)  # from the centre out to the rim
    t = (a % _TWO_PI) / _TWO_PI * k
    i0 = np.floor(t).astype(int) % k
    edge = ring[i0] + (t - np.floor(t))[:, None] * (ring[(i0 + 1) % k] - ring[i0])  # (8, 3)
    grid = centre + f[:, None, None] * (edge[None] - centre)  # (3, 8, 3) on the fan
    grid[..., 2] += 0.0004
    i, j = np.meshgrid(np.arange(len(f) - 1), np.arange(len(a) - 1), indexing="ij")
    p, q = i * len(a) + j, (i + 1) * len(a) + j
    faces = np.concatenate([np.stack([p, q + 1, p + 1], -1), np.stack([p, q, q + 1], -1)])
    faces = faces.reshape(-1, 3)
    return flat_mesh(grid.reshape(-1, 3), faces, np.full(len(faces), colour), n_colours)


def _wobble(
    rng: np.random.Generator, th: np.ndarray, amplitude: float, m_lo: int = 2, m_hi: int = 6
) -> np.ndarray:
    """Return a smooth random wave around a ring: a few harmonics, peak about ``amplitude``."""
    ms = rng.integers(m_lo, m_hi + 1, size=3)
    w = sum(rng.uniform(0.5, 1.0) * np.cos(m * th + rng.uniform(0, _TWO_PI)) for m in ms)
    return amplitude * w / 2.0


def _dents(
    rng: np.random.Generator, r: np.ndarray, z: np.ndarray, th: np.ndarray, first: int, last: int
) -> np.ndarray:
    """Push 2-3 dents (flattened patches, a few mm deep) into the wall rows ``first:last``."""
    r = r.copy()
    wall_z = z[first:last]
    for _ in range(int(rng.integers(2, 4))):
        t0, zc = rng.uniform(0, _TWO_PI), rng.uniform(wall_z.min(), wall_z.max())
        depth, width = rng.uniform(0.003, 0.005), rng.uniform(0.25, 0.45)
        dth = np.angle(np.exp(1j * (th - t0)))  # wrapped to [-pi, pi]
        r[first:last] -= (
            depth * np.exp(-((dth / width) ** 2)) * np.exp(-(((wall_z - zc) / 0.012) ** 2))
        )
    return r


def _band_faces(n_rows: int) -> np.ndarray:
    """Two triangles per quad between consecutive rings, band by band (outward when rows rise)."""
    i, j = np.meshgrid(np.arange(n_rows - 1), np.arange(N_AROUND), indexing="ij")
    jn = (j + 1) % N_AROUND
    a, b, c, d = (
        i * N_AROUND + j,
        (i + 1) * N_AROUND + j,
        (i + 1) * N_AROUND + jn,
        i * N_AROUND + jn,
    )
    return np.stack([np.stack([a, d, c], -1), np.stack([a, c, b], -1)], axis=2).reshape(-1, 3)


def _fan(ring: np.ndarray, centre: np.ndarray, up: bool, colour: int, n_colours: int) -> Mesh:
    """Close an end: a fan from the ring to the point ``centre`` (facing up or down)."""
    verts = np.vstack([ring, centre])
    k = np.arange(len(ring))
    faces = np.stack([np.full_like(k, len(ring)), k, (k + 1) % len(ring)], axis=1)
    if not up:
        faces = faces[:, ::-1]
    return flat_mesh(verts, faces, np.full(len(faces), colour), n_colours)


def _signed_volume(mesh: Mesh) -> float:
    v = mesh.vertices[mesh.indices]
    return float(np.einsum("ij,ij->i", v[:, 0], np.cross(v[:, 1], v[:, 2])).sum() / 6.0)
