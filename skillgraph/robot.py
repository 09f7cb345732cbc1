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

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from skillgraph.errors import ProfileError

Vec3 = tuple[float, float, float]


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class Placement(_Strict):
    """A pose in the world: position in metres, roll-pitch-yaw in radians."""

    position: Vec3 = (0.0, 0.0, 0.0)
    rpy: Vec3 = (0.0, 0.0, 0.0)


class HandSpec(_Strict):
    """An end effector: its actuated joints and named postures (one value per joint, radians or m)."""

    joints: list[str] = Field(min_length=1)
    postures: dict[str, list[float]]
    # Link whose contacts with an object count as "in the hand" (palm + fingers); empty = all links
    # below the end-effector frame.
    contact_links: list[str] = []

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
        return self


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

    @cached_property
    def urdf_joints(self) -> dict[str, tuple[str, float, float]]:
        """Non-fixed URDF joints: name -> (type, lower, upper)."""
        return _urdf_joints(self.urdf)

    def has(self, capability: str) -> bool:
        return capability in self.capabilities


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
        raw["urdf"] = str((path.parent / raw["urdf"]).resolve())
    raw["source"] = str(path)
    try:
        profile = RobotProfile.model_validate(raw)
    except ValidationError as e:
        field, problem = _first_error(e)
        raise ProfileError(path, field, problem) from None
    _cross_check(profile, path)
    return profile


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
        for pn, values in hand.postures.items():
            for j, v in zip(hand.joints, values, strict=True):
                _, lo, hi = joints[j]
                if not lo - 1e-9 <= v <= hi + 1e-9:
                    raise ProfileError(
                        path, f"hands.{hn}.postures.{pn}", f"{j}={v} outside [{lo}, {hi}]"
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
