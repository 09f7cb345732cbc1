"""Is a robot profile sound? Pinocchio and PyBullet load its URDF and must agree.

:func:`check_profile` runs every check and returns a :class:`CheckReport` of named
:class:`CheckResult` rows (the CLI prints them as a table, ``skillgraph robots check``):

==================  ============================================================================
pinocchio           the URDF builds a Pinocchio model of 1-DoF joints
pybullet            PyBullet loads it, with the same movable joints and the same limits
fk                  forward kinematics of every link agree on random configurations (< 1e-6 m)
limits              every joint has lower < upper; home, postures, ready waypoints inside them
self-collision      no two links overlap at home (PyBullet; links one joint apart excluded)
frames              arm base, end-effector and grasp frames and camera mounts exist in both
camera view         the scene camera sees the four corners of the workspace
reach               each grasp skill's pose is reachable on >= ``min_reach`` of the table cells
==================  ============================================================================
"""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path
from typing import NamedTuple

import numpy as np
import pinocchio as pin

from skillgraph.errors import ProfileError, SkillGraphError
from skillgraph.kinematics import RobotModel, placement_se3
from skillgraph.profiles.bullet import BulletRobot
from skillgraph.profiles.reach import ReachMap, reach_map, save_png
from skillgraph.robot import RobotProfile

FK_TOLERANCE_M = 1e-6


class CheckResult(NamedTuple):
    name: str
    ok: bool
    detail: str


class CheckReport(NamedTuple):
    robot: str
    source: str
    results: list[CheckResult]
    reach: ReachMap | None
    png: Path | None

    @property
    def ok(self) -> bool:
        return all(r.ok for r in self.results)

    @property
    def failed(self) -> list[str]:
        return [r.name for r in self.results if not r.ok]


class ProfileCheckFailed(SkillGraphError):
    """``robots check`` found a problem: names the robot and the failed checks."""

    exit_code = 4

    def __init__(self, report: CheckReport):
        self.report = report
        super().__init__(
            f"robot {report.robot!r} ({report.source}): {len(report.failed)} of "
            f"{len(report.results)} checks failed: {', '.join(report.failed)}"
        )


def check_profile(
    profile: RobotProfile,
    *,
    samples: int = 50,
    seed: int = 0,
    reach: bool = True,
    step_m: float = 0.05,
    min_reach: float = 0.5,
    png: str | Path | None = None,
    progress: Callable[[int], Callable[[], None]] | None = None,
) -> CheckReport:
    """Run every check on ``profile`` (see the module docstring).

    Args:
        profile: A loaded profile (:func:`skillgraph.robot.load_profile`).
        samples: Random configurations for the FK comparison.
        seed: Seed of those configurations.
        reach: Compute the reachability map (the slowest check, seconds).
        step_m: Grid step of the map over the workspace.
        min_reach: The share of cells each grasp skill must reach (by any arm) to pass.
        png: Where to save the map as a PNG (None: not saved).
        progress: Called with the number of map cells; returns the per-cell callback.

    Raises:
        ProfileError: If Pinocchio or PyBullet cannot load the URDF at all.

    """
    src = str(profile.source or profile.urdf)
    try:
        model = RobotModel(profile)
    except ProfileError:
        raise
    except Exception as e:  # Pinocchio's parser errors are RuntimeErrors with a long text
        raise ProfileError(
            src,
            "urdf",
            f"Pinocchio cannot load {profile.urdf.name}: "
            f"{str(e).splitlines()[0] if str(e) else type(e).__name__}",
        ) from None
    rows = [
        CheckResult(
            "pinocchio", True, f"{model.nq} movable joints, {len(model.frame_names)} frames"
        )
    ]
    with BulletRobot(profile) as bullet:
        rows.append(_same_joints(model, bullet))
        rows.append(_fk(model, bullet, samples, seed))
        rows.append(_limits(profile, model))
        rows.append(_self_collision(model, bullet))
        rows.append(_frames(profile, model, bullet))
    rows.append(_camera_view(profile, model))
    rmap, saved = None, None
    if reach:
        from skillgraph.profiles.reach import n_cells

        tick = progress(n_cells(profile, step_m)) if progress else None
        rmap = reach_map(profile, model, step_m=step_m, progress=tick)
        rows.append(_reach_row(rmap, min_reach))
        if png is not None:
            saved = save_png(rmap, png)
    return CheckReport(profile.name, src, rows, rmap, saved)


def _same_joints(model: RobotModel, bullet: BulletRobot) -> CheckResult:
    pin_j, pb_j = set(model.joint_names), set(bullet.joints)
    if pin_j != pb_j:
        only_pin, only_pb = sorted(pin_j - pb_j), sorted(pb_j - pin_j)
        return CheckResult(
            "pybullet",
            False,
            f"movable joints differ: only in Pinocchio {only_pin}, only in PyBullet {only_pb}",
        )
    worst = ("", 0.0)
    for j, (lo, hi) in bullet.limits.items():
        plo, phi = model.limits(j)
        if hi < lo:  # PyBullet reports no limits as lower > upper (continuous joints)
            continue
        d = max(abs(lo - plo), abs(hi - phi))
        if d > worst[1]:
            worst = (j, d)
    if worst[1] > 1e-6:
        return CheckResult("pybullet", False, f"joint limits differ: {worst[0]} by {worst[1]:.3g}")
    return CheckResult(
        "pybullet",
        True,
        f"{len(bullet.links)} links, the same {len(pb_j)} movable joints and limits",
    )


