"""Jerk-limited, time-optimal joint trajectories through waypoints, with ruckig.

The trajectory stops at every waypoint (rest to rest): each segment is one offline ruckig
calculation with phase synchronization, so every joint moves along the straight joint-space line
between the two waypoints (the segment :func:`skillgraph.kinematics.check_path` checked) and reaches
it at the same time, under the profile's per-joint velocity, acceleration and jerk limits. Segment
durations are rounded up to whole control periods, so the waypoints fall exactly on samples of the
control-rate grid. Every ruckig result code is checked; a failure raises :class:`SmoothingError`.

Units: seconds, and rad (rad/s, rad/s^2, rad/s^3) or m for prismatic joints.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import numpy as np
import ruckig

from skillgraph.errors import SkillGraphError
from skillgraph.robot import RobotProfile


class SmoothingError(SkillGraphError):
    """ruckig could not build a trajectory; names the segment and ruckig's result."""

    def __init__(self, segment: int, result: str, detail: str = ""):
        self.segment, self.result = segment, result
        extra = f": {detail.strip().splitlines()[0]}" if detail.strip() else ""
        super().__init__(
            f"cannot smooth segment {segment} (waypoint {segment} -> "
            f"{segment + 1}): ruckig returned {result}{extra}"
        )


class Trajectory(NamedTuple):
    """A sampled trajectory on the control-rate grid.

    Attributes:
        joint_names: The joints, one column each.
        times: (N,) sample times from 0 (s).
        positions: (N, D) joint positions.
        velocities: (N, D) joint velocities.
        accelerations: (N, D) joint accelerations.
        duration: Total duration (s), equal to ``times[-1]``.
        waypoint_times: (K,) the time at which each waypoint is reached (a sample time).

    """

    joint_names: tuple[str, ...]
    times: np.ndarray
    positions: np.ndarray
    velocities: np.ndarray
    accelerations: np.ndarray
    duration: float
    waypoint_times: np.ndarray


def _limits(profile: RobotProfile, joints: Sequence[str], scale: float) -> tuple[list, list, list]:
    lim = [profile.joint_limits(j) for j in joints]
    return (
        [x.velocity * scale for x in lim],
        [x.acceleration * scale**2 for x in lim],
        [x.jerk * scale**3 for x in lim],
    )


def smooth(
    profile: RobotProfile,
    joint_names: Sequence[str],
    waypoints,
    *,
    rate_hz: float | None = None,
    scale: float = 1.0,
) -> Trajectory:
    """Build a rest-to-rest trajectory through ``waypoints``, sampled at the control rate.

    Args:
        profile: Gives the per-joint limits (``profile.joint_limits``) and the control rate.
        joint_names: The joints the waypoint columns refer to.
        waypoints: (K, D) joint positions, K >= 1.
        rate_hz: Sampling rate (default: the profile's ``control_rate_hz``).
        scale: Fraction (0, 1] of the limits to use: velocity x scale, acceleration x scale^2 and
            jerk x scale^3, i.e. the same path slowed down by 1/scale.

    Raises:
        ValueError: On malformed waypoints or a scale outside (0, 1].
        SmoothingError: If ruckig rejects a segment.

    """
    pts = np.atleast_2d(np.asarray(waypoints, dtype=float))
    dofs = len(joint_names)
    if pts.ndim != 2 or pts.shape[1] != dofs or len(pts) < 1:
        raise ValueError(
            f"waypoints must be (K, {dofs}) for joints {list(joint_names)}, got shape {pts.shape}"
        )
    if not np.all(np.isfinite(pts)):
        raise ValueError("waypoints contain NaN or infinite values")
    if not 0.0 < scale <= 1.0:
        raise ValueError(f"scale must be in (0, 1], got {scale}")
    rate = profile.control_rate_hz if rate_hz is None else rate_hz
    dt = 1.0 / rate
    vmax, amax, jmax = _limits(profile, joint_names, scale)

    otg = ruckig.Ruckig(dofs, dt)
    inp = ruckig.InputParameter(dofs)
    inp.max_velocity, inp.max_acceleration, inp.max_jerk = vmax, amax, jmax
    inp.synchronization = ruckig.Synchronization.Phase
    inp.duration_discretization = ruckig.DurationDiscretization.Discrete
    zeros = [0.0] * dofs

    times, pos, vel, acc = [0.0], [pts[0].copy()], [np.zeros(dofs)], [np.zeros(dofs)]
    wp_times, t0 = [0.0], 0.0
    for k in range(len(pts) - 1):
        a, b = pts[k], pts[k + 1]
        if np.max(np.abs(b - a)) < 1e-12:
            wp_times.append(t0)
            continue
        inp.current_position, inp.current_velocity, inp.current_acceleration = (
            a.tolist(),
            zeros,
            zeros,
        )
        inp.target_position, inp.target_velocity, inp.target_acceleration = (
            b.tolist(),
            zeros,
            zeros,
        )
        traj = ruckig.Trajectory(dofs)
        try:
            result = otg.calculate(inp, traj)
        except ruckig.RuckigError as e:
            raise SmoothingError(k, "an error", str(e)) from None
        if result != ruckig.Result.Working:
            raise SmoothingError(k, str(result))
        n = max(1, round(traj.duration * rate))
        for i in range(1, n + 1):
            p, v, ac = traj.at_time(min(i * dt, traj.duration))
            times.append(t0 + i * dt)
            pos.append(np.asarray(p))
            vel.append(np.asarray(v))
            acc.append(np.asarray(ac))
        pos[-1] = b.copy()  # the waypoint itself, exactly
        t0 += n * dt
        wp_times.append(t0)
    return Trajectory(
        tuple(joint_names),
        np.array(times),
        np.array(pos),
        np.array(vel),
        np.array(acc),
        float(t0),
        np.array(wp_times),
    )
