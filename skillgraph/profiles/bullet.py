"""A profile's URDF in a PyBullet DIRECT client: set joints, read link frames, find self-contacts.

This is the second opinion :mod:`skillgraph.profiles.check` compares Pinocchio against: an
independent URDF parser and forward kinematics. Link frames are URDF link frames (the frame of the
joint above the link), so they compare one to one with Pinocchio's body frames.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from skillgraph.sim._quiet import quiet_fds  # isort: skip  (imports pybullet, banner kept quiet)

import pybullet as pb  # isort: skip

from skillgraph.errors import ProfileError
from skillgraph.robot import RobotProfile


class SelfContact(NamedTuple):
    """Two links of the robot that overlap: penetration depth in metres (positive)."""

    link_a: str
    link_b: str
    depth_m: float


class BulletRobot:
    """The profile's URDF loaded alone in a PyBullet DIRECT client (base at the profile's base).

    Raises:
        ProfileError: If PyBullet cannot load the URDF.

    """

    def __init__(self, profile: RobotProfile):
        self.profile = profile
        self.cid = pb.connect(pb.DIRECT)
        try:
            quat = pb.getQuaternionFromEuler(profile.base.rpy)
            with quiet_fds():
                self.body = pb.loadURDF(
                    str(profile.urdf),
                    profile.base.position,
                    quat,
                    useFixedBase=True,
                    flags=pb.URDF_USE_INERTIA_FROM_FILE,
                    physicsClientId=self.cid,
                )
        except pb.error as e:
            pb.disconnect(self.cid)
            raise ProfileError(
                profile.source or profile.urdf,
                "urdf",
                f"PyBullet cannot load {profile.urdf.name}: {e}",
            ) from None
        self.base_name = pb.getBodyInfo(self.body, physicsClientId=self.cid)[0].decode()
        self.links: dict[str, int] = {self.base_name: -1}
        self.joints: dict[str, int] = {}
        self.parent: dict[int, int] = {}
        self.limits: dict[str, tuple[float, float]] = {}
        self.joint_link: dict[str, int] = {}
        self.fixed: set[int] = set()  # links hanging off their parent by a fixed joint
        for i in range(pb.getNumJoints(self.body, physicsClientId=self.cid)):
            info = pb.getJointInfo(self.body, i, physicsClientId=self.cid)
            self.links[info[12].decode()] = i
            self.parent[i] = info[16]
            name = info[1].decode()
            self.joint_link[name] = i
            if info[2] == pb.JOINT_FIXED:
                self.fixed.add(i)
            else:
                self.joints[name] = i
                self.limits[name] = (info[8], info[9])

    def frames(self) -> set[str]:
        """Link and joint names PyBullet knows (a joint's frame is its child link's frame)."""
        return set(self.links) | set(self.joint_link)

    def set_q(self, values: dict[str, float]) -> None:
        for name, v in values.items():
            pb.resetJointState(self.body, self.joints[name], float(v), physicsClientId=self.cid)

    def link_poses(self) -> dict[str, np.ndarray]:
        """World pose (4x4) of every non-root link frame, by forward kinematics."""
        out = {}
        idx = [i for i in self.links.values() if i >= 0]
        states = (
            pb.getLinkStates(
                self.body, idx, computeForwardKinematics=True, physicsClientId=self.cid
            )
            if idx
            else []
        )
        names = {i: n for n, i in self.links.items()}
        for i, st in zip(idx, states, strict=True):
            t = np.eye(4)
            t[:3, :3] = np.array(pb.getMatrixFromQuaternion(st[5])).reshape(3, 3)
            t[:3, 3] = st[4]
            out[names[i]] = t
        return out

    def adjacent(self) -> set[tuple[int, int]]:
        """Link pairs that cannot collide: one body, or one joint apart.

        Links joined by fixed joints are one rigid body (their overlap is structural). Bodies one
        movable joint apart touch at that joint; co-located joints (zero-length links between
        them, as in a shoulder built of three revolute joints at one point) count as one.
        """
        origin = _joint_origins(self.profile.urdf)
        names = {i: n for n, i in self.links.items()}
        fixed = {i for i in self.parent if i in self.fixed}
        group = {i: i for i in names}

        def root(i: int) -> int:
            while i in fixed:
                i = self.parent[i]
            return i

        for i in names:
            group[i] = root(i)
        members: dict[int, list[int]] = {}
        for i, g in group.items():
            members.setdefault(g, []).append(i)
        pairs = set()

        def join(g1: int, g2: int) -> None:
            for a in members[g1]:
                for b in members[g2]:
                    if a != b:
                        pairs.add((min(a, b), max(a, b)))

        for g in members:
            join(g, g)
        for child, parent in self.parent.items():
            if child in fixed:
                continue
            p = parent
            while True:
                join(group[p], group[child])
                top = group[p]
                if top < 0 or np.linalg.norm(origin.get(names[top], (1.0,))) > 1e-9:
                    break
                p = self.parent[top]
        return pairs

    def self_contacts(self, tolerance_m: float = 1e-4) -> list[SelfContact]:
        """Overlapping pairs of links outside :meth:`adjacent` (deeper than ``tolerance_m``)."""
        names = {i: n for n, i in self.links.items()}
        idx = sorted(names)
        skip = self.adjacent()
        found = []
        for a_pos, a in enumerate(idx):
            for b in idx[a_pos + 1 :]:
                if (a, b) in skip:
                    continue
                pts = pb.getClosestPoints(self.body, self.body, 0.0, a, b, physicsClientId=self.cid)
                depth = max((-p[8] for p in pts), default=0.0)
                if depth > tolerance_m:
                    found.append(SelfContact(names[a], names[b], depth))
        return found

    def close(self) -> None:
        if self.cid is not None and pb.isConnected(self.cid):
            pb.disconnect(self.cid)
        self.cid = None

    def __enter__(self) -> BulletRobot:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _joint_origins(urdf) -> dict[str, tuple[float, ...]]:
    """Child link name -> the translation of the joint above it (URDF ``origin xyz``)."""
    import xml.etree.ElementTree as ET

    out = {}
    for j in ET.parse(urdf).getroot().iter("joint"):
        child, origin = j.find("child"), j.find("origin")
        xyz = origin.get("xyz", "0 0 0") if origin is not None else "0 0 0"
        if child is not None:
            out[child.get("link")] = tuple(float(v) for v in xyz.split())
    return out
