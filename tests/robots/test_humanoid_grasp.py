"""The humanoid hand holds what it grasps, in PyBullet.

The arm is placed by IK (collision-checked), driven along ruckig trajectories at the control rate
with position control, the hand closes to a posture of the profile, and the arm lifts 10 cm.
"""

import math

import numpy as np
import pybullet as pb
import pytest

from skillgraph.kinematics import ArmIK, Obstacle, Target, check_path, check_target, smooth

pytestmark = pytest.mark.sim

TABLE_TOP = 0.75
TABLE = Obstacle.box("table", (0.70, 1.20, 0.04), (0.55, 0.0, TABLE_TOP - 0.02))
LIFT_M = 0.10


class World:
    """A PyBullet DIRECT world: the robot on its base, a table slab and one object."""

    def __init__(self, profile, model):
        self.profile, self.model = profile, model
        self.cid = pb.connect(pb.DIRECT)
        pb.setGravity(0, 0, -9.81, physicsClientId=self.cid)
        pb.setTimeStep(1.0 / profile.control_rate_hz, physicsClientId=self.cid)
        quat = pb.getQuaternionFromEuler(profile.base.rpy)
        self.robot = pb.loadURDF(
            str(profile.urdf),
            profile.base.position,
            quat,
            useFixedBase=True,
            flags=pb.URDF_USE_INERTIA_FROM_FILE,
            physicsClientId=self.cid,
        )
        self.joints, self.links = {}, {}
        for i in range(pb.getNumJoints(self.robot, physicsClientId=self.cid)):
            info = pb.getJointInfo(self.robot, i, physicsClientId=self.cid)
            self.links[i] = info[12].decode()
            if info[2] != pb.JOINT_FIXED:
                self.joints[info[1].decode()] = (i, info[10], info[11])  # index, effort, velocity
        self._box(TABLE, mass=0.0)

    def _box(self, ob: Obstacle, mass: float, yaw: float = 0.0) -> int:
        if ob.shape == "box":
            half = [s / 2 for s in ob.size]
            col = pb.createCollisionShape(pb.GEOM_BOX, halfExtents=half, physicsClientId=self.cid)
        else:
            col = pb.createCollisionShape(
                pb.GEOM_CYLINDER, radius=ob.size[0], height=ob.size[1], physicsClientId=self.cid
            )
        quat = pb.getQuaternionFromEuler((0, 0, yaw))
        body = pb.createMultiBody(mass, col, -1, ob.position, quat, physicsClientId=self.cid)
        pb.changeDynamics(body, -1, lateralFriction=1.0, physicsClientId=self.cid)
        return body

    def add_object(self, ob: Obstacle, mass: float, yaw: float = 0.0) -> None:
        self.obj = self._box(ob, mass, yaw)

    def reset(self, q) -> None:
        for name, (i, _, _) in self.joints.items():
            pb.resetJointState(self.robot, i, q[self.model.index(name)], physicsClientId=self.cid)
        self.command(q)

    def command(self, q) -> None:
        for name, (i, effort, vel) in self.joints.items():
            pb.setJointMotorControl2(
                self.robot,
                i,
                pb.POSITION_CONTROL,
                targetPosition=q[self.model.index(name)],
                force=effort,
                maxVelocity=vel,
                physicsClientId=self.cid,
            )

    def step(self, n: int) -> None:
        for _ in range(n):
            pb.stepSimulation(physicsClientId=self.cid)

    def follow(self, q_from, q_to, joints) -> np.ndarray:
        """Drive ``joints`` from q_from to q_to along a smoothed trajectory (others held)."""
        idx = self.model.indices(joints)
        traj = smooth(self.profile, joints, [q_from[idx], q_to[idx]], scale=0.5)
        q = q_from.copy()
        for row in traj.positions:
            q[idx] = row
            self.command(q)
            self.step(1)
        return q

    def object_pose(self):
        pos, quat = pb.getBasePositionAndOrientation(self.obj, physicsClientId=self.cid)
        z_axis = np.array(pb.getMatrixFromQuaternion(quat)).reshape(3, 3)[:, 2]
        return np.array(pos), math.degrees(math.acos(min(1.0, abs(z_axis[2]))))

    def touching(self) -> set[str]:
        cps = pb.getContactPoints(self.robot, self.obj, physicsClientId=self.cid)
        return {self.links[c[3]] for c in cps}

    def close(self) -> None:
        pb.disconnect(self.cid)


def _plan(model, ik, targets, seed, obstacle, approach):
    """Return (grasp q, pre-grasp q) of the first collision-free candidate.

    Its grasp, its pre-grasp (``approach`` away) and the straight path between must all be clear.
    """
    for target in targets:
        grasp = check_target(ik, target, seed, [TABLE, obstacle], touch_ok=[obstacle.name])
        if not grasp.feasibility.ok:
            continue
        back = model.frame_pose(grasp.ik.q, ik.ee_frame)
        back[:3, 3] += approach(back)
        pre = check_target(ik, Target.pose(back), grasp.ik.q, [TABLE, obstacle])
        if (
            pre.feasibility.ok
            and check_path(
                model, [pre.ik.q, grasp.ik.q], [TABLE, obstacle], touch_ok=[obstacle.name]
            ).ok
        ):
            return grasp.ik.q, pre.ik.q
    raise AssertionError("no feasible grasp among the candidates")


