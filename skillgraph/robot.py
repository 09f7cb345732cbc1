"""Robot profiles: what an embodiment is, read from ``profile.toml`` beside its URDF.

A profile names the URDF, the arms (joints, base and end-effector frames), the hands (joints and named
postures), the cameras, the control rate, per-joint motion limits, the home posture, the workspace
the scene is laid out in and the capabilities skills may require. Loading checks the file against the
URDF, so a profile that names a joint or frame the URDF lacks fails at load time with the file, the
field and what was got.
"""

from __future__ import annotations

import math
import tomllib
import xml.etree.ElementTree as ET
from functools import cached_property
from pathlib import Path
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from skillgraph.errors import ProfileError

Vec3 = tuple[float, float, float]


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class Placement(_Strict):
    """A pose in the world: position in metres, roll-pitch-yaw in radians."""

    position: Vec3 = (0.0, 0.0, 0.0)
    rpy: Vec3 = (0.0, 0.0, 0.0)


class GripperSpec(_Strict):
    """A parallel-jaw gripper: jaw opening (m) <-> joint values, linear between closed and open.

    ``closed`` are the joint values with the jaws touching (width 0), ``open`` those at
    ``max_width_m``; ``widths_m`` names postures by jaw opening. Closing postures aim at 0 (past
    contact) so the force-limited fingers squeeze what they hold.
    """

    max_width_m: float = Field(gt=0)
    closed: list[float] = Field(min_length=1, max_length=2)
    open: list[float] = Field(min_length=1, max_length=2)
    widths_m: dict[str, float]

    @model_validator(mode="after")
    def _consistent(self) -> GripperSpec:
        if len(self.closed) != len(self.open):
            raise ValueError(
                f"closed has {len(self.closed)} values and open {len(self.open)}; expected one "
                "per gripper joint in both"
            )
        if "open" not in self.widths_m:
            raise ValueError(f"widths_m must include 'open'; got {sorted(self.widths_m)}")
        for name, w in self.widths_m.items():
            if not 0.0 <= w <= self.max_width_m + 1e-12:
                raise ValueError(
                    f"widths_m.{name} = {w} m is outside [0, max_width_m = {self.max_width_m}]"
                )
        return self

    def joint_values(self, width_m: float) -> list[float]:
        """Joint values (one per gripper joint) that open the jaws to ``width_m`` metres."""
        t = min(max(width_m / self.max_width_m, 0.0), 1.0)
        return [c + t * (o - c) for c, o in zip(self.closed, self.open, strict=True)]

    def width(self, values: list[float]) -> float:
        """Jaw opening (m) of joint values, from the first joint that moves between the ends."""
        for v, c, o in zip(values, self.closed, self.open, strict=True):
            if abs(o - c) > 1e-12:
                return (v - c) / (o - c) * self.max_width_m
        return 0.0


class HandSpec(_Strict):
    """An end effector: its actuated joints and named postures (one value per joint, radians or m).

    A dexterous hand lists ``postures`` directly. A parallel-jaw gripper (1-2 joints) gives a
    ``gripper`` table instead, whose ``widths_m`` become the postures: a skill's posture
    (``side_grasp``, ``lift_up``, ``top_pinch`` and their pre-shapes) maps onto a jaw opening.
    """

    joints: list[str] = Field(min_length=1)
    postures: dict[str, list[float]] = {}
    # Link whose contacts with an object count as "in the hand" (palm + fingers); empty = all links
    # below the end-effector frame.
    contact_links: list[str] = []
    # Fingertip links of force-limited fingers: they yield when pressed, so a grasp may rest
    # them on the table (``Skill.tip_rest_m`` deep in the collision model) as a hand picking up
    # something flat slides its thumb along the table.
    fingertip_links: list[str] = []
    gripper: GripperSpec | None = None

    @model_validator(mode="before")
    @classmethod
    def _postures_from_widths(cls, data):
        """A gripper's postures are its named jaw widths mapped to joint values."""
        if not isinstance(data, dict) or not isinstance(data.get("gripper"), dict):
            return data
        try:
            g = GripperSpec.model_validate(data["gripper"])
        except ValidationError:
            return data  # reported with its field path by the normal validation
        explicit = dict(data.get("postures") or {})
        clash = sorted(set(explicit) & set(g.widths_m))
        if clash:
            return data  # reported by _postures_match_joints
        widths = {n: g.joint_values(w) for n, w in g.widths_m.items()}
        return {**data, "postures": {**explicit, **widths}}

    @model_validator(mode="after")
    def _postures_match_joints(self) -> HandSpec:
        if "open" not in self.postures:
            raise ValueError(f"postures must include 'open'; got {sorted(self.postures)}")
        for name, values in self.postures.items():
            if len(values) != len(self.joints):
                raise ValueError(
                    f"posture {name!r} has {len(values)} values, expected {len(self.joints)} "
                    f"(one per joint of {self.joints})"
                )
        if self.gripper is not None:
            if len(self.joints) > 2 or len(self.gripper.closed) != len(self.joints):
                raise ValueError(
                    f"a gripper has 1-2 joints with one closed/open value each; got joints "
                    f"{self.joints} and closed {self.gripper.closed}"
                )
            for name, w in self.gripper.widths_m.items():
                if self.postures.get(name) != self.gripper.joint_values(w):
                    raise ValueError(
                        f"posture {name!r} is given both in postures and in gripper.widths_m; "
                        "name it in one of them"
                    )
        stray = [t for t in self.fingertip_links if t not in self.contact_links]
        if self.contact_links and stray:
            raise ValueError(f"fingertip_links {stray} are not among the hand's contact_links")
        return self

    @property
    def is_gripper(self) -> bool:
        return self.gripper is not None


