"""A floor for a grounded checkpoint: ridge regression from the target's image centroid alone.

The grounded input gives the network's head the centroid of the skill's object (and its
monomials, ``centroid_degree``) beside what the network reads from the frame. A quadratic ridge
fit from that centroid to the demonstrated joints is what the head could do with that input
alone, so it separates "the labels are not a function of the frame" (the ridge fit misses too)
from "the network does not fit them" (only the network misses). Measured as the distance (cm)
in the table plane between the grasp frame of the predicted joints and the object's true axis:

    python -m skillgraph.demos.centroid_baseline demos/desktop/side_grasp --robot desktop \\
        [--labels nominal] [--checkpoint checkpoints/desktop/side_grasp] [--seeds 20]

prints the leave-one-out miss on the demonstrations (degree 1 and 2, per arm, against the
demonstrated grasp frame) and, on ``--seeds`` unseen evaluation scenes (from 100000, as
``skillgraph eval``), the ridge fit's miss beside the checkpoint's.
"""

from __future__ import annotations

import argparse
import warnings

import numpy as np


def monomials(xy: np.ndarray, degree: int) -> np.ndarray:
    """(N, 2) centroids -> (N, F): 1, x, y and, for degree 2, x^2, y^2, xy."""
    x, y = xy[:, :1], xy[:, 1:2]
    cols = [np.ones_like(x), x, y] + ([x * x, y * y, x * y] if degree >= 2 else [])
    return np.concatenate(cols, axis=1)


def fit_ridge(xy: np.ndarray, targets: np.ndarray, degree: int = 2, lam: float = 1e-4):
    """Weights (F, D) of the ridge fit of ``targets`` (N, D) on the monomials of ``xy``."""
    f = monomials(xy, degree)
    return np.linalg.solve(f.T @ f + lam * np.eye(f.shape[1]), f.T @ targets)


def centroid(region: np.ndarray) -> np.ndarray:
    """The (x, y) centroid of a target region in [0, 1] image coordinates."""
    v, u = np.nonzero(region > 0.5)
    return np.array([u.mean() / region.shape[1], v.mean() / region.shape[0]])


def _grasp_xy(model, profile, arm: str, q_arm, q_full) -> np.ndarray:
    q = q_full.copy()
    for j, v in zip(profile.arms[arm].joints, q_arm, strict=True):
        q[model.index(j)] = v
    return model.frame_pose(q, profile.arms[arm].ee_frame)[:2, 3]


def main(argv: list[str] | None = None) -> None:
    from skillgraph.demos.loading import load_demos
    from skillgraph.demos.training import with_regions
    from skillgraph.demos.wrist import canonical_demos
    from skillgraph.kinematics.model import RobotModel
    from skillgraph.registry import load_robot

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("dataset")
    ap.add_argument("--robot", default="humanoid")
    ap.add_argument("--labels", default="auto")
    ap.add_argument("--demos", type=int, default=40)
    ap.add_argument("--checkpoint", default=None)
    ap.add_argument("--seeds", type=int, default=20)
    ap.add_argument("--object", default="fanta")
    args = ap.parse_args(argv)
    warnings.simplefilter("ignore")
    profile = load_robot(args.robot)
    model = RobotModel(profile)
    d = load_demos(args.dataset, robot=profile.name, labels=args.labels, limit=args.demos)
    d, _ = canonical_demos(with_regions(d, "box"), profile)
    home = model.home_q()
    weights: dict[str, np.ndarray] = {}
    print(f"{d.root}: {len(d.episodes)} episodes, {d.labels} key poses")
    print("| arm | episodes | LOO miss deg 1 (cm, median / max) | deg 2 |")
    print("|---|---|---|---|")
    for arm in profile.arms:
        rows = [i for i, e in enumerate(d.episodes) if e.arm == arm]
        if len(rows) < 8:
            continue
        cols = [d.joint_names.index(j) for j in profile.arms[arm].joints]
        xy = np.array([centroid(d.dataset.regions[i]) for i in rows])
        y = d.dataset.targets[rows][:, cols]
        cells = []
        for degree in (1, 2):
            miss = []
            for k in range(len(rows)):
                keep = [t for t in range(len(rows)) if t != k]
                w = fit_ridge(xy[keep], y[keep], degree)
                p = monomials(xy[k:k + 1], degree) @ w
                miss.append(100 * np.linalg.norm(_grasp_xy(model, profile, arm, p[0], home)
                                                 - _grasp_xy(model, profile, arm, y[k], home)))
            cells.append(f"{np.median(miss):.2f} / {max(miss):.1f}")
        weights[arm] = fit_ridge(xy, y, 2)
        print(f"| {arm} | {len(rows)} | {cells[0]} | {cells[1]} |")
    if args.checkpoint and args.seeds:
        _unseen(args, profile, model, weights, d.dataset.regions[0].shape)


def _unseen(args, profile, model, weights, shape) -> None:
    import cv2

    from skillgraph.bench import case_world
    from skillgraph.demos.cases import case_for
    from skillgraph.planning import PlanningContext
    from skillgraph.policy import load_checkpoint
    from skillgraph.policy.grounding import target_region
    from skillgraph.sim.expert import ExpertPolicy

    policy = load_checkpoint(args.checkpoint)
    c = policy.contract
    ridge, net = [], []
    for seed in range(100_000, 100_000 + args.seeds):
        w = case_world(case_for("side_grasp", args.object), profile, seed, ExpertPolicy())
        try:
            obs = w.observe()
            true = np.array(w.scene.pose(args.object).position[:2])
            arm = "right" if true[1] <= 0 else "left"  # as the bench's cases choose
            if arm not in weights:
                continue
            region = target_region(obs.rgb, args.object, c.target, c.grounding, observation=obs,
                                   context=PlanningContext(robot=profile))
            r = region if region.shape == shape else cv2.resize(
                region.astype(np.float32), shape[::-1])
            q = w.q_full()
            p = monomials(centroid(r)[None], 2) @ weights[arm]
            ridge.append(100 * np.linalg.norm(_grasp_xy(model, profile, arm, p[0], q) - true))
            joints = list(profile.arms[arm].joints)
            names, mirror = policy.joints_for(joints)
            known = {n: float(q[model.index(j)]) for n, j in zip(policy.joint_names, names,
                                                                  strict=True) if j not in joints}
            out = policy.predict(obs.rgb, known=known, mirror=mirror, target=region).a_star
            pred = dict(zip(names, out, strict=True))
            a = [pred[j] for j in joints]
            net.append(100 * np.linalg.norm(_grasp_xy(model, profile, arm, a, q) - true))
        finally:
            w.close()
    print(f"\n{len(net)} unseen {args.object} scenes (seeds from 100000): grasp frame to the "
          "object's axis, cm")
    print("| proposal | median | max |\n|---|---|---|")
    print(f"| ridge on the centroid | {np.median(ridge):.2f} | {max(ridge):.1f} |")
    print(f"| {args.checkpoint} | {np.median(net):.2f} | {max(net):.1f} |")


if __name__ == "__main__":
    main()
