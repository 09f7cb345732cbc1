"""Motions: how a skill's key pose becomes a checked, smoothed, executed movement in PyBullet.

A policy (the scripted expert, or RASNet-GMM) proposes the skill's key pose: one arm's joint
configuration (the grasp, the handover, the pour). The motion builds the way there and back
around it (pre-pose along the palm's approach axis, lift or retreat), solves IK for those,
checks every configuration and path segment for joint limits, self-collision and scene
collision **before anything moves** (an infeasible node raises InfeasibleError, which the
executor treats as a refusal), smooths each segment with ruckig within the profile's limits,
and plays it at the control rate with position control. Motions are behaviours: ``update()``
advances one control step and returns RUNNING until the motion ends.

Motions are registered by name (the skill's ``motion``) in :data:`motions`; a package adds its
own under the ``skillgraph.motions`` entry points.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Generator
from typing import NamedTuple

import numpy as np

from skillgraph.errors import InfeasibleError
from skillgraph.predicates import Delivered
from skillgraph.registry import Registry
from skillgraph.sim.pose import quat_to_matrix
from skillgraph.skill import Skill, SkillParams
from skillgraph.world import Behaviour, Status

motions: Registry = Registry("motion", "skillgraph.motions")


class KeyPose(NamedTuple):
    """A policy's proposal for one skill: the arm and its joint configuration at the key pose."""

    arm: str
    q_arm: np.ndarray  # radians, in the profile's arm joint order
    source: str  # "expert", "rasnet", ...
    info: dict = {}


class Segment(NamedTuple):
    """One smoothed piece of a motion, for the report."""

    name: str
    duration_s: float
    max_tracking_error_rad: float


class MotionBehaviour(Behaviour):
    """A motion as a generator of control steps; subclasses write ``run()``."""

    def __init__(self, skill: Skill, params: SkillParams, world):
        super().__init__(skill, params)
        self.world = world
        self.segments: list[Segment] = []
        self.timings: dict[str, float] = {}
        self._gen: Generator[None, None, Status] | None = None

    def initialise(self) -> None:
        self._gen = self.run()
        self.feedback_message = f"{self.skill.describe(self.params)}: planning"

    def update(self) -> Status:
        try:
            next(self._gen)
            return Status.RUNNING
        except StopIteration as stop:
            return stop.value or Status.SUCCESS

    def terminate(self, status: Status) -> None:
        if self._gen is not None:
            self._gen.close()
        self._gen = None

    def run(self) -> Generator[None, None, Status]:  # pragma: no cover - abstract
        raise NotImplementedError
        yield

    # -- building blocks ------------------------------------------------------------------

    def say(self, text: str) -> None:
        who = self.skill.describe(self.params) if self.skill is not None else type(self).__name__
        self.feedback_message = f"{who}: {text}"

    def play(self, name: str, waypoints: list[dict[str, float]], scale: float = 1.0):
        """Smooth joint-space waypoints with ruckig and play them; yields once per control step.

        Args:
            scale: fraction of the profile's limits (slower near objects).
        """
        from skillgraph.kinematics.smoothing import smooth

        w = self.world
        joints = list(waypoints[0])
        traj = smooth(w.profile, joints, [[wp[j] for j in joints] for wp in waypoints], scale=scale)
        worst = 0.0
        steps_per_sample = max(1, round(1.0 / (w.profile.control_rate_hz * w.client.time_step_s)))
        for k in range(len(traj.times)):
            w.robot.command(dict(zip(joints, traj.positions[k], strict=True)),
                            velocity=dict(zip(joints, traj.velocities[k], strict=True)))
            w.step(steps_per_sample)
            actual = w.robot.q_array(joints)
            worst = max(worst, float(np.abs(actual - traj.positions[k]).max()))
            yield
        self.segments.append(Segment(name, float(traj.duration), worst))

    def hand_to(self, arm: str, posture: str, seconds: float = 0.6, force_scale: float = 1.0,
                frac: float = 1.0):
        """Move the arm's hand to a named posture (or ``frac`` of the way there) over
        ``seconds``, linear in joint space."""
        w = self.world
        hand = w.profile.hand_of(arm)
        start = w.robot.q_array(hand.joints)
        goal = start + frac * (np.array(hand.postures[posture]) - start)
        n = max(1, round(seconds * w.profile.control_rate_hz))
        for k in range(1, n + 1):
            q = start + (goal - start) * k / n
            w.robot.command(dict(zip(hand.joints, q, strict=True)), force_scale)
            w.step(max(1, round(1.0 / (w.profile.control_rate_hz * w.client.time_step_s))))
            yield

    def close_guarded(self, arm: str, posture: str, obj: str, seconds: float = 0.8,
                      squeeze: float = 0.1):
        """Close toward ``posture`` digit by digit: each closing joint stops where a link it
        moves touches ``obj`` (the first tip to arrive does not push the object ahead of it);
        once every closing joint has stopped or arrived, all squeeze ``squeeze`` (a fraction
        of their whole closing) further."""
        w = self.world
        hand = w.profile.hand_of(arm)
        start = w.robot.q_array(hand.joints)
        goal = np.array(hand.postures[posture])
        body = w.scene[obj].body
        moves = [w.robot.links_moved_by(j) for j in hand.joints]
        closing = np.abs(goal - start) > 1e-6
        stopped = ~closing
        frac = np.zeros(len(start))
        n = max(1, round(seconds * w.profile.control_rate_hz))
        for _ in range(n):
            touching = w.robot.contacts_with(body, hand.contact_links)
            stopped |= np.array([bool(m & touching) for m in moves])
            frac = np.where(stopped, frac, np.minimum(1.0, frac + 1.0 / n))
            done = bool(np.all(stopped | (frac >= 1.0)))
            q = start + (goal - start) * np.where(done & stopped & closing,
                                                  np.minimum(1.0, frac + squeeze), frac)
            w.robot.command(dict(zip(hand.joints, q, strict=True)))
            w.step(max(1, round(1.0 / (w.profile.control_rate_hz * w.client.time_step_s))))
            yield
            if done:
                return

    def wait(self, seconds: float):
        n = max(1, round(seconds * self.world.profile.control_rate_hz))
        for _ in range(n):
            self.world.step(max(1, round(1.0 / (self.world.profile.control_rate_hz * self.world.client.time_step_s))))
            yield

    def stand_up(self, arm: str, obj: str, q: np.ndarray, checks, tries: int = 3):
        """Before letting a tall object held from above go, turn the hand about the object's
        centre until the object stands as it will rest (within :data:`STAND_UP_TOL_DEG`), as
        it is held now, not as it was planned: a can wrapped from above turns in the fingers
        as it is carried and lowered ("I want Fanta" seed 12: planned upright at the human
        palm, it arrived 10.8 deg off, was lowered to 20 deg and toppled off the palm when let
        go). The turn raises the object's lowest point. A turn whose path ``checks`` refuse is
        not made.

        Args:
            q: the configuration the arm was last commanded to (where it stands).

        Returns (through ``yield from``): the configuration the arm ends at, or None if it did
        not move (already upright, not tall, or no clear turn).
        """
        from skillgraph.kinematics.ik import Target
        from skillgraph.sim.expert import _rest_axis

        w = self.world
        ee = w.profile.arms[arm].ee_frame
        # held from above (the palm facing down): a can side-grasped about its middle tips in
        # the fingers about their grip line, which turning the hand does not undo ("Give me
        # the Fanta and then a tissue" seed 0: turned, it went from 12 to 16 deg)
        if not _topples(w, obj) or w.model.frame_pose(q, ee)[2, 2] > -math.cos(math.radians(45)):
            return None
        moved = None
        for _ in range(tries):
            pose = w.scene.pose(obj)
            centre = np.array(pose.position)
            axis = _rest_axis(w, obj, quat_to_matrix(pose.orientation))
            tilt = math.degrees(math.acos(min(1.0, float(axis[2]))))
            if tilt <= STAND_UP_TOL_DEG:
                break
            # the object's axis up, its centre where it is; the turn about the vertical is free
            now = w.model.frame_pose(q, ee)
            target = Target.axis_aligned(centre, now[:3, :3].T @ axis, [0.0, 0.0, 1.0],
                                         point_local=now[:3, :3].T @ (centre - now[:3, 3]))
            q_up = _continue(w, arm, [target], q)
            problems = ["unreachable"] if q_up is None else checks.path([q, q_up], from_contact=True)
            if problems:
                self.say(f"the {obj} is {tilt:.0f} deg off upright; not turned ({problems[0]})")
                break
            self.say(f"standing the {obj} up ({tilt:.0f} deg off upright)")
            yield from self.play("stand up", [self.arm_dict(arm, q), self.arm_dict(arm, q_up)], scale=0.3)
            yield from self.wait(0.2)
            q = moved = q_up
        return moved

    def arm_dict(self, arm: str, q_full: np.ndarray) -> dict[str, float]:
        m = self.world.model
        return {j: float(q_full[m.index(j)]) for j in self.world.profile.arms[arm].joints}


