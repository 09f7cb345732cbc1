"""Scaffold a ``profile.toml`` from a URDF, for the user to finish and then ``robots check``.

What the URDF tells is filled in: the movable joints and their limits, the arm chain (root to the
chosen end-effector frame), the gripper (the movable joints beyond the arm chain, mapped from
closed = lower limit to open = upper limit), the grasp axes from the direction the jaws move,
candidate end-effector frames (leaf links and links named like tool/ee/grasp/tcp/hand) and
candidate camera frames (links named like camera/cam/optical). What it cannot tell (the home
posture, the workspace, where the camera is, the smoother's limits) gets a sensible guess and a
``TODO`` comment. An existing file is never overwritten.
"""

from __future__ import annotations

import math
import os
import re
import tempfile
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import NamedTuple

import numpy as np

from skillgraph.errors import SkillGraphError

EE_WORDS = re.compile(r"(tcp|tool|grasp|ee|end_?effector|hand|gripper)", re.IGNORECASE)
CAMERA_WORDS = re.compile(r"(camera|cam|optical|rgb)", re.IGNORECASE)


class ScaffoldError(SkillGraphError):
    """The scaffold cannot be written (file exists, URDF unreadable)."""

    exit_code = 4


class UrdfJoint(NamedTuple):
    name: str
    kind: str
    parent: str
    child: str
    lower: float
    upper: float
    velocity: float
    axis: tuple[float, float, float]


class UrdfTree(NamedTuple):
    root: str
    links: list[str]
    joints: dict[str, UrdfJoint]  # by name, all (fixed included)
    parent_joint: dict[str, str]  # child link -> joint name

    def chain(self, link: str) -> list[UrdfJoint]:
        """Movable joints from the root down to ``link``."""
        out = []
        while link in self.parent_joint:
            j = self.joints[self.parent_joint[link]]
            if j.kind not in ("fixed",):
                out.append(j)
            link = j.parent
        return out[::-1]

    @property
    def movable(self) -> list[UrdfJoint]:
        return [j for j in self.joints.values() if j.kind != "fixed"]


def read_urdf(path: Path) -> UrdfTree:
    """Links, joints (type, limits, axis) and the tree of a URDF file.

    Raises:
        ScaffoldError: If the file is missing or not a URDF.

    """
    try:
        root = ET.parse(path).getroot()
    except (OSError, ET.ParseError) as e:
        raise ScaffoldError(f"{path}: cannot read the URDF: {e}") from None
    links = [lk.get("name") for lk in root.iter("link")]
    joints, parent_joint = {}, {}
    for j in root.iter("joint"):
        lim = j.find("limit")
        axis = j.find("axis")
        kind = j.get("type", "fixed")
        lo = float(lim.get("lower", "-inf")) if lim is not None else -math.inf
        hi = float(lim.get("upper", "inf")) if lim is not None else math.inf
        if kind == "continuous":
            lo, hi = -math.pi, math.pi
        vel = float(lim.get("velocity", "1.0")) if lim is not None else 1.0
        ax = tuple(
            float(v) for v in (axis.get("xyz", "1 0 0") if axis is not None else "1 0 0").split()
        )
        uj = UrdfJoint(
            j.get("name"),
            kind,
            j.find("parent").get("link"),
            j.find("child").get("link"),
            lo,
            hi,
            vel,
            ax,
        )
        joints[uj.name] = uj
        parent_joint[uj.child] = uj.name
    roots = [lk for lk in links if lk not in parent_joint]
    if len(roots) != 1:
        raise ScaffoldError(f"{path}: expected one root link, found {roots}")
    return UrdfTree(roots[0], links, joints, parent_joint)


def ee_candidates(tree: UrdfTree) -> list[str]:
    """Links a gripper's grasp frame may be: named like tool/tcp/grasp/ee first, then leaves."""
    parents = {j.parent for j in tree.joints.values()}
    leaves = [lk for lk in tree.links if lk not in parents and tree.chain(lk)]
    named = [lk for lk in tree.links if EE_WORDS.search(lk) and tree.chain(lk)]

    def rank(lk: str) -> tuple:
        m = EE_WORDS.search(lk)
        word = m.group(1).lower() if m else ""
        order = ["tcp", "grasp", "ee", "end_effector", "endeffector", "tool", "hand", "gripper"]
        return (order.index(word) if word in order else len(order), lk not in leaves, lk)

    return sorted(dict.fromkeys(named + leaves), key=rank)


def camera_candidates(tree: UrdfTree) -> list[str]:
    return [lk for lk in tree.links if CAMERA_WORDS.search(lk)]


