"""Inverse kinematics of one arm with placo: full pose, one aligned axis, or position only.

:class:`ArmIK` moves only the joints of one arm of the profile (every other joint, hands included,
keeps its seed value) and iterates placo's QP step with joint limits on until the arm's
``ee_frame`` reaches the :class:`Target` or the iteration budget runs out. A target may pin the
full orientation (:meth:`Target.pose`), only one axis of the end-effector frame
(:meth:`Target.axis_aligned`: a side grasp needs the palm's y axis vertical and leaves the approach
direction free, which widens the reachable region), or nothing but the position. Any of them may
put a point fixed in the end-effector frame (``point_local``: a held object's centre, a tool tip)
at the target position instead of the frame's origin; with the rotation partly free, where that
point lands depends on the rotation the solver settles on, so its position task follows it.

Units: metres, radians.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
import pinocchio as pin
import placo

from skillgraph.kinematics.model import RobotModel


@dataclass(frozen=True)
class Target:
    """Where the end-effector frame should go (world frame).

    Build with :meth:`pose`, :meth:`axis_aligned` or :meth:`position_only`.
    """

    position: np.ndarray  # (3,) m
    rotation: np.ndarray | None = None  # (3, 3) full orientation, or None
    axis_local: np.ndarray | None = None  # (3,) unit axis in the end-effector frame ...
    axis_world: np.ndarray | None = None  # ... to align with this unit axis in the world
    point_local: np.ndarray | None = None  # (3,) the point (end-effector frame) put at position

    @classmethod
    def pose(cls, pose: np.ndarray | pin.SE3, point_local=None) -> Target:
        """Target a full pose: 4x4 homogeneous matrix or ``pin.SE3``."""
        m = pose.homogeneous if isinstance(pose, pin.SE3) else np.asarray(pose, dtype=float)
        return cls(m[:3, 3].copy(), rotation=m[:3, :3].copy(), point_local=_point(point_local))

    @classmethod
    def axis_aligned(cls, position, axis_local, axis_world, point_local=None) -> Target:
        """Target a position plus one end-effector axis aligned with a world direction.

        Rotation about that axis is free.
        """
        a, b = np.asarray(axis_local, dtype=float), np.asarray(axis_world, dtype=float)
        return cls(
            np.asarray(position, dtype=float),
            axis_local=a / np.linalg.norm(a),
            axis_world=b / np.linalg.norm(b),
            point_local=_point(point_local),
        )

    @classmethod
    def position_only(cls, position, point_local=None) -> Target:
        """Target a position; any orientation."""
        return cls(np.asarray(position, dtype=float), point_local=_point(point_local))

    def origin_for(self, rotation: np.ndarray) -> np.ndarray:
        """Where the frame's origin goes for the target point to be reached at ``rotation``."""
        if self.point_local is None:
            return self.position
        return self.position - np.asarray(rotation) @ self.point_local

    def errors(self, pose: pin.SE3) -> tuple[float, float]:
        """Return (position error m, orientation error rad) of an end-effector pose (the error
        of ``point_local`` where it is given)."""
        point = pose.translation
        if self.point_local is not None:
            point = point + pose.rotation @ self.point_local
        dp = float(np.linalg.norm(point - self.position))
        if self.rotation is not None:
            return dp, float(np.linalg.norm(pin.log3(self.rotation.T @ pose.rotation)))
        if self.axis_local is not None:
            c = float(np.clip((pose.rotation @ self.axis_local) @ self.axis_world, -1.0, 1.0))
            return dp, math.acos(c)
        return dp, 0.0


def _point(p) -> np.ndarray | None:
    return None if p is None else np.asarray(p, dtype=float).reshape(3)


class IKResult(NamedTuple):
    """Outcome of one IK solve.

    Attributes:
        q: Full configuration (every joint of the model, in :class:`RobotModel` order).
        position_error_m: Distance from the end-effector origin to the target position.
        orientation_error_rad: Rotation angle to the target orientation (or the angle between the
            aligned axes; 0 for a position-only target).
        iterations: QP steps taken, over every restart.
        converged: Both errors under the solver's tolerances.

    """

    q: np.ndarray
    position_error_m: float
    orientation_error_rad: float
    iterations: int
    converged: bool