def scene_obstacles(world, skip: tuple[str, ...] = ()):
    """Collision primitives of the table and every object (boxes around their own geometry)."""
    from skillgraph.kinematics.collision import Obstacle

    sc = world.scene
    out = []
    lo, hi = sc.client.getAABB(sc.table_body)
    top = np.array(hi)
    out.append(Obstacle.box("table", (hi[0] - lo[0], hi[1] - lo[1], 0.04),
                            (0.5 * (lo[0] + hi[0]), 0.5 * (lo[1] + hi[1]), top[2] - 0.02)))
    for name in sc.names():
        if name in skip or sc.kind(name) == "water":
            continue
        parts = getattr(sc[name].model, "_parts", None)
        if parts:  # compound objects (the human hand): one primitive per part
            out += _part_obstacles(name, parts, sc.pose(name).matrix())
            continue
        b_lo, b_hi = sc[name].model.bounds_m
        pose = sc.pose(name)
        local_c = 0.5 * (np.array(b_lo) + np.array(b_hi))
        centre = pose.matrix() @ np.r_[local_c, 1.0]
        out.append(Obstacle.box(name, tuple(np.array(b_hi) - np.array(b_lo)), tuple(centre[:3]),
                                tuple(pose.orientation)))
    return out


def _part_obstacles(name: str, parts, world_from_obj: np.ndarray):
    """Boxes and cylinders stay as they are; capsules become cylinders as long as the capsule
    (caps included)."""
    import pybullet

    from skillgraph.kinematics.collision import Obstacle
    from skillgraph.sim.pose import matrix_to_quat, quat_to_matrix

    out = []
    for i, p in enumerate(parts):
        local = np.eye(4)
        local[:3, :3], local[:3, 3] = quat_to_matrix(p.orientation), p.position
        pose = world_from_obj @ local
        quat = matrix_to_quat(pose[:3, :3])
        if p.radius == 0.0:
            out.append(Obstacle.box(f"{name}:{i}", tuple(2 * np.array(p.half_extents)), pose[:3, 3], quat))
        elif p.length > 0.0:
            caps = 0.0 if p.shape == pybullet.GEOM_CYLINDER else 2 * p.radius
            out.append(Obstacle.cylinder(f"{name}:{i}", p.radius, p.length + caps, pose[:3, 3], quat))
        else:
            out.append(Obstacle.sphere(f"{name}:{i}", p.radius, pose[:3, 3]))
    return out


class _Checks:
    """Feasibility of a motion's configurations and paths, as one-line reasons."""

    # Routes keep this far from everything where they can: the arm tracks its trajectory to
    # about 0.05 rad, a centimetre at the hand, and a route planned at zero clearance met the
    # can it was going to grasp.
    route_margin_m = 0.015
    # how much deeper a contact a path starts in may get on its way out (the checker's depth
    # is read every 0.02 rad of the path, and a grazing contact's depth wobbles as it slides)
    deepening_m = 0.002

    def __init__(self, world, touch: tuple[str, ...] = (), skip: tuple[str, ...] = (),
                 searches: int = 1, extra: tuple = (), tip_rest_m: float = 0.0):
        """``tip_rest_m``: how far fingertips may rest in the table (a grasp's
        ``Skill.tip_rest_m``), for every check but the routes' clearance."""
        from skillgraph.kinematics.collision import CollisionChecker

        self.searches = searches  # path searches allowed for this motion (they cost seconds)
        obstacles = scene_obstacles(world, skip) + list(extra)
        self.model = world.model
        self.free = CollisionChecker(world.model, obstacles, tip_rest_m=tip_rest_m)
        self.clear = CollisionChecker(world.model, obstacles, scene_margin_m=self.route_margin_m)
        self.touch = (CollisionChecker(world.model, obstacles, touch_ok=touch,
                                       tip_rest_m=tip_rest_m) if touch else self.free)
        self._segments: dict[tuple, list[str]] = {}

    def config(self, q: np.ndarray, touching: bool = False) -> list[str]:
        return self.path([q], touching)

    def path(self, qs: list[np.ndarray], touching: bool = False,
             from_contact: bool = False, margin: bool = False, graze_m: float = 0.0,
             fixed_ok: tuple[str, ...] = ()) -> list[str]:
        """Violations along the straight joint-space segments through ``qs``.

        Args:
            from_contact: contacts the path starts in are allowed until they first clear, as
                long as they get no deeper (the arm may rest against something when the
                motion begins, e.g. a forearm grazing the human hand after a lift, and must be
                free to move away from it, not further into it: on humanoid seed 1005 a carry
                pressed on into the hand, which stopped the shoulder 0.86 rad behind its
                command until it slipped past and threw the can).
            graze_m: with ``from_contact``, new contacts at most this deep are let pass.
            fixed_ok: with ``from_contact``, obstacles (by name) contacts with which are let
                pass: immovable ones a sweeping finger merely stops at, e.g. the table.
        """
        from skillgraph.kinematics.feasibility import check_path

        checker = self.touch if touching else self.clear if margin else self.free
        if not from_contact:
            return [str(v) for v in check_path(self.model, qs, checker=checker).violations]
        allowed = {(c.link, c.other): c.depth_m for c in checker.contacts(qs[0])}
        out: list[str] = []
        for k in range(len(qs) - 1):
            a, b = qs[k], qs[k + 1]
            n = max(1, math.ceil(float(np.max(np.abs(b - a))) / 0.02))
            for j in range(1, n + 1):
                hits = {(c.link, c.other): c for c in checker.contacts(a + (b - a) * (j / n))}
                # a contact that cleared is an obstacle again; one may not deepen meanwhile
                allowed = {key: d for key, d in allowed.items() if key in hits}
                for key, c in hits.items():
                    if graze_m > 0.0 and c.depth_m <= graze_m:  # (a touch reads 0 mm deep)
                        continue
                    if c.other.split(":")[0] in fixed_ok:
                        continue
                    if key not in allowed or c.depth_m > allowed[key] + self.deepening_m:
                        out.append(f"{c.link} hits {c.other} ({c.depth_m * 1000:.1f} mm deep) "
                                   f"at path s={k + j / n:.2f}")
                if out:
                    return out
        return out

    def sweep(self, closed: np.ndarray, opened: np.ndarray) -> list[str]:
        """Violations of a hand opening from ``closed`` to ``opened``, over the fingers' whole
        sweep: the table is let pass (it stops a finger), other contacts up to
        ``SWEEP_GRAZE_M`` deep too (a brush nudges; deeper, it would knock the object over)."""
        return self.path([closed, opened], from_contact=True, graze_m=SWEEP_GRAZE_M,
                         fixed_ok=("table",))

    def segment(self, a: np.ndarray, b: np.ndarray, from_contact: bool = False,
                margin: bool = False) -> bool:
        """Whether the straight segment a-b is clear (memoised: roadmap edges are shared)."""
        key = (a.tobytes(), b.tobytes(), from_contact, margin)
        if key not in self._segments:
            self._segments[key] = self.path([a, b], from_contact=from_contact, margin=margin)
        return not self._segments[key]


