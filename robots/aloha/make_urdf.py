"""Write ``aloha.urdf`` from the dimensions below: ``python robots/aloha/make_urdf.py``.

An ALOHA-style bimanual station: two ViperX-300-6DoF-class arms on pedestals at the left and
right ends of the table, facing each other across it, with parallel-jaw grippers; a central
("high") RGB camera on a mast behind the table and a camera on each wrist. World = ``base_link``
on the floor: +x away from the mast across the table, +y left, +z up.

The arm's joint layout, link offsets and joint limits follow the published ViperX 300 6DoF
kinematics (README.md gives the source); the geometry is primitives sized to the real links.
Both arms are the same arm (``robots/_arm6.py``), turned to face each other.

All lengths in metres, masses in kilograms, angles in radians.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from _arm6 import ArmDims, arm  # noqa: E402
from _urdfgen import Joint, Link, box, cyl, rot, to_urdf  # noqa: E402

TABLE_Z = 0.75  # the arms' bases sit at table height
ARM_X = 0.40  # both arms at this x ...
ARM_Y = 0.48  # ... and y = -ARM_Y (right, facing +y) / +ARM_Y (left, facing -y)
CAMERA = (0.0, 0.0, 1.40)  # central camera optical centre, on the mast behind the table
CAMERA_PITCH = math.radians(55.0)

# ViperX 300 6DoF: waist axis -> shoulder axis 0.12705 m up (0.079 + 0.04805); shoulder -> elbow
# (0.05955, 0, 0.300); elbow -> forearm roll 0.200 along x; -> wrist angle 0.100; -> wrist rotate
# 0.069744; the jaws' centre about 0.107 beyond the wrist-rotate joint. Limits (rad) as published.
DIMS = ArmDims(
    shoulder_z=0.12705,
    upper_arm=(0.05955, 0.300),
    forearm_roll_x=0.200,
    wrist_x=0.100,
    wrist_roll_x=0.069744,
    palm_x=0.066,
    finger_length=0.060,
    grasp_x=0.105,
    finger_stroke_m=0.042,
    radius=0.030,
    limits={
        "waist": (-3.14158, 3.14158),
        "shoulder": (-1.85005, 1.25664),
        "elbow": (-1.76278, 1.6057),
        "forearm_roll": (-3.14158, 3.14158),
        "wrist_pitch": (-1.8675, 2.23402),
        "wrist_roll": (-3.14158, 3.14158),
    },
    efforts={
        "waist": 10,
        "shoulder": 20,
        "elbow": 15,
        "forearm_roll": 2,
        "wrist_pitch": 5,
        "wrist_roll": 1,
    },
    finger_effort=20.0,
    wrist_camera=True,
)

COLORS = {
    "body": (0.12, 0.12, 0.13, 1.0),
    "dark": (0.08, 0.08, 0.09, 1.0),
    "grey": (0.55, 0.57, 0.60, 1.0),
    "finger": (0.30, 0.31, 0.33, 1.0),
    "lens": (0.05, 0.25, 0.55, 1.0),
    "marker": (0.9, 0.2, 0.2, 1.0),
}


def body() -> tuple[list[Link], list[Joint]]:
    cx, cy, cz = CAMERA
    ped = TABLE_Z - 0.04
    links = [
        Link(
            "base_link",
            30.0,
            [
                box((0.30, 0.30, 0.04), (cx - 0.10, 0, 0.02), color="grey"),
                cyl(0.025, cz + 0.05 - 0.04, (cx - 0.10, 0, 0.04 + (cz + 0.01) / 2), color="grey"),
                box((0.14, 0.04, 0.04), (cx - 0.05, 0, cz + 0.07), color="grey"),
                # pedestals under the arms, standing just beyond the table's ends
                box((0.16, 0.16, 0.04), (ARM_X, -ARM_Y, 0.02), color="grey"),
                cyl(0.05, ped, (ARM_X, -ARM_Y, 0.04 + ped / 2), color="grey"),
                box((0.16, 0.16, 0.04), (ARM_X, ARM_Y, 0.02), color="grey"),
                cyl(0.05, ped, (ARM_X, ARM_Y, 0.04 + ped / 2), color="grey"),
            ],
        ),
        Link(
            "high_camera",
            0.05,
            [
                box((0.02, 0.09, 0.025), (-0.01, 0, 0), color="dark"),
                cyl(0.009, 0.006, (0.003, 0, 0), rot("y", math.pi / 2), "lens", collide=False),
            ],
        ),
    ]
    joints = [
        Joint(
            "high_camera_joint", "fixed", "base_link", "high_camera", CAMERA, rot("y", CAMERA_PITCH)
        ),
    ]
    return links, joints


def build() -> tuple[list[Link], list[Joint]]:
    links, joints = body()
    for prefix, y, yaw in (("r_", -ARM_Y, math.pi / 2), ("l_", ARM_Y, -math.pi / 2)):
        lk, jt = arm(prefix, "base_link", (ARM_X, y, TABLE_Z), yaw, DIMS)
        links += lk
        joints += jt
    return links, joints


def urdf_text() -> str:
    return to_urdf("skillgraph_aloha", *build(), COLORS, "make_urdf.py")


if __name__ == "__main__":
    out = Path(__file__).resolve().parent / "aloha.urdf"
    out.write_text(urdf_text())
    print(f"wrote {out}")
