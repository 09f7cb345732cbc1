"""Write ``humanoid.urdf`` from the dimensions below: ``python robots/humanoid/make_urdf.py``.

The URDF is generated so that the geometry, the inertias and the mirror symmetry of the two arms
stay consistent: every link is a list of primitives (box, cylinder, sphere) with one mass, its
inertia is computed from the primitives (parallel-axis theorem), and the left arm is the exact
mirror image of the right one through the sagittal plane (y -> -y). Mirroring maps a revolute
axis a to (-a_x, a_y, -a_z), so **the same joint values give mirrored poses** and both arms share
one set of joint limits.

All lengths in metres, masses in kilograms, angles in radians.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import _urdfgen  # noqa: E402
from _urdfgen import Joint, Link, Shape, marker, rot  # noqa: E402

# --- body ----------------------------------------------------------------------------------------
TORSO_Z = 0.80  # torso frame (bottom of the torso box) above the floor
TORSO_SIZE = (0.18, 0.26, 0.40)  # x (depth), y (width), z (height)
SHOULDER = (0.05, 0.18, 0.30)  # right shoulder centre in the torso frame, y mirrored for the left
# The torso box is set back so that its front face is at the shoulder joints' axes: the upper arms
# swing in front of it toward the middle of the table. (Centred on them, it reached 4 cm past
# the axes and the upper arm of a hand reaching the middle palm-down met its front corner.)
TORSO_X = SHOULDER[0] - TORSO_SIZE[0] / 2
HEAD_CAMERA = (0.10, 0.0, 0.56)  # camera optical centre in the torso frame (1.36 m above the floor)
HEAD_CAMERA_PITCH = math.radians(60.0)  # camera looks down by this much

# --- arm -----------------------------------------------------------------------------------------
UPPER_ARM = 0.30  # shoulder centre -> elbow axis
FOREARM = 0.28  # elbow axis -> wrist centre
ARM_LIMITS = {  # (lower, upper) rad, same for both arms (the left one is a mirror)
    "shoulder_pitch": (-2.8, 0.9),  # negative raises the arm forward
    "shoulder_roll": (-1.8, 0.7),  # negative lifts the arm sideways, away from the body
    "shoulder_yaw": (-1.8, 1.8),  # rotation about the upper arm
    "elbow": (-0.05, 2.5),  # positive bends the forearm forward
}

# Hand frame in the forearm frame at zero (arm hanging): fingers down, palm toward the body.
HAND_MOUNT = np.array([[0.0, -1.0, 0.0], [0.0, 0.0, 1.0], [-1.0, 0.0, 0.0]])
# Wrist: roll about the forearm axis (in the forearm frame), then flexion toward the palm (in the
# hand frame): name, axis, (lower, upper).
WRIST_JOINTS = (
    ("wrist_roll", (0.0, 0.0, 1.0), (-2.8, 2.8)),
    ("wrist_pitch", (0.0, -1.0, 0.0), (-1.6, 1.6)),
)
# The palm sits at a fixed angle to the flexion hinge: deviated in the palm plane (so the forearm
# can come down onto a side grasp instead of lying flat on the table) and not twisted.
WRIST_OFFSET = -0.5
WRIST_TWIST = 0.0

# --- hand (hand frame at the wrist centre: +x toward the fingertips, +z out of the palm) ----------
PALM_X = (0.006, 0.100)  # proximal / distal edge of the palm plate
PALM_HALF_WIDTH = 0.0425
PALM_Z = (-0.015, 0.012)  # back / front (contact) face of the palm plate
GRASP = (0.058, 0.0, 0.048)  # grasp centre: the axis of a held 66 mm can, 3 mm off the palm
FINGER_W = 0.018  # finger width (y) and thickness (z)
FINGER_Y = (-0.0315, -0.0105, 0.0105, 0.0315)  # index, middle, ring, little (right hand)
FINGER_NAMES = ("index", "middle", "ring", "little")
FINGER_SEGMENTS = {  # proximal (actuated), middle, distal lengths
    "index": (0.045, 0.028, 0.024),
    "middle": (0.048, 0.030, 0.024),
    "ring": (0.045, 0.028, 0.024),
    "little": (0.038, 0.024, 0.022),
}
FINGER_BEND = (0.30, 0.30)  # fixed pre-bend of the middle and distal segments toward the palm
THUMB_BASE = (0.010, -0.036, 0.0)  # thumb rotation axis origin (right hand: radial side is -y)
THUMB_META = 0.025  # rotation axis -> flexion axis
THUMB_SEGMENTS = (0.040, 0.032)  # proximal (actuated) and distal lengths
THUMB_BEND = 0.30
FRICTION = 1.2  # lateral friction of the hand links (PyBullet <contact>)

ALU, SKIN, DARK, GREY = "white", "skin", "dark", "grey"
COLORS = {
    ALU: (0.86, 0.87, 0.90, 1.0),
    SKIN: (0.30, 0.32, 0.36, 1.0),
    DARK: (0.15, 0.15, 0.17, 1.0),
    GREY: (0.55, 0.57, 0.60, 1.0),
    "lens": (0.05, 0.25, 0.55, 1.0),
    "marker": (0.9, 0.2, 0.2, 1.0),
}
def box(size, xyz=(0, 0, 0), r=None, color=ALU, collide=True) -> Shape:
    return Shape("box", tuple(size), tuple(xyz), np.eye(3) if r is None else r, color, collide)


def cyl(radius, length, xyz=(0, 0, 0), r=None, color=ALU, collide=True) -> Shape:
    return Shape(
        "cylinder", (radius, length), tuple(xyz), np.eye(3) if r is None else r, color, collide
    )


def sphere(radius, xyz=(0, 0, 0), color=ALU, collide=True) -> Shape:
    return Shape("sphere", (radius,), tuple(xyz), np.eye(3), color, collide)


# --- the right arm (the left one is its mirror) --------------------------------------------------
def right_arm() -> tuple[list[Link], list[Joint]]:
    yx = rot("x", math.pi / 2)  # cylinder along y
    xy = rot("y", math.pi / 2)  # cylinder along x
    links = [
        Link("r_shoulder_pitch_link", 0.6, [cyl(0.045, 0.07, (0, 0.005, 0), yx, GREY)]),
        Link("r_shoulder_roll_link", 0.4, [cyl(0.042, 0.07, (0, 0, 0), xy, GREY)]),
        Link("r_upper_arm", 1.2, [cyl(0.040, 0.22, (0, 0, -0.15))]),
        Link(
            "r_forearm",
            0.8,
            [cyl(0.040, 0.075, (0, 0, 0), yx, GREY), cyl(0.034, 0.20, (0, 0, -0.14))],
        ),
        Link(
            "r_wrist",
            0.1,
            [
                sphere(0.026, color=GREY, collide=False),  # clear of the thumb:
                Shape("sphere", (0.018,), visual=False),
            ],
        ),  # smaller collision
    ]
    (n1, a1, lim1), (n2, a2, lim2) = WRIST_JOINTS
    # the palm sits at a fixed deviation WRIST_OFFSET from the last wrist joint's frame
    offset = rot("z", WRIST_OFFSET) @ rot("x", WRIST_TWIST)
    mount = HAND_MOUNT @ offset
    a2 = tuple(offset.T @ np.array(a2, dtype=float))
    joints = [
        Joint(
            "r_shoulder_pitch",
            "revolute",
            "torso",
            "r_shoulder_pitch_link",
            (SHOULDER[0], -SHOULDER[1], SHOULDER[2]),
            axis=(0, 1, 0),
            limit=(*ARM_LIMITS["shoulder_pitch"], 60.0, 3.0),
        ),
        Joint(
            "r_shoulder_roll",
            "revolute",
            "r_shoulder_pitch_link",
            "r_shoulder_roll_link",
            (0, 0, 0),
            axis=(1, 0, 0),
            limit=(*ARM_LIMITS["shoulder_roll"], 60.0, 3.0),
        ),
        Joint(
            "r_shoulder_yaw",
            "revolute",
            "r_shoulder_roll_link",
            "r_upper_arm",
            (0, 0, 0),
            axis=(0, 0, 1),
            limit=(*ARM_LIMITS["shoulder_yaw"], 30.0, 3.0),
        ),
        Joint(
            "r_elbow",
            "revolute",
            "r_upper_arm",
            "r_forearm",
            (0, 0, -UPPER_ARM),
            axis=(0, -1, 0),
            limit=(*ARM_LIMITS["elbow"], 30.0, 3.0),
        ),
        Joint(
            f"r_{n1}",
            "revolute",
            "r_forearm",
            "r_wrist",
            (0, 0, -FOREARM),
            axis=a1,
            limit=(*lim1, 10.0, 4.0),
        ),
        Joint(
            f"r_{n2}",
            "revolute",
            "r_wrist",
            "r_palm",
            (0, 0, 0),
            r=mount,
            axis=a2,
            limit=(*lim2, 10.0, 4.0),
        ),
    ]
    hand_links, hand_joints = right_hand()
    return links + hand_links, joints + hand_joints


def chain_points(lengths, bends, q: float) -> np.ndarray:
    """Corners (along, toward-palm) of a finger's segment boxes, joint turned by ``q``."""
    pts, origin, angle = [], np.zeros(2), q
    for i, length in enumerate(lengths):
        d = np.array([math.cos(angle), math.sin(angle)])
        n = np.array([-d[1], d[0]]) * FINGER_W / 2
        end = origin + length * d
        pts += [origin + n, origin - n, end + n, end - n]
        origin = end
        if i < len(bends):
            angle += bends[i]
    r = FINGER_W / 2  # the round fingertip
    pts += [origin + r * np.array(v) for v in ((1, 0), (-1, 0), (0, 1), (0, -1))]
    return np.array(pts)