class _HeldChecks(_Checks):
    """:class:`_Checks` that also keep the held object, carried rigidly by the hand, off the
    human hand (its box at each sampled configuration against the hand's parts), or with
    ``everything`` off the table and every object too. The checks model the arm alone: on the
    desktop a can carried to the palm swept through the hovering fingers, tilted 40 deg in the
    jaws and fell off the palm; the humanoid's bottle, carried to its pouring pose, knocked
    the cup over."""

    step_rad = 0.02  # path sampling, as check_path's

    def __init__(self, world, arm: str, obj: str, everything: bool = False, **kw):
        import coal

        super().__init__(world, **kw)
        self._ee = world.profile.arms[arm].ee_frame
        lo, hi = (np.asarray(b, dtype=float) for b in world.scene[obj].model.bounds_m)
        centre = np.eye(4)
        centre[:3, 3] = 0.5 * (lo + hi)
        hand = world.model.frame_pose(world.q_full(), self._ee)
        self._in_hand = np.linalg.inv(hand) @ world.scene.pose(obj).matrix() @ centre
        self._box = coal.Box(*(hi - lo))
        humans = set(world.scene.names("hand"))
        self._against = []
        for o in scene_obstacles(world, skip=(obj,)):
            name = o.name.split(":")[0]  # a compound's parts are named "hand:<i>"
            if everything or name in humans:
                at = o.placement()
                place = coal.Transform3s(at.rotation, at.translation)
                self._against.append((o.geometry(), place, name))

    def path(self, qs: list[np.ndarray], touching: bool = False,
             from_contact: bool = False, margin: bool = False, **kw) -> list[str]:
        return super().path(qs, touching, from_contact, margin, **kw) or self._held_path(qs)

    def _held_path(self, qs: list[np.ndarray]) -> list[str]:
        import coal

        samples = [qs[0]]
        for a, b in zip(qs, qs[1:], strict=False):
            n = max(1, math.ceil(float(np.max(np.abs(b - a))) / self.step_rad))
            samples += [a + (b - a) * (j / n) for j in range(1, n + 1)]
        req = coal.CollisionRequest()
        for k, q in enumerate(samples):
            t = self.model.frame_pose(q, self._ee) @ self._in_hand
            tf = coal.Transform3s(t[:3, :3], t[:3, 3])
            for geom, place, name in self._against:
                if coal.collide(self._box, tf, geom, place, req, coal.CollisionResult()):
                    return [f"the held object hits the {name} (sample {k} of {len(samples)})"]
        return []


def _carry_checks(world, arm: str, obj: str) -> _Checks:
    """Checks for carrying ``obj`` to the human hand: the arm, and the held object against the
    human hand (:class:`_HeldChecks`). For grippers first; on the humanoid the carry ("I want
    Fanta" seed 17) swung a tall can held from above, its hand tipped 25 deg, through the
    human hand, which knocked it out of the fingers."""
    return _HeldChecks(world, arm, obj, touch=(obj,), skip=(obj,))


#: how deep an opening hand's fingers may graze something on their way (the sweep is sampled
#: linearly in the joints; the fingers, position-controlled, nudge what they brush and stop
#: at nothing): deeper, the opening is refused as one that would knock it over
SWEEP_GRAZE_M = 0.002


def _with_posture(world, q: np.ndarray, arm: str, posture: str, frac: float = 1.0) -> np.ndarray:
    """``q`` with ``arm``'s hand at ``posture``, or ``frac`` of the way there from where it is."""
    hand = world.profile.hand_of(arm)
    q = q.copy()
    for j, v in zip(hand.joints, hand.postures[posture], strict=True):
        i = world.model.index(j)
        q[i] += frac * (v - q[i])
    return q


#: how far off standing a held tall object may be let go (deg): a can let go at 20 deg toppled
#: off the human palm, one at 2 deg stood
STAND_UP_TOL_DEG = 5.0


def _topples(world, obj: str) -> bool:
    """Whether ``obj`` stands taller than its narrowest base is wide (along the axis it rests
    on): let go tipped, such a thing falls over; a flat one settles."""
    from skillgraph.sim.expert import _rest_axis

    rot = quat_to_matrix(world.scene.pose(obj).orientation)
    lo, hi = (np.array(b) for b in world.scene[obj].model.bounds_m)
    size = hi - lo
    k = int(np.argmax(np.abs(rot.T @ _rest_axis(world, obj, rot))))
    return bool(size[k] > min(np.delete(size, k)))


def _continue(world, arm: str, targets, seed: np.ndarray, step_m: float = 0.02):
    """IK by continuation: follow a straight Cartesian line to each target in ``step_m`` steps,
    each solve seeded by the last and never restarted, so consecutive configurations stay close
    (no elbow flips mid-motion). Returns the configuration at the end, or None if it stalls."""
    ik = _arm_ik(world, arm, restarts=0)
    q = seed
    ee = world.profile.arms[arm].ee_frame
    for target in targets:
        now = world.model.frame_pose(q, ee)
        start = now[:3, 3]
        if target.point_local is not None:  # the point the target places, not the frame's origin
            start = start + now[:3, :3] @ target.point_local
        n = max(1, int(np.ceil(np.linalg.norm(target.position - start) / step_m)))
        for k in range(1, n + 1):
            t = type(target)(start + (target.position - start) * k / n, target.rotation,
                             target.axis_local, target.axis_world, target.point_local)
            res = ik.solve(t, q)
            if not res.converged:
                return None
            q = res.q
    return q


def _ready_chain(world, arm: str, start: np.ndarray) -> list[np.ndarray]:
    """The profile's ready waypoints as full configurations (other joints as in ``start``)."""
    spec = world.profile.arms[arm]
    out = []
    for wp in spec.ready:
        q = start.copy()
        for j, v in zip(spec.joints, wp, strict=True):
            q[world.model.index(j)] = v
        out.append(q)
    return out


#: the most a carry may tip the held object beyond how it hangs at the route's end (deg): a joint-space
#: route turns the wrist freely, and on the desktop three deliveries of 100 turned a side-grasped
#: can upside down on the way and back, which slid it along the jaws and off the palm
MAX_CARRY_TILT_DEG = 45.0


def _carry_tilt_deg(world, arm: str, route: list[np.ndarray], steps: int = 8,
                    reference: np.ndarray | None = None) -> float:
    """The largest angle (deg) between the vertical and the held object's axis that was
    vertical at ``reference`` (default ``route[0]``), along the straight joint-space segments
    of ``route``."""
    ee = world.profile.arms[arm].ee_frame
    at = route[0] if reference is None else reference
    up = world.model.frame_pose(at, ee)[:3, :3].T @ np.array([0.0, 0.0, 1.0])
    worst = 0.0
    for a, b in zip(route[:-1], route[1:], strict=False):
        for s in np.linspace(0.0, 1.0, steps + 1)[1:]:
            z = world.model.frame_pose(a + (b - a) * s, ee)[:3, :3] @ up
            worst = max(worst, math.degrees(math.acos(float(np.clip(z[2], -1.0, 1.0)))))
    return worst


def _tilting(world, arm: str, route: list[np.ndarray], obj: str) -> list[str]:
    """A one-line violation if carrying along ``route`` tips ``obj`` more than
    :data:`MAX_CARRY_TILT_DEG` beyond the tilt of the route's end (a handover pose may turn the
    hand on purpose), else none. For a parallel gripper: two jaws hold an object about the
    line through their contacts, so a tipped object turns in them. For a hand, only where the
    skill that grasped the object sets a limit (``Skill.max_carry_tilt_deg``): the humanoid's
    wrapped grasp carries a can or a pinched tissue through 75-86 deg mid-route and delivers it
    (its deliver/tissue went from 12/13 to 6/16 with the check)."""
    limit = _carry_tilt_limit(world, arm, obj)
    if limit is None:
        return []
    tilt = _carry_tilt_deg(world, arm, route)
    planned = _carry_tilt_deg(world, arm, [route[0], route[-1]], steps=1)
    if tilt - planned > limit:
        return [f"the carry tips the {obj} {tilt:.0f} deg on the way ({planned:.0f} at its end)"]
    return []


def _grasped_with(world, obj: str):
    """The grasp skill that took ``obj`` in hand, or None (a world may not record it)."""
    return getattr(world, "grasped_with", {}).get(obj)


def _carry_tilt_limit(world, arm: str, obj: str) -> float | None:
    """How far (deg) a carry of ``obj`` in ``arm``'s hand may tip it beyond the tilt of its end;
    None: any (see :func:`_tilting`)."""
    if world.profile.hand_of(arm).is_gripper:
        return MAX_CARRY_TILT_DEG
    return getattr(_grasped_with(world, obj), "max_carry_tilt_deg", None)