class GraspSpec(_Strict):
    """How one skill's grasp sits on an arm's end effector, for reach checks and the expert.

    The grasp puts ``frame``'s origin at the object (``height_m`` above the table top for a typical
    object) with its ``axis_local`` along the world direction ``axis_world``; the rotation about
    that axis (the approach yaw) is free. A symmetric gripper sets ``either_sign``: the opposite
    world direction serves as well.
    """

    frame: str | None = None  # default: the arm's ee_frame
    axis_local: Vec3
    axis_world: Vec3
    either_sign: bool = False
    height_m: float = Field(gt=0)

    @field_validator("axis_local", "axis_world")
    @classmethod
    def _nonzero(cls, v: Vec3) -> Vec3:
        if math.hypot(*v) < 1e-9:
            raise ValueError(f"expected a non-zero direction, got {list(v)}")
        return v


# The grasp conventions of a profile that declares none (the humanoid's, robots/humanoid/README.md):
# the ee frame has +z out of the palm toward the object and +y along the axis of a side-grasped
# can. A side grasp closes 61 mm up the object (half way up a shorter one). A top grasp holds the
# frame 6 cm above the table: a pre-shaped hand's fingers and thumb reach about 5 cm below it.
DEFAULT_GRASPS: dict[str, GraspSpec] = {
    "side": GraspSpec(axis_local=(0, 1, 0), axis_world=(0, 0, -1), either_sign=True, height_m=0.061),
    "top": GraspSpec(axis_local=(0, 0, 1), axis_world=(0, 0, -1), height_m=0.06),
}


class ArmSpec(_Strict):
    """A kinematic chain from ``base_frame`` to ``ee_frame`` with the hand it carries."""

    joints: list[str] = Field(min_length=1)
    base_frame: str
    ee_frame: str  # the grasp frame: origin at the grasp centre, +z out of the palm
    hand: str
    # Joint-space waypoints (this arm's joint order) from home up to a pose above the table.
    # Motions route through them when the straight path from the arm's start is blocked: a
    # hanging arm swung forward sweeps its forearm through the table's edge, and finding the
    # way round by search alone is slow and seed-dependent. Empty: search only.
    ready: list[list[float]] = []
    # Per skill (or per approach, "side" / "top"): how its grasp sits on this end effector.
    # Missing entries fall back to DEFAULT_GRASPS for the skill's approach.
    grasps: dict[str, GraspSpec] = {}

    def grasp(self, skill: str, approach: str) -> GraspSpec:
        """The grasp of ``skill`` (approach ``side`` or ``top``) on this arm's end effector."""
        spec = self.grasps.get(skill) or self.grasps.get(approach) or DEFAULT_GRASPS[approach]
        return spec if spec.frame else spec.model_copy(update={"frame": self.ee_frame})

    @model_validator(mode="after")
    def _ready_matches_joints(self) -> ArmSpec:
        for i, wp in enumerate(self.ready):
            if len(wp) != len(self.joints):
                raise ValueError(
                    f"ready[{i}] has {len(wp)} values, expected {len(self.joints)} (one per joint)"
                )
        return self