def _jaw_axis_in_ee(urdf: Path, ee: str, gripper: list[UrdfJoint]) -> np.ndarray | None:
    """Return the direction the first gripper joint moves, in the end-effector frame (q = 0)."""
    if not gripper or gripper[0].kind != "prismatic":
        return None
    import pinocchio as pin

    from skillgraph.profiles.packages import resolved_copy

    model = pin.buildModelFromUrdf(str(resolved_copy(urdf)))
    data = model.createData()
    pin.framesForwardKinematics(model, data, pin.neutral(model))
    jid = model.getJointId(gripper[0].name)
    r_joint = data.oMi[jid].rotation
    r_ee = data.oMf[model.getFrameId(ee)].rotation
    return r_ee.T @ r_joint @ np.array(gripper[0].axis)


def _fmt(v: float) -> str:
    return f"{v:.6g}" if math.isfinite(v) else ("inf" if v > 0 else "-inf")


def _list(values) -> str:
    return "[" + ", ".join(f'"{v}"' if isinstance(v, str) else _fmt(v) for v in values) + "]"


def scaffold_text(name: str, urdf: Path, urdf_ref: str, ee: str | None = None) -> str:
    """Write the ``profile.toml`` text for ``urdf`` (``urdf_ref``: how the profile names it)."""
    tree = read_urdf(urdf)
    ees = ee_candidates(tree)
    if not ees:
        raise ScaffoldError(f"{urdf}: no link below a movable joint to use as end effector")
    ee = ee or ees[0]
    arm = tree.chain(ee)
    # the gripper: movable joints off the arm chain, hanging below the arm's last joint
    arm_names = {j.name for j in arm}
    below = {arm[-1].child} if arm else set()
    changed = True
    while changed:
        changed = False
        for j in tree.joints.values():
            if j.parent in below and j.child not in below:
                below.add(j.child)
                changed = True
    grip = [j for j in tree.movable if j.name not in arm_names and j.parent in below][:2]
    cams = camera_candidates(tree)
    reach = sum(float(np.linalg.norm(_origin(urdf, j.name))) for j in arm) or 0.8
    lines = [
        f"# Profile for {name}, scaffolded by `skillgraph robots new` from {urdf.name}.",
        "# Finish every TODO, then run `skillgraph robots check <this file>`.",
        "# Conventions: world +x toward the table, +y left, +z up; the arm's ee_frame (grasp",
        "# frame) has +z out of the palm toward the object and +y along a side-grasped can's axis",
        "# (jaws closing along x); declare [arms.right.grasps.*] where the URDF's frame differs.",
        "",
        f'name = "{name}"',
        f'description = "{name} (from {urdf.name})"  # TODO: one line about the robot',
        f'urdf = "{urdf_ref}"',
        "control_rate_hz = 240",
        f"capabilities = {_list(['parallel_gripper'] if grip else [])}"
        "  # TODO: what skills may require",
        "",
        "# TODO: where the robot stands. Its base on a 0.75 m table top, facing +x.",
        "[base]",
        "position = [0.0, 0.0, 0.75]",
        "rpy = [0.0, 0.0, 0.0]",
        "",
        "# TODO: the arm's name must be right or left (skills take arm = right | left).",
        f"# End-effector candidates (named like tool/ee/grasp, or leaves): {', '.join(ees[:8])}",
        "[arms.right]",
        f"joints = {_list(j.name for j in arm)}",
        f'base_frame = "{tree.root}"',
        f'ee_frame = "{ee}"',
        'hand = "right"',
        "",
    ]
    axis = _jaw_axis_in_ee(urdf, ee, grip)
    if axis is not None and abs(axis[1]) > 0.9:
        lines += [
            f"# {ee}'s jaws move along its y, so its x runs along a side-grasped can's axis.",
            "[arms.right.grasps.side]",
            "axis_local = [1.0, 0.0, 0.0]",
            "axis_world = [0.0, 0.0, -1.0]",
            "either_sign = true",
            "height_m = 0.06",
            "",
        ]
    if axis is not None:
        lines += [
            "[arms.right.grasps.top]  # TODO: the ee frame's height above the table in a top grasp",
            "axis_local = [0.0, 0.0, 1.0]",
            "axis_world = [0.0, 0.0, -1.0]",
            "height_m = 0.03",
            "",
        ]
    lines += ["[hands.right]"]
    if grip:
        lo = [j.lower for j in grip]
        hi = [j.upper for j in grip]
        width = (
            sum(abs(h - lo_) for lo_, h in zip(lo, hi, strict=True))
            if all(j.kind == "prismatic" for j in grip)
            else 0.08
        )
        lines += [
            f"joints = {_list(j.name for j in grip)}",
            "contact_links = []  # TODO: palm and finger links (empty: every link below the ee)",
            "",
            "# TODO: check the jaw opening; closed = the lower limits, open = the upper ones.",
            "[hands.right.gripper]",
            f"max_width_m = {_fmt(width)}",
            f"closed = {_list(lo)}",
            f"open = {_list(hi)}",
            f"widths_m = {{ open = {_fmt(width)}, side_open = {_fmt(width)}, side_grasp = 0.0, "
            f"top_open = {_fmt(width)}, lift_up = 0.0, pinch_open = {_fmt(width / 2)}, "
            "top_pinch = 0.0 }",
            "",
        ]
    else:
        last = arm[-1]
        lines += [
            "# TODO: this URDF has no gripper joints. A hand needs at least one: add a gripper to",
            f"# the URDF. Until then the last arm joint ({last.name}) stands in, with one posture.",
            f"joints = {_list([last.name])}",
            f"postures = {{ open = [{_fmt(min(max(0.0, last.lower), last.upper))}] }}",
            "",
        ]
    lines += [
        f"# Camera frame candidates: {', '.join(cams) or '(none in the URDF)'}",
        "# TODO: the optical frame (+z forward, +x right, +y down) in the mount frame.",
        "[cameras.scene]",
    ]
    if cams:
        lines += [
            f'mount_frame = "{cams[0]}"',
            "offset = { position = [0.0, 0.0, 0.0], rpy = [0.0, 0.0, 0.0] }",
        ]
    else:
        # behind and above the base, looking 60 deg down at the workspace's middle
        r, p, y = _looking_down_rpy(math.radians(60))
        lines += [
            'mount_frame = "world"',
            f"offset = {{ position = [-0.25, 0.0, {0.75 + 0.6 * reach:.3g}], "
            f"rpy = [{r:.6f}, {p:.6f}, {y:.6f}] }}",
        ]
    lines += [
        "width_px = 640",
        "height_px = 480",
        "fov_y_deg = 60.0",
        "",
        "# TODO: the smoother's limits (rad/s, rad/s^2, rad/s^3); half the slowest URDF velocity.",
        "[limits.default]",
        f"velocity = {_fmt(0.5 * min((j.velocity for j in arm), default=1.0))}",
        "acceleration = 4.0",
        "jerk = 40.0",
        "",
        "# TODO: a home posture out of the camera's view of the table (0 where inside the limits).",
        "[home]",
    ]
    for j in arm + grip:
        v = j.upper if j in grip else min(max(0.0, j.lower), j.upper)
        if j not in grip and not j.lower < 0.0 < j.upper:
            v = 0.5 * (j.lower + j.upper)
        lines.append(f"{j.name} = {_fmt(v)}")
    x0, x1 = 0.30 * reach, 0.65 * reach
    lines += [
        "",
        "# TODO: the table region objects stand in (world frame, m) and the table's height.",
        "[workspace]",
        f"x_m = [{x0:.2f}, {x1:.2f}]",
        f"y_m = [{-0.35 * reach:.2f}, {0.35 * reach:.2f}]",
        "table_height_m = 0.75",
        "",
    ]
    return "\n".join(lines)