def lowest(lengths, bends, axis: int, q_range=(-1.0, 2.5)) -> tuple[float, float]:
    """Find (joint angle, depth) where a finger reaches deepest along ``axis``.

    ``axis`` is in the finger's chain frame: 1 for the fingers (the palm normal), 0 for the thumb
    standing out of the palm.
    """
    qs = np.linspace(*q_range, 3501)
    depth = np.array([chain_points(lengths, bends, q)[:, axis].max() for q in qs])
    k = int(depth.argmax())
    return float(qs[k]), float(depth[k])


def pinch_point() -> tuple[float, float, float]:
    """Midway between the lowest points of the index and the thumb (rotated 90 deg) surfaces.

    A finger tip moves parallel to the palm at the bottom of its arc, so two tips whose arcs bottom
    out at the same depth sweep toward each other along the table: that is the pinch.
    """
    _, di = lowest(FINGER_SEGMENTS["index"], FINGER_BEND, axis=1)
    _, dt = lowest(THUMB_SEGMENTS, (THUMB_BEND,), axis=0)
    index = np.array([PALM_X[1] - 0.002, FINGER_Y[0], 0.002 + di])
    thumb = np.array([THUMB_BASE[0], THUMB_BASE[1], THUMB_BASE[2] + THUMB_META + dt])
    return tuple((index + thumb) / 2)