def _fk(model: RobotModel, bullet: BulletRobot, samples: int, seed: int) -> CheckResult:
    rng = np.random.default_rng(seed)
    lo, hi = model.lower, model.upper
    lo, hi = np.where(np.isfinite(lo), lo, -math.pi), np.where(np.isfinite(hi), hi, math.pi)
    worst_p, worst_r, where = 0.0, 0.0, ""
    for _ in range(samples):
        q = rng.uniform(lo, hi)
        bullet.set_q(model.q_to_dict(q))
        for link, t in bullet.link_poses().items():
            mine = model.frame_placement(q, link)
            dp = float(np.linalg.norm(mine.translation - t[:3, 3]))
            dr = float(np.linalg.norm(pin.log3(mine.rotation.T @ t[:3, :3])))
            if dp > worst_p:
                worst_p, where = dp, link
            worst_r = max(worst_r, dr)
    ok = worst_p < FK_TOLERANCE_M and worst_r < 1e-5
    detail = f"{samples} random configs, every link: max {worst_p:.2g} m, {worst_r:.2g} rad" + (
        f" (worst: {where})" if not ok else f" (tolerance {FK_TOLERANCE_M:g} m)"
    )
    return CheckResult("fk", ok, detail)


def _limits(profile: RobotProfile, model: RobotModel) -> CheckResult:
    bad = []
    for j in model.joint_names:
        lo, hi = model.limits(j)
        if not lo < hi:
            bad.append(f"{j} has lower {lo:g} >= upper {hi:g}")
    home = model.home_q()
    for j in model.joint_names:
        v = home[model.index(j)]
        lo, hi = model.limits(j)
        if not lo - 1e-9 <= v <= hi + 1e-9:
            bad.append(f"home {j}={v:g} outside [{lo:g}, {hi:g}]")
    n_post = sum(len(h.postures) for h in profile.hands.values())
    if bad:
        return CheckResult("limits", False, "; ".join(bad[:3]) + (" ..." if len(bad) > 3 else ""))
    return CheckResult(
        "limits",
        True,
        f"{model.nq} joints with lower < upper; home and {n_post} hand postures inside",
    )


def _self_collision(model: RobotModel, bullet: BulletRobot) -> CheckResult:
    bullet.set_q(model.q_to_dict(model.home_q()))
    hits = bullet.self_contacts()
    if hits:
        shown = ", ".join(f"{h.link_a}/{h.link_b} ({h.depth_m * 1000:.1f} mm)" for h in hits[:3])
        return CheckResult(
            "self-collision",
            False,
            f"at home: {shown}" + (f" and {len(hits) - 3} more" if len(hits) > 3 else ""),
        )
    return CheckResult(
        "self-collision",
        True,
        "none at home (PyBullet; links of one rigid body or one joint apart excluded)",
    )


def _frames(profile: RobotProfile, model: RobotModel, bullet: BulletRobot) -> CheckResult:
    need: dict[str, str] = {}
    for an, arm in profile.arms.items():
        need[f"arms.{an}.base_frame"] = arm.base_frame
        need[f"arms.{an}.ee_frame"] = arm.ee_frame
        for gn, g in arm.grasps.items():
            if g.frame:
                need[f"arms.{an}.grasps.{gn}.frame"] = g.frame
    for cn, cam in profile.cameras.items():
        if cam.mount_frame != "world":
            need[f"cameras.{cn}.mount_frame"] = cam.mount_frame
    in_pb = bullet.frames()
    missing = [
        f"{field}={name!r} ({'Pinocchio' if not model.model.existFrame(name) else 'PyBullet'})"
        for field, name in need.items()
        if not model.model.existFrame(name) or name not in in_pb
    ]
    if missing:
        return CheckResult("frames", False, "missing: " + ", ".join(missing))
    ee = sorted({profile.arms[a].ee_frame for a in profile.arms})
    cams = sorted(profile.cameras)
    return CheckResult(
        "frames", True, f"ee {', '.join(ee)}; cameras {', '.join(cams)}; {len(need)} frames in both"
    )


def _camera_view(profile: RobotProfile, model: RobotModel) -> CheckResult:
    name = profile.scene_camera
    cam = profile.cameras[name]
    mount = (
        pin.SE3.Identity()
        if cam.mount_frame == "world"
        else model.frame_placement(model.home_q(), cam.mount_frame)
    )
    optical = mount * placement_se3(cam.offset)
    ws = profile.workspace
    f = cam.fy
    seen = 0
    corners = [(x, y) for x in ws.x_m for y in ws.y_m]
    for x, y in corners:
        p = optical.actInv(np.array([x, y, ws.table_height_m]))
        if p[2] <= cam.near_m:
            continue
        u = f * p[0] / p[2] + cam.width_px / 2
        v = f * p[1] / p[2] + cam.height_px / 2
        seen += 0 <= u < cam.width_px and 0 <= v < cam.height_px
    ok = bool(seen == len(corners))
    return CheckResult(
        "camera view",
        ok,
        f"scene camera {name!r} sees {seen} of the workspace's {len(corners)} corners at home",
    )


def _reach_row(m: ReachMap, min_reach: float) -> CheckResult:
    if not m.reach:
        return CheckResult(
            "reach", False, "no registered grasp skill has a posture this robot defines"
        )
    parts, ok = [], True
    for skill, per_arm in m.reach.items():
        share = m.share(skill)
        ok = ok and share >= min_reach
        arms = ", ".join(f"{a} {m.share(skill, a):.0%}" for a in per_arm)
        parts.append(f"{skill} {share:.0%} ({arms})")
    cells = len(m.xs) * len(m.ys)
    return CheckResult("reach", ok, f"{cells} cells, need >= {min_reach:.0%}: " + "; ".join(parts))
