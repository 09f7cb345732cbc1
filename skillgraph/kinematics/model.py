"""The Pinocchio model of a robot profile's URDF, placed in the world.

:class:`RobotModel` owns one ``pinocchio.Model`` built from the profile's URDF with the profile's
base placement folded into the joints hanging off the root, so every pose it returns is in the
world frame. It maps joint names to configuration indices (every movable joint of a profile URDF is
one-dimensional: revolute or prismatic, so ``q`` has one entry per joint), converts between ``q``
vectors and ``{joint: value}`` dicts, and gives forward kinematics of any link or joint frame.

Units: metres and radians throughout.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from functools import cached_property

import numpy as np
import pinocchio as pin

from skillgraph.errors import ProfileError, UnknownNameError
from skillgraph.robot import Placement, RobotProfile


def placement_se3(placement: Placement) -> pin.SE3:
    """Convert a profile :class:`Placement` (position m, roll-pitch-yaw rad) to a ``pin.SE3``."""
    rotation = pin.rpy.rpyToMatrix(*placement.rpy)
    return pin.SE3(rotation, np.array(placement.position, dtype=float))


class RobotModel:
    """Pinocchio model of a profile's URDF, with the base placement applied.

    Args:
        profile: A validated robot profile (see :func:`skillgraph.robot.load_profile`).

    Raises:
        ProfileError: If the URDF has a joint Pinocchio cannot map to a single ``q`` entry.

    """

    def __init__(self, profile: RobotProfile):
        self.profile = profile
        self.model: pin.Model = pin.buildModelFromUrdf(str(profile.urdf))
        self.base = placement_se3(profile.base)
        self._place_base(self.model, self.base)
        for j in range(1, self.model.njoints):
            if self.model.nqs[j] != 1 or self.model.nvs[j] != 1:
                raise ProfileError(
                    profile.source or profile.urdf,
                    "urdf",
                    f"joint {self.model.names[j]!r} has nq={self.model.nqs[j]}; only 1-DoF "
                    "revolute or prismatic joints are supported",
                )
        self.data: pin.Data = self.model.createData()
        self.joint_names: tuple[str, ...] = tuple(self.model.names[1:])
        self._index = {n: self.model.idx_qs[self.model.getJointId(n)] for n in self.joint_names}
        self._q_cached: np.ndarray | None = None

    @staticmethod
    def _place_base(model: pin.Model, base: pin.SE3) -> None:
        """Express everything attached to the universe in the world frame."""
        for j in range(1, model.njoints):
            if model.parents[j] == 0:
                model.jointPlacements[j] = base * model.jointPlacements[j]
        for frame in model.frames:
            if frame.parentJoint == 0 and frame.name != "universe":
                frame.placement = base * frame.placement

    # --- names and indices -----------------------------------------------------------------------
    @property
    def nq(self) -> int:
        """Number of configuration entries (one per movable joint)."""
        return self.model.nq

    def index(self, joint: str) -> int:
        """Index of ``joint`` in ``q``.

        Raises:
            UnknownNameError: If the URDF has no movable joint of that name.

        """
        try:
            return self._index[joint]
        except KeyError:
            raise UnknownNameError("joint", joint, self.joint_names) from None

    def indices(self, joints: Iterable[str]) -> np.ndarray:
        """Return the indices in ``q`` of several joints, in the order given."""
        return np.array([self.index(j) for j in joints], dtype=int)

    @cached_property
    def frame_names(self) -> tuple[str, ...]:
        """Every link and joint frame of the URDF."""
        return tuple(f.name for f in self.model.frames if f.name != "universe")

    def frame_id(self, frame: str) -> int:
        """Pinocchio frame id of a link or joint name.

        Raises:
            UnknownNameError: If the URDF has no such frame.

        """
        if frame == "universe" or not self.model.existFrame(frame):
            raise UnknownNameError("frame", frame, self.frame_names)
        return self.model.getFrameId(frame)

    def arm_joints(self, arm: str) -> tuple[str, ...]:
        """Return the joints of one arm of the profile (shoulder to wrist)."""
        if arm not in self.profile.arms:
            raise UnknownNameError("arm", arm, self.profile.arms)
        return tuple(self.profile.arms[arm].joints)

    # --- limits ----------------------------------------------------------------------------------
    @property
    def lower(self) -> np.ndarray:
        """Lower position limits (rad or m), one per ``q`` entry."""
        return self.model.lowerPositionLimit.copy()

    @property
    def upper(self) -> np.ndarray:
        """Upper position limits (rad or m), one per ``q`` entry."""
        return self.model.upperPositionLimit.copy()

    def limits(self, joint: str) -> tuple[float, float]:
        """``(lower, upper)`` position limits of one joint (rad or m)."""
        i = self.index(joint)
        return float(self.model.lowerPositionLimit[i]), float(self.model.upperPositionLimit[i])

    def clip(self, q: np.ndarray) -> np.ndarray:
        """``q`` clipped into the joint limits."""
        return np.clip(q, self.model.lowerPositionLimit, self.model.upperPositionLimit)

    def random_q(
        self,
        rng: np.random.Generator,
        joints: Iterable[str] | None = None,
        base_q: np.ndarray | None = None,
    ) -> np.ndarray:
        """Draw uniform values within limits for ``joints`` (default: all).

        The other joints come from ``base_q`` (default: home).
        """
        q = self.home_q() if base_q is None else np.array(base_q, dtype=float)
        idx = np.arange(self.nq) if joints is None else self.indices(joints)
        q[idx] = rng.uniform(self.model.lowerPositionLimit[idx], self.model.upperPositionLimit[idx])
        return q

    # --- configurations --------------------------------------------------------------------------
    def q_from_dict(
        self, values: Mapping[str, float], base_q: np.ndarray | None = None
    ) -> np.ndarray:
        """Build a ``q`` vector from ``{joint: value}``.

        Joints not named come from ``base_q`` (default: home).

        Raises:
            UnknownNameError: If a name is not a movable joint.

        """
        q = self.home_q() if base_q is None else np.array(base_q, dtype=float).copy()
        for name, value in values.items():
            q[self.index(name)] = float(value)
        return q

    def q_to_dict(self, q: np.ndarray, joints: Iterable[str] | None = None) -> dict[str, float]:
        """Read ``{joint: value}`` for ``joints`` (default: all) from ``q``."""
        names = self.joint_names if joints is None else joints
        return {n: float(q[self.index(n)]) for n in names}

    def home_q(self) -> np.ndarray:
        """Return the home posture; joints the profile does not name sit at 0, clipped to limits."""
        q = self.clip(np.zeros(self.nq))
        for name, value in self.profile.home.items():
            q[self.index(name)] = value
        return q

    def hand_q(self, hand: str, posture: str, base_q: np.ndarray | None = None) -> np.ndarray:
        """``base_q`` (default: home) with one hand set to a named posture of the profile."""
        if hand not in self.profile.hands:
            raise UnknownNameError("hand", hand, self.profile.hands)
        spec = self.profile.hands[hand]
        if posture not in spec.postures:
            raise UnknownNameError(f"posture of hand {hand!r}", posture, spec.postures)
        return self.q_from_dict(dict(zip(spec.joints, spec.postures[posture], strict=True)), base_q)

    # --- forward kinematics ----------------------------------------------------------------------
    def forward(self, q: np.ndarray) -> pin.Data:
        """Run forward kinematics (joints and frames) for ``q``; returns the updated data."""
        q = np.asarray(q, dtype=float)
        if q.shape != (self.nq,):
            raise ValueError(f"q must have shape ({self.nq},), got {q.shape}")
        if self._q_cached is None or not np.array_equal(q, self._q_cached):
            pin.framesForwardKinematics(self.model, self.data, q)
            self._q_cached = q.copy()
        return self.data

    def frame_placement(self, q: np.ndarray, frame: str) -> pin.SE3:
        """World pose of a link or joint frame as a ``pin.SE3`` (m, rotation matrix)."""
        fid = self.frame_id(frame)
        return pin.SE3(self.forward(q).oMf[fid])

    def frame_pose(self, q: np.ndarray, frame: str) -> np.ndarray:
        """World pose of a link or joint frame as a 4x4 homogeneous matrix (m)."""
        return self.frame_placement(q, frame).homogeneous

    def frame_position(self, q: np.ndarray, frame: str) -> np.ndarray:
        """World position (m) of a link or joint frame's origin."""
        return self.frame_placement(q, frame).translation.copy()