def right_hand() -> tuple[list[Link], list[Joint]]:
    px0, px1 = PALM_X
    pz0, pz1 = PALM_Z
    palm = Link(
        "r_palm",
        0.35,
        [
            box(
                (px1 - px0, 2 * PALM_HALF_WIDTH, pz1 - pz0),
                ((px0 + px1) / 2, 0, (pz0 + pz1) / 2),
                color=SKIN,
            ),
            cyl(0.026, 0.03, (0.0, 0.0, -0.004), rot("y", math.pi / 2), SKIN, collide=False),
        ],
        FRICTION,
    )
    links = [palm, marker("r_grasp"), marker("r_pinch")]
    joints = [
        Joint("r_grasp_joint", "fixed", "r_palm", "r_grasp", GRASP),
        Joint("r_pinch_joint", "fixed", "r_palm", "r_pinch", pinch_point()),
    ]
    w = FINGER_W
    for name, y in zip(FINGER_NAMES, FINGER_Y, strict=True):
        l1, l2, l3 = FINGER_SEGMENTS[name]
        seg = [
            (f"r_{name}_proximal", l1, 0.030),
            (f"r_{name}_middle", l2, 0.015),
            (f"r_{name}_distal", l3, 0.010),
        ]
        for i, (link, length, mass) in enumerate(seg):
            shapes = [box((length, w, w), (length / 2, 0, 0), color=DARK)]
            if i == len(seg) - 1:  # round fingertip: pushes a thin object down, not out
                shapes.append(sphere(w / 2, (length, 0, 0), color=DARK))
            links.append(Link(link, mass, shapes, FRICTION))
            if i == 0:
                joints.append(
                    Joint(
                        f"r_{name}",
                        "revolute",
                        "r_palm",
                        link,
                        (px1 - 0.002, y, 0.002),
                        axis=(0, -1, 0),
                        limit=(0.0, 2.0, 2.0, 4.0),
                    )
                )
            else:
                prev, plen, _ = seg[i - 1]
                joints.append(
                    Joint(
                        f"{link}_joint",
                        "fixed",
                        prev,
                        link,
                        (plen, 0, 0),
                        r=rot("y", -FINGER_BEND[i - 1]),
                    )
                )
    # thumb: rotation about an axis along the palm swings it from the palm plane (pointing to the
    # radial side) to standing out of the palm; flexion then curls it toward the fingers.
    l1, l2 = THUMB_SEGMENTS
    links += [
        Link(
            "r_thumb_metacarpal",
            0.03,
            [box((w, THUMB_META, w), (0, -THUMB_META / 2, 0), color=DARK)],
            FRICTION,
        ),
        Link("r_thumb_proximal", 0.03, [box((w, l1, w), (0, -l1 / 2, 0), color=DARK)], FRICTION),
        Link(
            "r_thumb_distal",
            0.015,
            [box((w, l2, w), (0, -l2 / 2, 0), color=DARK), sphere(w / 2, (0, -l2, 0), color=DARK)],
            FRICTION,
        ),
    ]
    joints += [
        Joint(
            "r_thumb_rot",
            "revolute",
            "r_palm",
            "r_thumb_metacarpal",
            THUMB_BASE,
            axis=(-1, 0, 0),
            limit=(0.0, 1.75, 2.0, 4.0),
        ),
        Joint(
            "r_thumb_flex",
            "revolute",
            "r_thumb_metacarpal",
            "r_thumb_proximal",
            (0, -THUMB_META, 0),
            axis=(0, 0, 1),
            limit=(-0.6, 1.4, 1.5, 4.0),
        ),
        Joint(
            "r_thumb_distal_joint",
            "fixed",
            "r_thumb_proximal",
            "r_thumb_distal",
            (0, -l1, 0),
            r=rot("z", THUMB_BEND),
        ),
    ]
    return links, joints


