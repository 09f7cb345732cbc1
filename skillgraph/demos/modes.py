"""How multi-modal a side-grasp dataset's key poses are, and how good a checkpoint is on it.

``python -m skillgraph.demos.modes [DATASET] [--checkpoint DIR]`` prints, per episode, the
object's position (rebuilt from the seed's scene), the arm, the grasp the expert chose (its yaw
step ``k`` from the nominal approach, 15 deg each, thumb up or down, height offset) and the key
pose; then the counts of each mode. With ``--checkpoint`` it also prints, on the checkpoint's
validation episodes, the RMSE of the moving arm's joints (rad) against the predict-the-mean
baseline (the training episodes' mean of the same arm's joints), and the hand's position error
(cm, forward kinematics) of both.

The expert (``skillgraph.sim.expert.ExpertPolicy.side_poses``) tries yaws nominal + 15 k deg in
the order k = 0, -1, 1, -2, ..., thumb up then down, and takes the first feasible one; ``k``
here is read back from the key pose's grasp frame.
"""

from __future__ import annotations

import argparse
import math
from collections import Counter
from pathlib import Path

import numpy as np


def episode_modes(root: str | Path) -> list[dict]:
    """Per episode: seed, arm, object xy, yaw step k, thumb, dz (m), q (the moving arm)."""
    from skillgraph.bench import case_world
    from skillgraph.demos.cases import case_for
    from skillgraph.demos.loading import load_demos
    from skillgraph.sim.expert import ExpertPolicy

    return _modes(load_demos(root), case_for, case_world, ExpertPolicy)


def _modes(d, case_for, case_world, expert_cls) -> list[dict]:
    from skillgraph.registry import load_robot
    from skillgraph.sim.expert import side_grasp_height

    profile = load_robot(d.manifest.robot)
    out = []
    for e in d.episodes:
        w = case_world(case_for(e.skill, e.object), profile, e.seed, expert_cls())
        try:
            pos = np.asarray(w.scene.pose(e.object).position)
            top = w.scene.box_corners(e.object)[:, 2]
            q = w.q_full()
            shoulder = w.model.frame_pose(q, profile.arms[e.arm].joints[0])[:3, 3]
            for j, v in e.key_config.items():
                q[w.model.index(j)] = v
            t = w.model.frame_pose(q, profile.arms[e.arm].ee_frame)
        finally:
            w.close()
        sign = 1.0 if e.arm == "right" else -1.0
        nominal = math.atan2(pos[1] - shoulder[1], pos[0] - shoulder[0]) + sign * math.radians(60)
        yaw = math.atan2(t[1, 2], t[0, 2])
        height = side_grasp_height(profile, e.arm, top.min(), top.max())
        out.append({"seed": e.seed, "arm": e.arm, "x": float(pos[0]), "y": float(pos[1]),
                    "k": round(math.remainder(yaw - nominal, 2 * math.pi) / math.radians(15)),
                    "thumb": "up" if t[2, 1] * -sign > 0 else "down",
                    "dz": round(float(t[2, 3] - height), 3), "q": list(e.key_pose.q_rad)})
    return out


def checkpoint_errors(root: str | Path, checkpoint: str | Path) -> dict:
    """Measure validation RMSE (rad) and hand error (cm) of a checkpoint and of the mean."""
    from skillgraph.demos.loading import load_demos
    from skillgraph.demos.mirroring import mirror_demos
    from skillgraph.demos.training import with_regions
    from skillgraph.demos.wrist import canonical_demos
    from skillgraph.kinematics.model import RobotModel
    from skillgraph.policy import load_checkpoint
    from skillgraph.registry import load_robot

    policy = load_checkpoint(checkpoint)
    d = load_demos(root)
    profile = load_robot(d.manifest.robot)
    if policy.needs_target:
        d = with_regions(d, policy.contract.target, policy.contract.grounding)
    if policy.meta.mirrored_arms:
        d, _ = mirror_demos(d, profile, canonical=_canonical(policy, profile))
    d, _ = canonical_demos(d, profile)   # as training saw them
    ids = list(d.dataset.ids)
    val = [ids.index(i) for i in policy.meta.dataset.val_ids]
    train = [i for i in range(len(ids)) if i not in val]
    names = policy.joint_names
    model = RobotModel(profile)
    q0 = model.home_q()

    def arm_cols(e):
        own = list(profile.arms[e.arm].joints)
        if all(j in names for j in own):
            return own, [names.index(j) for j in own]
        return own, list(range(len(names)))      # mirrored: the canonical arm's columns

    def hand(e, values):
        q = q0.copy()
        for j, v in zip(arm_cols(e)[0], values, strict=True):
            q[model.index(j)] = v
        return model.frame_pose(q, profile.arms[e.arm].ee_frame)[:3, 3]

    regions = d.dataset.regions[val] if policy.needs_target else None
    states = d.dataset.states[val] if policy.needs_state else None
    a_in = policy.predict_a_in(d.dataset.frames[val], regions, states)
    err, base, herr, hbase = [], [], [], []
    for n, i in enumerate(val):
        e = d.episodes[i]
        _, cols = arm_cols(e)
        same = [t for t in train if d.episodes[t].arm == e.arm or policy.meta.mirrored_arms]
        mean = d.dataset.targets[same][:, cols].mean(axis=0)
        truth = d.dataset.targets[i, cols]
        pred = a_in[n, cols]
        err.append((pred - truth) ** 2)
        base.append((mean - truth) ** 2)
        h = hand(e, truth)
        herr.append(np.linalg.norm(hand(e, pred) - h) * 100)
        hbase.append(np.linalg.norm(hand(e, mean) - h) * 100)
    return {"val_rmse_rad": float(np.sqrt(np.mean(err))),
            "mean_baseline_rmse_rad": float(np.sqrt(np.mean(base))),
            "hand_error_cm_median": float(np.median(herr)),
            "hand_error_cm_max": float(np.max(herr)),
            "mean_baseline_hand_error_cm_median": float(np.median(hbase)),
            "n_val": len(val)}


def _canonical(policy, profile) -> str:
    return next(a for a, arm in profile.arms.items() if list(arm.joints) == policy.joint_names)


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(prog="python -m skillgraph.demos.modes", description=__doc__)
    ap.add_argument("dataset", nargs="?", default="demos/humanoid/side_grasp")
    ap.add_argument("--checkpoint", default=None)
    args = ap.parse_args(argv)
    from skillgraph.bench import case_world
    from skillgraph.demos.cases import case_for
    from skillgraph.demos.loading import load_demos
    from skillgraph.sim.expert import ExpertPolicy

    rows = _modes(load_demos(args.dataset), case_for, case_world, ExpertPolicy)
    for r in rows:
        print(f"seed {r['seed']:6d} {r['arm']:5s} object ({r['x']:+.3f}, {r['y']:+.3f}) "
              f"k {r['k']:+d} thumb {r['thumb']:4s} dz {r['dz']:+.3f}  q "
              + " ".join(f"{v:+.2f}" for v in r["q"]))
    print("arm:", dict(Counter(r["arm"] for r in rows)))
    print("yaw step k:", dict(sorted(Counter(r["k"] for r in rows).items())))
    print("thumb:", dict(Counter(r["thumb"] for r in rows)))
    print("height offset dz (m):", dict(sorted(Counter(r["dz"] for r in rows).items())))
    if args.checkpoint:
        for k, v in checkpoint_errors(args.dataset, args.checkpoint).items():
            print(f"{k}: {v:.3f}" if isinstance(v, float) else f"{k}: {v}")


if __name__ == "__main__":
    main()