def _level_edges(world, arm: str, start: np.ndarray, goal: np.ndarray, obj: str):
    """For :func:`_route`: ``keeps(a, b)``, whether the straight segment a-b keeps the object
    held at ``start`` within its carry tilt limit (beyond the tilt at ``goal``), memoised; None
    when the object has no limit. Routing round a tipping edge finds the level way where a
    check of the finished route only refused it (humanoid, "Hand me the squashed Coke" seed
    17: every handover pose refused, each route tipping the palm 75 deg).
    """
    limit = _carry_tilt_limit(world, arm, obj)
    if limit is None:
        return None
    allowed = _carry_tilt_deg(world, arm, [start, goal], steps=1) + limit
    seen: dict[tuple[bytes, bytes], bool] = {}

    def keeps(a: np.ndarray, b: np.ndarray) -> bool:
        key = (a.tobytes(), b.tobytes())
        if key not in seen:
            seen[key] = _carry_tilt_deg(world, arm, [a, b], reference=start) <= allowed
        return seen[key]

    return keeps


def _carry_speed(world, params) -> float:
    """The share of the joint limits a held object is carried at: a fingertip grasp from above
    (lift_up, top_pinch) holds less than a wrapped side grasp, and a fast carry shook a puck
    out of the hand on its way to the human's."""
    how = _grasped_with(world, params.obj)
    return 0.6 if getattr(how, "approach", "side") == "side" else 0.35


def _raised_configs(world, arm: str, q: np.ndarray, heights=(0.08, 0.16),
                    checks: _Checks | None = None) -> list[np.ndarray]:
    """``q`` with the hand carried straight up by each height, as it is oriented (continuation
    IK; the heights it cannot reach are left out): roadmap nodes for a carry, since lifting
    the held object clear first takes the elbow off whatever the hand came from. With
    ``checks``, a height whose continued configuration collides is solved again with restarts
    for one clear of them: raised 8 or 16 cm with the hand kept as it was, the wrist turned
    the closed thumb into the forearm (deliver/coke seed 1006, whose only way to the human
    palm led up first)."""
    ee = world.model.frame_pose(q, world.profile.arms[arm].ee_frame)
    out = []
    for dz in heights:
        target = _upright_target(ee[:3, 3] + [0, 0, dz], ee)
        up = _continue(world, arm, [target], q)
        if up is not None and checks is not None and checks.config(up):
            res = _arm_ik(world, arm).solve(target, up, accept=lambda c: not checks.config(c),
                                            max_rejections=20)
            up = res.q if res.converged else up
        if up is not None:
            out.append(up)
    return out


def _arm_ik(world, arm: str, restarts: int | None = None):
    """The arm's IK, cached on the world: with ``restarts`` random restarts (None: ArmIK's
    default; the continuation IK has none)."""
    from skillgraph.kinematics.ik import ArmIK

    cache = world.__dict__.setdefault("_motion_ik", {})
    if (arm, restarts) not in cache:
        kw = {} if restarts is None else {"restarts": restarts}
        cache[arm, restarts] = ArmIK(world.model, arm, **kw)
    return cache[arm, restarts]


def _escape_configs(world, arm: str, q: np.ndarray, step_m: float = 0.03) -> list[np.ndarray]:
    """``q`` with the hand moved ``step_m`` down, or along either horizontal axis, as it is
    oriented (continuation IK; the moves it cannot make are left out): ways out of a contact."""
    ee = world.model.frame_pose(q, world.profile.arms[arm].ee_frame)
    out = []
    for d in ((0, 0, -1), (-1, 0, 0), (1, 0, 0), (0, -1, 0), (0, 1, 0)):
        moved = _continue(world, arm, [_upright_target(ee[:3, 3] + np.multiply(d, step_m), ee)], q)
        if moved is not None:
            out.append(moved)
    return out


def _turned_configs(world, arm: str, q: np.ndarray, degrees=(15, -15, 30, -30, 45, -45),
                    heights=(0.0, 0.04, 0.08)) -> list[np.ndarray]:
    """``q`` with the hand turned about the vertical through it by each angle, at each height
    above where it is (continuation IK; what it cannot reach is left out). An upright held
    object stays upright."""
    ee = world.model.frame_pose(q, world.profile.arms[arm].ee_frame)
    out = []
    for deg in degrees:
        c, s = math.cos(math.radians(deg)), math.sin(math.radians(deg))
        turned = ee.copy()
        turned[:3, :3] = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]) @ ee[:3, :3]
        for dz in heights:
            moved = _continue(world, arm, [_pose_target(_raised(turned, dz))], q)
            if moved is not None:
                out.append(moved)
    return out


def _route(world, arm: str, start: np.ndarray, goal: np.ndarray, checks: _Checks,
           via_goal: list[np.ndarray] = (), from_contact: bool = False,
           seed: int = 0, keeps=None) -> tuple[list[np.ndarray], list[str]]:
    """Collision-free joint-space waypoints from ``start`` to ``goal``.

    First the straight segment; then the shortest way over a small roadmap whose nodes are the
    start, the profile's ready waypoints, ``via_goal`` (extra configurations: above the goal, on
    the line it is approached along, or above the start) and the goal, with an edge wherever the straight segment is clear (checked lazily, memoised);
    then, within this motion's search budget, RRT-Connect. Returns (waypoints, problems);
    problems name what blocks the straight segment when every way fails. ``from_contact``: see
    :meth:`_Checks.path` (applies to the segments leaving the start). ``keeps(a, b)``: a
    further test every roadmap edge must pass (:func:`_level_edges`; the search ignores it).
    """
    import networkx as nx

    from skillgraph.kinematics.path_planner import plan_path

    nodes = [start, *_ready_chain(world, arm, start)]
    nodes += list(via_goal)

    def clear(a, b, contact, margin):
        return checks.segment(a, b, contact, margin) and (keeps is None or keeps(a, b))

    def over_roadmap(nodes):
        """The shortest clear way from start (node 0) to goal (the last node), else None."""
        target = len(nodes) - 1
        for margin in (True, False):  # a way with clearance to spare, else any clear way
            if clear(start, goal, from_contact, margin):
                return [start, goal]
            g = nx.Graph()
            g.add_nodes_from(range(len(nodes)))
            for i in range(len(nodes)):
                for j in range(i + 1, len(nodes)):
                    if (i, j) != (0, target):
                        g.add_edge(i, j, w=float(np.abs(nodes[i] - nodes[j]).max()))
            while True:  # lazy shortest path: check the best candidate's edges, drop blocked ones
                try:
                    best = nx.shortest_path(g, 0, target, weight="w")
                except nx.NetworkXNoPath:
                    break
                blocked = [(a, b) for a, b in zip(best, best[1:], strict=False)
                           if not clear(nodes[a], nodes[b], from_contact and a == 0, margin)]
                if not blocked:
                    return [nodes[i] for i in best]
                g.remove_edges_from(blocked)
        return None

    way = over_roadmap([*nodes, goal])
    in_contact = way is None and from_contact and bool(checks.config(start))
    if in_contact:
        # every way out of the contact the start is in pressed further in (humanoid "Hand me
        # the squashed Coke" seed 2: the 6 cm lift ended with the forearm on a human finger):
        # the hand moved a few cm down, back along its lift, or sideways first; tried only
        # now, so a way found without them stays the one taken
        nodes += _escape_configs(world, arm, start)
        way = over_roadmap([*nodes, goal])
    if way is None:
        # the hand turned about the vertical where it is (and raised) first: the turn swings
        # the elbow, which on deliver/coke seed 1006 hung over the human fingers and dipped
        # into them on every way out; only turns the arm leaves the start for clear of
        # everything, so the roadmap stays small
        nodes += [q for q in _turned_configs(world, arm, start)
                  if not checks.config(q) and checks.segment(start, q, from_contact)]
        way = over_roadmap([*nodes, goal])
    if way is not None:
        return way, []
    problems = checks.path([start, goal], from_contact=from_contact)
    if not problems:  # the straight way is clear of collisions: it is ``keeps`` that refused it
        problems = ["no way there keeps the held object within its carry tilt"]
    nodes.append(goal)
    if checks.searches <= 0:
        return [], problems
    checks.searches -= 1
    head = [start]
    if in_contact:
        # the search cannot grow from a configuration in contact: leave it first, to the
        # nearest roadmap node the arm reaches from there moving out of the contact
        away = [q for q in nodes[1:-1] if not checks.config(q) and checks.segment(start, q, True)]
        if away:
            head = [start, min(away, key=lambda q: float(np.abs(q - start).max()))]
    res = plan_path(world.model, checks.free, head[-1], goal, list(world.profile.arms[arm].joints),
                    seed=seed, max_iterations=600)
    return (head[:-1] + res.waypoints, []) if res.ok else ([], problems)


