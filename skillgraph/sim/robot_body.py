"""A robot profile's URDF as a PyBullet body: joint and link maps, state, position control.

Joints are addressed by their URDF names. Commands go through PyBullet's position controller with
each joint's URDF effort limit as its maximum force, so a closing hand squeezes with bounded force
and stops on contact instead of driving through the object.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from skillgraph.errors import UnknownNameError
from skillgraph.robot import RobotProfile
from skillgraph.sim.client import SimClient
from skillgraph.sim.pose import Pose


HAND_FRICTION = 1.2  # finger and palm pads (Coulomb), as rubber on paper or aluminium
GEAR_FORCE_N = 200.0  # couples a gripper's fingers: well above their own motors' 20 N


class RobotBody:
    """The profile's robot, loaded fixed-base at the profile's base placement.

    Args:
        client: the world to load into.
        profile: a validated robot profile.
    """

    def __init__(self, client: SimClient, profile: RobotProfile):
        self.client, self.profile = client, profile
        base = Pose.from_placement(profile.base)
        flags = client.URDF_USE_INERTIA_FROM_FILE
        self.id = client.loadURDF(str(profile.urdf), basePosition=base.position,
                                  baseOrientation=base.orientation, useFixedBase=True, flags=flags)
        self.joint_index: dict[str, int] = {}
        self.link_index: dict[str, int] = {client.getBodyInfo(self.id)[0].decode(): -1}
        self.max_force: dict[str, float] = {}
        self.max_velocity: dict[str, float] = {}
        for j in range(client.getNumJoints(self.id)):
            info = client.getJointInfo(self.id, j)
            name, kind, link = info[1].decode(), info[2], info[12].decode()
            self.link_index[link] = j
            if kind in (client.JOINT_REVOLUTE, client.JOINT_PRISMATIC):
                self.joint_index[name] = j
                self.max_force[name] = float(info[10]) if info[10] > 0 else 50.0
                self.max_velocity[name] = float(info[11]) if info[11] > 0 else 3.0
        # Rubber-padded hands: PyBullet multiplies the two bodies' coefficients, and its default
        # 0.5 on the fingers halves every object's grip (a pinched tissue slid out at 0.5).
        for hand in profile.hands.values():
            for link in hand.contact_links:
                client.changeDynamics(self.id, self.link_index[link], lateralFriction=HAND_FRICTION)
        self._couple_gripper_jaws()
        # Default motors off their velocity mode so joints hold position from the start.
        self.reset(self.home())

    def _couple_gripper_jaws(self) -> None:
        """Gear each two-finger parallel gripper's fingers to move together, as the one motor
        and linkage of a real one do. Two independent force-limited fingers squeezing a can
        balance at any position along the jaws: the can slid 9 mm as the desktop arm lifted it,
        one finger back at its stop. Dexterous hands are untouched."""
        for hand in self.profile.hands.values():
            if not hand.is_gripper or len(hand.joints) != 2:
                continue
            a, b = (self._idx(j) for j in hand.joints)
            c = self.client.createConstraint(self.id, a, self.id, b, self.client.JOINT_GEAR,
                                             [0, 1, 0], [0, 0, 0], [0, 0, 0])
            # ratio -1: equal joint values (both fingers' joints open with +q)
            self.client.changeConstraint(c, gearRatio=-1, maxForce=GEAR_FORCE_N)

    def home(self) -> dict[str, float]:
        return {j: float(self.profile.home.get(j, 0.0)) for j in self.joint_index}

    def _idx(self, joint: str) -> int:
        try:
            return self.joint_index[joint]
        except KeyError:
            raise UnknownNameError("joint", joint, self.joint_index) from None

    def link(self, name: str) -> int:
        try:
            return self.link_index[name]
        except KeyError:
            raise UnknownNameError("link", name, self.link_index) from None

    def reset(self, q: Mapping[str, float]) -> None:
        """Teleport joints (no dynamics) and hold them there."""
        for j, v in q.items():
            self.client.resetJointState(self.id, self._idx(j), float(v), 0.0)
        self.command(q)

    def q(self, joints: list[str] | None = None) -> dict[str, float]:
        names = joints or list(self.joint_index)
        states = self.client.getJointStates(self.id, [self._idx(j) for j in names])
        return {j: float(s[0]) for j, s in zip(names, states, strict=True)}

    def q_array(self, joints: list[str]) -> np.ndarray:
        return np.array(list(self.q(joints).values()))

    def command(self, q: Mapping[str, float], force_scale: float = 1.0,
                velocity: Mapping[str, float] | None = None) -> None:
        """Position targets for some joints (the others keep their last targets).

        Args:
            velocity: the trajectory's joint velocities at this sample (feed-forward). Without
                them PyBullet's motor damps toward zero velocity and the arm lags its
                trajectory (0.015 rad against 0.006 on a fast reach).
        """
        names = list(q)
        idx = [self._idx(j) for j in names]
        self.client.setJointMotorControlArray(
            self.id, idx, self.client.POSITION_CONTROL,
            targetPositions=[float(q[j]) for j in names],
            targetVelocities=[float(velocity[j]) if velocity else 0.0 for j in names],
            forces=[self.max_force[j] * force_scale for j in names],
            positionGains=[0.3] * len(names),
        )

    def link_pose(self, link: str) -> np.ndarray:
        i = self.link(link)
        if i == -1:
            pos, orn = self.client.getBasePositionAndOrientation(self.id)
            return Pose(tuple(pos), tuple(orn)).matrix()
        s = self.client.getLinkState(self.id, i, computeForwardKinematics=1)
        return Pose(tuple(s[4]), tuple(s[5])).matrix()

    def links_moved_by(self, joint: str) -> set[str]:
        """Names of the links downstream of ``joint`` (its child link and everything below)."""
        if not hasattr(self, "_below"):
            parent = {j: self.client.getJointInfo(self.id, j)[16]
                      for j in range(self.client.getNumJoints(self.id))}
            names = {v: k for k, v in self.link_index.items()}
            self._below = {}
            for j in parent:  # a link's index is its joint's index
                k = j
                while k != -1:
                    self._below.setdefault(k, set()).add(names[j])
                    k = parent[k]
        return self._below.get(self._idx(joint), set())

    def contacts_with(self, body: int, links: list[str] | None = None) -> set[str]:
        """Names of this robot's links touching ``body`` (optionally only among ``links``)."""
        names = {v: k for k, v in self.link_index.items()}
        touching = {names[c[3]] for c in self.client.getContactPoints(self.id, body)}
        return touching & set(links) if links else touching
