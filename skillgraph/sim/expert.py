"""The scripted expert: key poses for every built-in motion from privileged object poses.

It is the demonstrator the learned policies are trained from, so it searches: for each skill it
builds a small set of candidate end-effector poses around the object (approach directions, hand
roll), solves IK for each from the current configuration, and keeps the first whose key pose,
pre-pose and path are feasible. Candidates are ordered, never sampled, so a seed fixes the result.
"""

from __future__ import annotations

import itertools
import math
import weakref
from collections.abc import Iterator
from types import SimpleNamespace
from typing import NamedTuple

import numpy as np

from skillgraph.errors import InfeasibleError
from skillgraph.kinematics.ik import ArmIK, Target
from skillgraph.sim.motion import KeyPose
from skillgraph.sim.pose import matrix_to_quat, quat_to_matrix


def _frame(z: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Rotation with the given z axis and y as close as possible to ``y``."""
    z = z / np.linalg.norm(z)
    x = np.cross(y, z)
    x /= np.linalg.norm(x)
    return np.stack([x, np.cross(z, x), z], axis=1)


def _pose(rot: np.ndarray, pos: np.ndarray) -> np.ndarray:
    t = np.eye(4)
    t[:3, :3], t[:3, 3] = rot, pos
    return t


class Landing(NamedTuple):
    """A put-down candidate (a handover, a place) whose hand target leaves the turn about the
    vertical to the IK with the hand's offset from the object fixed in the world: where the
    held object's centre (``point_local``, in the hand frame) must end up, checked on the IK's
    solution (an object held off the grasp frame's axis swings round with the turn)."""

    target: Target
    point_local: np.ndarray
    goal: np.ndarray


class ExpertPolicy:
    """Key poses from the simulator's ground truth (object poses and sizes)."""

    name = "expert"
    max_candidates = 400  # poses tried by IK per key pose
    # grasp frame above the object's top (the squashed can: 4 cm tall, so 2.5 cm above its
    # centre); the fingers sweep 2-4 cm below it and wrap the top of anything taller
    top_grasp_heights_m = (0.004, 0.009, -0.006, 0.014)
    tall_m = 0.06  # taller than this, a top power grasp wraps the top instead
    tall_grasp_heights_m = (-0.032, -0.025, -0.018)  # palm 0.4-1.8 cm above the top
    # ... set off toward the closed thumb too (``top_grasp_thumbward_m``, below). Centred, the
    # hand let a tall can creep out of its wrapped top. lift_up/fanta (side blocked), bench
    # seeds 1000-1019, held 10 s still, tipped 34 deg each way about the wrist, then swung 0.4
    # rad at the shoulder: centred, 13 lifted and 6 of them lost; set off 1 cm, 16 lifted and
    # 1 lost (in a swing); 2 cm, 19 lifted and 4 lost (in the swings). "I want Sprite" seeds 2,
    # 11 and 17 let the can fall on the way to the human hand; set off 1 cm, all three deliver.
    tall_grasp_thumbward_m = 0.01
    top_grasp_ahead_m = 0.01  # toward the fingertips (centred: the puck slips out, 0/3 seeds)
    # ... and the object's axis this far toward the side of the palm the closed thumb's tip
    # ends on (``_thumb_side``). Centred between the palm's edges, the humanoid's thumb and
    # curled fingertips met the squashed can within one half of its rim (117 deg apart), all
    # pushing it one way, and friction alone held it: of 8 lifted (bench seeds 1000-1007), 4
    # slid out within a 3 s hold or a 34 deg tip of the palm. Set off 2 cm: none of 11
    # (1000-1011); 3 cm: 1 of 12.
    top_grasp_thumbward_m = 0.02
    pinch_heights_m = (0.006, 0.008, 0.011)  # pinch point above the object's bottom
    # A pinch this far off a side's normal or more is only tried level: tilted too, its tips
    # meet the tissue near a corner on a slope, and it closed without holding on 4 of the 5
    # unseen seeds where it was taken (top_pinch/tissue, seeds 100000-100049: 30 deg off and
    # tilted 10 or 20 deg; level, all 3 held)
    pinch_level_beyond_deg = 30.0
    # a parallel gripper's grasp frame (between the jaws) from its profile's top-grasp height
    # above the object's bottom: there, a little higher, a little lower (tips nearer the table)
    gripper_height_offsets_m = (0.0, 0.004, -0.002)
    # IK solutions in collision before a candidate pose is given up: grasps have hundreds of
    # candidates, a place or a handover a few dozen spots, each worth a longer search
    max_rejections = {"grasp": 6, "handshake": 6}
    max_rejections_default = 20
    # handshake: a dexterous hand's grasp frame (on the axis of a held 66 mm can) goes this far
    # past the offered hand's palm centre, so the palms meet (the can's radius less half the
    # 22 mm hand); a gripper's jaws close across the fingers this far toward their tips (its
    # palm, 4 cm behind the jaws' centre, stays clear of the fingertips)
    handshake_inset_m = 0.022
    handshake_gripper_ahead_m = (0.09, 0.075, 0.105)
    # how far above the table a placed object is let go: 8 mm, else (where fingers that curl
    # under it meet the table at every spot; the IK's collision test refuses those) 2 cm
    place_drops_m = (0.008, 0.02)
    # A put-down candidate whose object would land further than this from its goal is passed
    # over (``Landing``). Coke seed 15: the squashed can, held 4-5 cm toward the wrist, was let
    # go 7 cm from the human palm's centre and fell to the table.
    landing_tolerance_m = 0.025
    # a pass to a pinching taker first tries, at its first few spots, the giving hand turned
    # so that the object lands square to the taker (``_squared_for_taker``): this many spots,
    # turns per spot, and at most this far (deg) from the turn the IK leaves
    squared_pass_spots = 6
    squared_pass_turns = 2
    squared_turn_deg = 35.0
    # ... let go a little higher before any spot is taken unsquared: levelling a tissue the
    # pinch had tilted 13 deg put the index 1.3 mm into the table 8 mm up (seed 3)
    squared_drops_m = (0.008, 0.014, 0.02)
    max_checked = 40  # of those, checked by the motion (cheap checks first; path searches are budgeted)

    def __init__(self) -> None:
        self._ik: dict[tuple[str, str], ArmIK] = {}
        self._centred = False  # a top power grasp's second search: the object centred
        self._offset_used = False  # the last search's candidates were held toward the thumb
        self._thumb_sides: dict[tuple[str, str | None], float] = {}
        # a pass's taker yaws, per world and spot; weak, so a closed world's entry goes with it
        # (keyed by id(), a new world at a freed address would have read another scene's)
        self._taker_cache: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()

    def ik(self, world, arm: str, frame: str | None = None) -> ArmIK:
        key = (arm, frame or "")
        if key not in self._ik:
            self._ik[key] = ArmIK(world.model, arm, frame=frame)
        return self._ik[key]

    # -- candidates --------------------------------------------------------------------------

    def grasp_candidates(self, skill, params, world, at: np.ndarray | None = None
                         ) -> Iterator[tuple[str | None, np.ndarray]]:
        """(IK frame, 4x4 target pose) candidates for a grasp of ``params.obj``; ``at`` (xy):
        as if the object stood on the table there, as it is oriented now (a pass's spot)."""
        sc = world.scene
        obj = params.obj
        pose = sc.pose(obj)
        centre = np.array(pose.position)
        corners = sc.box_corners(obj)
        if at is not None:
            # as it will stand there: levelled as a put-down levels it (_holds). Held tilted,
            # the squashed can's box stood 6.2 cm tall, not 4, and was checked as a tall
            # object's centred grasp, which the right arm reached where its real grasp was
            # refused (bar seed 11: the pass put it at a spot the taker then failed at)
            now = quat_to_matrix(pose.orientation)
            rot = _levelled(world, obj, now)
            corners = (corners - centre) @ now @ rot.T
            centre = np.r_[at, world.profile.workspace.table_height_m - corners[:, 2].min()]
            corners = corners + centre
            pose = SimpleNamespace(position=tuple(centre), orientation=matrix_to_quat(rot))
        top_z, bottom_z = corners[:, 2].max(), corners[:, 2].min()
        approach = getattr(skill, "approach", "side")
        if approach == "side":
            yield from ((None, t) for t in self.side_poses(world, params.arm, centre, bottom_z, top_z))
        elif skill.posture == "top_pinch":
            # thumb and index close across one of the object's horizontal sides, at mid-height
            spec = world.profile.arms[params.arm].grasp("top_pinch", "top")
            gripper = _has_gripper(world, params.arm)
            heights = self._gripper_heights(spec) if gripper else self.pinch_heights_m
            for rot in self._top_rotations(world, params.arm, centre, pose, pinch=True):
                for h in heights:  # the lowest whose fingertips clear the table
                    yield spec.frame, _pose(rot, np.r_[centre[:2], bottom_z + h])
        else:  # top-down power grasp of a roughly round object: the hand's yaw is free
            # The closing fingers sweep down 2-4 cm below the grasp frame and pull the object
            # toward the thumb. A low one slides: the frame sits above it, a little toward the
            # fingers. A tall one would tip over: the hand comes down round its top.
            tall = top_z - bottom_z > self.tall_m
            heights = self.tall_grasp_heights_m if tall else self.top_grasp_heights_m
            ahead = 0.0 if tall else self.top_grasp_ahead_m
            # A parallel gripper's jaws close straight across (along x, so no offset that way)
            # and reach 2 cm below the grasp frame: a low object is held over its whole height,
            # the frame at the profile's top-grasp height (tips just clear of the table).
            if not tall and _has_gripper(world, params.arm):
                spec = world.profile.arms[params.arm].grasp(skill.name, "top")
                heights = [bottom_z + h - top_z for h in self._gripper_heights(spec)]
                ahead = 0.0
            thumbward = self.tall_grasp_thumbward_m if tall else self.top_grasp_thumbward_m
            side = 0.0 if self._centred else thumbward * self._thumb_side(world, params.arm,
                                                                          skill.posture)
            if at is None:  # a pass's spot check (``can_grasp_at``) is not the grasp's search
                self._offset_used = self._offset_used or bool(side)
            free = self._ik_yaw_rotations(skill, params, world, centre, [top_z + dz for dz in heights])
            # (a dexterous hand's opened thumb: the grippers' jaws need no more tilt, 100/100)
            stepped = self._top_rotations(world, params.arm, centre, pose, pinch=False,
                                          tall=tall and not _has_gripper(world, params.arm))
            for rot in itertools.chain(free, stepped):
                for dz in heights:
                    yield None, _pose(rot, np.r_[centre[:2], top_z + dz] + rot[:, 0] * ahead
                                      - rot[:, 1] * side)

    def _thumb_side(self, world, arm: str, posture: str | None) -> float:
        """+1 or -1: the side of the grasp frame's y axis that the closed hand's fingertips lean
        to (a dexterous hand's fingers close symmetrically about the palm's midline and the
        thumb's tip ends on one side of it); 0 for a hand without named fingertips or with a
        gripper's jaws."""
        key = (arm, posture)
        if key not in self._thumb_sides:
            from skillgraph.sim.motion import _with_posture

            hand = world.profile.hand_of(arm)
            tips = hand.fingertip_links
            side = 0.0
            if tips and not _has_gripper(world, arm) and posture in hand.postures:
                q = _with_posture(world, world.model.home_q(), arm, posture)
                grasp = world.model.frame_pose(q, world.profile.arms[arm].ee_frame)
                ys = [(np.linalg.inv(grasp) @ world.model.frame_pose(q, t)[:, 3])[1] for t in tips]
                side = float(np.sign(np.mean(ys)))
            self._thumb_sides[key] = side
        return self._thumb_sides[key]

    def _gripper_heights(self, spec) -> list[float]:
        """Grasp-frame heights above a low object's bottom for a parallel gripper from above."""
        return [spec.height_m + d for d in self.gripper_height_offsets_m]

    @staticmethod
    def side_poses(world, arm: str, centre: np.ndarray, bottom_z: float, top_z: float):
        """Side-grasp poses of an upright cylinder standing at ``centre`` (xy).

        Thumb up, palm facing the can; the comfortable approach comes from outside, the palm 60
        deg inward of the shoulder-to-can line; then 15 deg steps either way.
        """
        shoulder = world.model.frame_pose(world.q_full(), world.profile.arms[arm].joints[0])[:3, 3]
        sign = 1.0 if arm == "right" else -1.0
        height = side_grasp_height(world.profile, arm, bottom_z, top_z)
        nominal = math.atan2(centre[1] - shoulder[1], centre[0] - shoulder[0]) + sign * math.radians(60)
        y_axis = np.array([0.0, 0.0, -sign])
        for k in sorted(range(-12, 12), key=abs):
            a = nominal + math.radians(15 * k)
            z = np.array([math.cos(a), math.sin(a), 0.0])
            # thumb up (fingers round the far side), else thumb down (round the near side,
            # when something stands behind the can): a cylinder does not mind which
            for y in (y_axis, -y_axis):
                rot = np.column_stack([np.cross(y, z), y, z])
                # a little higher or lower, or 1 cm shallower, when the arm is at its limits
                for dz, back in ((0.0, 0.0), (0.015, 0.0), (-0.012, 0.0), (0.0, 0.01)):
                    yield _pose(rot, np.r_[centre[:2] - z[:2] * back, height + dz])

    def can_grasp_at(self, world, skill, arm: str, obj: str, at: np.ndarray,
                     free: tuple[str, ...] = (), tries: int = 24) -> bool:
        """Whether ``arm`` has a reachable, collision-free ``skill`` grasp of ``obj`` as if it
        stood at ``at`` (xy): the key and the pre-grasp configurations, the arms in ``free``
        at home (IK and configuration checks, no paths: a cheap filter, not a guarantee)."""
        from skillgraph.sim.motion import GraspMotion, _Checks, _with_posture

        checks = _Checks(world, skip=(obj,), tip_rest_m=skill.tip_rest_m)
        seed = world.q_full()
        for other in free:  # e.g. the giver, which goes home after putting the object down
            for j in world.profile.arms[other].joints:
                seed[world.model.index(j)] = world.profile.home.get(j, 0.0)
        hand = world.profile.hand_of(arm)
        preshape = skill.preshape if skill.preshape in hand.postures else "open"
        back = GraspMotion.approaches_m[-1]
        params = SimpleNamespace(obj=obj, arm=arm)
        for n, (frame, pose) in enumerate(self.grasp_candidates(skill, params, world, at=at)):
            if n >= tries:
                return False
            ik = self.ik(world, arm, frame)
            res = ik.solve(Target.pose(pose), seed)
            if not res.converged:
                continue
            q_key = _with_posture(world, res.q, arm, preshape)
            if checks.config(q_key):
                continue
            pre = pose.copy()
            pre[:3, 3] -= pose[:3, 2] * back
            res_pre = ik.solve(Target.pose(pre), q_key)
            if res_pre.converged and not checks.config(_with_posture(world, res_pre.q, arm, preshape)):
                return True
        return False

    def _ik_yaw_rotations(self, skill, params, world, centre: np.ndarray, zs: list[float]):
        """Palm-down rotations with the yaw left to the IK (the palm's normal pointing down,
        free about it; restarts until the arm is clear of the body and the scene): at the far
        side of the table only a narrow window of yaws is reachable without the elbow in the
        torso or the forearm on the table, which the 15 deg steps of ``_top_rotations`` can
        miss (of the 360 stepped poses for a crushed can in the middle, 52 were reachable at
        all). One rotation per height that has a solution, most often the same one; tried
        before the stepped ones."""
        ik = self.ik(world, params.arm)
        accept = self._collision_free(skill, params, world)
        frame = world.profile.arms[params.arm].ee_frame
        yaws: list[float] = []
        for z in zs:
            target = Target.axis_aligned(np.r_[centre[:2], z], (0.0, 0.0, 1.0), (0.0, 0.0, -1.0))
            res = ik.solve(target, world.q_full(), accept=accept,
                           max_rejections=self.max_rejections.get(skill.motion, self.max_rejections_default))
            if not res.converged:
                continue
            x = world.model.frame_pose(res.q, frame)[:3, 0]
            yaw = math.atan2(x[1], x[0])
            if all(abs(math.remainder(yaw - y, 2 * math.pi)) > math.radians(5) for y in yaws):
                yaws.append(yaw)
        z = np.array([0.0, 0.0, -1.0])
        for yaw in yaws:
            x = np.array([math.cos(yaw), math.sin(yaw), 0.0])
            yield np.column_stack([x, np.cross(z, x), z])

    @staticmethod
    def _top_rotations(world, arm: str, centre: np.ndarray, pose, pinch: bool, tall: bool = False):
        """Palm-down hand rotations, tilted up to 20 deg about the fingers' axis (30 deg for a
        power grasp round a tall object's top).

        A 6-DoF arm can only point a palm-down hand within a window of yaws, so: for a pinch,
        the fingers' axis runs along either horizontal side of the object, either way round; for
        a power grasp, every yaw in 15 deg steps from the comfortable one (40 deg across the
        shoulder-to-object line, toward the body's middle).
        """
        sign = 1.0 if arm == "right" else -1.0
        shoulder = world.model.frame_pose(world.q_full(), world.profile.arms[arm].joints[0])[:3, 3]
        comfy = math.atan2(centre[1] - shoulder[1], centre[0] - shoulder[0]) + sign * math.radians(40)
        if pinch:
            axes = quat_to_matrix(pose.orientation)
            sides = [math.atan2(axes[1, i], axes[0, i]) for i in range(3) if abs(axes[2, i]) < 0.7]
            # yaws more than 100 deg off the comfortable one are out of reach
            yield from pinch_rotations(sides, comfy, within_deg=100.0)
            return
        yaws = [comfy + math.radians(15 * k) for k in sorted(range(-12, 12), key=abs)]
        z = np.array([0.0, 0.0, -1.0])
        tilts = list(PINCH_TILTS_DEG)
        if tall:
            # round a tall can's top the opened thumb reaches 5-8 cm down its side, into a 7 cm
            # wall in front of it at every yaw the arm reaches far out; tilted 30 deg it clears
            # it (lift_up/fanta side-blocked, bench seeds 1006, 1008, 1018 and 1019, refused
            # at 20 deg, all lifted and held)
            tilts += [30.0, -30.0]
        rolls = [_rotation_x(math.radians(t)) for t in tilts]
        for yaw in yaws:
            x = np.array([math.cos(yaw), math.sin(yaw), 0.0])
            rot = np.column_stack([x, np.cross(z, x), z])
            for r in rolls:
                yield rot @ r

    # -- the policy interface ----------------------------------------------------------------

    def key_pose(self, skill, params, world, check) -> KeyPose:
        """The first candidate whose key pose the motion's ``check`` accepts.

        A top power grasp of a low object searches its poses twice: held toward the thumb
        (``top_grasp_thumbward_m``, the firmer grasp), then, if none is accepted, centred in
        the palm (reachable where the offset one is not: "Hand me the squashed Coke" seeds 8
        and 17 were refused on both arms with the offset alone).

        Args:
            check: ``check(arm, frame, target_pose, q_key) -> list[str]`` violations (empty = ok);
                the motion supplies it, since it knows the pre-pose and the path it will take.

        Raises:
            InfeasibleError: no candidate is reachable and collision-free, with the reasons.
        """
        self._offset_used = False
        try:
            return self._key_pose(skill, params, world, check)
        except InfeasibleError:
            if not self._offset_used:
                raise
            self._centred = True
            try:
                return self._key_pose(skill, params, world, check)
            finally:
                self._centred = False

    def _key_pose(self, skill, params, world, check) -> KeyPose:
        tried: list[str] = []
        checked = 0
        accept = self._collision_free(skill, params, world)
        rejections = self.max_rejections.get(skill.motion, self.max_rejections_default)
        seeds = _ik_seeds(world, params.arm)
        for n, (frame, target) in enumerate(self._candidates(skill, params, world)):
            # Bounded search (counts, not seconds, so a seed still fixes the outcome): the full
            # check of a candidate (continuation IK, collision paths, maybe a path search) costs
            # up to seconds, IK alone about a millisecond.
            if checked >= self.max_checked or n >= self.max_candidates:
                tried.append(f"gave up after {n} candidate poses ({checked} fully checked)")
                break
            target, landing = _unwrap(target)
            ik = self.ik(world, params.arm, frame)
            # IK restarts until a solution is free of the body and the scene: the first one
            # found from the hanging arm often folds the elbow into the torso
            res = ik.solve(target, seeds[0], accept=accept, max_rejections=rejections)
            if not res.converged and len(seeds) > 1:  # then from the arm raised, elbow out
                res = ik.solve(target, seeds[1], accept=accept, max_rejections=rejections)
            if not res.converged:
                if accept.last and res.position_error_m < 0.002:  # reached, never clear
                    tried.append(f"no collision-free IK solution: {accept.last[0]}")
                else:
                    tried.append(f"unreachable ({res.position_error_m * 1000:.0f} mm off)")
                accept.last = []
                continue
            off = self._landing_error(world, params.arm, frame, landing, res.q)
            if off > self.landing_tolerance_m:
                tried.append(f"the {params.obj} would land {off * 100:.0f} cm off its goal "
                             "(the hand turned)")
                continue
            checked += 1
            problems = check(params.arm, frame, target, res.q)
            if problems:
                tried.append(problems[0])
                continue
            q_arm = np.array([res.q[world.model.index(j)] for j in world.profile.arms[params.arm].joints])
            return KeyPose(params.arm, q_arm, self.name, {"frame": frame})
        reasons = _most_common(tried, 3) or ["no candidate pose"]
        raise InfeasibleError(f"{skill.name} of {params.obj} with the {params.arm} arm", reasons)

    def nominal_key_pose(self, skill, params, world) -> KeyPose | None:
        """The key pose this demonstrator would take with nothing else on the table.

        Its first candidate (for a side grasp the comfortable approach, ``side_poses``) that IK
        reaches clear of the robot's own body and the table, every object ignored: first
        straight from the arm as it is, then from its ready pose, only then with IK's random
        restarts; None if none of the first ``max_candidates`` is. (Candidate by candidate
        with restarts, another IK branch won on 2 of 40 humanoid seeds: a label 2.5 rad off its
        neighbours' in shoulder yaw and wrist roll.)
        A learned policy is trained on it (``skillgraph train --labels nominal``): the pose the
        demonstrator actually took also turns away from clutter (on the desktop, 16 of 41 side
        grasps by up to 105 deg), which is not a smooth function of the frame; the run-time
        search turns the learned proposal the same way (``RASNetSimPolicy``).
        """
        from skillgraph.sim.motion import _Checks, _with_posture

        checks = _Checks(world, skip=tuple(world.scene.names()))
        preshape = skill.preshape if skill.motion in _CLOSING_MOTIONS else None

        def accept(q: np.ndarray) -> bool:
            return not checks.config(_with_posture(world, q, params.arm, preshape)
                                     if preshape else q)

        arm = world.profile.arms[params.arm]
        seeds = _ik_seeds(world, params.arm)
        rejections = self.max_rejections.get(skill.motion, self.max_rejections_default)
        for seed, restarts in [(s, 0) for s in seeds] + [(s, rejections) for s in seeds]:
            candidates = self._candidates(skill, params, world)
            for frame, target in itertools.islice(candidates, self.max_candidates):
                target, landing = _unwrap(target)
                ik = self.ik(world, params.arm, frame)
                res = ik.solve(target, seed, accept=accept, max_rejections=restarts)
                if res.converged and self._landing_error(world, params.arm, frame, landing,
                                                         res.q) <= self.landing_tolerance_m:
                    q_arm = np.array([res.q[world.model.index(j)] for j in arm.joints])
                    return KeyPose(params.arm, q_arm, self.name, {"frame": frame,
                                                                  "nominal": True})
        return None

    @staticmethod
    def _landing_error(world, arm: str, frame: str | None, landing: Landing | None,
                       q: np.ndarray) -> float:
        """How far (horizontally) a ``Landing`` candidate's object ends from its goal at ``q``
        (0 for any other candidate)."""
        if landing is None:
            return 0.0
        hand = world.model.frame_pose(q, frame or world.profile.arms[arm].ee_frame)
        return float(np.linalg.norm((hand[:3, :3] @ landing.point_local + hand[:3, 3]
                                     - landing.goal)[:2]))

    @staticmethod
    def _collision_free(skill, params, world):
        """``accept(q)`` for IK: the key configuration, hand pre-shaped for a grasp, touches
        nothing but the object it is for (the motion's own check is still the judge)."""
        from skillgraph.sim.motion import _Checks, _with_posture

        grasp = skill.motion in _CLOSING_MOTIONS
        # a held object moves with the hand: its present pose is no obstacle to the key pose
        rest = getattr(world, "tip_rest_m", 0.0)  # set by a grasp once no pose clears the table
        checks = (_Checks(world, touch=(params.obj,), tip_rest_m=rest) if grasp
                  else _Checks(world, skip=(params.obj,)))
        preshape = skill.preshape if grasp else None

        def accept(q: np.ndarray) -> bool:
            if preshape:
                q = _with_posture(world, q, params.arm, preshape)
            accept.last = checks.config(q, touching=True)  # the reason of the latest rejection
            return not accept.last

        accept.last = []
        return accept

    def _candidates(self, skill, params, world):
        motion = skill.motion
        if motion == "grasp":
            return self.grasp_candidates(skill, params, world)
        return getattr(self, f"{motion}_candidates")(skill, params, world)

    def handshake_candidates(self, skill, params, world):
        """Side-grasp poses on an offered hand (``HandshakeHand``: +y out of its palm, +x along
        the fingers): a dexterous hand palm to palm, approaching against the hand's palm normal,
        thumb up; a gripper along the fingers, its jaws across them. Then 15 deg steps
        either way about the vertical, a little higher or lower."""
        pose = world.scene.pose(params.obj).matrix()
        centre, fingers, normal = pose[:3, 3], pose[:3, 0], pose[:3, 1]
        gripper = _has_gripper(world, params.arm)
        ahead = -fingers if gripper else -normal
        ahead = np.r_[ahead[:2] / max(np.linalg.norm(ahead[:2]), 1e-9), 0.0]
        model = world.scene[params.obj].model
        # a gripper's jaws aim at the middle of the fingers (they close together, mimicking
        # each other: centred, both reach them), turning about the vertical through it
        fingers_mid = [pose[:3, :3] @ model.fingers_at(d) + centre
                       for d in self.handshake_gripper_ahead_m]
        sign = 1.0 if params.arm == "right" else -1.0
        thumbs = [np.array([0.0, 0.0, -sign])]
        if gripper:  # two jaws do not mind which way up
            thumbs.append(-thumbs[0])
        nominal = math.atan2(ahead[1], ahead[0])
        for k in sorted(range(-4, 5), key=abs):  # out to 60 deg either way (90: no more seeds)
            a = nominal + math.radians(15 * k)
            z = np.array([math.cos(a), math.sin(a), 0.0])
            # a hand turns about the palm centre, its grasp frame kept the inset beyond it
            for pos in fingers_mid if gripper else [centre + z * self.handshake_inset_m]:
                for y in thumbs:
                    rot = np.column_stack([np.cross(y, z), y, z])
                    for dz in (0.0, 0.01, -0.01):
                        yield None, _pose(rot, pos + [0.0, 0.0, dz])

    def deliver_candidates(self, skill, params, world):
        """The held object just above the human palm, hand kept as it holds the object."""
        palm = world.handover_pose()
        if palm is None:
            raise InfeasibleError(f"deliver {params.obj}", [f"no {params.to!r} in the scene"])
        ee = world.model.frame_pose(world.q_full(), world.profile.arms[params.arm].ee_frame)
        palm_top = palm[:3, 3] + palm[:3, 2] * 0.012
        holds = _holds(world, params.obj, ee)
        held = _in_hand(world, params.obj, ee)
        gripper = _has_gripper(world, params.arm)
        for dz in (0.015, 0.03, 0.05):
            for dx, dy in ((0, 0), (0.02, 0), (-0.02, 0), (0, 0.02), (0, -0.02)):
                for offset, axis_local, axis_world, below in holds:
                    goal_obj = palm_top + np.array([dx, dy, below + dz])
                    if gripper:
                        turned = _yawed_holds(ee, goal_obj, offset, axis_local, axis_world)
                        yield from ((None, t) for t in turned)
                    else:
                        yield from _landing_pair(goal_obj, offset, axis_local, axis_world, held)

    def place_candidates(self, skill, params, world):
        """Free spots for the held object, nearest the preferred one first: the middle of the
        table (a hand-to-hand pass) or near where it is held. A spot is free when an object
        standing there would have the requested approach clear (the skill's promised effect,
        with the world's own thresholds), a 3 cm grid over the workspace. A pass to an arm
        that pinches across the object's sides first lands it square to that arm
        (``_squared_for_taker``)."""
        from skillgraph.sim.predicates import approaches_at, table_neighbours

        ws = world.profile.workspace
        ee = world.model.frame_pose(world.q_full(), world.profile.arms[params.arm].ee_frame)
        obj = np.array(world.scene.pose(params.obj).position)
        others = table_neighbours(world, params.obj)
        if params.region == "middle":
            # the strip both arms reach, centre first: toward the taker's side the giving arm
            # folds its elbow into the torso (the taker's own reach is checked below), but with
            # a tall can in the middle the spots within 12 cm all had the forearm over it
            # (humanoid, bar seed 6): 18 cm either side, nearest the centre first
            want = np.array([0.5 * sum(ws.x_m), 0.0])
            spots = [np.array([x, y]) for x in np.arange(ws.x_m[0] + 0.03, ws.x_m[1] - 0.02, 0.03)
                     for y in np.arange(-0.18, 0.1801, 0.03)]
        else:
            want = obj[:2]
            spots = [np.array([x, y]) for x in np.arange(ws.x_m[0], ws.x_m[1] + 1e-9, 0.03)
                     for y in np.arange(ws.y_m[0], ws.y_m[1] + 1e-9, 0.03)]
        need = 0 if params.approach == "side" else 1  # (side clear, top clear)
        spots = [p for p in spots if approaches_at(p, others, world.thresholds)[need]]
        # and nothing where the object's own footprint lands (the top clearance is a centre
        # distance: a tissue 4.6 cm from a can's centre was put down leaning on it)
        clear = _footprint_test(world, params.obj)
        spots = [p for p in spots if clear(p)]
        spots.sort(key=lambda p: float(np.linalg.norm(p - want)))
        if params.toward and params.then:
            # a pass: spots where the arm that takes it next reaches its grasp first
            from skillgraph.registry import skills

            then = skills.get(params.then)
            good = [p for p in spots[:40] if self.can_grasp_at(
                world, then, params.toward, params.obj, p, free=(params.arm,))]
            groups = [good, [p for p in spots if not any(p is g for g in good)]]
        else:
            groups = [spots]
        holds = _holds(world, params.obj, ee)
        held = _in_hand(world, params.obj, ee)
        # every spot low first (checked poses are budgeted), but a pass tries the spots its
        # taker reaches at every drop before any it does not: put down out of the taker's
        # reach, the pass fails there ("Hand me the squashed Coke" seed 7: the one such spot
        # was refused 8 mm up, the opening's thumb on a box, and a spot on the far side taken)
        squared = params.toward and params.then and _pinches_across_sides(then)
        for n, group in enumerate(groups):
            for drop in self.place_drops_m:
                for k, p in enumerate(group):
                    for h, (offset, axis_local, axis_world, below) in enumerate(holds):
                        goal = np.r_[p, ws.table_height_m + below + drop]
                        if (squared and n == 0 and h == 0 and k < self.squared_pass_spots
                                and drop == self.place_drops_m[0]):
                            for lift in self.squared_drops_m:
                                yield from self._squared_for_taker(
                                    world, then, params, goal + [0.0, 0.0, lift - drop],
                                    holds[0], ee)
                        yield from _landing_pair(goal, offset, axis_local, axis_world, held)

    def _squared_for_taker(self, world, then, params, goal: np.ndarray, hold, ee: np.ndarray):
        """Full-pose put-downs of a pass whose taker pinches across the object's sides: the
        giving hand turned about the vertical through the object so that a side lands square
        to a yaw the taker's palm-down hand reaches at the spot.

        Left to the IK, the two arms' hands at a spot in the middle turn mirror-wise (about
        -40 and +40 deg at x 0.55 m), so a square object let go square in the giver's pinch
        lands 20-30 deg off every yaw the taker reaches: its pinch then closed 30 deg off the
        sides and the tissue fell out on the way to the human hand ("Give me a tissue" seeds
        3 and 13). Each arm reaches a window of about 30 deg of palm-down yaws there.
        """
        offset, axis_local, axis_world, _ = hold
        taker = self._taker_yaws(world, then, params, goal[:2])
        if not taker:
            return
        # the hand turned about the object so that it stands as it will rest (the hold)
        level = _rotation_between(ee[:3, :3] @ axis_local, axis_world)
        base = level @ ee[:3, :3]
        # the giver's own turn, as the IK leaves it: the candidates nearest it first
        free = self.ik(world, params.arm).solve(
            Target.axis_aligned(goal + offset, axis_local, axis_world), world.q_full())
        x_free = world.model.frame_pose(free.q, world.profile.arms[params.arm].ee_frame)[:3, 0]
        turn_free = _yaw_of(x_free) - _yaw_of(base[:, 0]) if free.converged else 0.0
        # the object's sides as the hold levels it, and each turn that lands one on a taker yaw
        rot = level @ quat_to_matrix(world.scene.pose(params.obj).orientation)
        side = next(_yaw_of(rot[:, i]) for i in range(3) if abs(rot[2, i]) < 0.7)
        turns = []
        for yaw in taker:
            for k in range(4):
                t = math.remainder(yaw - side + k * math.pi / 2, 2 * math.pi)
                if abs(math.remainder(t - turn_free, 2 * math.pi)) <= math.radians(self.squared_turn_deg):
                    turns.append(t)
        turns.sort(key=lambda t: abs(math.remainder(t - turn_free, 2 * math.pi)))
        for t in turns[:self.squared_pass_turns]:
            z = _rotation_z(t)
            yield None, Target.pose(_pose(z @ base, goal + z @ offset))

    def _taker_yaws(self, world, then, params, at: np.ndarray) -> list[float]:
        """The palm-down yaws (rad, the pinch line's) at which the taker's pinch frame reaches
        ``at`` with the giver at home: the IK's own turn, then 7.5 deg steps either side of it
        while they converge, the middle of that window first."""
        key = (params.toward, round(float(at[0]), 3), round(float(at[1]), 3))
        cache = self._taker_cache.setdefault(world, {})
        if key in cache:
            return cache[key]
        spec = world.profile.arms[params.toward].grasp(then.name, "top")
        ik = self.ik(world, params.toward, spec.frame)
        seed = world.q_full()
        for j in world.profile.arms[params.arm].joints:
            seed[world.model.index(j)] = world.profile.home.get(j, 0.0)
        bottom = world.profile.workspace.table_height_m
        point = np.r_[at, bottom + self.pinch_heights_m[0]]
        down = np.array([0.0, 0.0, -1.0])
        free = ik.solve(Target.axis_aligned(point, [0.0, 0.0, 1.0], down), seed)
        out: list[float] = []
        if free.converged:
            centre = _yaw_of(world.model.frame_pose(free.q, spec.frame)[:3, 0])
            out = [centre]
            for sign in (1.0, -1.0):
                for step in range(1, 5):
                    yaw = centre + sign * math.radians(7.5 * step)
                    x = np.array([math.cos(yaw), math.sin(yaw), 0.0])
                    rot = np.column_stack([x, np.cross(down, x), down])
                    if not ik.solve(Target.pose(_pose(rot, point)), free.q).converged:
                        break
                    out.append(yaw)
            mid = (max(out) + min(out)) / 2  # (a window of under 60 deg never wraps)
            out.sort(key=lambda y: abs(y - mid))
        cache[key] = out
        return out

    def drop_candidates(self, skill, params, world):
        """The held object upright over the open container, its bottom a little above the rim,
        over the part of the floor farthest from what is already in it (a can dropped onto one
        standing inside stays on top of it, above the rim): spots on two rings, the outer one
        just clear of the wall, in 30 deg steps, the freest first; into an empty container,
        against the wall on the arm's side first."""
        from skillgraph.predicates import Inside
        from skillgraph.sim.containers import Container

        c = world.scene[params.into].model
        if not isinstance(c, Container):
            raise InfeasibleError(f"put {params.obj} into {params.into}",
                                  [f"{params.into!r} is not an open container"])
        ee = world.model.frame_pose(world.q_full(), world.profile.arms[params.arm].ee_frame)
        centre = np.array(world.scene.pose(params.into).position)
        rim = world.scene.box_corners(params.into)[:, 2].max()
        lo, hi = (np.array(b) for b in world.scene[params.obj].model.bounds_m)
        room = c.cavity_m.radius_m - 0.5 * float(max(hi[:2] - lo[:2]))  # off-centre it still fits
        spots = [f * max(room, 0.0) * np.array([math.cos(a), math.sin(a)]) for f in (0.95, 0.5)
                 for a in np.radians(np.arange(0, 360, 30))] + [np.zeros(2)]
        inside = [np.array(world.scene.pose(p.obj).position[:2]) - centre[:2]
                  for p in world.state() if isinstance(p, Inside) and p.container == params.into]
        if inside:
            spots.sort(key=lambda s: -min(float(np.linalg.norm(s - q)) for q in inside))
        else:  # against the wall on the arm's side: the rest of the floor stays free for more
            arm_xy = world.model.frame_pose(world.q_full(), world.profile.arms[params.arm].joints[0])[:2, 3]
            spots.sort(key=lambda s: (round(-float(np.linalg.norm(s)), 3),
                                      float(np.linalg.norm(centre[:2] + s - arm_xy))))
        holds = _holds(world, params.obj, ee)
        for above in (0.03, 0.06):
            for off in spots[:12]:
                for offset, axis_local, axis_world, below in holds:
                    goal = np.r_[centre[:2] + off, rim + below + above]
                    yield None, Target.axis_aligned(goal + offset, axis_local, axis_world)

    def pour_candidates(self, skill, params, world):
        """Where to hold the bottle upright so that the motion's tilt about the grasp
        (:func:`~skillgraph.sim.motion.pour_targets`, to its pivot angle) brings the mouth a
        few cm above the cup, from where it pours: the hand back from the cup the way it came,
        or round the cup by up to 80 deg either way; the turn about the bottle's axis is left
        to the IK (holding the hand as it was, turned about the vertical, and tipping the
        bottle about the fingers' axis, the six-joint arm ran out of wrist more often). The
        mouth stops short of the cup's centre by :func:`~skillgraph.sim.motion.pour_lead_m`:
        the water leaves it still moving along the tilt."""
        from skillgraph.sim.motion import PourMotion, mouth_in_hand, pour_lead_m, tilted_axis

        ee = world.model.frame_pose(world.q_full(), world.profile.arms[params.arm].ee_frame)
        mouth = mouth_in_hand(world, params.arm, params.obj)
        length = float(np.linalg.norm(mouth))
        cup = np.array(world.scene.pose(params.into).position)
        over = np.r_[cup[:2], world.scene.box_corners(params.into)[:, 2].max()]
        toward = np.r_[cup[:2] - ee[:2, 3], 0.0]
        toward /= max(float(np.linalg.norm(toward)), 1e-9)
        for above in (0.04, 0.06, 0.08, 0.10):
            for turn in sorted(range(-4, 5), key=abs):
                u = _rotation_z(math.radians(20 * turn)) @ toward
                mouth_at = over - pour_lead_m(above) * u + [0.0, 0.0, above]
                grasp = mouth_at - length * tilted_axis(u, PourMotion.pivot_rad)
                yield None, Target.axis_aligned(grasp, mouth / length, np.array([0.0, 0.0, 1.0]))


def _footprint_test(world, obj: str, gap_m: float = 0.01):
    """``clear(at)``: whether ``obj`` stood at ``at`` (xy) keeps ``gap_m`` from everything else
    on the table (footprints as circles round their axis-aligned bounds; the human hand hovers,
    water flows). The others' footprints are read once, for all the spots tested."""
    sc = world.scene

    def radius(name: str) -> float:
        lo, hi = sc.aabb(name)
        return 0.5 * max(hi[0] - lo[0], hi[1] - lo[1])

    mine = radius(obj)
    others = [(np.asarray(sc.pose(n).position[:2]), mine + radius(n) + gap_m) for n in sc.names()
              if n != obj and sc.kind(n) not in ("hand", "water")]

    def clear(at: np.ndarray) -> bool:
        return all(np.linalg.norm(xy - at) >= need for xy, need in others)

    return clear


def _footprint_clear(world, obj: str, at: np.ndarray, gap_m: float = 0.01) -> bool:
    return _footprint_test(world, obj, gap_m)(at)


def _ik_seeds(world, arm: str) -> list[np.ndarray]:
    """IK seeds for a key pose: the configuration now, then (where the profile has one) the arm
    at its last ready waypoint, up in front with the elbow out."""
    seeds = [world.q_full()]
    spec = world.profile.arms[arm]
    if spec.ready:
        seeds.append(seeds[0].copy())
        for j, v in zip(spec.joints, spec.ready[-1], strict=True):
            seeds[1][world.model.index(j)] = v
    return seeds


def _most_common(reasons: list[str], n: int) -> list[str]:
    """The ``n`` most frequent reasons, the kind of a reason being its text before any figure
    in brackets (\"unreachable (248 mm off)\" counts with \"unreachable (251 mm off)\")."""
    kinds: dict[str, list[str]] = {}
    for r in reasons:
        kinds.setdefault(r.split(" (")[0], []).append(r)
    ranked = sorted(kinds.values(), key=len, reverse=True)[:n]
    return [f"{rs[0]} (x{len(rs)})" if len(rs) > 1 else rs[0] for rs in ranked]


#: a side grasp closes at least this far below the object's top (or half way up a shorter one)
SIDE_GRASP_TOP_CLEARANCE_M = 0.025
#: ... and at least this share of the way up (a can: the profile's height decides). Held at a
#: can's 6.1 cm, the humanoid's palm edge pressed on the 22 cm bottle's base rim, and the
#: squeeze between it and the thumb shook the water out through the bottle's wall.
SIDE_GRASP_MIN_FRACTION = 0.4


# motions that close the hand on the object they are for (the key pose pre-shaped, touching it)
_CLOSING_MOTIONS = ("grasp", "handshake")


def side_grasp_height(profile, arm: str, bottom_z: float, top_z: float) -> float:
    """World height of a side grasp's frame on an object spanning ``bottom_z .. top_z``: the
    profile's side-grasp height above the object's bottom, or :data:`SIDE_GRASP_MIN_FRACTION`
    of the way up a tall object if that is higher, but no higher than
    :data:`SIDE_GRASP_TOP_CLEARANCE_M` below its top, or than half way up an object under
    twice that tall. (The cap was half way up anything under twice the declared height, so
    the grippers' declared 8 cm, above a 12.2 cm can's centre of mass, became 6.1 cm.)"""
    spec = profile.arms[arm].grasp("side_grasp", "side")
    h = top_z - bottom_z
    want = max(spec.height_m, SIDE_GRASP_MIN_FRACTION * h)
    return bottom_z + min(want, max(0.5 * h, h - SIDE_GRASP_TOP_CLEARANCE_M))


def _unwrap(candidate) -> tuple[Target, Landing | None]:
    """A candidate as the IK's ``Target`` and its ``Landing`` check (None when it has none)."""
    landing = candidate if isinstance(candidate, Landing) else None
    target = landing.target if landing else candidate
    return (target if isinstance(target, Target) else Target.pose(target)), landing


def _in_hand(world, obj: str, ee: np.ndarray) -> np.ndarray:
    """The held object's centre in the hand frame ``ee``."""
    return ee[:3, :3].T @ (np.array(world.scene.pose(obj).position) - ee[:3, 3])


def _landing_pair(goal: np.ndarray, offset: np.ndarray, axis_local, axis_world,
                  held: np.ndarray):
    """Two candidates that put a held object's centre at ``goal``: the hand at ``offset`` from
    it, as held, its turn about the vertical left to the IK, accepted only if the object still
    lands within the tolerance (``Landing``); then the object's centre itself as the IK's point
    (``Target.point_local``: exact at any turn). The first keeps the forearm as it carries the
    object, which the second may not (session 15, measured alone, lost Coke seeds 2 and 13 to
    the forearm on the human fingers, and three tissue passes)."""
    yield None, Landing(Target.axis_aligned(goal + offset, axis_local, axis_world), held, goal)
    yield None, Target.axis_aligned(goal, axis_local, axis_world, point_local=held)


def _holds(world, obj: str, ee: np.ndarray) -> list[tuple[np.ndarray, np.ndarray, np.ndarray, float]]:
    """How to hold ``obj`` (in the hand at ``ee``) when putting it down: (hand position minus
    object centre, hand axis, the world direction to align it with, object centre above its
    lowest point). First levelled: the hand turned about the object so that the object stands
    as it rests, its own z axis vertical for the kinds that stand on it (a can held 20 deg off
    from above landed on its rim and toppled off the human palm; a squashed can the top grasp
    had turned on its edge, levelled on its most vertical axis, was put down on the edge and
    rolled off the palm), else its most vertical axis. Then turned part of the way (a six-joint
    arm over the human palm often cannot turn the hand a full 60 deg; on deliver/coke seed 1005
    the can, turned a third of the way and let go at 48 deg, fell flat), then as it is held.
    The hand may turn about the aligned axis either way."""
    pose = world.scene.pose(obj)
    centre = np.array(pose.position)
    axis = _rest_axis(world, obj, quat_to_matrix(pose.orientation))
    corners = world.scene.box_corners(obj) - centre
    up = np.array([0.0, 0.0, 1.0])
    tilt = math.degrees(math.acos(min(1.0, float(axis @ up))))
    out = []
    for frac in LEVEL_FRACTIONS if tilt > LEVEL_STEP_DEG else (1.0,):
        turn = _rotation_between(axis, up, frac)
        out.append((turn @ (ee[:3, 3] - centre), ee[:3, :3].T @ axis, turn @ axis,
                    -float((corners @ turn.T)[:, 2].min())))
    as_held = _vertical_axis(ee)
    out.append((ee[:3, 3] - centre, as_held, ee[:3, :3] @ as_held, -float(corners[:, 2].min())))
    return out


def _rest_axis(world, obj: str, rot: np.ndarray) -> np.ndarray:
    """The axis of ``obj`` (rotation ``rot``) that a put-down stands vertical, pointing up: its
    own z for the kinds that stand on it (unless it is upside down), else its most vertical."""
    from skillgraph.sim.predicates import UPRIGHT_KINDS

    k = int(np.argmax(np.abs(rot[2])))
    if world.scene.kind(obj) in UPRIGHT_KINDS and rot[2, 2] > -0.5:
        k = 2
    return rot[:, k] * (np.sign(rot[2, k]) or 1.0)


def _levelled(world, obj: str, rot: np.ndarray) -> np.ndarray:
    """``rot`` turned the least way that stands ``obj`` as a put-down does (its rest axis up)."""
    return _rotation_between(_rest_axis(world, obj, rot), np.array([0.0, 0.0, 1.0])) @ rot


# How far a held object is turned toward standing as it rests (_holds), when it is tilted more
# than LEVEL_STEP_DEG: all the way first, then part of it.
LEVEL_FRACTIONS = (1.0, 2 / 3, 1 / 3)
LEVEL_STEP_DEG = 15.0


def _rotation_between(a: np.ndarray, b: np.ndarray, frac: float = 1.0) -> np.ndarray:
    """The smallest rotation taking unit vector ``a`` to unit vector ``b`` (not opposite), or
    ``frac`` of it (the same axis, that share of the angle)."""
    v = np.cross(a, b)
    s, c = float(np.linalg.norm(v)), float(a @ b)
    if s < 1e-12:
        return np.eye(3)
    angle = frac * math.atan2(s, c)
    n = v / s
    nx = np.array([[0.0, -n[2], n[1]], [n[2], 0.0, -n[0]], [-n[1], n[0], 0.0]])
    return np.eye(3) + math.sin(angle) * nx + (1.0 - math.cos(angle)) * nx @ nx


def _vertical_axis(ee: np.ndarray) -> np.ndarray:
    """The grasp frame's axis (local, +-) nearest the world vertical: y for a side grasp, z for
    a grasp from above. Keeping it where it is keeps the held object upright."""
    k = int(np.argmax(np.abs(ee[2, :3])))
    out = np.zeros(3)
    out[k] = 1.0
    return out


DELIVER_YAWS_DEG = (0, 45, -45, 90, -90, 135, -135, 180)


def _yawed_holds(ee: np.ndarray, goal_obj: np.ndarray, offset: np.ndarray, axis_local: np.ndarray,
                 axis_world: np.ndarray):
    """Full-pose targets for a hold whose yaw is free: the hand at ``ee`` turned so that its
    ``axis_local`` lies along ``axis_world``, then about the vertical through the object (held
    ``offset`` from the hand) in 45 deg steps, the object at ``goal_obj``. For a parallel
    gripper held palm down the IK of the axis-aligned target (yaw free) fails where full poses
    converge (desktop, a can held from above over the human palm: 92 mm off against 0 at 8 of
    12 yaws), so the yaw is sampled here instead."""
    held = ee[:3, :3] @ axis_local
    base = _rotation_between(held / np.linalg.norm(held), axis_world) @ ee[:3, :3]
    for deg in DELIVER_YAWS_DEG:
        turn = _rotation_z(math.radians(deg))
        yield Target.pose(_pose(turn @ base, goal_obj + turn @ offset))


def _has_gripper(world, arm: str) -> bool:
    """Whether ``arm`` carries a parallel-jaw gripper (else a dexterous hand, the humanoid's):
    the grasp heights from above differ, the grasp frames' axes do not."""
    return world.profile.hand_of(arm).is_gripper


def _pinches_across_sides(skill) -> bool:
    """Whether ``skill`` grasps from above across two opposite sides of the object (its
    grasp's yaw is set by the object's, ``_top_rotations(pinch=True)``)."""
    return getattr(skill, "approach", "side") != "side" and skill.posture == "top_pinch"


def _yaw_of(v: np.ndarray) -> float:
    return math.atan2(float(v[1]), float(v[0]))


# a palm-down hand's tilts about the fingers' axis (deg), level first
PINCH_TILTS_DEG = (0.0, 10.0, -10.0, 20.0, -20.0)


def pinch_rotations(sides: list[float], reference: float, within_deg: float | None = None):
    """Yield palm-down pinch rotations across an object's sides, the likeliest first.

    ``sides`` are the yaws (rad) of the object's horizontal axes; the fingers' axis runs along
    one of them, either way round, or 15 or 30 deg off it: with fingertip friction near 1 the
    squeeze still holds, and a 6-DoF arm reaches a palm-down hand in only a 45-75 deg window
    of yaws. They are ordered by their turn from ``reference`` (rad), an offset off a side
    counting three times its angle (a square squeezed off-normal holds less well); with
    ``within_deg``, turns further than that from it are left out. Each is tried level, then
    tilted (``PINCH_TILTS_DEG``), but one ``pinch_level_beyond_deg`` off a side only level.
    """
    turns = [(a + flip + math.radians(off), abs(off)) for a in sides
             for flip in (0.0, math.pi) for off in (0, 15, -15, 30, -30)]
    dist = {y: math.degrees(abs(math.remainder(y - reference, 2 * math.pi))) for y, _ in turns}
    turns = [t for t in turns if within_deg is None or dist[t[0]] <= within_deg]
    z = np.array([0.0, 0.0, -1.0])
    for yaw, off in sorted(turns, key=lambda t: dist[t[0]] + 3 * t[1]):
        x = np.array([math.cos(yaw), math.sin(yaw), 0.0])
        rot = np.column_stack([x, np.cross(z, x), z])
        level = off >= ExpertPolicy.pinch_level_beyond_deg
        for t in PINCH_TILTS_DEG[:1] if level else PINCH_TILTS_DEG:
            yield rot @ _rotation_x(math.radians(t))


def _rotation_x(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def _rotation_z(a: float) -> np.ndarray:
    c, s_ = math.cos(a), math.sin(a)
    return np.array([[c, -s_, 0.0], [s_, c, 0.0], [0.0, 0.0, 1.0]])