def _pose_target(pose: np.ndarray):
    from skillgraph.kinematics.ik import Target

    return Target.pose(pose)


def _upright_target(position: np.ndarray, key_ee: np.ndarray):
    """Keep the grasp frame's most vertical axis (y for a side grasp, z from above) where it
    was, so the held object stays upright; the yaw may change."""
    from skillgraph.kinematics.ik import Target

    k = int(np.argmax(np.abs(key_ee[2, :3])))
    local = np.zeros(3)
    local[k] = 1.0
    return Target.axis_aligned(position, local, key_ee[:3, k])


class GraspMotion(MotionBehaviour):
    """Reach a pre-grasp pose 4.5-8 cm back along the palm normal, open the hand to the skill's
    pre-shape, move in, close to the skill's posture, lift 12 cm (8 or 6 cm where 12 is out of
    reach or not clear) and hold for a second."""

    approaches_m = (0.08, 0.06, 0.045)  # pre-grasp distance back along the palm normal
    # the highest clear one: 6 cm still counts as lifted (5 cm) where the forearm would rise
    # into the offered hand higher up ("Give me a tissue" seed 18, "I want Sprite" seed 6)
    lifts_m = (0.12, 0.08, 0.06)
    # a lift may brush something this far into its collision model (boxes round objects,
    # primitives round the human hand): lift_up/coke seed 1005's forearm passed 0.6 mm into
    # the hand's; the Fanta lifts the check is for went 6.6 mm in
    lift_graze_m = 0.001
    clearances_m = (0.06, 0.12, 0.2)  # the roadmap's nodes above the pre-grasp pose

    def run(self):
        w, p = self.world, self.params
        arm, posture = p.arm, self.skill.posture or "side_grasp"
        checks = _Checks(w, touch=(p.obj,))
        plan: dict[str, np.ndarray] = {}
        preshape = self.skill.preshape or "open"
        start = w.q_full()  # the arm travels with the hand as it is, pre-shapes at the pre-grasp
        ee = w.profile.arms[arm].ee_frame
        travel = {j: start[w.model.index(j)] for j in w.profile.hand_of(arm).joints}

        def as_travel(q):
            q = q.copy()
            for j, v in travel.items():
                q[w.model.index(j)] = v
            return q

        def check(arm_, frame, target, q_key):
            # cheapest first: configurations, then short paths, then the route (may search)
            q_key = _with_posture(w, q_key, arm, preshape)
            problems = checks.config(q_key, touching=True)
            if problems:
                return problems
            key_ee = w.model.frame_pose(q_key, ee)
            for back in self.approaches_m:  # the longest approach whose pre-grasp pose is clear
                pre = key_ee.copy()
                pre[:3, 3] -= key_ee[:3, 2] * back
                q_pre = _continue(w, arm, [_pose_target(pre)], q_key)
                if q_pre is None:
                    problems = ["pre-grasp pose unreachable"]
                    continue
                problems = checks.config(q_pre) or checks.path([q_pre, q_key], touching=True)
                if problems:
                    continue
                # the hand opens to the pre-shape there: the thumb swings out of the palm's plane
                # (it knocked over a can 14 cm from a crushed one while opening above it); if
                # that sweep is not clear, it opens higher up and comes down pre-shaped
                q_open = q_pre
                problems = checks.path([as_travel(q_pre), q_pre])
                for dz in self.clearances_m[:2] if problems else ():
                    q_up = _continue(w, arm, [_pose_target(_raised(pre, dz))], q_pre)
                    if q_up is not None and not (checks.path([as_travel(q_up), q_up])
                                                 or checks.path([q_up, q_pre])):
                        q_open, problems = q_up, []
                        break
                if not problems:
                    break
            if problems:
                return problems
            q_lift, problems = self._lift(arm, posture, key_ee, q_key, checks)
            if problems:
                return problems
            via, q = [], q_pre
            for dz in self.clearances_m:  # straight up from the pre-grasp pose
                q = _continue(w, arm, [_pose_target(_raised(pre, dz))], q)
                if q is None:
                    break
                via.append(as_travel(q))
            route, problems = _route(w, arm, start, as_travel(q_open), checks, via_goal=via)
            if problems and len(via) < len(self.clearances_m):
                # the hand could not be carried straight up from the pre-grasp pose as it is
                # turned (side_grasp/spray seed 1006: a bottle 0.54 m out, the shoulder's yaw at
                # its limit), so the roadmap had no way down onto it from above: those heights
                # with the hand's turn about the vertical free, solved again clear of the scene
                # where they collide; only now, so a route found without them stays the one taken
                more = _raised_configs(w, arm, q_pre, self.clearances_m[len(via):], checks)
                if more:
                    again, still = _route(w, arm, start, as_travel(q_open), checks,
                                          via_goal=via + [as_travel(q) for q in more])
                    if not still:
                        route, problems = again, []
            if problems:
                return problems
            plan.update(route=route, open=q_open, pre=q_pre, key=q_key, lift=q_lift)
            return []

        self.say("choosing the grasp")
        try:
            key = w.policy.key_pose(self.skill, p, w, check)
        except InfeasibleError:
            rest = self.skill.tip_rest_m
            if not rest or not w.profile.hand_of(arm).fingertip_links:
                raise
            # no pose clear of the table: the fingertips may rest on it (they yield); tried
            # second, since a hand that clears the table holds more often (lift_up/coke, bench
            # seeds 1000-1019: 16/20 with resting allowed from the start, 18/20 without)
            self.say("no grasp clear of the table: resting the fingertips on it "
                     f"(<= {rest * 1000:.0f} mm)")
            checks = _Checks(w, touch=(p.obj,), tip_rest_m=rest)
            w.tip_rest_m = rest
            try:
                key = w.policy.key_pose(self.skill, p, w, check)
            finally:
                w.tip_rest_m = 0.0
        if not plan:  # a learned policy's proposal: check it the same way
            q = w.q_full()
            for j, v in zip(w.profile.arms[arm].joints, key.q_arm, strict=True):
                q[w.model.index(j)] = v
            problems = check(arm, None, None, q)
            if problems:
                raise InfeasibleError(f"{self.skill.name} of {p.obj}", problems[:3])
        self.say("reaching the pre-grasp pose")
        yield from self.play("approach", [self.arm_dict(arm, q) for q in plan["route"]])
        self.say(f"opening the hand to {preshape}")
        yield from self.hand_to(arm, preshape, 0.4)
        if plan["open"] is not plan["pre"]:  # opened higher up: down to the pre-grasp pose
            yield from self.play("lower", [self.arm_dict(arm, plan["open"]), self.arm_dict(arm, plan["pre"])],
                                 scale=0.5)
        self.say(f"moving in on the {p.obj}")
        yield from self.play("insert", [self.arm_dict(arm, plan["pre"]), self.arm_dict(arm, plan["key"])],
                             scale=0.5)
        self.say(f"closing to {posture}")
        if self.skill.closing == "guarded":
            yield from self.close_guarded(arm, posture, p.obj, 0.8)
        else:
            yield from self.hand_to(arm, posture, 0.8)
        yield from self.wait(0.3)
        yield from self._closed(arm, plan)
        self.say("done")
        return Status.SUCCESS

    def _closed(self, arm: str, plan: dict[str, np.ndarray]):
        """What the hand does once closed on the object: lift it and hold it for a second."""
        w, p = self.world, self.params
        w.grasped_with[p.obj] = self.skill
        self.say(f"lifting the {p.obj}")
        yield from self.play("lift", [self.arm_dict(arm, plan["key"]), self.arm_dict(arm, plan["lift"])],
                             scale=0.5)
        self.say("holding")
        yield from self.wait(1.0)

    def _lift(self, arm: str, posture: str, key_ee: np.ndarray, q_key: np.ndarray, checks: _Checks):
        """(the lift configuration, hand closed; problems): the highest of ``lifts_m`` reachable
        whose path is clear (touching the grasped object allowed). On ALOHA a wrist rose into
        the human hand hovering over the table and the can stayed 3 cm up; on the humanoid
        ("I want Fanta", bar seeds 11 and 13) the forearm rose into the offered hand, the can
        was not lifted, and every carry from there would have pressed further into the hand."""
        w = self.world
        problems = ["lift pose unreachable"]
        for lift in self.lifts_m:
            q = _continue(w, arm, [_upright_target(key_ee[:3, 3] + [0, 0, lift], key_ee)], q_key)
            if q is None:
                continue
            q = _with_posture(w, q, arm, posture)
            # from the closed hand: a top power grasp's fingers curl under the object and
            # meet the table, which they may leave (lift_up/fanta side-blocked seed 1009 was
            # refused without it)
            problems = checks.path([_with_posture(w, q_key, arm, posture), q], touching=True,
                                   from_contact=True, graze_m=self.lift_graze_m)
            if not problems:
                return q, []
        return None, problems