class CameraSpec(_Strict):
    """A pinhole camera on a frame of the robot (or ``world``).

    The optical frame follows the ROS convention: +z forward, +x right, +y down, offset from
    ``mount_frame`` by ``offset``.
    """

    mount_frame: str
    offset: Placement = Placement()
    width_px: int = Field(gt=0)
    height_px: int = Field(gt=0)
    fov_y_deg: float = Field(gt=1.0, lt=179.0)
    near_m: float = Field(default=0.05, gt=0.0)
    far_m: float = Field(default=3.0, gt=0.0)
    # "scene": looks at the workspace (planners observe through the first one); "wrist": rides
    # on an arm and looks along its approach.
    role: Literal["scene", "wrist"] = "scene"

    @property
    def fy(self) -> float:
        return 0.5 * self.height_px / math.tan(math.radians(self.fov_y_deg) / 2)


class JointLimits(_Strict):
    """Motion limits used by the smoother: rad/s, rad/s^2, rad/s^3 (m for prismatic joints)."""

    velocity: float = Field(gt=0)
    acceleration: float = Field(gt=0)
    jerk: float = Field(gt=0)


class LimitsSpec(_Strict):
    default: JointLimits
    joints: dict[str, JointLimits] = {}


class Workspace(_Strict):
    """The table region (world frame, metres) where scenes place objects."""

    x_m: tuple[float, float]
    y_m: tuple[float, float]
    table_height_m: float = Field(gt=0)
    # Where the human hand waits for handovers, relative to the table region.
    handover_xy_m: tuple[float, float] | None = None

    @field_validator("x_m", "y_m")
    @classmethod
    def _ordered(cls, v: tuple[float, float]) -> tuple[float, float]:
        if not v[0] < v[1]:
            raise ValueError(f"expected [low, high] with low < high, got {list(v)}")
        return v


class RobotProfile(_Strict):
    """A validated robot profile. Build with :func:`load_profile`."""

    name: str
    description: str = ""
    urdf: Path  # resolved to an absolute path at load time
    base: Placement = Placement()
    control_rate_hz: float = Field(gt=0)
    capabilities: list[str] = []
    arms: dict[str, ArmSpec] = Field(min_length=1)
    hands: dict[str, HandSpec] = Field(min_length=1)
    cameras: dict[str, CameraSpec] = Field(min_length=1)
    limits: LimitsSpec
    home: dict[str, float] = {}
    workspace: Workspace
    source: Path | None = None  # the profile.toml it came from
    # The URDF as written when it had package:// references: ``urdf`` is then a resolved copy.
    urdf_original: Path | None = None

    @model_validator(mode="after")
    def _hands_exist(self) -> RobotProfile:
        for arm_name, arm in self.arms.items():
            if arm.hand not in self.hands:
                raise ValueError(
                    f"arms.{arm_name}.hand: {arm.hand!r} is not a hand; hands: {sorted(self.hands)}"
                )
        return self

    def joint_limits(self, joint: str) -> JointLimits:
        return self.limits.joints.get(joint, self.limits.default)

    def hand_of(self, arm: str) -> HandSpec:
        """The hand ``arm`` carries."""
        return self.hands[self.arms[arm].hand]

    @cached_property
    def urdf_joints(self) -> dict[str, tuple[str, float, float]]:
        """Non-fixed URDF joints: name -> (type, lower, upper)."""
        return _urdf_joints(self.urdf)

    def has(self, capability: str) -> bool:
        return capability in self.capabilities

    @property
    def scene_camera(self) -> str:
        """The camera planners observe through: the first with role "scene" (else the first)."""
        scene = [n for n, c in self.cameras.items() if c.role == "scene"]
        return (scene or list(self.cameras))[0]


def _urdf_joints(urdf: Path) -> dict[str, tuple[str, float, float]]:
    root = ET.parse(urdf).getroot()
    out = {}
    for j in root.iter("joint"):
        kind = j.get("type", "")
        if kind in ("fixed", "floating", "planar"):
            continue
        lim = j.find("limit")
        lo = float(lim.get("lower", "-inf")) if lim is not None else -math.inf
        hi = float(lim.get("upper", "inf")) if lim is not None else math.inf
        if kind == "continuous":
            lo, hi = -math.inf, math.inf
        out[j.get("name")] = (kind, lo, hi)
    return out


def _urdf_frames(urdf: Path) -> set[str]:
    root = ET.parse(urdf).getroot()
    return {link.get("name") for link in root.iter("link")} | {
        j.get("name") for j in root.iter("joint")
    }


def _first_error(err: ValidationError) -> tuple[str, str]:
    e = err.errors()[0]
    field = ".".join(str(p) for p in e["loc"]) or "(top level)"
    got = e.get("input")
    shown = repr(got) if not isinstance(got, dict) else "a table"
    msg = e["msg"].removeprefix("Value error, ")
    return field, f"{msg} (got {shown})"


