"""A 6-DoF arm with a spherical-ish wrist and a parallel-jaw gripper, for the generated robots.

Joints, in order: ``waist`` (about z), ``shoulder`` (y), ``elbow`` (y), ``forearm_roll`` (x),
``wrist_pitch`` (y), ``wrist_roll`` (x). At zero the upper arm stands up from the shoulder and the
forearm points along the arm base's +x. Positive shoulder leans the arm forward, positive elbow
and wrist pitch bend down.

The gripper: a palm on the last link, two fingers sliding along the link's y (each finger's joint
from 0 = jaws touching to ``finger_stroke_m``, so jaw opening = 2 q). Its **grasp frame**
``{prefix}grasp`` sits between the fingers and follows the humanoid's convention: +z out of the
palm toward the object (the approach), +y along the axis of a side-grasped can, jaws closing along
x. A wrist camera (``{prefix}wrist_camera``, +x along its line of sight) looks past the fingers.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

try:
    from _urdfgen import ALONG_X, ALONG_Y, Joint, Link, box, cyl, marker, rot, sphere
except ImportError:  # imported as skillgraph_robots._arm6
    from ._urdfgen import ALONG_X, ALONG_Y, Joint, Link, box, cyl, marker, rot, sphere

# Grasp frame in the last link's frame: z_ee = x_link, y_ee = z_link, x_ee = y_link.
EE_R = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
FINGER_FRICTION = 1.5


@dataclass(frozen=True)
class ArmDims:
    """Lengths m, masses kg, limits rad (lower, upper)."""

    shoulder_z: float  # arm base -> shoulder axis
    upper_arm: tuple[float, float]  # shoulder -> elbow axis, (x, z)
    forearm_roll_x: float  # elbow -> forearm roll joint, along x
    wrist_x: float  # forearm roll -> wrist pitch axis
    wrist_roll_x: float  # wrist pitch -> wrist roll joint
    palm_x: float  # wrist roll joint -> palm face (fingers start here)
    finger_length: float
    grasp_x: float  # wrist roll joint -> grasp centre
    finger_stroke_m: float  # each finger's travel; jaw opening = 2 q
    radius: float  # link tube radius
    limits: dict[str, tuple[float, float]]
    efforts: dict[str, float]
    finger_effort: float = 20.0
    wrist_camera: bool = False


JOINTS = ("waist", "shoulder", "elbow", "forearm_roll", "wrist_pitch", "wrist_roll")


def arm(prefix: str, parent: str, xyz, yaw: float, d: ArmDims) -> tuple[list[Link], list[Joint]]:
    """Links and joints of one arm, its base fixed to ``parent`` at ``xyz``, turned by ``yaw``."""
    r = d.radius
    ux, uz = d.upper_arm
    p = prefix
    links = [
        Link(f"{p}arm_base", 1.0, [cyl(0.055, 0.04, (0, 0, 0.02), color="dark")]),
        Link(
            f"{p}shoulder_link",
            0.6,
            [cyl(0.045, d.shoulder_z - 0.04, (0, 0, -(d.shoulder_z - 0.04) / 2 + 0.0))],
        ),
        Link(
            f"{p}upper_arm_link",
            0.9,
            [
                cyl(r * 1.05, 0.07, (0, 0, 0), ALONG_Y, "dark"),
                _tube((0, 0, 0.04), (ux, 0, uz - 0.04), r),
            ],
        ),
        Link(
            f"{p}upper_forearm_link",
            0.5,
            [
                cyl(r, 0.07, (0, 0, 0), ALONG_Y, "dark"),
                _tube((0.04, 0, 0), (d.forearm_roll_x, 0, 0), r * 0.9),
            ],
        ),
        Link(
            f"{p}lower_forearm_link",
            0.4,
            [_tube((0, 0, 0), (d.wrist_x - 0.035, 0, 0), r * 0.85)],
        ),
        Link(f"{p}wrist_link", 0.2, [cyl(r * 0.8, 0.06, (0, 0, 0), ALONG_Y, "dark")]),
    ]
    joints = [
        Joint(f"{p}mount", "fixed", parent, f"{p}arm_base", tuple(xyz), rot("z", yaw)),
        Joint(f"{p}waist", "revolute", f"{p}arm_base", f"{p}shoulder_link", (0, 0, d.shoulder_z)),
        Joint(
            f"{p}shoulder",
            "revolute",
            f"{p}shoulder_link",
            f"{p}upper_arm_link",
            (0, 0, 0),
            axis=(0, 1, 0),
        ),
        Joint(
            f"{p}elbow",
            "revolute",
            f"{p}upper_arm_link",
            f"{p}upper_forearm_link",
            (ux, 0, uz),
            axis=(0, 1, 0),
        ),
        Joint(
            f"{p}forearm_roll",
            "revolute",
            f"{p}upper_forearm_link",
            f"{p}lower_forearm_link",
            (d.forearm_roll_x, 0, 0),
            axis=(1, 0, 0),
        ),
        Joint(
            f"{p}wrist_pitch",
            "revolute",
            f"{p}lower_forearm_link",
            f"{p}wrist_link",
            (d.wrist_x, 0, 0),
            axis=(0, 1, 0),
        ),
        Joint(
            f"{p}wrist_roll",
            "revolute",
            f"{p}wrist_link",
            f"{p}gripper_link",
            (d.wrist_roll_x, 0, 0),
            axis=(1, 0, 0),
        ),
    ]
    for j in joints[1:]:
        name = j.name.removeprefix(p)
        j.limit = (*d.limits[name], d.efforts[name], 3.0)
    g_links, g_joints = gripper(p, d)
    return links + g_links, joints + g_joints


def _tube(a, b, radius: float):
    """Make a cylinder from point a to point b (link frame)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    v = b - a
    length = float(np.linalg.norm(v))
    z = v / length
    x = np.cross([0.0, 1.0, 0.0], z)
    if np.linalg.norm(x) < 1e-9:
        x = np.array([1.0, 0.0, 0.0])
    x /= np.linalg.norm(x)
    r = np.column_stack([x, np.cross(z, x), z])
    return cyl(radius, length, tuple((a + b) / 2), r)


