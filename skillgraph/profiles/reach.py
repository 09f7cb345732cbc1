"""Reachability map: the table cells where each arm can take each grasp skill's pose.

A grid over the profile's ``workspace`` (``step_m`` apart, at the table height). For every
registered grasp skill (one with an ``approach`` of ``side`` or ``top``) and every arm, a cell is
reachable when IK (:class:`skillgraph.kinematics.ArmIK`) puts the arm's grasp frame for that skill
(:meth:`skillgraph.robot.ArmSpec.grasp`: frame, aligned axis, height above the table) on the cell
with the hand in the skill's pre-shape, within joint limits and clear of the table and of itself
(:func:`skillgraph.kinematics.check_target`). The approach yaw is free, as in the skills.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import NamedTuple

import numpy as np

from skillgraph.kinematics import ArmIK, Obstacle, RobotModel, Target, check_target
from skillgraph.robot import RobotProfile


class GraspSkill(NamedTuple):
    name: str
    approach: str  # side | top
    preshape: str  # hand posture during the approach


class ReachMap(NamedTuple):
    """Reachable cells per (skill, arm): ``reach[skill][arm]``, bools (len(xs), len(ys))."""

    robot: str
    xs: np.ndarray  # m, cell centres along x
    ys: np.ndarray  # m, along y
    table_z: float
    reach: dict[str, dict[str, np.ndarray]]

    def share(self, skill: str, arm: str | None = None) -> float:
        """Share of cells reachable for ``skill`` by ``arm`` (None: by any arm)."""
        per_arm = self.reach[skill]
        cells = per_arm[arm] if arm else np.logical_or.reduce(list(per_arm.values()))
        return float(cells.mean())


def grasp_skills(profile: RobotProfile, skills=None) -> list[GraspSkill]:
    """List the registered side or top grasp skills whose postures the robot has."""
    if skills is None:
        from skillgraph.registry import skills
    out = []
    postures = {k for h in profile.hands.values() for k in h.postures}
    for name in skills.names():
        s = skills.get(name)
        approach = getattr(s, "approach", None)
        if approach not in ("side", "top") or (s.posture and s.posture not in postures):
            continue
        pre = s.preshape if s.preshape in postures else "open"
        out.append(GraspSkill(name, approach, pre))
    return out


def table_obstacle(profile: RobotProfile, margin_m: float = 0.15) -> Obstacle:
    """Make a 4 cm slab whose top is the table, reaching ``margin_m`` beyond the workspace."""
    ws = profile.workspace
    x0, x1 = ws.x_m[0] - margin_m, ws.x_m[1] + margin_m
    y0, y1 = ws.y_m[0] - margin_m, ws.y_m[1] + margin_m
    centre = ((x0 + x1) / 2, (y0 + y1) / 2, ws.table_height_m - 0.02)
    return Obstacle.box("table", (x1 - x0, y1 - y0, 0.04), centre)


def grid(profile: RobotProfile, step_m: float) -> tuple[np.ndarray, np.ndarray]:
    """Cell centres over the workspace, ``step_m`` apart, both edges included."""
    if step_m <= 0:
        raise ValueError(f"step_m must be > 0, got {step_m}")
    ws = profile.workspace

    def axis(lo: float, hi: float) -> np.ndarray:
        n = max(1, int(round((hi - lo) / step_m)) + 1)
        return np.linspace(lo, hi, n) if n > 1 else np.array([(lo + hi) / 2])

    return axis(*ws.x_m), axis(*ws.y_m)


def reach_map(
    profile: RobotProfile,
    model: RobotModel | None = None,
    *,
    step_m: float = 0.05,
    restarts: int = 12,
    skills=None,
    progress: Callable[[], None] | None = None,
) -> ReachMap:
    """Compute the map (see the module docstring). ``progress`` is called once per cell solved."""
    model = model or RobotModel(profile)
    xs, ys = grid(profile, step_m)
    z0 = profile.workspace.table_height_m
    table = [table_obstacle(profile)]
    out: dict[str, dict[str, np.ndarray]] = {}
    solvers: dict[tuple[str, str], ArmIK] = {}
    for sk in grasp_skills(profile, skills):
        out[sk.name] = {}
        for arm_name, arm in profile.arms.items():
            g = arm.grasp(sk.name, sk.approach)
            key = (arm_name, g.frame)
            if key not in solvers:
                solvers[key] = ArmIK(
                    model, arm_name, frame=g.frame, restarts=restarts, max_iterations=80
                )
            ik = solvers[key]
            home = model.hand_q(arm.hand, sk.preshape)
            signs = (1.0, -1.0) if g.either_sign else (1.0,)
            cells = np.zeros((len(xs), len(ys)), dtype=bool)
            seed = home
            for i, x in enumerate(xs):
                for j, y in enumerate(ys):
                    pos = (x, y, z0 + g.height_m)
                    # from the last cell's solution (neighbours share an IK branch), else from home
                    starts = (seed,) if seed is home else (seed, home)
                    for sgn, start in ((s, st) for st in starts for s in signs):
                        target = Target.axis_aligned(
                            pos, g.axis_local, sgn * np.array(g.axis_world)
                        )
                        res = check_target(ik, target, start, table)
                        if res.feasibility.ok:
                            cells[i, j] = True
                            seed = res.ik.q
                            break
                    if progress:
                        progress()
            out[sk.name][arm_name] = cells
    return ReachMap(profile.name, xs, ys, z0, out)


def n_cells(profile: RobotProfile, step_m: float, skills=None) -> int:
    """How many (skill, arm, cell) solves :func:`reach_map` makes: for a progress bar."""
    xs, ys = grid(profile, step_m)
    return len(grasp_skills(profile, skills)) * len(profile.arms) * len(xs) * len(ys)


def save_png(m: ReachMap, path: str | Path) -> Path:
    """Draw one panel per skill seen from above (+x up, +y left): who reaches each cell."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import ListedColormap
    from matplotlib.patches import Patch

    path = Path(path)
    skills = list(m.reach)
    arms = sorted({a for per in m.reach.values() for a in per})
    fig, axes = plt.subplots(
        1, max(1, len(skills)), figsize=(3.6 * max(1, len(skills)), 3.6), squeeze=False
    )
    colours = ["#d9d9d9", "#4c72b0", "#dd8452", "#55a868"]  # none, first arm, second arm, both
    cmap = ListedColormap(colours)
    step_x = m.xs[1] - m.xs[0] if len(m.xs) > 1 else 0.05
    step_y = m.ys[1] - m.ys[0] if len(m.ys) > 1 else 0.05
    extent = (
        m.ys[-1] + step_y / 2,
        m.ys[0] - step_y / 2,
        m.xs[0] - step_x / 2,
        m.xs[-1] + step_x / 2,
    )
    for ax, skill in zip(axes[0], skills, strict=False):
        code = np.zeros((len(m.xs), len(m.ys)), dtype=int)
        for k, arm in enumerate(arms[:2]):
            code += (k + 1) * m.reach[skill].get(arm, np.zeros_like(code, dtype=bool))
        if len(arms) == 1:
            code = np.where(code > 0, 3, 0)
        # columns run from +y on the left to -y on the right (seen from behind the robot)
        ax.imshow(
            code[:, ::-1],
            origin="lower",
            cmap=cmap,
            vmin=0,
            vmax=3,
            extent=extent,
            aspect="equal",
            interpolation="nearest",
        )
        ax.set_title(f"{skill}: {m.share(skill):.0%} of cells", fontsize=10)
        ax.set_xlabel("y (m), robot's left <-")
        ax.set_ylabel("x (m), away from the robot")
    for ax in axes[0][len(skills) :]:
        ax.axis("off")
    if len(arms) >= 2:
        labels = ["none", f"{arms[0]} only", f"{arms[1]} only", "both"]
    else:
        labels = ["none", arms[0] if arms else "arm"]
        colours = [colours[0], colours[3]]
    fig.legend(
        handles=[Patch(color=c, label=t) for c, t in zip(colours, labels, strict=False)],
        loc="lower center",
        ncol=len(labels),
        frameon=False,
    )
    fig.suptitle(f"{m.robot}: grasp reachability over the workspace (table at {m.table_z:.2f} m)")
    fig.tight_layout(rect=(0, 0.08, 1, 0.95))
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp.png")
    fig.savefig(tmp, dpi=110)
    plt.close(fig)
    tmp.replace(path)
    return path