def _looking_down_rpy(pitch: float) -> tuple[float, float, float]:
    """Roll-pitch-yaw of an optical frame looking along +x world, ``pitch`` below horizontal."""
    import pinocchio as pin

    z = np.array([math.cos(pitch), 0.0, -math.sin(pitch)])
    x = np.array([0.0, -1.0, 0.0])
    rot = np.column_stack([x, np.cross(z, x), z])
    return tuple(float(v) for v in pin.rpy.matrixToRpy(rot))


def _origin(urdf: Path, joint: str) -> np.ndarray:
    for j in ET.parse(urdf).getroot().iter("joint"):
        if j.get("name") == joint:
            o = j.find("origin")
            return np.array(
                [float(v) for v in (o.get("xyz", "0 0 0") if o is not None else "0 0 0").split()]
            )
    return np.zeros(3)


def scaffold(
    name: str, urdf: str | Path, out_dir: str | Path | None = None, ee: str | None = None
) -> Path:
    """Write ``out_dir/profile.toml`` (default ``./name/``) for ``urdf``; returns its path.

    The profile names the URDF by a path relative to ``out_dir``.

    Raises:
        ScaffoldError: If ``profile.toml`` already exists there, or the URDF cannot be read.

    """
    urdf = Path(urdf).resolve()
    if not urdf.is_file():
        raise ScaffoldError(f"{urdf}: no such URDF file")
    out = Path(out_dir if out_dir is not None else name).resolve()
    target = out / "profile.toml"
    if target.exists():
        raise ScaffoldError(f"{target} already exists; not overwritten (pass another --out)")
    text = scaffold_text(name, urdf, os.path.relpath(urdf, out), ee)
    out.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=out, suffix=".toml.tmp")
    try:
        with os.fdopen(fd, "w") as f:
            f.write(text)
        os.link(tmp, target)  # fails if the file appeared meanwhile: never overwrite
    except FileExistsError:
        raise ScaffoldError(f"{target} already exists; not overwritten") from None
    finally:
        os.unlink(tmp)
    return target
