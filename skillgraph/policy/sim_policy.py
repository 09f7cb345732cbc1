"""The ``rasnet`` policy for simulated worlds: a skill's key pose from its checkpoint and the frame.

It has the interface of :class:`skillgraph.sim.expert.ExpertPolicy`: ``key_pose(skill, params,
world, check)``. It renders the world's head camera, predicts the joint vector with the skill's
checkpoint (RASNet, then the GMM refinement; the joints of the other arms are given to it as
known, where they are now; a checkpoint whose input has a target channel gets the skill's object
grounded in the frame as in training, ``skillgraph.policy.grounding``; a checkpoint trained on
mirrored demonstrations predicts for the other arm on the flipped frame, ``mirrored_arms``;
a checkpoint with the state input gets every joint it predicts as it is now), puts the predicted
joints of the arm the skill runs on into the current configuration, and has
the motion check that configuration (the motion fills its plan from the check). When the check
refuses a side grasp, ``search="yaw"`` (the default) tries the same grasp turned about the
predicted object's axis and raised or lowered a little, as the demonstrator does, and takes
the first the check accepts (``_turned``); a grasp from above is turned about the vertical
through its grasp point and only raised (a pinch put on the measured face is followed by the
next pinches on it instead, ``_pinches``), a delivery about the vertical through the hand's
grasp frame (the held object stays upright) and only raised. A refused check raises
:class:`~skillgraph.errors.InfeasibleError` with the check's reasons; a missing or mismatched
checkpoint raises :class:`~skillgraph.errors.CheckpointError`. It never falls back to another
policy or a default pose for a learned skill; a skill declared with ``checkpoint = None`` (a
scripted one, e.g. ``place``) has no network, and the scripted expert proposes its pose.

Checkpoint lookup, for skill ``S`` (checkpoint name ``C`` = ``S.checkpoint`` or its name) on
robot ``R``: a path given for ``S`` to the constructor; else, in each root, ``<root>/R/C`` and
then ``<root>/C``, the roots being those in ``$SKILLGRAPH_CHECKPOINTS`` (``os.pathsep``
separated), ``./checkpoints`` (where ``skillgraph train`` writes), and the ``checkpoints``
folder beside the skill's module (the built-ins ship theirs in ``skills/checkpoints/C``). The
first folder whose ``config.json`` is for ``S`` and ``R`` wins.
"""

from __future__ import annotations

import itertools
import os
import sys
from pathlib import Path

import numpy as np

from skillgraph.errors import CheckpointError, InfeasibleError
from skillgraph.policy.errors import OutOfDistributionError
from skillgraph.policy.grounding import GroundingError

ENV_ROOTS = "SKILLGRAPH_CHECKPOINTS"


def checkpoint_name(skill) -> str:
    return getattr(skill, "checkpoint", None) or skill.name


def trained_for(skill) -> set[str]:
    """The skills whose checkpoints ``skill`` runs: its own, and the one it names as its
    ``checkpoint`` (the handshake runs the side grasp's, zero-shot)."""
    return {skill.name, checkpoint_name(skill)}


def load_for(skill, path: Path, robot: str):
    """Load the checkpoint at ``path`` for ``skill`` on ``robot``.

    Raises:
        CheckpointError: unreadable, for another robot, or trained for a skill ``skill`` does
            not run (:func:`trained_for`).

    """
    from skillgraph.policy.checkpoint import load_checkpoint

    policy = load_checkpoint(path, expect_robot=robot)
    if policy.skill not in trained_for(skill):
        raise CheckpointError(f"{path}: checkpoint is for skill {policy.skill!r}, "
                              f"expected {' or '.join(sorted(trained_for(skill)))}")
    return policy


def checkpoint_roots(skill) -> list[Path]:
    """Folders searched for ``skill``'s checkpoint, in order."""
    roots = [Path(p).resolve() for p in os.environ.get(ENV_ROOTS, "").split(os.pathsep) if p]
    roots.append(Path("checkpoints").resolve())
    module = sys.modules.get(type(skill).__module__)
    if module is not None and getattr(module, "__file__", None):
        roots.append(Path(module.__file__).resolve().parent / "checkpoints")
    return roots


