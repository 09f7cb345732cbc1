"""Self- and scene-collision checks with Pinocchio + coal on the URDF's collision geometry.

Why Pinocchio + coal rather than a PyBullet client: the kinematics layer already holds the Pinocchio
model, so the check needs no simulator (data flows one way: kinematics never reaches up into
``skillgraph.sim``), runs the narrow phase in C++ over exactly the URDF's collision primitives, is
deterministic, and gives penetration depths for the violation report.

Pairs that can never be meaningful are dropped once, when the checker is built:

* geometries rigidly attached to one another (same parent joint) or on adjacent bodies (one joint
  apart);
* pairs inside one hand (fingers touching each other or the palm is the hand's business);
* pairs already touching in the home posture (structural overlaps at a joint housing).

Scene checks skip the bodies fixed to the world (base, torso, head): they cannot move, so a
collision there is a property of the scene layout, not of a motion.
"""

from __future__ import annotations

import weakref
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Literal, NamedTuple

import coal
import numpy as np
import pinocchio as pin

from skillgraph.kinematics.model import RobotModel

# Self-collision pairs depend only on the model: computed once per RobotModel.
_ROBOT_PAIRS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


@dataclass(frozen=True)
class Obstacle:
    """A primitive in the world (metres): build with :meth:`box`, :meth:`cylinder`, :meth:`sphere`.

    ``size`` is (x, y, z) side lengths for a box, (radius, height) for a cylinder along its local
    z, (radius,) for a sphere. ``quaternion`` is (x, y, z, w), PyBullet's order.
    """

    name: str
    shape: Literal["box", "cylinder", "sphere"]
    size: tuple[float, ...]
    position: tuple[float, float, float] = (0.0, 0.0, 0.0)
    quaternion: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 1.0)

    @classmethod
    def box(cls, name: str, size, position, quaternion=(0.0, 0.0, 0.0, 1.0)) -> Obstacle:
        return cls(
            name,
            "box",
            tuple(map(float, size)),
            tuple(map(float, position)),
            tuple(map(float, quaternion)),
        )

    @classmethod
    def cylinder(
        cls, name: str, radius: float, height: float, position, quaternion=(0.0, 0.0, 0.0, 1.0)
    ) -> Obstacle:
        return cls(
            name,
            "cylinder",
            (float(radius), float(height)),
            tuple(map(float, position)),
            tuple(map(float, quaternion)),
        )

    @classmethod
    def sphere(cls, name: str, radius: float, position) -> Obstacle:
        return cls(name, "sphere", (float(radius),), tuple(map(float, position)))

    def geometry(self) -> coal.CollisionGeometry:
        if self.shape == "box":
            return coal.Box(*self.size)
        if self.shape == "cylinder":
            return coal.Cylinder(*self.size)
        if self.shape == "sphere":
            return coal.Sphere(self.size[0])
        raise ValueError(
            f"obstacle {self.name!r}: unknown shape {self.shape!r}; "
            "expected box, cylinder or sphere"
        )

    def placement(self) -> pin.SE3:
        x, y, z, w = self.quaternion
        return pin.SE3(pin.Quaternion(w, x, y, z).normalized().matrix(), np.array(self.position))


class Contact(NamedTuple):
    """One colliding pair: ``link`` of the robot against another link or an obstacle."""

    link: str
    other: str
    depth_m: float  # penetration depth (0 when only within the margin)
    scene: bool  # True when ``other`` is an obstacle