def load_profile(path: str | Path) -> RobotProfile:
    """Read, validate and cross-check a ``profile.toml`` against its URDF.

    Raises:
        ProfileError: naming the file, the field and the value that is wrong.
    """
    path = Path(path).resolve()
    if path.is_dir():
        path = path / "profile.toml"
    if not path.is_file():
        raise ProfileError(path, "(file)", "no such profile file")
    try:
        raw = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as e:
        raise ProfileError(path, "(syntax)", str(e)) from None
    if isinstance(raw.get("urdf"), str):
        raw.update(_resolve_urdf(path, raw["urdf"]))
    raw["source"] = str(path)
    try:
        profile = RobotProfile.model_validate(raw)
    except ValidationError as e:
        field, problem = _first_error(e)
        raise ProfileError(path, field, problem) from None
    _cross_check(profile, path)
    return profile


def _resolve_urdf(path: Path, urdf: str) -> dict[str, str]:
    """The ``urdf`` field as a file: relative to the profile, or ``package://`` (ROS style).

    A URDF that names its meshes with ``package://`` is replaced by a resolved copy (absolute
    paths) that Pinocchio, placo and PyBullet all read; ``urdf_original`` keeps the one named.
    """
    from skillgraph.profiles.packages import PackageNotFound, resolve_package_uri, resolved_copy

    try:
        target = resolve_package_uri(urdf) if urdf.startswith("package://") else None
    except PackageNotFound as e:
        raise ProfileError(path, "urdf", str(e)) from None
    target = target or (path.parent / urdf).resolve()
    if not target.is_file():
        return {"urdf": str(target)}  # reported by _cross_check
    try:
        copy = resolved_copy(target)
    except PackageNotFound as e:
        raise ProfileError(path, "urdf", f"{target.name}: {e}") from None
    if copy == target:
        return {"urdf": str(target)}
    return {"urdf": str(copy), "urdf_original": str(target)}


def _cross_check(p: RobotProfile, path: Path) -> None:
    if not p.urdf.is_file():
        raise ProfileError(path, "urdf", f"file not found: {p.urdf}")
    try:
        joints = p.urdf_joints
        frames = _urdf_frames(p.urdf)
    except ET.ParseError as e:
        raise ProfileError(path, "urdf", f"not valid XML: {e}") from None

    def need_joint(field: str, name: str) -> None:
        if name not in joints:
            raise ProfileError(path, field, f"{name!r} is not a movable joint of {p.urdf.name}")

    def need_frame(field: str, name: str) -> None:
        if name != "world" and name not in frames:
            raise ProfileError(path, field, f"{name!r} is not a link or joint of {p.urdf.name}")

    for an, arm in p.arms.items():
        for i, j in enumerate(arm.joints):
            need_joint(f"arms.{an}.joints[{i}]", j)
        need_frame(f"arms.{an}.base_frame", arm.base_frame)
        need_frame(f"arms.{an}.ee_frame", arm.ee_frame)
        for gn, g in arm.grasps.items():
            if g.frame is not None:
                need_frame(f"arms.{an}.grasps.{gn}.frame", g.frame)
        for i, wp in enumerate(arm.ready):
            for j, v in zip(arm.joints, wp, strict=True):
                _, lo, hi = joints[j]
                if not lo - 1e-9 <= v <= hi + 1e-9:
                    raise ProfileError(path, f"arms.{an}.ready[{i}]", f"{j}={v} outside [{lo}, {hi}]")
    for hn, hand in p.hands.items():
        for i, j in enumerate(hand.joints):
            need_joint(f"hands.{hn}.joints[{i}]", j)
        for link in hand.contact_links:
            need_frame(f"hands.{hn}.contact_links", link)
        for link in hand.fingertip_links:
            need_frame(f"hands.{hn}.fingertip_links", link)
        for pn, values in hand.postures.items():
            for j, v in zip(hand.joints, values, strict=True):
                _, lo, hi = joints[j]
                if not lo - 1e-9 <= v <= hi + 1e-9:
                    where = "gripper.widths_m" if pn in getattr(hand.gripper, "widths_m", {}) else "postures"
                    raise ProfileError(
                        path, f"hands.{hn}.{where}.{pn}", f"{j}={v} outside [{lo}, {hi}]"
                    )
    for cn, cam in p.cameras.items():
        need_frame(f"cameras.{cn}.mount_frame", cam.mount_frame)
    for j in p.limits.joints:
        need_joint("limits.joints", j)
    for j, v in p.home.items():
        need_joint("home", j)
        _, lo, hi = joints[j]
        if not lo - 1e-9 <= v <= hi + 1e-9:
            raise ProfileError(path, f"home.{j}", f"{v} outside the joint limits [{lo}, {hi}]")