class ArmIK:
    """placo IK for one arm's ``ee_frame``, joint limits on, other joints fixed.

    Args:
        model: The robot model (its profile gives the URDF, base placement and arm).
        arm: Arm name in the profile.
        max_iterations: QP steps per attempt.
        position_tolerance_m: Converged when the position error is under this.
        orientation_tolerance_rad: ... and the orientation error under this.
        posture_weight: Weight of a task pulling the arm toward the seed (keeps the redundant
            directions of a partial target near the seed); the pose tasks weigh 1.
        restarts: Extra attempts from random arm configurations (seeded, deterministic) when the
            seed does not converge.
        frame: The frame to place (default: the arm's ``ee_frame``); any frame moved by the arm,
            e.g. a pinch point on the hand.

    """

    def __init__(
        self,
        model: RobotModel,
        arm: str,
        *,
        max_iterations: int = 100,
        position_tolerance_m: float = 5e-4,
        orientation_tolerance_rad: float = math.radians(0.25),
        posture_weight: float = 1e-4,
        restarts: int = 40,
        frame: str | None = None,
    ):
        if max_iterations < 1 or restarts < 0:
            raise ValueError(
                f"need max_iterations >= 1 and restarts >= 0, got {max_iterations} and {restarts}"
            )
        self.model, self.arm = model, arm
        self.joints = model.arm_joints(arm)
        self.ee_frame = frame or model.profile.arms[arm].ee_frame
        self._check_moved_by_arm(model, self.ee_frame, self.joints)
        self.max_iterations, self.restarts = max_iterations, restarts
        self.position_tolerance_m = position_tolerance_m
        self.orientation_tolerance_rad = orientation_tolerance_rad
        self.posture_weight = posture_weight
        self._arm_idx = model.indices(self.joints)
        self.robot = placo.RobotWrapper(str(model.profile.urdf), placo.Flags.ignore_collisions)
        self.robot.set_T_world_fbase(model.base.homogeneous)
        # placo q = [floating base (7) | joints]; map it to the RobotModel order by name.
        self._placo_idx = np.array([self.robot.get_joint_offset(n) for n in model.joint_names])
        self.solver = placo.KinematicsSolver(self.robot)
        self.solver.mask_fbase(True)
        self.solver.enable_joint_limits(True)
        for name in model.joint_names:
            if name not in self.joints:
                self.solver.mask_dof(name)
        self.solver.add_regularization_task(1e-6)

    @staticmethod
    def _check_moved_by_arm(model: RobotModel, frame: str, joints: tuple[str, ...]) -> None:
        m = model.model
        j = m.frames[model.frame_id(frame)].parentJoint  # raises on an unknown frame
        chain = set()
        while j != 0:
            chain.add(m.names[j])
            j = m.parents[j]
        if not chain & set(joints):
            raise ValueError(f"frame {frame!r} is not moved by the arm joints {list(joints)}")

    def _set_q(self, q: np.ndarray) -> None:
        state_q = self.robot.state.q.copy()
        state_q[self._placo_idx] = q
        self.robot.state.q = state_q
        self.robot.update_kinematics()

    def _get_q(self) -> np.ndarray:
        return self.robot.state.q[self._placo_idx].copy()

    def _tasks(self, target: Target, seed: np.ndarray) -> list:
        s, f = self.solver, self.ee_frame
        if target.rotation is not None:
            t = np.eye(4)
            t[:3, :3], t[:3, 3] = target.rotation, target.origin_for(target.rotation)
            task = s.add_frame_task(f, t)
            task.configure(f"{f}_pose", "soft", 1.0, 1.0)
            tasks = [task.position(), task.orientation()]
        else:
            pos = s.add_position_task(f, target.origin_for(self.robot.get_T_world_frame(f)[:3, :3]))
            pos.configure(f"{f}_position", "soft", 1.0)
            tasks = [pos]
            if target.axis_local is not None:
                axis = s.add_axisalign_task(f, target.axis_local, target.axis_world)
                axis.configure(f"{f}_axis", "soft", 1.0)
                tasks.append(axis)
        posture = s.add_joints_task()
        posture.set_joints(
            {n: float(seed[i]) for n, i in zip(self.joints, self._arm_idx, strict=True)}
        )
        posture.configure("posture", "soft", self.posture_weight)
        return [*tasks, posture]

    def _attempt(self, target: Target, start: np.ndarray) -> IKResult:
        """Run one attempt from ``start``.

        Phase 1 iterates with the posture task; once that stalls, phase 2 drops it so its pull
        does not leave a residual error, and polishes.
        """
        self._set_q(start)
        tasks = self._tasks(target, start)
        posture = tasks[-1]
        follow = target.point_local is not None and target.rotation is None
        it, err, prev = 0, (math.inf, math.inf), math.inf
        try:
            for it in range(1, self.max_iterations + self._POLISH + 1):
                try:
                    self.solver.solve(True)
                except RuntimeError:  # placo's QP can fail (NaN) near singularities: no solution
                    err = (math.inf, math.inf)
                    break
                self.robot.update_kinematics()
                now = self.robot.get_T_world_frame(self.ee_frame)
                if follow:  # the point's place depends on the free part of the rotation
                    tasks[0].target_world = target.origin_for(now[:3, :3])
                err = target.errors(pin.SE3(now))
                if self._ok(err):
                    break
                score = err[0] + 0.1 * err[1]
                stalled = prev - score < 1e-6 * max(score, 1e-3)
                if posture is not None and (stalled or it >= self.max_iterations):
                    self.solver.remove_task(posture)
                    tasks.pop()
                    posture = None
                elif posture is None and stalled and score > 20 * self.position_tolerance_m:
                    break  # stuck far from the target: a restart will do better
                prev = score
        finally:
            for task in tasks:
                self.solver.remove_task(task)
        return IKResult(self._get_q(), err[0], err[1], it, self._ok(err))

    _POLISH = 30  # extra steps without the posture task

    def _ok(self, err: tuple[float, float]) -> bool:
        return err[0] < self.position_tolerance_m and err[1] < self.orientation_tolerance_rad

    def solve(
        self,
        target: Target,
        seed_q: np.ndarray | None = None,
        accept: Callable[[np.ndarray], bool] | None = None,
        max_rejections: int | None = None,
    ) -> IKResult:
        """Solve for ``target`` from ``seed_q`` (default: home).

        Restarts from random arm configurations (seeded, so deterministic) while the attempt does
        not converge or is not accepted.

        Args:
            target: Where the frame should go.
            seed_q: Start configuration; also gives the values of every non-arm joint.
            accept: Optional test of a converged ``q`` (e.g. collision-free); a rejected solution
                counts as not converged and the search goes on with the next restart.
            max_rejections: Give up after this many rejected solutions (default: never; a
                target whose every solution collides would otherwise cost every restart).

        Returns:
            The first accepted converged attempt, or the best attempt (smallest weighted error;
            ``converged`` False) if none; ``iterations`` counts every attempt.

        """
        seed = self.model.home_q() if seed_q is None else np.asarray(seed_q, dtype=float)
        seed = self.model.clip(seed)
        best, total, rejected = None, 0, 0
        rng = np.random.default_rng(0)
        for attempt in range(self.restarts + 1):
            start = seed if attempt == 0 else self.model.random_q(rng, self.joints, seed)
            result = self._attempt(target, start)
            if result.converged and accept is not None and not accept(result.q):
                result = result._replace(converged=False)
                rejected += 1
            total += result.iterations
            score = result.position_error_m + 0.05 * result.orientation_error_rad
            if best is None or result.converged or score < best[0]:
                best = (score, result)
            if result.converged or (max_rejections is not None and rejected >= max_rejections):
                break
        return best[1]._replace(iterations=total)