class CollisionChecker:
    """Collision queries for one robot model against a set of obstacles.

    Args:
        model: The robot model.
        obstacles: Scene primitives (world frame).
        margin_m: Report pairs closer than this (0: only actual contact).
        scene_margin_m: The margin of robot-obstacle pairs, if not ``margin_m`` (clearance from
            the scene without flagging links that sit close to each other by design).
        touch_ok: Obstacle names the hands may touch (the object being grasped); an
            obstacle named ``name:i`` is part ``i`` of a compound object ``name`` and may be
            touched when ``name`` may.
        tip_rest_m: How far the hands' ``fingertip_links`` may press into ``rest_on`` (the
            table) without a contact being reported: force-limited fingertips yield.
        rest_on: The obstacles fingertips may rest on.

    """

    def __init__(
        self,
        model: RobotModel,
        obstacles: Sequence[Obstacle] = (),
        *,
        margin_m: float = 0.0,
        scene_margin_m: float | None = None,
        touch_ok: Iterable[str] = (),
        tip_rest_m: float = 0.0,
        rest_on: Iterable[str] = ("table",),
    ):
        self.model, self.margin_m = model, margin_m
        self.tip_rest_m, self.rest_on = tip_rest_m, frozenset(rest_on)
        self._tips = frozenset(t for h in model.profile.hands.values() for t in h.fingertip_links)
        self.obstacles = tuple(obstacles)
        names = [o.name for o in self.obstacles]
        if len(set(names)) != len(names):
            raise ValueError(f"obstacle names must be unique, got {names}")
        self.touch_ok = frozenset(touch_ok)
        gm = pin.buildGeomFromUrdf(model.model, str(model.profile.urdf), pin.COLLISION)
        self._n_robot = gm.ngeoms
        self._link = [model.model.frames[g.parentFrame].name for g in gm.geometryObjects]
        for o in self.obstacles:
            gm.addGeometryObject(
                pin.GeometryObject(f"obstacle:{o.name}", 0, 0, o.placement(), o.geometry())
            )
            self._link.append(o.name)
        self.geom_model = gm
        self._add_pairs()
        self.geom_data = gm.createData()
        scene = margin_m if scene_margin_m is None else scene_margin_m
        for pair, req in zip(gm.collisionPairs, self.geom_data.collisionRequests, strict=True):
            req.security_margin = scene if pair.second >= self._n_robot else margin_m
            req.enable_contact = True
            req.num_max_contacts = 1

    def _hand_of(self) -> dict[str, str]:
        out = {}
        for hand, spec in self.model.profile.hands.items():
            for link in spec.contact_links:
                out[link] = hand
        return out

    def _robot_pairs(self) -> tuple[list[pin.CollisionPair], list[tuple[str, str]]]:
        """Self-collision pairs worth checking, and those dropped for touching at home."""
        if self.model in _ROBOT_PAIRS:
            return _ROBOT_PAIRS[self.model]
        gm, m = self.geom_model, self.model.model
        objs = gm.geometryObjects
        hand_of = self._hand_of()
        home = self.model.home_q()
        robot_pairs = []
        for i in range(self._n_robot):
            ji = objs[i].parentJoint
            for j in range(i + 1, self._n_robot):
                jj = objs[j].parentJoint
                if ji == jj or m.parents[ji] == jj or m.parents[jj] == ji:
                    continue
                hi, hj = hand_of.get(self._link[i]), hand_of.get(self._link[j])
                if hi is not None and hi == hj:
                    continue
                robot_pairs.append(pin.CollisionPair(i, j))
        # drop pairs that already touch at home (structural overlaps)
        probe = pin.GeometryModel()
        for g in objs:
            probe.addGeometryObject(g)
        for p in robot_pairs:
            probe.addCollisionPair(p)
        pdata = probe.createData()
        pin.computeCollisions(m, m.createData(), probe, pdata, home, False)
        keep, ignored = [], []
        for k, p in enumerate(robot_pairs):
            if pdata.collisionResults[k].isCollision():
                ignored.append((self._link[p.first], self._link[p.second]))
            else:
                keep.append(p)
        _ROBOT_PAIRS[self.model] = keep, ignored
        return keep, ignored

    def _add_pairs(self) -> None:
        gm, objs = self.geom_model, self.geom_model.geometryObjects
        hand_of = self._hand_of()
        keep, self.ignored_at_home = self._robot_pairs()
        for p in keep:
            gm.addCollisionPair(p)
        # scene pairs: moving robot geometries x obstacles
        for k in range(len(self.obstacles)):
            o = self._n_robot + k
            for i in range(self._n_robot):
                if objs[i].parentJoint == 0:
                    continue
                if self._link[i] in hand_of and self._owner(self._link[o]) in self.touch_ok:
                    continue
                gm.addCollisionPair(pin.CollisionPair(i, o))

    @staticmethod
    def _owner(obstacle: str) -> str:
        """Return the object an obstacle belongs to: ``spray:0`` -> ``spray`` (compound parts)."""
        return obstacle.partition(":")[0]

    @property
    def n_pairs(self) -> int:
        """Number of pairs checked (self + scene)."""
        return len(self.geom_model.collisionPairs)

    def contacts(self, q: np.ndarray) -> list[Contact]:
        """Every colliding pair (closer than ``margin_m``) at configuration ``q``."""
        data = self.model.forward(q)
        pin.updateGeometryPlacements(self.model.model, data, self.geom_model, self.geom_data)
        if not pin.computeCollisions(self.geom_model, self.geom_data, False):
            return []
        out = []
        for k, pair in enumerate(self.geom_model.collisionPairs):
            res = self.geom_data.collisionResults[k]
            if not res.isCollision():
                continue
            # coal reports penetration as a negative signed distance
            depth = max(0.0, -res.getContact(0).penetration_depth) if res.numContacts() else 0.0
            if (depth <= self.tip_rest_m and self._link[pair.first] in self._tips
                    and self._link[pair.second] in self.rest_on):
                continue  # a fingertip resting on the table
            out.append(
                Contact(
                    self._link[pair.first],
                    self._link[pair.second],
                    float(depth),
                    pair.second >= self._n_robot,
                )
            )
        return out
