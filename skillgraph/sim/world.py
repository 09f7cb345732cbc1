"""The PyBullet world the executor runs on: a robot profile in a seeded scene.

``SimWorld`` implements :class:`skillgraph.world.World`: ``state()`` reads the predicates live
from the simulation, ``observe()`` renders the robot's camera (with the camera's pose from the
robot's own forward kinematics, as a real robot knows it), and ``behaviour()`` returns the motion
that carries a skill out, chosen by the skill's ``motion`` name from the motion registry.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from skillgraph.errors import UnknownNameError
from skillgraph.perception import PinholeCamera
from skillgraph.predicates import State
from skillgraph.robot import RobotProfile
from skillgraph.skill import Skill, SkillParams
from skillgraph.world import Behaviour, Observation, Status, World
from skillgraph.sim.camera import Camera, mounted_pose
from skillgraph.sim.client import DEFAULT_SOLVER_ITERATIONS, SimClient
from skillgraph.sim.predicates import Thresholds, read_state
from skillgraph.sim.robot_body import RobotBody
from skillgraph.sim.scene import Scene, SceneSpec, build_scene, scene_spec


class SimWorld(World):
    """A robot in a scene, simulated.

    Args:
        profile: the robot.
        scene: a named scene ("bar", "pour") or a SceneSpec.
        seed: fixes the layout (and so the whole run).
        policy: what proposes each skill's key pose: an object with ``target(...)``; see
            :mod:`skillgraph.sim.motion`. Set by the caller (expert or learned).
        gui: open the PyBullet window.
        camera: which profile camera ``observe`` uses (default: the first).
        on_frame: called with an RGB frame every ``record_every`` control steps (recording).
    """

    def __init__(self, profile: RobotProfile, scene: str | SceneSpec = "bar", seed: int = 0,
                 policy=None, gui: bool = False, camera: str | None = None,
                 thresholds: Thresholds | None = None,
                 on_frame: Callable[[np.ndarray], None] | None = None, record_every: int = 24):
        self.profile, self.seed, self.policy = profile, seed, policy
        self.thresholds = thresholds or Thresholds()
        self.camera_name = camera or next(iter(profile.cameras))
        if self.camera_name not in profile.cameras:
            raise UnknownNameError("camera", self.camera_name, profile.cameras)
        spec = scene_spec(scene) if isinstance(scene, str) else scene
        iterations = spec.water.solver_iterations if spec.water else DEFAULT_SOLVER_ITERATIONS
        self.client = SimClient(gui=gui, solver_iterations=iterations)
        self.robot = RobotBody(self.client, profile)
        self.scene: Scene = build_scene(self.client, spec, profile.workspace, seed)
        self.on_frame, self.record_every = on_frame, record_every
        self.control_steps = 0
        # object -> the grasp skill that took it: how fast and how tipped it may be carried
        self.grasped_with: dict[str, Skill] = {}
        self.taken: dict[str, str] = {}  # object -> the recipient who took it away (delivered)
        # human hand -> the arm whose hand held it through a handshake's hold (HandshakeMotion
        # samples the contacts; Shaken is read from here after the hands let go)
        self.shaken: dict[str, str] = {}
        # how far fingertips may rest in the table: 0, but during a grasp's second search
        # (Skill.tip_rest_m, once no pose clears the table)
        self.tip_rest_m = 0.0
        self._model = None  # kinematics, built on first use

    # -- the World interface ----------------------------------------------------------------

    def state(self) -> State:
        return read_state(self, self.thresholds)

    def behaviour(self, skill: Skill, params: SkillParams) -> Behaviour:
        from skillgraph.sim.motion import motions

        return motions.get(skill.motion)(skill, params, self)

    def observe(self, resolution: tuple[int, int] | None = None) -> Observation:
        spec = self.profile.cameras[self.camera_name]
        pose = self.camera_pose()
        cam = Camera.from_spec(spec, pose, resolution)
        frame = cam.render(self.client)
        k = cam.intrinsics
        model = PinholeCamera.from_opencv(k.fx, k.fy, k.cx, k.cy, k.width_px, k.height_px,
                                          pose)
        return Observation(rgb=frame.rgb, camera=self.camera_name, camera_model=model,
                           table_z=self.profile.workspace.table_height_m)

    def fingerprint(self) -> tuple:
        """The joints to 1 mrad, the objects' positions to 1 mm and orientations to 1e-3, who
        has taken what and which skill holds what: what the expert's and the checks' answers
        depend on (both are seeded, not timed). Rounded so that a settled scene keys alike;
        one on a rounding edge only misses the executor's memo of refusals."""
        joints = tuple(np.round(self.q_full(), 3))
        poses = tuple((n, tuple(np.round(p.position, 3)), tuple(np.round(p.orientation, 3)))
                      for n, p in sorted((n, self.scene.pose(n)) for n in self.scene.names()))
        grasped = tuple(sorted((o, s.name) for o, s in self.grasped_with.items()))
        return joints, poses, tuple(sorted(self.taken.items())), grasped

    def recover(self) -> list[str]:
        from skillgraph.sim.motion import StowMotion

        stow = StowMotion(self)
        stow.initialise()
        while stow.update() == Status.RUNNING:
            pass
        return [f"the empty {arm} arm went home" for arm in stow.moved] + stow.stayed

    def close(self) -> None:
        self.client.close()

    # -- helpers for motions, predicates and the expert ---------------------------------------

    @property
    def model(self):
        """The robot's Pinocchio model (kinematics), built once."""
        if self._model is None:
            from skillgraph.kinematics.model import RobotModel

            self._model = RobotModel(self.profile)
        return self._model

    def q_full(self) -> np.ndarray:
        """The robot's configuration as a Pinocchio q vector, read from the simulation."""
        return self.model.q_from_dict(self.robot.q())

    def camera_pose(self) -> np.ndarray:
        """World pose of the camera's optical frame, from forward kinematics of the read joints."""
        spec = self.profile.cameras[self.camera_name]
        if spec.mount_frame == "world":
            return mounted_pose(np.eye(4), spec)
        return mounted_pose(self.model.frame_pose(self.q_full(), spec.mount_frame), spec)

    def take(self, obj: str, by: str) -> None:
        """The recipient takes a delivered ``obj`` away (before the next delivery to the same
        hand: the simulated hand is static, and a can left on its palm blocked the tissue
        asked for after it). It leaves the scene's reach and stays Delivered."""
        self.taken[obj] = by
        far = (5.0 + len(self.taken), 5.0, 0.1)  # on the floor, out of view and reach
        self.client.resetBasePositionAndOrientation(self.scene.body(obj), far, (0, 0, 0, 1))

    def human_hand(self) -> str | None:
        hands = self.scene.names("hand")
        return hands[0] if hands else None

    def handover_pose(self) -> np.ndarray | None:
        """4x4 pose of the human hand's palm centre (+z out of the palm), or None if no hand."""
        hand = self.human_hand()
        return None if hand is None else self.scene.pose(hand).matrix()

    def water_targets(self) -> list[str]:
        """Containers water could be poured into (there is water in the scene)."""
        return self.scene.names("cup") if self.scene.names("water") else []

    def water_fraction_in(self, container: str) -> float:
        """Share of the water drops inside ``container``'s cavity (its frame, any tilt)."""
        drops = self.scene.names("water")
        if not drops:
            return 0.0
        cav = self.scene[container].model.cavity_m
        inv = np.linalg.inv(self.scene.pose(container).matrix())
        inside = 0
        for d in drops:
            p = inv @ np.r_[self.scene.pose(d).position, 1.0]
            if np.hypot(p[0], p[1]) <= cav.radius_m and cav.bottom_z_m - 0.01 <= p[2] <= cav.top_z_m + 0.01:
                inside += 1
        return inside / len(drops)

    def step(self, n: int = 1) -> None:
        """Advance the simulation by ``n`` control steps, recording frames if asked."""
        for _ in range(n):
            self.client.step()
            self.control_steps += 1
            if self.on_frame is not None and self.control_steps % self.record_every == 0:
                self.on_frame(self.observe((320, 240)).rgb)
