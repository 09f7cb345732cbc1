"""Kinematics: the Pinocchio model of a profile, placo IK, feasibility checks, ruckig smoothing.

Typical use::

    model = RobotModel(profile)
    ik = ArmIK(model, "right")
    check = check_target(ik, Target.pose(T_world_grasp), obstacles=scene, touch_ok=["can"])
    check.feasibility.raise_if_infeasible("side grasp of can")
    path = check_path(model, [model.home_q(), check.ik.q], scene)
    traj = smooth(profile, model.joint_names, [model.home_q(), check.ik.q])
"""

from skillgraph.kinematics.collision import CollisionChecker, Contact, Obstacle
from skillgraph.kinematics.feasibility import (
    Feasibility,
    ReachCheck,
    Violation,
    ViolationKind,
    check_configuration,
    check_path,
    check_target,
)
from skillgraph.kinematics.ik import ArmIK, IKResult, Target
from skillgraph.kinematics.model import RobotModel, placement_se3
from skillgraph.kinematics.smoothing import SmoothingError, Trajectory, smooth

__all__ = [
    "ArmIK",
    "CollisionChecker",
    "Contact",
    "Feasibility",
    "IKResult",
    "Obstacle",
    "ReachCheck",
    "RobotModel",
    "SmoothingError",
    "Target",
    "Trajectory",
    "Violation",
    "ViolationKind",
    "check_configuration",
    "check_path",
    "check_target",
    "placement_se3",
    "smooth",
]