class HandshakeMotion(GraspMotion):
    """A side grasp of a static human hand: reach, close, hold for a second without lifting
    (the contacts sampled throughout: ``SimWorld.shaken`` records a hold whose every sample
    had the thumb and two fingers on the hand), open, and draw back to the pre-grasp pose."""

    hold_s = 1.0
    samples = 10

    def _lift(self, arm, posture, key_ee, q_key, checks):
        return _with_posture(self.world, q_key, arm, posture), []  # nothing is lifted

    def _closed(self, arm: str, plan: dict[str, np.ndarray]):
        from skillgraph.sim.predicates import clasping

        w, p = self.world, self.params
        self.say(f"holding the {p.obj}")
        held = clasping(w, arm, p.obj)
        for _ in range(self.samples):
            yield from self.wait(self.hold_s / self.samples)
            held = held and clasping(w, arm, p.obj)
        if held:
            w.shaken[p.obj] = arm
        self.say("letting go")
        yield from self.hand_to(arm, self.skill.preshape or "open", 0.5)
        back = [self.arm_dict(arm, plan["key"]), self.arm_dict(arm, plan["pre"])]
        yield from self.play("retreat", back, scale=0.5)


def _raised(pose: np.ndarray, dz: float) -> np.ndarray:
    out = pose.copy()
    out[2, 3] += dz
    return out


class DeliverMotion(MotionBehaviour):
    """Carry the held object above the human palm, lower it onto the palm, open, retreat."""

    def run(self):
        w, p = self.world, self.params
        arm = p.arm
        # whatever the hand was given before, its owner has taken by now
        for fact in w.state():
            if isinstance(fact, Delivered) and fact.obj != p.obj:
                w.take(fact.obj, fact.to)
        checks = _carry_checks(w, arm, p.obj)
        plan: dict[str, np.ndarray] = {}
        start = w.q_full()
        ee = w.profile.arms[arm].ee_frame
        lifts = _raised_configs(w, arm, start, checks=checks)

        def check(arm_, frame, target, q_key):
            key_ee = w.model.frame_pose(q_key, ee)
            q_above = _continue(w, arm, [_upright_target(key_ee[:3, 3] + [0, 0, 0.06], key_ee)], q_key)
            if q_above is None:
                return ["pose above the hand unreachable"]
            # the human fingers reach toward the robot, under the elbow of an arm coming
            # from the middle of the table: over them, from above
            via = lifts + _raised_configs(w, arm, q_above, (0.06, 0.12), checks=checks)
            level = _level_edges(w, arm, start, q_above, p.obj)
            route, problems = _route(w, arm, start, q_above, checks, via_goal=via,
                                     from_contact=True, keeps=level)
            problems = problems or _tilting(w, arm, route, p.obj)
            if problems:
                return problems
            q_back = _continue(w, arm, [_upright_target(key_ee[:3, 3] + [0, 0, 0.10], key_ee)], q_key)
            plan.update(route=route, key=q_key, back=q_back if q_back is not None else q_above)
            return []

        self.say("finding the handover pose")
        w.policy.key_pose(self.skill, p, w, check)
        self.say(f"carrying the {p.obj} to the hand")
        yield from self.play("carry", [self.arm_dict(arm, q) for q in plan["route"]],
                             scale=_carry_speed(self.world, self.params))
        self.say("lowering onto the palm")
        yield from self.play("lower", [self.arm_dict(arm, plan["route"][-1]), self.arm_dict(arm, plan["key"])],
                             scale=0.4)
        key, back = plan["key"], plan["back"]
        stood = yield from self.stand_up(arm, p.obj, key, checks)
        if stood is not None:  # the retreat leaves from where the hand now is
            stood_ee = w.model.frame_pose(stood, ee)
            key, back = stood, _continue(
                w, arm, [_upright_target(stood_ee[:3, 3] + [0, 0, 0.10], stood_ee)], stood)
            back = stood if back is None else back
        self.say("releasing")
        yield from self.hand_to(arm, "open", 0.6)
        yield from self.wait(0.3)
        self.say("retreating")
        yield from self.play("retreat", [self.arm_dict(arm, key), self.arm_dict(arm, back)], scale=0.5)
        yield from self.wait(0.8)
        self.say("done")
        return Status.SUCCESS


def _release_posture(world, arm: str, obj: str) -> str:
    """The posture a hand may let go of ``obj`` on the table with where a flat hand is not
    clear: the pre-shape of the grasp that took it, which was clear of the table round the
    standing object, else "open". Opening flat swings the thumb out of opposition: a side
    grasp held thumb down drove it into the table at every spot of a pass (humanoid "I want
    Fanta" seed 19)."""
    preshape = getattr(_grasped_with(world, obj), "preshape", None)
    return preshape if preshape in world.profile.hand_of(arm).postures else "open"


