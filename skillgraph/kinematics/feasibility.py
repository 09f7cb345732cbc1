"""Is a configuration, a joint-space path or a target pose feasible? Named answers.

Each check returns a :class:`Feasibility` listing every :class:`Violation` it found: joint limits,
reach (IK failure), self-collision and scene collision, each naming the joint, link or obstacle
involved and the numbers (value and bounds, penetration depth, IK error). Nothing here moves a robot
or falls back to a default: an infeasible answer is for the caller to act on, or to raise with
:meth:`Feasibility.raise_if_infeasible`.

Units: metres and radians.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from skillgraph.errors import InfeasibleError
from skillgraph.kinematics.collision import CollisionChecker, Obstacle
from skillgraph.kinematics.ik import ArmIK, IKResult, Target
from skillgraph.kinematics.model import RobotModel


class ViolationKind(enum.StrEnum):
    JOINT_LIMIT = "joint_limit"
    UNREACHABLE = "unreachable"
    SELF_COLLISION = "self_collision"
    SCENE_COLLISION = "scene_collision"


@dataclass(frozen=True)
class Violation:
    """One reason a configuration or path is infeasible.

    Attributes:
        kind: What was violated.
        subject: The joint (joint_limit), frame (unreachable) or robot link (collisions).
        other: The other link (self_collision) or obstacle (scene_collision).
        value: Joint value (rad or m), IK position error (m) or penetration depth (m).
        bounds: Joint limits (lower, upper), or the IK tolerances (m, rad).
        angle_rad: IK orientation error (unreachable only).
        at: Where along a path it first happened: segment index + fraction (None for a single
            configuration).

    """

    kind: ViolationKind
    subject: str
    other: str | None = None
    value: float | None = None
    bounds: tuple[float, float] | None = None
    angle_rad: float | None = None
    at: float | None = None

    def __str__(self) -> str:
        where = f" at path s={self.at:.2f}" if self.at is not None else ""
        if self.kind is ViolationKind.JOINT_LIMIT:
            lo, hi = self.bounds
            return f"joint {self.subject}={self.value:.4f} outside [{lo:.4f}, {hi:.4f}]{where}"
        if self.kind is ViolationKind.UNREACHABLE:
            return (
                f"{self.subject} cannot reach the target (IK error {self.value * 1000:.1f} mm,"
                f" {math.degrees(self.angle_rad):.2f} deg){where}"
            )
        what = "itself" if self.kind is ViolationKind.SELF_COLLISION else "the scene"
        return f"{self.subject} hits {self.other} ({what}, {self.value * 1000:.1f} mm deep){where}"


class Feasibility(NamedTuple):
    """The answer of a check: ``ok`` and every violation found (empty when ``ok``)."""

    ok: bool
    violations: list[Violation]

    def raise_if_infeasible(self, what: str) -> None:
        """Raise :class:`InfeasibleError` naming ``what`` and the violations, if not ``ok``."""
        if not self.ok:
            raise InfeasibleError(what, [str(v) for v in self.violations])

    @classmethod
    def of(cls, violations: Iterable[Violation]) -> Feasibility:
        found = list(violations)
        return cls(not found, found)


class ReachCheck(NamedTuple):
    """A target checked by IK then by :func:`check_configuration` on the solution."""

    feasibility: Feasibility
    ik: IKResult


def _checker(
    model: RobotModel,
    obstacles: Sequence[Obstacle],
    checker: CollisionChecker | None,
    touch_ok: Iterable[str],
    margin_m: float,
) -> CollisionChecker:
    if checker is not None:
        return checker
    return CollisionChecker(model, obstacles, margin_m=margin_m, touch_ok=touch_ok)


# A joint this little outside its limit is no violation: a configuration read back from position
# control sits a few 1e-5 rad past the limit it was driven to (a finger commanded to 0.0 reads
# -0.00002), and naming that made every roadmap node copied from it infeasible.
LIMIT_TOLERANCE_RAD = 1e-3


def _configuration_violations(
    model: RobotModel, q: np.ndarray, checker: CollisionChecker, at: float | None,
    tol: float = LIMIT_TOLERANCE_RAD,
) -> list[Violation]:
    out = []
    lo, hi = model.model.lowerPositionLimit, model.model.upperPositionLimit
    for i in np.flatnonzero((q < lo - tol) | (q > hi + tol)):
        name = model.joint_names[i]
        out.append(
            Violation(
                ViolationKind.JOINT_LIMIT,
                name,
                value=float(q[i]),
                bounds=(float(lo[i]), float(hi[i])),
                at=at,
            )
        )
    for c in checker.contacts(q):
        kind = ViolationKind.SCENE_COLLISION if c.scene else ViolationKind.SELF_COLLISION
        out.append(Violation(kind, c.link, c.other, value=c.depth_m, at=at))
    return out


def check_configuration(
    model: RobotModel,
    q: np.ndarray,
    obstacles: Sequence[Obstacle] = (),
    *,
    touch_ok: Iterable[str] = (),
    margin_m: float = 0.0,
    checker: CollisionChecker | None = None,
) -> Feasibility:
    """Joint limits, self-collision and scene collision of one configuration.

    Args:
        model: The robot model.
        q: Full configuration.
        obstacles: Scene primitives (ignored when ``checker`` is given).
        touch_ok: Obstacles the hands may touch (the object being grasped).
        margin_m: Report pairs closer than this.
        checker: A prebuilt checker to reuse across calls (faster).

    """
    cc = _checker(model, obstacles, checker, touch_ok, margin_m)
    return Feasibility.of(_configuration_violations(model, np.asarray(q, dtype=float), cc, None))


def check_path(
    model: RobotModel,
    waypoints: Sequence[np.ndarray],
    obstacles: Sequence[Obstacle] = (),
    *,
    resolution_rad: float = 0.02,
    touch_ok: Iterable[str] = (),
    margin_m: float = 0.0,
    checker: CollisionChecker | None = None,
) -> Feasibility:
    """Check the straight joint-space segments between consecutive waypoints.

    Each segment is sampled so that no joint moves more than ``resolution_rad`` between samples
    (the smoother's phase-synchronized profiles follow these straight segments). A violation is
    reported once per (kind, subject, other), at the first path parameter where it appears.
    """
    if resolution_rad <= 0:
        raise ValueError(f"resolution_rad must be > 0, got {resolution_rad}")
    pts = [np.asarray(w, dtype=float) for w in waypoints]
    if not pts:
        raise ValueError("check_path needs at least one waypoint")
    cc = _checker(model, obstacles, checker, touch_ok, margin_m)
    seen, found = set(), []

    def visit(q: np.ndarray, at: float) -> None:
        for v in _configuration_violations(model, q, cc, at):
            key = (v.kind, v.subject, v.other)
            if key not in seen:
                seen.add(key)
                found.append(v)

    visit(pts[0], 0.0)
    for k in range(len(pts) - 1):
        a, b = pts[k], pts[k + 1]
        n = max(1, math.ceil(float(np.max(np.abs(b - a))) / resolution_rad))
        for j in range(1, n + 1):
            visit(a + (b - a) * (j / n), k + j / n)
    return Feasibility.of(found)


def check_target(
    ik: ArmIK,
    target: Target,
    seed_q: np.ndarray | None = None,
    obstacles: Sequence[Obstacle] = (),
    *,
    touch_ok: Iterable[str] = (),
    margin_m: float = 0.0,
    checker: CollisionChecker | None = None,
) -> ReachCheck:
    """Solve IK for ``target``, preferring a collision-free solution, and check it.

    The IK restarts until a solution passes :func:`check_configuration` (each restart may land on
    another IK branch). If none does, the reply is the violations of the best converged solution
    (e.g. a target inside the table gives scene collisions); if IK never converges, it is one
    ``unreachable`` violation with the remaining error.
    """
    cc = _checker(ik.model, obstacles, checker, touch_ok, margin_m)
    converged = []

    def accept(q: np.ndarray) -> bool:
        converged.append(q.copy())
        return not _configuration_violations(ik.model, q, cc, None)

    result = ik.solve(target, seed_q, accept=accept)
    if result.converged:
        return ReachCheck(Feasibility(True, []), result)
    if converged:  # reachable, but every solution collides: report the first one
        q = converged[0]
        pose = ik.model.frame_placement(q, ik.ee_frame)
        pos_err, rot_err = target.errors(pose)
        result = IKResult(q, pos_err, rot_err, result.iterations, True)
        return ReachCheck(Feasibility.of(_configuration_violations(ik.model, q, cc, None)), result)
    v = Violation(
        ViolationKind.UNREACHABLE,
        ik.ee_frame,
        value=result.position_error_m,
        bounds=(ik.position_tolerance_m, ik.orientation_tolerance_rad),
        angle_rad=result.orientation_error_rad,
    )
    return ReachCheck(Feasibility(False, [v]), result)