def body() -> tuple[list[Link], list[Joint]]:
    tx, ty, tz = TORSO_SIZE
    cx, cy, cz = HEAD_CAMERA
    links = [
        Link(
            "base_link",
            25.0,
            [
                box((0.40, 0.40, 0.04), (0, 0, 0.02), color=DARK),
                cyl(0.05, TORSO_Z - 0.04, (0, 0, 0.04 + (TORSO_Z - 0.04) / 2), color=GREY),
            ],
        ),
        Link(
            "torso",
            12.0,
            [box((tx, ty, tz), (TORSO_X, 0, tz / 2)), cyl(0.04, 0.06, (0, 0, tz + 0.03), color=GREY)],
        ),
        Link(
            "head",
            1.5,
            [
                box((0.14, 0.16, 0.15), (0.0, 0, 0.075)),
                box((0.02, 0.12, 0.04), (0.07, 0, 0.085), color=DARK),
            ],
        ),
        Link(
            "head_camera",
            0.05,
            [
                box((0.02, 0.05, 0.025), (-0.01, 0, 0), color=DARK),
                cyl(0.008, 0.006, (0.003, 0, 0), rot("y", math.pi / 2), "lens", collide=False),
            ],
        ),
    ]
    joints = [
        Joint("torso_joint", "fixed", "base_link", "torso", (0, 0, TORSO_Z)),
        Joint("head_joint", "fixed", "torso", "head", (0, 0, tz + 0.06)),
        Joint(
            "head_camera_joint",
            "fixed",
            "head",
            "head_camera",
            (cx, cy, cz - tz - 0.06),
            r=rot("y", HEAD_CAMERA_PITCH),
        ),
    ]
    return links, joints


def build() -> tuple[list[Link], list[Joint]]:
    links, joints = body()
    arm_links, arm_joints = right_arm()
    links += arm_links
    joints += arm_joints

    def rename(n: str) -> str:
        return "l_" + n[2:] if n.startswith("r_") else n

    links += [lk.mirrored(rename(lk.name)) for lk in arm_links]
    joints += [j.mirrored(rename) for j in arm_joints]
    return links, joints


def to_urdf(links: list[Link], joints: list[Joint]) -> str:
    return _urdfgen.to_urdf("skillgraph_humanoid", links, joints, COLORS, "make_urdf.py")


def write(path: Path) -> None:
    path.write_text(to_urdf(*build()))


if __name__ == "__main__":
    out = Path(__file__).resolve().parent / "humanoid.urdf"
    write(out)
    print(f"wrote {out}")
