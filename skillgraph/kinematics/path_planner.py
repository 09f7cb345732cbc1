"""Collision-free joint-space paths: RRT-Connect over one arm's joints, then shortcutting.

Used when the straight joint-space segment between two configurations collides (a hanging arm
swung forward sweeps through the table). Seeded, so the same query gives the same path. Every
edge is checked with :func:`check_path` at the same resolution the executor's checks use.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from skillgraph.kinematics.collision import CollisionChecker
from skillgraph.kinematics.feasibility import check_path
from skillgraph.kinematics.model import RobotModel


class PathResult(NamedTuple):
    waypoints: list[np.ndarray]  # full configurations, start and goal included; empty if none
    iterations: int
    ok: bool


def _free(model, checker, a, b, resolution) -> bool:
    return check_path(model, [a, b], checker=checker, resolution_rad=resolution).ok


def plan_path(model: RobotModel, checker: CollisionChecker, start: np.ndarray, goal: np.ndarray,
              joints: list[str], *, seed: int = 0, max_iterations: int = 1500,
              step_rad: float = 0.25, resolution_rad: float = 0.03) -> PathResult:
    """RRT-Connect from ``start`` to ``goal`` moving only ``joints`` (the rest stay as in start).

    Args:
        step_rad: the largest joint-space step of one extension.
        resolution_rad: collision-check resolution along each edge.
    """
    idx = model.indices(joints)
    lo, hi = model.lower[idx], model.upper[idx]
    rng = np.random.default_rng(seed)
    if _free(model, checker, start, goal, resolution_rad):
        return PathResult([start, goal], 0, True)

    def full(x: np.ndarray) -> np.ndarray:
        q = start.copy()
        q[idx] = x
        return q

    trees = [([start[idx]], [-1]), ([goal[idx]], [-1])]
    start_tree = trees[0]

    def extend(tree, target):
        nodes, parents = tree
        d = np.linalg.norm(np.array(nodes) - target, axis=1)
        i = int(np.argmin(d))
        near = nodes[i]
        step = target - near
        dist = np.linalg.norm(step)
        new = target if dist <= step_rad else near + step * (step_rad / dist)
        if not _free(model, checker, full(near), full(new), resolution_rad):
            return None
        nodes.append(new)
        parents.append(i)
        return len(nodes) - 1

    for it in range(1, max_iterations + 1):
        sample = rng.uniform(lo, hi) if rng.random() > 0.1 else trees[1][0][0]
        a, b = trees[0], trees[1]
        ia = extend(a, sample)
        if ia is not None:
            target = a[0][ia]
            while True:  # connect: greedily extend the other tree toward the new node
                ib = extend(b, target)
                if ib is None:
                    break
                if np.linalg.norm(b[0][ib] - target) < 1e-9:
                    path = _join(a, ia, b, ib)
                    if a is not start_tree:  # grown from the goal: reverse
                        path = path[::-1]
                    path = [full(x) for x in path]
                    return PathResult(_shortcut(model, checker, path, rng, resolution_rad), it, True)
        trees.reverse()
    return PathResult([], max_iterations, False)


def _join(a, ia, b, ib) -> list[np.ndarray]:
    def back(tree, i):
        out = []
        while i != -1:
            out.append(tree[0][i])
            i = tree[1][i]
        return out

    return back(a, ia)[::-1] + back(b, ib)[1:]


def _shortcut(model, checker, path, rng, resolution, rounds: int = 60) -> list[np.ndarray]:
    path = list(path)
    for _ in range(rounds):
        if len(path) <= 2:
            break
        i, j = sorted(rng.choice(len(path), 2, replace=False))
        if j - i < 2:
            continue
        if _free(model, checker, path[i], path[j], resolution):
            path = path[: i + 1] + path[j:]
    return path