def side_grasp_targets(model, arm, xyz, step_deg=15):
    """Side-grasp poses around a standing can, thumb up, best approach first.

    The yaw of the approach is free; candidates are ordered by closeness to a comfortable one:
    the hand comes from the outside, the palm facing 60 deg inward of the line from the
    shoulder to the can.
    """
    sign = 1.0 if arm == "right" else -1.0
    shoulder = model.frame_position(model.home_q(), f"{arm[0]}_shoulder_pitch_link")
    nominal = math.atan2(xyz[1] - shoulder[1], xyz[0] - shoulder[0]) + sign * math.radians(60)
    y_axis = np.array([0.0, 0.0, -sign])  # right hand: +y toward the little finger = down
    out = []
    for k in sorted(range(-12, 12), key=abs):
        a = nominal + math.radians(step_deg * k)
        z_axis = np.array([math.cos(a), math.sin(a), 0.0])
        pose = np.eye(4)
        pose[:3, :3] = np.column_stack([np.cross(y_axis, z_axis), y_axis, z_axis])
        pose[:3, 3] = xyz
        out.append(Target.pose(pose))
    return out


def _grasp_and_lift(
    humanoid, model, arm, targets, frame, obstacle, mass, pre, close, yaw_of_hand, approach
):
    """Plan -> approach -> close -> lift 10 cm; returns (rise m, tilt deg, links touching)."""
    hand = humanoid.arms[arm].hand
    hand_joints = humanoid.hands[hand].joints
    arm_joints = list(humanoid.arms[arm].joints)
    ik = ArmIK(model, arm, frame=frame)
    grasp_q, pre_q = _plan(model, ik, targets, model.hand_q(hand, pre), obstacle, approach)
    up = model.frame_pose(grasp_q, frame)
    up[2, 3] += LIFT_M
    lift = ik.solve(Target.pose(up), grasp_q)
    assert lift.converged

    world = World(humanoid, model)
    try:
        yaw = yaw_of_hand(model.frame_pose(grasp_q, frame)) if yaw_of_hand else 0.0
        world.add_object(obstacle, mass, yaw)
        world.reset(pre_q)
        world.step(30)
        q = world.follow(pre_q, grasp_q, arm_joints)
        world.step(30)
        start, _ = world.object_pose()
        q = world.follow(q, model.hand_q(hand, close, q), list(hand_joints))
        world.step(60)
        closed = q.copy()
        closed[model.indices(arm_joints)] = lift.q[model.indices(arm_joints)]
        world.follow(q, closed, arm_joints)
        world.step(120)
        end, tilt = world.object_pose()
        return end[2] - start[2], tilt, world.touching()
    finally:
        world.close()


@pytest.mark.parametrize(
    "arm,xy", [("right", (0.42, -0.12)), ("right", (0.52, -0.26)), ("left", (0.34, 0.16))]
)
def test_side_grasp_holds_a_can_while_lifting(humanoid, humanoid_model, arm, xy):
    """66 mm can, 0.2 kg, friction 1.0, standing on the table; side grasp, thumb up."""
    centre = (xy[0], xy[1], TABLE_TOP + 0.061)
    can = Obstacle.cylinder("can", 0.033, 0.122, centre)
    targets = side_grasp_targets(humanoid_model, arm, centre)
    rise, tilt, touching = _grasp_and_lift(
        humanoid,
        humanoid_model,
        arm,
        targets,
        humanoid.arms[arm].ee_frame,
        can,
        0.2,
        "side_open",
        "side_grasp",
        None,
        lambda pose: -0.08 * pose[:3, 2],
    )
    assert rise > LIFT_M - 0.01, f"can rose {rise:.3f} m"
    assert tilt < 10.0, f"can tilted {tilt:.1f} deg"
    assert touching and touching <= set(humanoid.hands[humanoid.arms[arm].hand].contact_links)


def test_top_pinch_lifts_a_squashed_can(humanoid, humanoid_model):
    """66 x 90 x 30 mm squashed can, 50 g, pinched between thumb and index from above."""
    x, y = 0.42, -0.12
    flat = Obstacle.box("squashed", (0.066, 0.09, 0.03), (x, y, TABLE_TOP + 0.015))
    targets = [Target.axis_aligned([x, y, TABLE_TOP + 0.015], [0, 0, 1], [0, 0, -1])]
    # the can's 66 mm side lies along the pinch direction (the hand's x axis)
    rise, tilt, touching = _grasp_and_lift(
        humanoid,
        humanoid_model,
        "right",
        targets,
        "r_pinch",
        flat,
        0.05,
        "pinch_open",
        "top_pinch",
        lambda pose: math.atan2(pose[1, 0], pose[0, 0]),
        lambda pose: np.array([0, 0, 0.06]),
    )
    assert rise > LIFT_M - 0.01, f"squashed can rose {rise:.3f} m"
    assert {"r_thumb_distal", "r_index_distal"} <= touching


@pytest.mark.slow
def test_side_grasp_success_rate_over_the_workspace(humanoid, humanoid_model):
    """Random can positions over the whole workspace, each arm its own half: >= 95 % held."""
    rng = np.random.default_rng(2024)
    held = 0
    n = 20
    for _ in range(n):
        x, y = rng.uniform(*humanoid.workspace.x_m), rng.uniform(*humanoid.workspace.y_m)
        arm = "right" if y < 0 else "left"
        centre = (x, y, TABLE_TOP + 0.061)
        can = Obstacle.cylinder("can", 0.033, 0.122, centre)
        rise, tilt, _ = _grasp_and_lift(
            humanoid,
            humanoid_model,
            arm,
            side_grasp_targets(humanoid_model, arm, centre),
            humanoid.arms[arm].ee_frame,
            can,
            0.2,
            "side_open",
            "side_grasp",
            None,
            lambda pose: -0.08 * pose[:3, 2],
        )
        held += rise > LIFT_M - 0.01 and tilt < 10.0
    assert held >= 0.95 * n, f"held {held}/{n}"
