"""Write ``desktop.urdf`` from the dimensions below: ``python robots/desktop/make_urdf.py``.

A desktop dual-arm manipulator: two 6-DoF arms with parallel-jaw grippers on low pedestals at the
near edge of the table, and an RGB camera on a mast looking down at the workspace from above.
World = ``base_link`` on the floor: +x toward the table, +y left, +z up. Both arms are built from
the same description (``robots/_arm6.py``) and face +x: a parallel gripper is symmetric, so the
left arm is a copy of the right one shifted in y (not a mirror image), and the same joint values
give the same pose 0.5 m apart.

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
ARM_Y = 0.25  # arm bases at y = -ARM_Y (right) and +ARM_Y (left)
ARM_X = 0.05
CAMERA = (0.30, 0.0, 1.50)  # overhead camera optical centre
CAMERA_PITCH = math.radians(70.0)  # looks down by this much (90 = straight down)

DIMS = ArmDims(
    shoulder_z=0.11,
    upper_arm=(0.03, 0.28),
    forearm_roll_x=0.10,
    wrist_x=0.17,
    wrist_roll_x=0.06,
    palm_x=0.055,
    finger_length=0.060,
    grasp_x=0.095,
    finger_stroke_m=0.045,
    radius=0.035,
    limits={
        "waist": (-2.9, 2.9),
        "shoulder": (-1.9, 1.9),
        "elbow": (-1.9, 2.4),
        "forearm_roll": (-3.0, 3.0),
        "wrist_pitch": (-2.0, 2.0),
        "wrist_roll": (-3.0, 3.0),
    },
    efforts={
        "waist": 40,
        "shoulder": 60,
        "elbow": 40,
        "forearm_roll": 15,
        "wrist_pitch": 15,
        "wrist_roll": 10,
    },
)

COLORS = {
    "body": (0.86, 0.87, 0.90, 1.0),
    "dark": (0.15, 0.15, 0.17, 1.0),
    "grey": (0.55, 0.57, 0.60, 1.0),
    "finger": (0.25, 0.27, 0.30, 1.0),
    "lens": (0.05, 0.25, 0.55, 1.0),
    "marker": (0.9, 0.2, 0.2, 1.0),
}


def body() -> tuple[list[Link], list[Joint]]:
    cx, cy, cz = CAMERA
    mast_x = -0.12
    links = [
        Link(
            "base_link",
            30.0,
            [
                box((0.30, 0.80, 0.04), (0.0, 0, 0.02), color="dark"),
                # pedestals under the arms, up to table height
                cyl(
                    0.06, TABLE_Z - 0.04, (ARM_X, -ARM_Y, 0.04 + (TABLE_Z - 0.04) / 2), color="grey"
                ),
                cyl(
                    0.06, TABLE_Z - 0.04, (ARM_X, ARM_Y, 0.04 + (TABLE_Z - 0.04) / 2), color="grey"
                ),
                # camera mast behind the arms and a boom forward over the table
                cyl(
                    0.025,
                    cz + 0.05 - 0.04,
                    (mast_x, 0, 0.04 + (cz + 0.05 - 0.04) / 2),
                    color="grey",
                ),
                box(
                    (cx - mast_x + 0.04, 0.04, 0.04),
                    ((cx + mast_x) / 2, 0, cz + 0.07),
                    color="grey",
                ),
            ],
        ),
        Link(
            "overhead_camera",
            0.05,
            [
                box((0.02, 0.06, 0.03), (-0.01, 0, 0), color="dark"),
                cyl(0.009, 0.006, (0.003, 0, 0), rot("y", math.pi / 2), "lens", collide=False),
            ],
        ),
    ]
    joints = [
        Joint(
            "overhead_camera_joint",
            "fixed",
            "base_link",
            "overhead_camera",
            CAMERA,
            rot("y", CAMERA_PITCH),
        ),
    ]
    return links, joints


def build() -> tuple[list[Link], list[Joint]]:
    links, joints = body()
    for prefix, y in (("r_", -ARM_Y), ("l_", ARM_Y)):
        lk, jt = arm(prefix, "base_link", (ARM_X, y, TABLE_Z), 0.0, DIMS)
        links += lk
        joints += jt
    return links, joints


def urdf_text() -> str:
    return to_urdf("skillgraph_desktop", *build(), COLORS, "make_urdf.py")


if __name__ == "__main__":
    out = Path(__file__).resolve().parent / "desktop.urdf"
    out.write_text(urdf_text())
    print(f"wrote {out}")