class PlaceMotion(MotionBehaviour):
    """Carry the held object above a free spot, lower it onto the table, open the hand (flat,
    else to the grasp's pre-shape), draw the hand back along the palm normal (else straight
    up) and take the arm home (out of the other arm's way)."""

    # how far the hand withdraws: 8 cm, else 5 (a placed squashed can's fingers then clear its
    # top, and the way home is checked from there): on "Hand me the squashed Coke" seed 7 the
    # one spot the taker reached had every 8 cm retreat end with a fingertip 0.7 mm in the
    # human hand hovering beside it
    retreats_m = (0.08, 0.05)

    def _retreats(self, key_ee: np.ndarray, top_m: float) -> list[np.ndarray]:
        """Where the hand may withdraw to from ``key_ee``, for each of ``retreats_m``: back
        along the palm normal, then (for a hand beside the object) straight up until it is that
        far above the object's top ``top_m``, the fingers sliding up its side and off it. A
        half-opened side grasp's thumb still reaches round the can: drawn back, it went into
        the placed can at every spot of a pass ("I want Sprite" seed 14)."""
        out = []
        for dist in self.retreats_m:
            back = key_ee.copy()
            back[:3, 3] -= key_ee[:3, 2] * dist
            out.append(back)
            if key_ee[2, 2] > -0.7:  # the palm normal is not already pointing down
                up = key_ee.copy()
                up[2, 3] = max(up[2, 3], top_m) + dist
                out.append(up)
        return out

    def run(self):
        w, p = self.world, self.params
        arm = p.arm
        checks = _Checks(w, touch=(p.obj,), skip=(p.obj,))
        plan: dict[str, list] = {}
        start = w.q_full()
        ee = w.profile.arms[arm].ee_frame
        lifts = _raised_configs(w, arm, start)
        # flat, else to the grasp's pre-shape; each all the way, else half-way (the fingers of
        # a power grasp from above unfold 8 cm out on their way flat: in a cluttered middle
        # every spot had them through the mug or the box, bar seed 11)
        releases = [(name, frac) for frac in (1.0, 0.5)
                    for name in dict.fromkeys(["open", _release_posture(w, arm, p.obj)])]

        def check(arm_, frame, target, q_key):
            key_ee = w.model.frame_pose(q_key, ee)
            q_above = _continue(w, arm, [_upright_target(key_ee[:3, 3] + [0, 0, 0.06], key_ee)], q_key)
            if q_above is None:
                return ["pose above the spot unreachable"]
            problems = checks.path([q_above, q_key])
            if problems:
                return problems
            # the object stands where it is put: an obstacle for the hand leaving it (built
            # only for a candidate that needs it: a checker costs a geometry model)
            placed = functools.cache(lambda: _Checks(
                w, skip=(p.obj,), extra=(_held_obstacle(w, p.obj, ee, start, q_key),)))
            moved = key_ee @ np.linalg.inv(w.model.frame_pose(start, ee))
            top = float((w.scene.box_corners(p.obj) @ moved[:3, :3].T + moved[:3, 3])[:, 2].max())
            for release in releases:  # the first whose opening and retreat are clear
                q_open = _with_posture(w, q_key, arm, *release)
                # the fingers' whole sweep, not only where they end: on bar seed 11 an opening
                # clear at its end swung through the mug beside the spot and threw it 7 cm
                problems = checks.sweep(q_key, q_open)
                if problems:
                    continue
                # a hand left half-closed must not drag the object up with it
                leave = checks if release[1] == 1.0 else placed()
                for way in self._retreats(key_ee, top):
                    q_back = _continue(w, arm, [_pose_target(way)], q_open)
                    if q_back is None:
                        problems = ["retreat from the spot unreachable"]
                        continue
                    problems = leave.path([q_open, q_back], from_contact=release[1] < 1.0)
                    if not problems:
                        break
                if not problems:
                    break
            if problems:
                return problems
            route, problems = _route(w, arm, start, q_above, checks, from_contact=True,
                                     via_goal=lifts + _raised_configs(w, arm, q_above, (0.08,)),
                                     keeps=_level_edges(w, arm, start, q_above, p.obj))
            problems = problems or _tilting(w, arm, route, p.obj)
            if problems:
                return problems
            home = _arm_home(w, arm, q_back)
            way_home, problems = _route(w, arm, q_back, home, placed())
            if problems:
                return ["no way home after placing: " + problems[0]]
            plan.update(route=route, key=[q_key], back=[q_back], home=way_home, release=release)
            return []

        self.say("finding a free spot")
        w.policy.key_pose(self.skill, p, w, check)
        key, back = plan["key"][0], plan["back"][0]
        self.say(f"carrying the {p.obj}")
        yield from self.play("carry", [self.arm_dict(arm, q) for q in plan["route"]],
                             scale=_carry_speed(self.world, self.params))
        self.say(f"putting the {p.obj} down")
        yield from self.play("lower", [self.arm_dict(arm, plan["route"][-1]), self.arm_dict(arm, key)],
                             scale=0.3)
        name, frac = plan["release"]
        self.say(f"releasing to {name}" if frac == 1.0 else f"releasing {frac:.0%} of the way to {name}")
        yield from self.hand_to(arm, name, 0.6, frac=frac)
        yield from self.wait(0.3)
        self.say("withdrawing")
        yield from self.play("retreat", [self.arm_dict(arm, key), self.arm_dict(arm, back)], scale=0.4)
        yield from self.play("home", [self.arm_dict(arm, q) for q in plan["home"]])
        yield from self.wait(0.5)
        self.say("done")
        return Status.SUCCESS


class DropMotion(MotionBehaviour):
    """Carry the held object over an open container, open the hand there, draw it up and take
    the arm home (out of the way of the other arm, which may bring the next object)."""

    retreat_m = 0.08

    def run(self):
        w, p = self.world, self.params
        arm = p.arm
        # the container is an obstacle like the others: the hand and the held object's way in
        # passes above its rim (the candidates hold the object's bottom clear of it)
        checks = _Checks(w, touch=(p.obj,), skip=(p.obj,))
        plan: dict[str, list] = {}
        start = w.q_full()
        ee = w.profile.arms[arm].ee_frame
        lifts = _raised_configs(w, arm, start)

        def check(arm_, frame, target, q_key):
            key_ee = w.model.frame_pose(q_key, ee)
            q_open = _with_posture(w, q_key, arm, "open")
            # the fingers' sweep (the table stops a finger; an object it would throw)
            problems = checks.sweep(q_key, q_open)
            if problems:
                return problems
            q_back = _continue(w, arm, [_upright_target(key_ee[:3, 3] + [0, 0, self.retreat_m], key_ee)],
                               q_open)
            if q_back is None:
                return ["withdrawal above the container unreachable"]
            route, problems = _route(w, arm, start, q_key, checks, from_contact=True,
                                     via_goal=lifts + _raised_configs(w, arm, q_key, (0.06, 0.12)))
            if problems:
                return problems
            way_home, problems = _route(w, arm, q_back, _arm_home(w, arm, q_back), _Checks(w, skip=(p.obj,)))
            if problems:
                return ["no way home after letting go: " + problems[0]]
            plan.update(route=route, back=[q_back], home=way_home)
            return []

        self.say(f"finding a way over the {p.into}")
        w.policy.key_pose(self.skill, p, w, check)
        self.say(f"carrying the {p.obj} over the {p.into}")
        yield from self.play("carry", [self.arm_dict(arm, q) for q in plan["route"]],
                             scale=_carry_speed(self.world, self.params))
        yield from self.wait(0.3)  # let the held object stop swinging before it falls
        self.say("letting go")
        yield from self.hand_to(arm, "open", 0.5)
        yield from self.wait(0.5)
        self.say("withdrawing")
        yield from self.play("retreat", [self.arm_dict(arm, plan["route"][-1]), self.arm_dict(arm, plan["back"][0])],
                             scale=0.4)
        yield from self.play("home", [self.arm_dict(arm, q) for q in plan["home"]])
        yield from self.wait(0.5)
        self.say("done")
        return Status.SUCCESS


def _arm_home(world, arm: str, q: np.ndarray) -> np.ndarray:
    """``q`` with ``arm``'s joints at the home posture (the hand and the other arm as they are)."""
    home = q.copy()
    idx = world.model.indices(world.profile.arms[arm].joints)
    home[idx] = world.model.home_q()[idx]
    return home


def _held_obstacle(world, obj: str, ee: str, q_now: np.ndarray, q_then: np.ndarray):
    """The held object's box where it will be when the hand is at ``q_then`` (it moves rigidly
    with the hand)."""
    from skillgraph.kinematics.collision import Obstacle
    from skillgraph.sim.pose import matrix_to_quat

    m = world.model
    in_hand = np.linalg.inv(m.frame_pose(q_now, ee)) @ world.scene.pose(obj).matrix()
    then = m.frame_pose(q_then, ee) @ in_hand
    lo, hi = (np.array(b) for b in world.scene[obj].model.bounds_m)
    centre = then @ np.r_[0.5 * (lo + hi), 1.0]
    return Obstacle.box(f"{obj}@placed", tuple(hi - lo), tuple(centre[:3]),
                        tuple(matrix_to_quat(then[:3, :3])))