def find_checkpoint(skill, robot: str) -> Path:
    """Find the checkpoint folder of ``skill`` (a Skill) for ``robot`` (a profile name).

    Raises:
        CheckpointError: none found, or only checkpoints of another skill or robot.

    """
    from skillgraph.policy.checkpoint import read_meta

    name = checkpoint_name(skill)
    roots, rejected = checkpoint_roots(skill), []
    for root in roots:
        for folder in (root / robot / name, root / name):
            if not (folder / "config.json").is_file():
                continue
            meta = read_meta(folder)
            if meta.skill in trained_for(skill) and meta.robot == robot:
                return folder
            rejected.append(f"{folder} (skill {meta.skill!r}, robot {meta.robot!r})")
    if rejected:
        raise CheckpointError(f"no checkpoint of {skill.name!r} for robot {robot!r}; found only "
                              + "; ".join(rejected))
    raise CheckpointError(f"no checkpoint of {skill.name!r} for robot {robot!r} in "
                          f"{', '.join(map(str, roots))} (as {robot}/{name} or {name}); train "
                          f"one with `skillgraph train {skill.name} --robot {robot}`")


class RASNetSimPolicy:
    """Key poses from RASNet-GMM checkpoints, one per skill.

    Args:
        checkpoints: skill name -> checkpoint folder (or an already loaded
            :class:`~skillgraph.policy.RASNetPolicy`), overriding the lookup.
        gmm_mode: GMM refinement (``snap``, ``none``, ``gate``, ``blend``); default: each
            checkpoint's own.
        search: ``yaw`` (default) or ``none``: the search round a refused proposal.
        project: ``axis`` (default), ``level`` or ``none``: see :attr:`PROJECTIONS`.

    """

    name = "rasnet"

    #: ``search="yaw"``: yaw steps (deg) and height offsets (m) tried, in this order, when
    #: the check refuses the proposal (the demonstrator's steps, ``ExpertPolicy.side_poses``).
    #: Out to 120 deg: the desktop's demonstrator turned 6 of 40 side grasps by 60-105 deg
    #: away from clutter, and a checkpoint trained on its nominal poses leaves those turns here.
    YAW_STEPS_DEG = (0,) + tuple(s * d for d in range(15, 121, 15) for s in (-1, 1))
    HEIGHT_STEPS_M = (0.0, 0.015, -0.012)
    #: ... then, at each turn, 1 cm shallower along the approach (the demonstrator's last step)
    SHALLOWER_M = 0.01
    #: proposals the motion's check judges at most (each costs up to seconds: continuation IK,
    #: collision paths, maybe a path search), as the demonstrator's ``max_checked``
    MAX_CHECKED = 40
    # a grasp from above: only up (most refused lift_up proposals had the thumb tip a few mm in
    # the table); the turn is about the vertical through the grasp point above the object
    HEIGHT_STEPS_TOP_M = (0.0, 0.006, 0.012)
    # a delivery: the held object turned about the vertical through the hand's grasp frame (on
    # a held can's axis, so it stays upright where it was put: the demonstrator's own free turn,
    # ``ExpertPolicy.deliver_candidates``) and raised as the demonstrator raises it
    HEIGHT_STEPS_CARRY_M = (0.0, 0.015, 0.03)
    # a pour: the proposed hand turned about the cup's vertical axis (the bottle kept upright,
    # its distance from the cup kept) and raised: the demonstrator's own alternatives, 20 deg
    # steps round the cup out to 80 deg and 2 cm steps up (``ExpertPolicy.pour_candidates``).
    # From a proposal a few cm off the demonstrator's the tilt's last steps are often out of
    # the wrist's reach (humanoid pour, 14 trials: every proposal refused without the search)
    POUR_TURN_STEPS_DEG = (0,) + tuple(s * d for d in range(20, 81, 20) for s in (-1, 1))
    HEIGHT_STEPS_POUR_M = (0.0, 0.02, 0.04, -0.02)

    #: ``project`` values, how a grasp's proposal is put on the skill's own constraints
    #: before the check: ``axis`` (the default) levels a side grasp, sets its height and puts
    #: its grasp point on the object's axis as the camera measures them
    #: (:meth:`_projected_side`), moves a power grasp from above over the measured axis
    #: (:meth:`_projected_top`) and puts a pinch on the object's measured top face, a side
    #: along the fingers' axis (:meth:`_pinches`, for a skill that declares its objects'
    #: ``thickness_m``); ``level`` only levels a side grasp and sets its height,
    #: keeping the network's grasp point; ``none`` checks the network's output as it is
    #: (the paper's)
    PROJECTIONS = ("axis", "level", "none")

    def __init__(self, checkpoints: dict | None = None, gmm_mode: str | None = None,
                 search: str = "yaw", project: str = "axis"):
        from skillgraph.errors import UnknownNameError
        from skillgraph.policy.policy import RASNetPolicy

        if search not in ("none", "yaw"):
            raise UnknownNameError("key-pose search", search, ("none", "yaw"))
        if project not in self.PROJECTIONS:
            raise UnknownNameError("key-pose projection", project, self.PROJECTIONS)
        self.search = search
        self.project = project
        self._ik: dict = {}

        self.checkpoints: dict[str, Path] = {}
        self._given: dict[str, RASNetPolicy] = {}
        for skill, v in (checkpoints or {}).items():
            if isinstance(v, RASNetPolicy):
                self._given[skill] = v
            else:
                self.checkpoints[skill] = Path(v)
        self.gmm_mode = gmm_mode
        self._loaded: dict[tuple[str, str], RASNetPolicy] = {}
        self.last = None  # the last Prediction, for reports and tests

    def policy_for(self, skill, robot: str):
        """Return the loaded :class:`~skillgraph.policy.RASNetPolicy` of ``skill`` on ``robot``.

        Raises:
            CheckpointError: none found, or one for another skill or robot.

        """
        key = (skill.name, robot)
        if key in self._loaded:
            return self._loaded[key]
        given = self._given.get(skill.name)
        if given is not None:
            if given.skill not in trained_for(skill) or given.robot != robot:
                raise CheckpointError(f"the policy given for {skill.name!r} is for "
                                      f"{given.skill!r} on robot {given.robot!r}, expected "
                                      f"{skill.name!r} on {robot!r}")
            policy = given
        else:
            path = self.checkpoints.get(skill.name) or find_checkpoint(skill, robot)
            policy = load_for(skill, path, robot)
        self._loaded[key] = policy
        return policy

    @staticmethod
    def _target(policy, skill, params, obs, world):
        """Ground the skill's target object (its ``target_param``: a grasp's object, a delivery's
        recipient) in the frame, as in training: the target channel's region."""
        if not policy.needs_target:
            return None
        from skillgraph.planning import PlanningContext
        from skillgraph.policy.grounding import target_region

        name = skill.target_param
        obj = getattr(params, name, None)
        if obj is None:
            raise CheckpointError(f"the checkpoint of {policy.skill!r} needs the target object "
                                  f"(its input has a target channel), but the skill has no {name}")
        c = policy.contract
        return target_region(obs.rgb, obj, c.target, c.grounding, observation=obs,
                             context=PlanningContext(robot=world.profile))

    def key_pose(self, skill, params, world, check):
        """Predict ``skill``'s key pose from the head camera and have the motion check it.

        Raises:
            CheckpointError: no checkpoint, or one whose joints do not cover the arm.
            InfeasibleError: the check refused the prediction, or the GMM gate did.

        """
        from skillgraph.sim.motion import KeyPose

        if getattr(skill, "checkpoint", "") is None:  # a scripted skill (place): no network
            return self._expert().key_pose(skill, params, world, check)
        robot = world.profile.name
        policy = self.policy_for(skill, robot)
        arm = params.arm
        joints = list(world.profile.arms[arm].joints)
        how = policy.joints_for(joints)
        if how is None:
            missing = [j for j in joints if j not in policy.joint_names]
            raise CheckpointError(
                f"checkpoint of {skill.name!r} predicts {', '.join(policy.joint_names)}, not the "
                f"{arm} arm's {', '.join(missing)}; train it on demonstrations with that arm")
        names, mirror = how
        what = skill.describe(params)
        obs = world.observe()
        q = world.q_full()
        # the joints the skill does not move (the other arm) are known: where they are now
        known = {n: float(q[world.model.index(j)]) for n, j in zip(policy.joint_names, names,
                                                                    strict=True)
                 if j not in joints}
        # a checkpoint with the state input is given every joint it predicts as it is now
        state = ({j: float(q[world.model.index(j)]) for j in names} if policy.needs_state
                 else None)
        try:
            pred = policy.predict(obs.rgb, mode=self.gmm_mode, known=known, mirror=mirror,
                                  target=self._target(policy, skill, params, obs, world),
                                  state=state)
        except (OutOfDistributionError, GroundingError) as e:
            raise InfeasibleError(f"{what} (rasnet proposal)", [str(e)]) from None
        self.last = pred
        values = dict(zip(names, pred.a_star, strict=True))
        q_arm = np.array([values[j] for j in joints], dtype=np.float64)
        for j, v in zip(joints, q_arm, strict=True):
            q[world.model.index(j)] = v
        approach = getattr(skill, "approach", None)
        projected = None
        if self.project != "none" and skill.motion == "grasp" and approach == "side":
            projected = self._projected_side(world, arm, q, params.obj, obs,
                                             on_axis=self.project == "axis")
        elif (self.project == "axis" and skill.motion == "grasp" and approach == "top"
              and skill.posture != "top_pinch"):
            projected = self._projected_top(world, arm, q, skill, params.obj, obs)
        turned = (0.0, 0.0, 0.0)
        pinches = None
        if self.project == "axis" and skill.posture == "top_pinch" and approach == "top":
            pinches = self._pinches(world, arm, q, skill, params, obs)
            first = next(pinches, None)
            if first is not None:
                frame = world.profile.arms[arm].grasp(skill.name, "top").frame
                moved = (world.model.frame_pose(first[3], frame)[:3, 3]
                         - world.model.frame_pose(q, frame)[:3, 3])
                projected, turned = (first[3], tuple(float(v) for v in moved)), first[:3]
        if projected is not None:
            q, q_arm = projected[0], np.array([projected[0][world.model.index(j)]
                                               for j in joints])
        problems = check(arm, None, None, q)
        carry = skill.motion == "deliver"
        alternatives = None  # the search round a refused proposal, if the skill has one
        if problems and self.search == "yaw" and projected is not None and pinches is not None:
            alternatives = pinches  # the rest of the pinches on the measured face
        elif problems and self.search == "yaw" and skill.motion == "pour":
            alternatives = self._poured(world, arm, q, params)
        elif problems and self.search == "yaw" and (approach in ("side", "top") or carry):
            frame = (world.profile.arms[arm].ee_frame if carry
                     else world.profile.arms[arm].grasp(skill.name, approach).frame)
            heights = (self.HEIGHT_STEPS_CARRY_M if carry else
                       self.HEIGHT_STEPS_M if approach == "side" else self.HEIGHT_STEPS_TOP_M)
            alternatives = self._turned(world, arm, joints, q, frame, heights,
                                        accept=self._clear(skill, params, world),
                                        back=self.SHALLOWER_M if approach == "side" and not carry
                                        else 0.0)
        for deg, dz, back, q_alt in itertools.islice(alternatives or (), self.MAX_CHECKED - 1):
            if not check(arm, None, None, q_alt):
                problems, turned = [], (deg, dz, back)
                q_arm = np.array([q_alt[world.model.index(j)] for j in joints])
                break
        if problems:
            raise InfeasibleError(f"{what} (rasnet proposal)", problems[:3])
        return KeyPose(arm, q_arm, self.name, {"component": pred.component,
                                              "mahalanobis": pred.mahalanobis,
                                              "log_likelihood": pred.log_likelihood,
                                              "yaw_turned_deg": turned[0],
                                              "raised_m": turned[1],
                                              "drawn_back_m": turned[2],
                                              "projected_m": (None if projected is None
                                                              else projected[1])})

    @staticmethod
    def _grounded(obs, obj: str, min_px: int = 1):
        """The object's grounded mask in a calibrated frame; None where there is none."""
        from skillgraph.policy.grounding import ground

        if obs.camera_model is None or obs.table_z is None:
            return None
        try:
            _, mask = ground(obs.rgb, obj, observation=obs)
        except GroundingError:
            return None
        return None if mask is None or mask.sum() < min_px else mask

    @classmethod
    def _measured(cls, obs, obj: str):
        """The object's descriptors as the camera measures them (its grounded mask cast on the
        table plane, ``perception.geometry.describe``); None where they cannot be had."""
        from skillgraph.perception.geometry import describe

        mask = cls._grounded(obs, obj)
        return None if mask is None else describe(mask, obs.camera_model, obs.table_z)

    def _projected_side(self, world, arm: str, q: np.ndarray, obj: str, obs,
                        on_axis: bool = True):
        """Return ``(q, (dx, dy, dz))``: a side-grasp proposal put on the side grasp's own
        constraints and how far its grasp point moved (m), or None where it cannot be (the
        object's height not measured, or no IK solution).

        Beyond the paper, whose network output is executed as it is. A joint-space regression
        from 40 demonstrations places the hand about 1 cm from the object's axis, but errs in
        height too (a humanoid checkpoint trained on 40 Fanta demonstrations: 1.3 cm low on
        average on 20 unseen Fanta scenes, 2.7 cm at worst, so the palm meets the table), and
        it has never seen an object taller than the demonstrated cans, which the demonstrator
        grasps higher up (``side_grasp_height``). The skill itself fixes what the network does
        not need to learn: the approach is level, the thumb's axis vertical, and the grasp
        frame at ``side_grasp_height`` over the object as the camera measures it (its height
        above the table plane from its grounded mask, ``skillgraph.perception.geometry.
        describe``). So the proposal's grasp frame keeps its approach's heading (what the
        network learned from the frame), is levelled and set to that height, and is solved by
        IK from the proposal. With ``on_axis`` its grasp point also goes onto the object's
        axis where the camera sees its base (``Descriptors.foot_xy_m``: 0.4 cm from the true
        axis on the median of 20 Fanta scenes, 2.2 cm at worst). The network's point is
        within about 1 cm of it on scenes like its demonstrations, but where the arm on the
        object's side is blocked and the other arm reaches across, which the demonstrations
        rarely show, the mirrored proposal's point was 10-11 cm off (Fanta seeds 100006,
        100009: the palm in a neighbour); without ``on_axis`` the network's point is kept.
        """
        from skillgraph.kinematics.ik import Target
        from skillgraph.sim.expert import side_grasp_height

        seen = self._measured(obs, obj)
        if seen is None:
            return None
        height = seen.height_m
        if not np.isfinite(height) or height <= 0:
            return None
        frame = world.profile.arms[arm].grasp("side_grasp", "side").frame
        pose = world.model.frame_pose(q, frame)
        approach = np.r_[pose[:2, 2], 0.0]
        if np.linalg.norm(approach) < 0.3:   # pointing up or down: not a side grasp to level
            return None
        z = approach / np.linalg.norm(approach)
        y = np.array([0.0, 0.0, 1.0 if pose[2, 1] >= 0 else -1.0])  # the thumb's side kept
        target = np.eye(4)
        target[:3, :3] = np.column_stack([np.cross(y, z), y, z])
        xy = pose[:2, 3]
        if on_axis and np.all(np.isfinite(seen.foot_xy_m)):
            xy = np.asarray(seen.foot_xy_m, dtype=float)
        target[:3, 3] = np.r_[xy, side_grasp_height(world.profile, arm, obs.table_z,
                                                    obs.table_z + height)]
        res = self._arm_ik(world, arm, frame).solve(Target.pose(target), q)
        if not res.converged:
            return None
        return res.q, tuple(float(v) for v in target[:3, 3] - pose[:3, 3])

    def _projected_top(self, world, arm: str, q: np.ndarray, skill, obj: str, obs):
        """Return ``(q, (dx, dy, dz))``: a power grasp from above moved across the table so
        that its grasp point is where the demonstrator puts it over the object's axis as the
        camera sees it (toward the fingertips and the thumb, ``ExpertPolicy.grasp_candidates``),
        its height and rotation the network's; None where it cannot be.

        Only across the table: the height the camera reads for a squashed can is 1-3 cm under
        its top, and set from it the fingers went into the table (lift_up/coke 0.10 against
        0.55 unprojected, seeds 100000-100019). Not for a pinch (top_pinch/tissue 0.00 either
        way: what it misses is millimetres of height and the turn to the object's sides).
        """
        from skillgraph.kinematics.ik import Target
        from skillgraph.sim.expert import _has_gripper

        seen = self._measured(obs, obj)
        if seen is None or not np.all(np.isfinite(seen.foot_xy_m)) \
                or not np.isfinite(seen.height_m):
            return None
        expert = self._expert()
        frame = world.profile.arms[arm].ee_frame
        pose = world.model.frame_pose(q, frame)
        rot = pose[:3, :3]
        tall = seen.height_m > expert.tall_m
        ahead = 0.0 if tall or _has_gripper(world, arm) else expert.top_grasp_ahead_m
        thumbward = expert.tall_grasp_thumbward_m if tall else expert.top_grasp_thumbward_m
        side = thumbward * expert._thumb_side(world, arm, skill.posture)
        point = np.r_[np.asarray(seen.foot_xy_m, dtype=float), pose[2, 3]]
        point += rot[:, 0] * ahead - rot[:, 1] * side
        point[2] = pose[2, 3]
        target = pose.copy()
        target[:3, 3] = point
        res = self._arm_ik(world, arm, frame).solve(Target.pose(target), q)
        if not res.converged:
            return None
        return res.q, tuple(float(v) for v in point - pose[:3, 3])

    def _pinches(self, world, arm: str, q: np.ndarray, skill, params, obs):
        """Yield ``(deg, dz, 0.0, q)``: pinches from above on the object's measured top face.

        Each is put on the pinch's own constraints, the object's top face as the camera
        measures it (:meth:`_top_face`), and yielded where IK reaches it from the proposal or
        from the arm as it is (clear of the body and the scene, as the demonstrator's IK).

        Beyond the paper. The shipped checkpoint's proposals miss a 6 cm tissue by 2-9 cm
        across the table and turn 4-44 deg off its sides (the seven it proposed on unseen
        seeds 100000-100009), and none held it (0 of 20, with or without the search). A pinch
        closes across two opposite sides, so the skill fixes what the network need not learn:
        the pinch point over the face's centre at the demonstrator's pinch heights above the
        table (lowest first), the hand palm down with its fingers' axis along a side (the
        demonstrator's turns, ``skillgraph.sim.expert.pinch_rotations``: along a side or 15
        or 30 deg off it, an offset counting three times its angle; level, then tilted 10 or
        20 deg about the fingers' axis, 30 deg off only level). The network keeps the choice
        between the sides (the turns are ordered from its own) and the arm's posture (the IK
        starts from it). ``deg`` is each pinch's turn from the network's, ``dz`` its height
        over the lowest.
        """
        import math

        from skillgraph.kinematics.ik import Target
        from skillgraph.sim.expert import _pose, pinch_rotations

        thickness = getattr(skill, "thickness_m", None)
        face = None if thickness is None else self._top_face(obs, params.obj, thickness)
        if face is None:
            return
        frame = world.profile.arms[arm].grasp(skill.name, "top").frame
        net = world.model.frame_pose(q, frame)
        net_yaw = math.atan2(net[1, 0], net[0, 0])
        sides = [face.side_yaw_rad, face.side_yaw_rad + math.pi / 2]
        ik = self._arm_ik(world, arm, frame)
        accept = self._clear(skill, params, world)
        kw = {} if accept is None else {"accept": accept[0], "max_rejections": accept[1]}
        heights = self._expert().pinch_heights_m
        for rot, h in itertools.product(pinch_rotations(sides, net_yaw), heights):
            yaw = math.atan2(rot[1, 0], rot[0, 0])
            target = _pose(rot, np.r_[face.centre_xy_m, obs.table_z + h])
            found: list[np.ndarray] = []
            for start in (q, world.q_full()):
                res = ik.solve(Target.pose(target), start, **kw)
                if res.converged and not any(np.abs(res.q - f).max() < 0.1 for f in found):
                    found.append(res.q)
                    deg = math.degrees(math.remainder(yaw - net_yaw, 2 * math.pi))
                    yield deg, float(h - heights[0]), 0.0, res.q

    @classmethod
    def _top_face(cls, obs, obj: str, thickness_m: float):
        """Return the object's top face as the camera measures it, or None.

        Its grounded mask is cast onto the plane ``thickness_m`` over the table
        (:func:`skillgraph.perception.geometry.top_face`).
        """
        from skillgraph.perception.geometry import top_face

        mask = cls._grounded(obs, obj, min_px=5)
        return None if mask is None else top_face(mask, obs.camera_model,
                                                  obs.table_z + thickness_m)

    def _expert(self):
        """The scripted demonstrator, made once: scripted skills' key poses and its parameters."""
        from skillgraph.sim.expert import ExpertPolicy

        self._scripted = getattr(self, "_scripted", None) or ExpertPolicy()
        return self._scripted

    def _arm_ik(self, world, arm: str, frame: str):
        from skillgraph.kinematics.ik import ArmIK

        if (arm, frame) not in self._ik:
            self._ik[(arm, frame)] = ArmIK(world.model, arm, frame=frame)
        return self._ik[(arm, frame)]

    def _poured(self, world, arm: str, q: np.ndarray, params):
        """Yield ``(deg, dz, 0.0, q)``: the proposed pouring pose turned about the cup's vertical
        axis by :attr:`POUR_TURN_STEPS_DEG` and moved up by :attr:`HEIGHT_STEPS_POUR_M`, the
        held bottle upright (its axis, base to mouth, along the vertical; the turn about it left
        to the IK, as the demonstrator leaves it). The first is the proposal itself made
        upright: a learned pose a few degrees off tilts the bottle before the pour begins.
        Only poses IK reaches are yielded; the motion's check judges them."""
        from skillgraph.kinematics.ik import Target
        from skillgraph.sim.motion import mouth_in_hand

        frame = world.profile.arms[arm].ee_frame
        ik = self._arm_ik(world, arm, frame)
        mouth = mouth_in_hand(world, arm, params.obj)
        axis = mouth / max(float(np.linalg.norm(mouth)), 1e-9)
        cup = np.array(world.scene.pose(params.into).position)
        hand = world.model.frame_pose(q, frame)[:3, 3]
        for deg in self.POUR_TURN_STEPS_DEG:
            a = np.radians(deg)
            rz = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
            xy = cup[:2] + rz @ (hand[:2] - cup[:2])
            for dz in self.HEIGHT_STEPS_POUR_M:
                target = Target.axis_aligned(np.r_[xy, hand[2] + dz], axis, (0.0, 0.0, 1.0))
                res = ik.solve(target, q)
                if res.converged:
                    yield float(deg), float(dz), 0.0, res.q

    @staticmethod
    def _clear(skill, params, world):
        """The demonstrator's ``accept(q)`` for IK (the key configuration touches nothing but its
        object) and its restart budget, for the search's IK; None in a world without a scene
        to check against (the motion's check is then the only judge)."""
        from skillgraph.sim.expert import ExpertPolicy

        if getattr(world, "scene", None) is None:
            return None
        rejections = ExpertPolicy.max_rejections.get(skill.motion,
                                                     ExpertPolicy.max_rejections_default)
        return ExpertPolicy._collision_free(skill, params, world), rejections

    def _turned(self, world, arm: str, joints: list[str], q: np.ndarray, frame: str | None = None,
                heights=HEIGHT_STEPS_M, accept=None, back: float = 0.0):
        """Yield ``(deg, dz, back, q)``: the proposal turned about the vertical through its grasp
        point.

        Also raised or lowered a little, or drawn ``back`` along its approach (a shallower
        grasp), as the demonstrator does when the arm is at its limits or the hand's sides
        brush a neighbour.

        A side grasp's grasp frame has its origin on the held object's axis, so turning the
        frame about the vertical line through that origin approaches the same (predicted)
        object from another side: the demonstrator's own alternatives (15 deg steps about the
        nominal yaw, ``ExpertPolicy.side_poses``), here about the learned proposal. Each is
        solved by IK from the proposal (the other joints kept) and only converged ones are
        yielded; the motion's check judges them. ``accept``, ``(accept(q), max_rejections)``,
        has the IK restart, from the proposal and then from the arm as it is, while its
        solution collides, as the demonstrator's does: the arm's posture is the IK's business,
        not the network's, and the check would refuse a posture in the body or the clutter.
        """
        from skillgraph.kinematics.ik import Target

        frame = frame or world.profile.arms[arm].ee_frame
        ik = self._arm_ik(world, arm, frame)
        pose = world.model.frame_pose(q, frame)
        steps = [(dz, 0.0) for dz in heights] + ([(0.0, back)] if back else [])
        for deg in self.YAW_STEPS_DEG:
            for dz, b in steps:
                if deg == 0 and dz == 0.0 and b == 0.0:
                    continue          # the proposal itself, already refused
                a = np.radians(deg)
                rz = np.array([[np.cos(a), -np.sin(a), 0.0], [np.sin(a), np.cos(a), 0.0],
                               [0.0, 0.0, 1.0]])
                target = pose.copy()
                target[:3, :3] = rz @ pose[:3, :3]
                target[2, 3] += dz
                target[:2, 3] -= target[:2, 2] * b
                if accept is None:
                    res = ik.solve(Target.pose(target), q)
                    if res.converged:
                        yield float(deg), float(dz), float(b), res.q
                    continue
                found: list[np.ndarray] = []
                for start in (q, world.q_full()):   # the proposal's posture, then the arm's now
                    res = ik.solve(Target.pose(target), start, accept=accept[0],
                                   max_rejections=accept[1])
                    if res.converged and not any(np.abs(res.q - f).max() < 0.1 for f in found):
                        found.append(res.q)
                        yield float(deg), float(dz), float(b), res.q
