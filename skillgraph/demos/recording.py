"""Recording what the expert does: the frame before a skill, its key pose, its joint trajectory.

:class:`RecordingPolicy` wraps a policy (the scripted expert). When the recorded skill asks for
its key pose it renders the head camera first, asks the policy for its clutter-free choice (the
expert's ``nominal_key_pose``, where it has one), delegates, and keeps the frame, both proposals
and the configuration of every arm; from then on it samples the arm's and hand's joints after every
control step (it wraps the world's ``step``), until the episode ends. A refused or retried
invocation of the skill starts the take over, so the take is always that of the last invocation,
the one whose outcome the executor reports.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np


class Take(NamedTuple):
    """One recorded invocation of the skill."""

    frame: np.ndarray  # (H, W, 3) uint8 RGB, rendered just before the key pose was chosen
    camera: str
    key_pose: object  # the policy's KeyPose (arm, q_arm, source, info)
    nominal: object  # the demonstrator's clutter-free KeyPose (None: it has none, or unreachable)
    arm_joints: list[str]  # the arm's joints, in the profile's order
    key_config: dict[str, float]  # every arm joint at the key pose (rad)
    start_config: dict[str, float]  # every arm joint when the skill started (rad)
    joints: list[str]  # the trajectory's joints: the arm's, then its hand's
    t0: float  # simulated time when the skill started (s)
    target: str  # the scene object the skill's target_param names (what a policy is shown)


class RecordingPolicy:
    """``inner`` with a recorder on ``skill``'s key pose and the world's control steps."""

    def __init__(self, inner, skill: str):
        self.inner, self.skill = inner, skill
        self.name = inner.name
        self.take: Take | None = None
        self._t: list[float] = []
        self._q: list[np.ndarray] = []

    def attach(self, world) -> None:
        """Sample the trajectory after each control step of ``world`` (wraps its ``step``)."""
        step = world.step

        def recorded_step(n: int = 1) -> None:
            step(n)
            if self.take is not None:
                self._sample(world)

        world.step = recorded_step

    def _sample(self, world) -> None:
        self._t.append(world.client.time_s - self.take.t0)
        self._q.append(world.robot.q_array(self.take.joints))

    def key_pose(self, skill, params, world, check):
        if skill.name != self.skill:
            return self.inner.key_pose(skill, params, world, check)
        self.take, self._t, self._q = None, [], []  # a new invocation: start over
        obs = world.observe()
        arms = world.profile.arms
        everything = [j for a in arms.values() for j in a.joints]
        start = world.robot.q(everything)
        t0 = world.client.time_s
        nominal = getattr(self.inner, "nominal_key_pose", None)
        nominal = nominal(skill, params, world) if nominal is not None else None
        kp = self.inner.key_pose(skill, params, world, check)
        arm_joints = list(arms[kp.arm].joints)
        key = dict(start)
        key.update({j: float(v) for j, v in zip(arm_joints, kp.q_arm, strict=True)})
        hand = world.profile.hand_of(kp.arm).joints
        if nominal is not None and nominal.arm != kp.arm:
            nominal = None
        target = getattr(params, skill.target_param)
        self.take = Take(obs.rgb, obs.camera, kp, nominal, arm_joints, key, start,
                         arm_joints + list(hand), t0, target)
        self._sample(world)  # the configuration the skill starts from
        return kp

    def trajectory(self) -> tuple[np.ndarray, np.ndarray]:
        """(t (T,) s since the skill started, q (T, J) rad) of the current take."""
        if not self._t:
            return np.zeros(0), np.zeros((0, len(self.take.joints) if self.take else 0))
        return np.asarray(self._t), np.stack(self._q)