class PourMotion(MotionBehaviour):
    """Bring the held bottle beside the cup, tilt it until it pours, hold, level it again.

    The bottle's axis turns toward the cup in two parts (:func:`pour_targets`): about the
    grasp to :attr:`pivot_rad`, which brings the mouth over the cup before any water can
    leave (the first drop reached the neck at 63 deg), then about the mouth, which stays
    where it is while the bottle goes on to :attr:`tilt_rad`. Turned about the grasp all the
    way, the mouth was 13 cm up and 4 cm past the cup's centre near 90 deg, where most of the
    water left: 5 of 12 humanoid trials spilled. The hand may turn freely about the bottle's
    axis (the bottle is round), which a six-joint arm needs to follow the tilt. Levelling
    goes back the same way.
    """

    pivot_rad = math.radians(70.0)
    tilt_rad = math.radians(130.0)
    waypoint_rad = math.radians(10.0)  # the tilt's trajectory waypoints (IK steps are finer)
    tilt_speed = 0.25  # fractions of the profile's joint limits
    carry_speed = 0.3
    max_carry_tilt_deg = 30.0  # on the way to the pouring pose

    def run(self):
        w, p = self.world, self.params
        arm = p.arm
        # the carried bottle kept off the cup, the table and the rest as well as the arm
        checks = _HeldChecks(w, arm, p.obj, everything=True, touch=(p.obj,), skip=(p.obj,))
        plan: dict[str, list] = {}
        start = w.q_full()
        ee = w.profile.arms[arm].ee_frame
        mouth = mouth_in_hand(w, arm, p.obj)
        cup = np.array(w.scene.pose(p.into).position)
        lifts = _raised_configs(w, arm, start)

        def check(arm_, frame, target, q_key):
            key = w.model.frame_pose(q_key, ee)[:3, 3]
            toward = np.r_[cup[:2] - key[:2], 0.0]
            if np.linalg.norm(toward) < 1e-6:
                return ["the hand is over the cup"]
            tilts, seed, every = [], q_key, max(1, round(self.waypoint_rad / _POUR_IK_STEP_RAD))
            toward /= np.linalg.norm(toward)
            steps = pour_targets(key, mouth, toward, self.pivot_rad, self.tilt_rad)
            for k, (angle, target_) in enumerate(steps, start=1):
                seed = _continue(w, arm, [target_], seed)
                if seed is None:
                    return [f"tilt of {math.degrees(angle):.0f} deg unreachable"]
                if k % every == 0 or k == len(steps):
                    tilts.append(seed)
            problems = checks.path([q_key, *tilts])
            if problems:
                return [f"{problems[0]} while tilting"]
            via = lifts + _raised_configs(w, arm, q_key, (0.06, 0.12))
            route, problems = _route(w, arm, start, q_key, checks, via_goal=via, from_contact=True)
            if problems:
                return problems
            tipped = _carry_tilt_deg(w, arm, route)
            if tipped > self.max_carry_tilt_deg:  # an open bottle: a roadmap route emptied one
                return [f"the carry tips the {p.obj} {tipped:.0f} deg on the way"]
            plan.update(route=route, tilts=tilts)
            return []

        self.say("finding the pouring pose")
        w.policy.key_pose(self.skill, p, w, check)
        route, tilts = plan["route"], plan["tilts"]
        key = route[-1]
        self.say(f"bringing the {p.obj} to the {p.into}")
        # an open bottle: stopping hard from full speed threw 18 of 30 drops out of its neck
        yield from self.play("approach", [self.arm_dict(arm, q) for q in route],
                             scale=self.carry_speed)
        self.say("tilting")
        # slowly: a fast turn flings the drops out of the bottle before its mouth is over the cup
        yield from self.play("tilt", [self.arm_dict(arm, q) for q in [key, *tilts]],
                             scale=self.tilt_speed)
        yield from self.wait(2.0)
        self.say("levelling")
        yield from self.play("level", [self.arm_dict(arm, q) for q in [*tilts[::-1], key]],
                             scale=0.5)
        yield from self.wait(0.5)
        self.say("done")
        return Status.SUCCESS


_POUR_IK_STEP_RAD = math.radians(5.0)  # the bottle's axis turns this far per IK solve

#: how the water leaves the mouth of a bottle tipped past the horizontal (m/s): along the tilt,
#: and down. The drops roll out of the neck: on humanoid pour seeds 0 and 6 they left at
#: 0.3-0.45 m/s along it and 0.2-0.3 m/s down, and from a mouth over the cup's centre 7 cm
#: above its rim most crossed the rim 5-6 cm past the centre, outside the 3.1 cm cavity.
POUR_EXIT_VELOCITY_M_S = (0.4, 0.27)


def pour_lead_m(drop_m: float, exit_velocity=POUR_EXIT_VELOCITY_M_S) -> float:
    """How far short of the cup's centre the mouth pours from, ``drop_m`` above the rim: the
    distance along the tilt the water travels while it falls to the rim (a ballistic drop)."""
    from skillgraph.sim.client import GRAVITY_M_S2

    along, down = exit_velocity
    g = -GRAVITY_M_S2[2]
    t = (-down + math.sqrt(down * down + 2.0 * g * max(drop_m, 0.0))) / g
    return along * t


def mouth_in_hand(world, arm: str, obj: str) -> np.ndarray:
    """The centre of the held container's opening (the top of its frame's +z, where
    containers open), in the hand's frame."""
    hand = world.model.frame_pose(world.q_full(), world.profile.arms[arm].ee_frame)
    top = world.scene[obj].model.bounds_m[1][2]
    mouth = world.scene.pose(obj).matrix() @ np.r_[0.0, 0.0, top, 1.0]
    return (np.linalg.inv(hand) @ mouth)[:3]


def tilted_axis(toward: np.ndarray, angle: float) -> np.ndarray:
    """The bottle's axis (base to mouth) tilted ``angle`` from the vertical toward the
    horizontal unit vector ``toward``."""
    return np.array([0.0, 0.0, math.cos(angle)]) + math.sin(angle) * toward


def pour_targets(key: np.ndarray, mouth: np.ndarray, toward: np.ndarray, pivot: float,
                 tilt: float, step: float = _POUR_IK_STEP_RAD):
    """(tilt angle, IK target) steps of a pour by a hand at ``key`` (position) holding a
    bottle whose mouth is at ``mouth`` in the hand frame (the grasp on the bottle's axis, as
    the grasps take it): the axis tipped toward ``toward`` about the grasp to ``pivot``, then
    about the mouth to ``tilt``, in steps of at most ``step``. Each target aligns the hand's
    mouth direction with the tilted axis and leaves the turn about it free."""
    from skillgraph.kinematics.ik import Target

    length = float(np.linalg.norm(mouth))
    axis = mouth / length
    at = key + length * tilted_axis(toward, pivot)  # where the mouth pours from
    out = []
    n_a, n_b = max(1, math.ceil(pivot / step)), max(1, math.ceil((tilt - pivot) / step))
    angles = [pivot * k / n_a for k in range(1, n_a + 1)]
    angles += [pivot + (tilt - pivot) * k / n_b for k in range(1, n_b + 1)]
    for angle in angles:
        d = tilted_axis(toward, angle)
        grasp = key if angle <= pivot else at - length * d
        out.append((angle, Target.axis_aligned(grasp, axis, d)))
    return out


class StowMotion(MotionBehaviour):
    """Not a skill: after a node failed, each empty hand opens and its arm goes home along a
    checked route, so that the re-plan's camera frame shows the table and its motions start
    from home. A failed lift leaves the arm closed over the table between the head camera and
    the object ("Hand me the squashed Coke" seed 7: the re-plan saw no coke). An arm that holds
    something stays where it is; so does one with no clear way home (``moved``/``stayed``
    say which)."""

    near_home_rad = 0.05

    def __init__(self, world):
        super().__init__(None, None, world)
        self.moved: list[str] = []
        self.stayed: list[str] = []

    def initialise(self) -> None:
        self._gen = self.run()
        self.feedback_message = "stowing the empty arms"

    def run(self):
        from skillgraph.predicates import HandEmpty

        w = self.world
        state = w.state()
        for arm, spec in w.profile.arms.items():
            q = w.q_full()
            idx = [w.model.index(j) for j in spec.joints]
            if not state.holds(HandEmpty(arm)) or np.abs(q[idx] - w.model.home_q()[idx]).max() < self.near_home_rad:
                continue
            checks = _Checks(w)
            hand = w.profile.hand_of(arm)
            if "open" in hand.postures:
                opened = _with_posture(w, q, arm, "open")
                if not checks.path([q, opened], from_contact=True):  # the fingers' sweep is clear
                    yield from self.hand_to(arm, "open", 0.4)
                    q = w.q_full()
            route, problems = _route(w, arm, q, _arm_home(w, arm, q), checks, from_contact=True)
            if problems:
                self.stayed.append(f"the {arm} arm stays: {problems[0]}")
                continue
            self.say(f"bringing the empty {arm} arm home")
            yield from self.play("home", [self.arm_dict(arm, qq) for qq in route])
            self.moved.append(arm)
        return Status.SUCCESS


motions.register("grasp", GraspMotion, origin="skillgraph.sim.motion")
motions.register("handshake", HandshakeMotion, origin="skillgraph.sim.motion")
motions.register("deliver", DeliverMotion, origin="skillgraph.sim.motion")
motions.register("pour", PourMotion, origin="skillgraph.sim.motion")
motions.register("place", PlaceMotion, origin="skillgraph.sim.motion")
motions.register("drop", DropMotion, origin="skillgraph.sim.motion")
