"""Triangle meshes for procedural objects: lathed solids, boxes, capsules, arcs, palette colours.

Meshes are built in metres, triangles counter-clockwise seen from outside (TinyRenderer culls back
faces). Colour comes from a *palette texture*: a tiny image with one row per colour; a vertex
picks its colour with its ``v`` texture coordinate (:func:`palette_uv`), so one mesh can carry a
can's body colour and its silver lid.
"""

from __future__ import annotations

import atexit
import hashlib
import shutil
import tempfile
from collections.abc import Sequence
from pathlib import Path
from typing import NamedTuple

import cv2
import numpy as np

RGBA = tuple[float, float, float, float]


class Mesh(NamedTuple):
    """A triangle mesh.

    ``vertices`` (N, 3) m, unit ``normals`` (N, 3), ``uvs`` (N, 2), ``indices`` (M, 3).
    """

    vertices: np.ndarray
    normals: np.ndarray
    uvs: np.ndarray
    indices: np.ndarray

    def transformed(self, t: np.ndarray) -> Mesh:
        """Return the mesh moved by the 4x4 rigid transform ``t``."""
        r, p = t[:3, :3], t[:3, 3]
        return self._replace(vertices=self.vertices @ r.T + p, normals=self.normals @ r.T)

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Axis-aligned bounds ``(low, high)`` of the vertices (m)."""
        return self.vertices.min(axis=0), self.vertices.max(axis=0)

    def write_obj(self, path: str | Path) -> Path:
        """Write a Wavefront OBJ (positions, uvs, normals, faces); return the path."""
        path = Path(path)
        lines = [f"v {x:.6f} {y:.6f} {z:.6f}" for x, y, z in self.vertices]
        lines += [f"vt {u:.6f} {v:.6f}" for u, v in self.uvs]
        lines += [f"vn {x:.6f} {y:.6f} {z:.6f}" for x, y, z in self.normals]
        lines += ["f " + " ".join(f"{i}/{i}/{i}" for i in tri + 1) for tri in self.indices]
        path.write_text("\n".join(lines) + "\n")
        return path


def translation(x: float, y: float, z: float) -> np.ndarray:
    """Return the 4x4 transform that moves by ``(x, y, z)`` (m)."""
    t = np.eye(4)
    t[:3, 3] = (x, y, z)
    return t


def frame_along(direction: np.ndarray, centre: np.ndarray) -> np.ndarray:
    """Return a 4x4 pose whose +z points along ``direction``, placed at ``centre`` (m)."""
    z = direction / np.linalg.norm(direction)
    helper = np.array([0.0, 0.0, 1.0]) if abs(z[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    t = np.eye(4)
    t[:3, 0], t[:3, 1], t[:3, 2], t[:3, 3] = x, np.cross(z, x), z, centre
    return t


def merge(meshes: Sequence[Mesh]) -> Mesh:
    """One mesh holding all of ``meshes``."""
    offsets = np.cumsum([0] + [len(m.vertices) for m in meshes[:-1]])
    return Mesh(
        np.concatenate([m.vertices for m in meshes]),
        np.concatenate([m.normals for m in meshes]),
        np.concatenate([m.uvs for m in meshes]),
        np.concatenate([m.indices + o for m, o in zip(meshes, offsets, strict=True)]),
    )


def palette_uv(index: int, n_colours: int) -> tuple[float, float]:
    """Texture coordinate that samples colour ``index`` of an ``n_colours`` palette."""
    return 0.5, 1.0 - (index + 0.5) / n_colours  # v = 0 is the image's bottom row


def flat_mesh(vertices: np.ndarray, faces: np.ndarray, colour: np.ndarray, n_colours: int) -> Mesh:
    """Build a flat-shaded mesh (one normal per face) with a palette colour per face.

    Faces must be counter-clockwise seen from outside.
    """
    tri = np.asarray(vertices, float)[np.asarray(faces)]  # (M, 3, 3)
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    keep = np.linalg.norm(n, axis=1) > 1e-14
    tri, n, colour = tri[keep], n[keep], np.broadcast_to(colour, (len(faces),))[keep]
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    v = np.array([palette_uv(int(c), n_colours)[1] for c in colour])
    m = len(tri)
    uvs = np.stack([np.full(m, 0.5), v], axis=1).repeat(3, axis=0)
    return Mesh(tri.reshape(-1, 3), n.repeat(3, axis=0), uvs, np.arange(3 * m).reshape(m, 3))


def lathe(
    profile: Sequence[tuple[float, float]],
    colours: Sequence[int],
    n_colours: int,
    segments: int = 32,
) -> Mesh:
    """Build a solid of revolution about +z from a polyline in the (r, z) half plane.

    Walk the profile with the solid on the left (e.g. out along the bottom, up the outside, over
    the rim, down the inside); each edge gets a palette colour. Shading is smooth around the axis
    and sharp at the profile's corners.

    Args:
        profile: points ``(r, z)`` in metres, r >= 0.
        colours: one palette index per profile edge (``len(profile) - 1``).
        n_colours: palette size.
        segments: facets around the axis.

    """
    pts = np.asarray(profile, float)
    if len(colours) != len(pts) - 1:
        raise ValueError(f"lathe: {len(pts) - 1} edges but {len(colours)} colours")
    ang = np.linspace(0.0, 2 * np.pi, segments + 1)
    ca, sa = np.cos(ang), np.sin(ang)
    parts = []
    for (r0, z0), (r1, z1), colour in zip(pts[:-1], pts[1:], colours, strict=True):
        nr, nz = z1 - z0, -(r1 - r0)  # right-hand normal of the edge in (r, z)
        length = np.hypot(nr, nz)
        if length < 1e-12:
            continue
        nr, nz = nr / length, nz / length
        ring0 = np.stack([r0 * ca, r0 * sa, np.full_like(ca, z0)], axis=1)
        ring1 = np.stack([r1 * ca, r1 * sa, np.full_like(ca, z1)], axis=1)
        normals = np.stack([nr * ca, nr * sa, np.full_like(ca, nz)], axis=1)
        verts = np.concatenate([ring0, ring1])
        k = np.arange(segments)
        a, b, c, d = k, k + 1, segments + 2 + k, segments + 1 + k  # ring0[k], ring0[k+1], ring1..
        faces = np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)])
        uv = np.tile(palette_uv(colour, n_colours), (len(verts), 1))
        mesh = Mesh(verts, np.concatenate([normals, normals]), uv, faces)
        parts.append(_drop_degenerate(_orient(mesh)))
    return merge(parts)


def box_mesh(half_extents: Sequence[float], colour: int, n_colours: int) -> Mesh:
    """Build a flat-shaded box centred on the origin."""
    hx, hy, hz = half_extents
    corners = np.array(
        [[sx * hx, sy * hy, sz * hz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]
    )
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    faces = np.array([f for q in quads for f in ((q[0], q[1], q[2]), (q[0], q[2], q[3]))])
    return flat_mesh(corners, faces, np.full(len(faces), colour), n_colours)


def capsule_mesh(
    radius: float, length: float, colour: int, n_colours: int, segments: int = 16
) -> Mesh:
    """Build a capsule along +z centred on the origin, ``length`` between its sphere centres (m)."""
    t = np.linspace(0.0, np.pi / 2, max(2, segments // 4) + 1)
    low = [(radius * np.sin(a), -length / 2 - radius * np.cos(a)) for a in t]
    high = [(radius * np.cos(a), length / 2 + radius * np.sin(a)) for a in t]
    profile = low + high  # bottom pole -> equator -> up the side -> top pole
    return lathe(profile, [colour] * (len(profile) - 1), n_colours, segments)


def tube_arc(
    radius: float, tube_radius: float, start: float, stop: float, colour: int, n_colours: int
) -> Mesh:
    """Build part of a torus in the xz plane (a mug handle).

    The centre line has radius ``radius`` (m) and runs from angle ``start`` to ``stop`` (rad,
    from +x towards +z); the tube has radius ``tube_radius`` (m).
    """
    ns, nt = 16, 12
    s = np.linspace(start, stop, ns)
    t = np.linspace(0, 2 * np.pi, nt + 1)
    centre = np.stack([radius * np.cos(s), np.zeros(ns), radius * np.sin(s)], 1)
    radial = np.stack([np.cos(s), np.zeros(ns), np.sin(s)], 1)
    y = np.array([0.0, 1.0, 0.0])
    normal = np.cos(t)[None, :, None] * radial[:, None, :] + np.sin(t)[None, :, None] * y
    verts = (centre[:, None, :] + tube_radius * normal).reshape(-1, 3)
    i, j = np.meshgrid(np.arange(ns - 1), np.arange(nt), indexing="ij")
    a, b = i * (nt + 1) + j, (i + 1) * (nt + 1) + j
    faces = np.concatenate([np.stack([a, b, b + 1], -1), np.stack([a, b + 1, a + 1], -1)]).reshape(
        -1, 3
    )
    uv = np.tile(palette_uv(colour, n_colours), (len(verts), 1))
    return _drop_degenerate(_orient(Mesh(verts, normal.reshape(-1, 3), uv, faces)))


def _orient(mesh: Mesh) -> Mesh:
    """Flip faces whose winding disagrees with their vertex normals."""
    v, f = mesh.vertices, mesh.indices
    geo = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    flip = np.einsum("ij,ij->i", geo, mesh.normals[f].sum(axis=1)) < 0
    f = f.copy()
    f[flip] = f[flip][:, ::-1]
    return mesh._replace(indices=f)


def _drop_degenerate(mesh: Mesh) -> Mesh:
    v, f = mesh.vertices, mesh.indices
    area = np.linalg.norm(np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]]), axis=1)
    return mesh._replace(indices=f[area > 1e-14])


_TEXTURE_DIR: Path | None = None


def palette_png(colours: Sequence[RGBA]) -> Path:
    """Write (once) a palette PNG, one 8-pixel band per colour, in a per-process temp dir."""
    global _TEXTURE_DIR
    if _TEXTURE_DIR is None:
        _TEXTURE_DIR = Path(tempfile.mkdtemp(prefix="skillgraph-sim-"))
        atexit.register(shutil.rmtree, _TEXTURE_DIR, True)
    rgb = np.clip(np.round(np.asarray(colours, float)[:, :3] * 255), 0, 255).astype(np.uint8)
    key = hashlib.sha1(rgb.tobytes()).hexdigest()[:16]
    path = _TEXTURE_DIR / f"palette-{key}.png"
    if not path.exists():
        img = np.repeat(rgb[:, None, :], 8, axis=0).repeat(8, axis=1)  # (8n, 8, 3)
        cv2.imwrite(str(path), img[:, :, ::-1])
    return path