def gripper(p: str, d: ArmDims) -> tuple[list[Link], list[Joint]]:
    palm_depth = d.palm_x - 0.005
    palm = Link(
        f"{p}gripper_link",
        0.35,
        [
            cyl(d.radius * 0.8, 0.02, (0.01, 0, 0), ALONG_X, "dark"),
            box(
                (palm_depth - 0.02, 0.11, 0.05),
                (0.02 + (palm_depth - 0.02) / 2, 0, 0),
                color="dark",
            ),
            box((0.012, 0.10, 0.035), (d.palm_x - 0.006, 0, 0), color="grey"),
        ],
        FINGER_FRICTION,
    )
    t, h = 0.010, 0.028  # finger thickness (y) and height (z)
    x0 = d.palm_x + d.finger_length / 2
    links = [
        palm,
        Link(
            f"{p}left_finger_link",
            0.03,
            [box((d.finger_length, t, h), (x0, t / 2, 0), color="finger")],
            FINGER_FRICTION,
        ),
        Link(
            f"{p}right_finger_link",
            0.03,
            [box((d.finger_length, t, h), (x0, -t / 2, 0), color="finger")],
            FINGER_FRICTION,
        ),
        marker(f"{p}grasp"),
    ]
    lim = (0.0, d.finger_stroke_m, d.finger_effort, 0.3)
    joints = [
        Joint(
            f"{p}left_finger",
            "prismatic",
            f"{p}gripper_link",
            f"{p}left_finger_link",
            (0, 0, 0),
            axis=(0, 1, 0),
            limit=lim,
        ),
        Joint(
            f"{p}right_finger",
            "prismatic",
            f"{p}gripper_link",
            f"{p}right_finger_link",
            (0, 0, 0),
            axis=(0, -1, 0),
            limit=lim,
        ),
        Joint(f"{p}grasp_joint", "fixed", f"{p}gripper_link", f"{p}grasp", (d.grasp_x, 0, 0), EE_R),
    ]
    if d.wrist_camera:
        links.append(
            Link(
                f"{p}wrist_camera",
                0.03,
                [
                    box((0.02, 0.04, 0.02), (-0.01, 0, 0), color="dark"),
                    cyl(0.007, 0.006, (0.003, 0, 0), ALONG_X, "lens", collide=False),
                ],
            )
        )
        joints.append(
            Joint(
                f"{p}wrist_camera_joint",
                "fixed",
                f"{p}gripper_link",
                f"{p}wrist_camera",
                (0.03, 0, 0.045),
                rot("y", math.radians(25)),
            )
        )
    return links, joints


__all__ = ["JOINTS", "ArmDims", "arm", "gripper", "sphere"]
