"""Primitive-geometry URDF building blocks for the generated robots (humanoid, desktop, aloha).

A link is a list of primitives (box, cylinder, sphere) and one mass; its inertia is computed from
the primitives (mass shared by volume, parallel-axis theorem). A joint is a parent, a child, an
origin, an axis and limits. :func:`to_urdf` writes the XML. Lengths m, masses kg, angles rad.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

M = np.diag([1.0, -1.0, 1.0])  # mirror through the y = 0 (sagittal) plane


def rot(axis: str, angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return {
        "x": np.array([[1, 0, 0], [0, c, -s], [0, s, c]]),
        "y": np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]]),
        "z": np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]]),
    }[axis]


def rpy(r: np.ndarray) -> tuple[float, float, float]:
    """URDF roll-pitch-yaw (R = Rz(yaw) Ry(pitch) Rx(roll)) of a rotation matrix."""
    pitch = math.asin(max(-1.0, min(1.0, -r[2, 0])))
    if abs(math.cos(pitch)) > 1e-9:
        return math.atan2(r[2, 1], r[2, 2]), pitch, math.atan2(r[1, 0], r[0, 0])
    return 0.0, pitch, math.atan2(-r[0, 1], r[1, 1])


@dataclass
class Shape:
    kind: str  # box | cylinder | sphere
    size: tuple[float, ...]  # box (x, y, z); cylinder (radius, length along local z); sphere (r,)
    xyz: tuple[float, float, float] = (0.0, 0.0, 0.0)
    r: np.ndarray = field(default_factory=lambda: np.eye(3))
    color: str = "body"
    collide: bool = True
    visual: bool = True

    def volume(self) -> float:
        if self.kind == "box":
            return float(np.prod(self.size))
        if self.kind == "cylinder":
            return math.pi * self.size[0] ** 2 * self.size[1]
        return 4.0 / 3.0 * math.pi * self.size[0] ** 3

    def inertia(self, m: float) -> np.ndarray:
        if self.kind == "box":
            a, b, c = self.size
            i = np.diag([b * b + c * c, a * a + c * c, a * a + b * b]) * m / 12.0
        elif self.kind == "cylinder":
            rad, h = self.size
            side = m * (3 * rad * rad + h * h) / 12.0
            i = np.diag([side, side, m * rad * rad / 2.0])
        else:
            i = np.eye(3) * 0.4 * m * self.size[0] ** 2
        return self.r @ i @ self.r.T

    def mirrored(self) -> Shape:
        x, y, z = self.xyz
        return Shape(
            self.kind, self.size, (x, -y, z), M @ self.r @ M, self.color, self.collide, self.visual
        )


def box(size, xyz=(0, 0, 0), r=None, color="body", collide=True) -> Shape:
    return Shape("box", tuple(size), tuple(xyz), np.eye(3) if r is None else r, color, collide)


def cyl(radius, length, xyz=(0, 0, 0), r=None, color="body", collide=True) -> Shape:
    shape_r = np.eye(3) if r is None else r
    return Shape("cylinder", (radius, length), tuple(xyz), shape_r, color, collide)


def sphere(radius, xyz=(0, 0, 0), color="body", collide=True) -> Shape:
    return Shape("sphere", (radius,), tuple(xyz), np.eye(3), color, collide)


ALONG_X = rot("y", math.pi / 2)  # a cylinder's axis along the link's x
ALONG_Y = rot("x", math.pi / 2)  # ... along y


@dataclass
class Link:
    name: str
    mass: float
    shapes: list[Shape]
    friction: float | None = None

    def mirrored(self, name: str) -> Link:
        return Link(name, self.mass, [s.mirrored() for s in self.shapes], self.friction)

    def inertial(self) -> tuple[np.ndarray, np.ndarray]:
        """Centre of mass and inertia about it, mass shared among the shapes by volume."""
        vols = np.array([s.volume() for s in self.shapes])
        masses = self.mass * vols / vols.sum()
        pts = np.array([s.xyz for s in self.shapes], dtype=float)
        com = (masses[:, None] * pts).sum(0) / self.mass
        tensor = np.zeros((3, 3))
        for s, m, p in zip(self.shapes, masses, pts, strict=True):
            d = p - com
            tensor += s.inertia(m) + m * (d @ d * np.eye(3) - np.outer(d, d))
        return com, tensor


def marker(name: str) -> Link:
    """Make a frame-only link: tiny mass, a visual dot, no collision (it sits inside others)."""
    return Link(name, 0.001, [sphere(0.004, color="marker", collide=False)])


@dataclass
class Joint:
    name: str
    kind: str  # revolute | prismatic | fixed
    parent: str
    child: str
    xyz: tuple[float, float, float]
    r: np.ndarray = field(default_factory=lambda: np.eye(3))
    axis: tuple[float, float, float] = (0.0, 0.0, 1.0)
    limit: tuple[float, float, float, float] | None = None  # lower, upper, effort, velocity

    def mirrored(self, rename) -> Joint:
        """Mirror the joint through the y = 0 plane, names mapped by ``rename``."""
        x, y, z = self.xyz
        a = self.axis
        return Joint(rename(self.name), self.kind, rename(self.parent), rename(self.child),
                     (x, -y, z), M @ self.r @ M, (-a[0], a[1], -a[2]), self.limit)


def _f(v) -> str:
    return " ".join(f"{x:.6g}" if abs(x) > 1e-12 else "0" for x in v)


def _geometry(s: Shape) -> str:
    if s.kind == "box":
        return f'<box size="{_f(s.size)}"/>'
    if s.kind == "cylinder":
        return f'<cylinder radius="{s.size[0]:.6g}" length="{s.size[1]:.6g}"/>'
    return f'<sphere radius="{s.size[0]:.6g}"/>'


def to_urdf(name: str, links: list[Link], joints: list[Joint], colors: dict, generator: str) -> str:
    out = [
        '<?xml version="1.0"?>',
        f"<!-- Generated by {generator}: edit the dimensions there, then rerun it. -->",
        f'<robot name="{name}">',
    ]
    for cname, rgba in colors.items():
        out.append(f'  <material name="{cname}"><color rgba="{_f(rgba)}"/></material>')
    for lk in links:
        com, t = lk.inertial()
        out += [
            f'  <link name="{lk.name}">',
            "    <inertial>",
            f'      <origin xyz="{_f(com)}" rpy="0 0 0"/>',
            f'      <mass value="{lk.mass:.6g}"/>',
            f'      <inertia ixx="{t[0, 0]:.6g}" ixy="{t[0, 1]:.6g}" ixz="{t[0, 2]:.6g}" '
            f'iyy="{t[1, 1]:.6g}" iyz="{t[1, 2]:.6g}" izz="{t[2, 2]:.6g}"/>',
            "    </inertial>",
        ]
        for s in lk.shapes:
            origin = f'<origin xyz="{_f(s.xyz)}" rpy="{_f(rpy(s.r))}"/>'
            if s.visual:
                out.append(
                    f"    <visual>{origin}<geometry>{_geometry(s)}</geometry>"
                    f'<material name="{s.color}"/></visual>'
                )
            if s.collide:
                out.append(
                    f"    <collision>{origin}<geometry>{_geometry(s)}</geometry></collision>"
                )
        if lk.friction is not None:
            out.append(
                f'    <contact><lateral_friction value="{lk.friction:.6g}"/>'
                '<spinning_friction value="0.003"/></contact>'
            )
        out.append("  </link>")
    for j in joints:
        out.append(f'  <joint name="{j.name}" type="{j.kind}">')
        out.append(f'    <parent link="{j.parent}"/><child link="{j.child}"/>')
        out.append(f'    <origin xyz="{_f(j.xyz)}" rpy="{_f(rpy(j.r))}"/>')
        if j.kind != "fixed":
            out.append(f'    <axis xyz="{_f(j.axis)}"/>')
            lo, hi, effort, vel = j.limit
            out.append(
                f'    <limit lower="{lo:.6g}" upper="{hi:.6g}" effort="{effort:.6g}" '
                f'velocity="{vel:.6g}"/>'
            )
            out.append('    <dynamics damping="0.1" friction="0.0"/>')
        out.append("  </joint>")
    out.append("</robot>")
    return "\n".join(out) + "\n"
