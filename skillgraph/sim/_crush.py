"""The mesh of a crushed drink can: a cylinder flattened, buckled and creased, lying on its side.

The can's axis runs along +x, the flattened direction is z (height), so the mesh rests on a table as
authored. The shape is fixed by ``seed``; its height is exactly ``height_m`` by construction.
"""

from __future__ import annotations

import numpy as np

from skillgraph.sim._mesh import Mesh, flat_mesh, merge

N_AXIAL, N_AROUND = 36, 40


def crushed_can_mesh(
    radius_m: float,
    length_m: float,
    height_m: float,
    seed: int,
    body_colour: int,
    metal_colour: int,
    n_colours: int,
) -> tuple[Mesh, np.ndarray]:
    """Build the crushed can.

    Args:
        radius_m: radius of the can before crushing (m).
        length_m: length of the can before crushing (m).
        height_m: total height of the crushed can lying on its side (m).
        seed: shape of the dents and creases.
        body_colour: palette index of the painted wall.
        metal_colour: palette index of the bare rims and ends.
        n_colours: palette size.

    Returns:
        ``(mesh, points)``: the flat-shaded visual mesh centred on its bounding box, and the
        (N, 3) surface points (m) whose convex hull is the collision shape.

    """
    rng = np.random.default_rng(seed)
    s = np.linspace(0.0, 1.0, N_AXIAL)[:, None]  # along the axis
    th = np.linspace(0.0, 2 * np.pi, N_AROUND, endpoint=False)[None, :]  # around it
    rho = np.ones((N_AXIAL, N_AROUND))
    for _ in range(7):  # smooth dents
        f, m = rng.integers(1, 5), rng.integers(2, 6)
        a = rng.uniform(0.04, 0.09)
        rho += (
            a
            * np.sin(2 * np.pi * f * s + rng.uniform(0, 2 * np.pi))
            * np.cos(m * th + rng.uniform(0, 2 * np.pi))
        )
    for _ in range(3):  # sharp creases where the wall buckled
        s0, t0 = rng.uniform(0.2, 0.8), rng.uniform(0, 2 * np.pi)
        rho -= 0.16 * np.exp(-(((s - s0) / 0.035) ** 2)) * (0.4 + 0.6 * np.cos(th - t0) ** 2)
    end = np.abs(2 * s - 1) ** 4  # 0 in the middle, 1 at the rims (the rims stay rounder)
    y = radius_m * rho * np.cos(th) * (1.3 - 0.25 * end)
    z = radius_m * rho * np.sin(th) * (0.45 + 0.25 * end)
    z = z + 0.12 * y * (s - 0.5) * rng.choice([-1, 1])  # the two ends twisted apart
    y = y + 0.05 * length_m * (2 * s - 1) ** 2 * rng.choice([-1, 1])  # slightly bent
    x = (s - 0.5) * 0.92 * length_m + 0.004 * np.sin(3 * th + rng.uniform(0, 6)) * end
    pts = np.stack(np.broadcast_arrays(x, y, z), axis=-1)  # (N_AXIAL, N_AROUND, 3)
    pts[..., 2] *= height_m / np.ptp(pts[..., 2])
    pts -= (pts.reshape(-1, 3).min(0) + pts.reshape(-1, 3).max(0)) / 2

    side = _side_faces()
    rims = np.repeat(np.arange(N_AXIAL - 1), N_AROUND)
    rim = (rims < 2) | (rims >= N_AXIAL - 3)
    colours = np.where(np.concatenate([rim, rim]), metal_colour, body_colour)
    flat = pts.reshape(-1, 3)
    parts = [flat_mesh(flat, side, colours, n_colours)]
    for ring, inward in ((0, 1.0), (N_AXIAL - 1, -1.0)):
        parts.append(_cap(pts[ring], inward * 0.004, metal_colour, n_colours))
    mesh = merge(parts)
    if _signed_volume(mesh) < 0:  # wound inside-out: flip every face
        mesh = mesh._replace(indices=mesh.indices[:, ::-1], normals=-mesh.normals)
    return mesh, flat


def _side_faces() -> np.ndarray:
    i, j = np.meshgrid(np.arange(N_AXIAL - 1), np.arange(N_AROUND), indexing="ij")
    jn = (j + 1) % N_AROUND
    a, b, c, d = (
        i * N_AROUND + j,
        (i + 1) * N_AROUND + j,
        (i + 1) * N_AROUND + jn,
        i * N_AROUND + jn,
    )
    return np.concatenate(
        [np.stack([a, d, c], -1).reshape(-1, 3), np.stack([a, c, b], -1).reshape(-1, 3)]
    )


def _cap(ring: np.ndarray, dent_m: float, colour: int, n_colours: int) -> Mesh:
    """Close an end: a fan from the rim to its centre, pushed ``dent_m`` along +x (concave end)."""
    centre = ring.mean(axis=0) + np.array([dent_m, 0.0, 0.0])
    verts = np.vstack([ring, centre])
    k = np.arange(len(ring))
    faces = np.stack([np.full_like(k, len(ring)), (k + 1) % len(ring), k], axis=1)
    if dent_m < 0:  # the far end faces +x
        faces = faces[:, ::-1]
    return flat_mesh(verts, faces, np.full(len(faces), colour), n_colours)


def _signed_volume(mesh: Mesh) -> float:
    v = mesh.vertices[mesh.indices]
    return float(np.einsum("ij,ij->i", v[:, 0], np.cross(v[:, 1], v[:, 2])).sum() / 6.0)
