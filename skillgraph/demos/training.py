"""Train a skill's RASNet-GMM checkpoint on a collected dataset.

``train_skill("side_grasp")`` loads ``demos/<robot>/<skill>`` (or ``data_dir``), keeps the first
``demos`` episodes by seed, and runs :func:`skillgraph.policy.train` (validation split, early
stopping, loss curve, resumable state) into ``checkpoints/<robot>/<checkpoint name>`` (or
``out_dir``), where the ``rasnet`` policy finds it. The checkpoint records the dataset's hash,
the demonstration count, the dataset folder (relative to the working directory when under it,
:func:`dataset_source`) and the seeds trained on.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from skillgraph.demos.loading import Demos, load_demos
from skillgraph.errors import CheckpointError, UnknownNameError

#: ``skillgraph train``'s model and training settings when none are given, by ``input``:
#:
#: * ``grounded`` (the default): the input has a target channel, the box of the skill's object as
#:   the rule-based planner grounds it; the head reads softargmax keypoints, the target's centroid
#:   and spread (``head_target="centroid"``), standardised (``head_norm``), with dropout 0.7 on the
#:   keypoints only, and learns at 10x the body's lr; the linear layer also gets the centroid's
#:   quadratic monomials (``centroid_degree=2``: the joints are a smooth, not a linear, function of
#:   where the object is; ridge regression from the centroid onto the grippers' nominal side grasps
#:   misses the grasp frame by 1.2-2.1 cm with degree 1 and by 0.4-0.9 cm with degree 2,
#:   leave-one-out; the humanoid's shipped checkpoints predate this and were trained with degree 1,
#:   ``skillgraph train --centroid-degree 1``). The head starts from a frozen ridge fit on those
#:   centroid features (``centroid_prior``; the network learns the residual): side_grasp Acc_t on 90
#:   scored unseen Fanta scenes went from 0.78 to 0.96 (desktop) and 0.73 to 0.98 (ALOHA); the
#:   humanoid's shipped checkpoints predate it. On the humanoid's side_grasp demos (40 episodes, 32
#:   for training) its validation RMSE on the moving arm is 0.142 / 0.095 / 0.085 rad on three
#:   seeded splits, where the paper's RGB-only model gives 0.55 / 0.45 / 0.45 (0.24 / 0.20 / 0.18
#:   with the masked loss) and ridge regression on the target's centroid 0.136 / 0.094 / 0.067 (all
#:   with ``--targets arms``; the default mirrored targets: 0.127 on the first split). Its
#:   checkpoint refines with ``gmm.mode`` ``none``: the paper's ``snap`` grasped 3 of 16 held-out
#:   Fanta scenes where a_in grasped 13; see ``skillgraph/policy/README.md``.
#: * ``rgb``: the paper's RGB-only RASNet (``RASNetConfig()`` defaults).
INPUT_PRESETS: dict[str, tuple[dict, dict]] = {
    "grounded": ({"target_channel": "box", "head_pool": "softargmax", "head_target": "centroid",
                  "head_norm": True, "head_dropout": 0.7, "centroid_degree": 2,
                  "centroid_prior": True, "gmm": {"mode": "none"}},
                 {"head_lr_scale": 10.0}),
    "rgb": ({}, {}),
}


#: ``skillgraph train --targets``: see :func:`train_skill`.
TARGET_FORMS = ("auto", "mirrored", "arms")


def preset(input: str = "grounded", **model_changes):
    """``(RASNetConfig, TrainConfig)`` of the ``input`` preset (see :data:`INPUT_PRESETS`).

    ``model_changes`` replace model fields and are validated with the rest (a pydantic
    ``ValidationError`` for a combination the model refuses).
    """
    from skillgraph.policy import RASNetConfig, TrainConfig

    if input not in INPUT_PRESETS:
        raise UnknownNameError("input preset", input, tuple(INPUT_PRESETS))
    model, training = INPUT_PRESETS[input]
    return RASNetConfig(**{**model, **model_changes}), TrainConfig(**training)


def default_out(skill, robot: str) -> Path:
    """``checkpoints/<robot>/<checkpoint name>``: the first place the rasnet policy looks."""
    from skillgraph.policy.sim_policy import checkpoint_name

    return Path("checkpoints") / robot / checkpoint_name(skill)


def _check_out(out: Path, overwrite: bool) -> None:
    """Refuse to replace anything but a checkpoint, and a checkpoint unless ``overwrite``."""
    if not out.exists():
        return
    if not out.is_dir():
        raise CheckpointError(f"{out} exists and is not a folder; not overwriting it")
    if not any(out.iterdir()):
        return
    if not (out / "config.json").is_file():
        raise CheckpointError(f"{out} holds files but no checkpoint; name another --out folder")
    if not overwrite:
        raise CheckpointError(f"a checkpoint exists at {out}; pass --overwrite to replace it")


def dataset_source(data: str | Path) -> str:
    """Return the dataset folder as a checkpoint records it: relative to the working directory.

    ``demos/humanoid/side_grasp`` for a dataset under the working directory (where ``skillgraph
    collect`` writes), so a shipped checkpoint does not embed the path of the machine it was
    trained on; the absolute path, POSIX style, for a dataset elsewhere.
    """
    path = Path(data).resolve()
    try:
        return path.relative_to(Path.cwd().resolve()).as_posix() or "."
    except ValueError:
        return path.as_posix()


#: the most episodes (share) whose object the grounding may miss before training is refused
MAX_UNGROUNDED_SHARE = 0.25


def with_regions(d: Demos, kind: str, grounding=None) -> Demos:
    """``d`` with the target channel's regions: each episode's object grounded in its frame.

    An episode whose object the planner does not find in its frame is left out, with a warning:
    a grounded policy cannot be told what to act on there (on the desktop's overhead camera, a
    can right under the lens shows only its silver lid). Up to :data:`MAX_UNGROUNDED_SHARE`.

    Raises:
        DatasetError: the grounding missed the object in more frames than that.

    """
    import dataclasses
    import warnings

    from skillgraph.policy.errors import DatasetError
    from skillgraph.policy.grounding import dataset_regions
    from skillgraph.policy.metadata import GroundingConfig

    targets = [e.target or e.object for e in d.episodes]
    regions, missing = dataset_regions(d.dataset.frames, targets, kind, grounding)
    planner = (grounding or GroundingConfig()).planner
    if len(missing) > MAX_UNGROUNDED_SHARE * len(d.episodes):
        i, why = next(iter(missing.items()))
        raise DatasetError(
            f"{d.root}: the {planner} planner found the skill's object in only "
            f"{len(d.episodes) - len(missing)} of {len(d.episodes)} frames (e.g. seed "
            f"{d.seeds[i]}: {why})")
    for i, why in missing.items():
        warnings.warn(f"seed {d.seeds[i]} left out: the {planner} planner does not find the "
                      f"{targets[i]} in its frame ({why})", stacklevel=2)
    d = d._replace(dataset=dataclasses.replace(d.dataset, regions=regions))
    return subset(d, [i for i in range(len(d.episodes)) if i not in missing])


def subset(d: Demos, keep: list[int]) -> Demos:
    """``d`` reduced to the samples at ``keep`` (in order)."""
    import dataclasses

    if len(keep) == len(d.episodes):
        return d
    ds = d.dataset
    take = np.asarray(keep, dtype=int)
    fields = {f: (None if getattr(ds, f) is None else getattr(ds, f)[take])
              for f in ("frames", "targets", "mask", "regions", "states")}
    ids = None if ds.ids is None else tuple(ds.ids[i] for i in keep)
    return d._replace(dataset=dataclasses.replace(ds, ids=ids, **fields),
                      seeds=[d.seeds[i] for i in keep], episodes=[d.episodes[i] for i in keep])


def train_skill(skill: str, robot: str = "humanoid", data_dir: str | Path | None = None,
                out_dir: str | Path | None = None, demos: int | None = None,
                epochs: int = 300, resume: bool = False, overwrite: bool = False,
                config=None, train_config=None, progress: bool = True,
                input: str = "grounded", targets: str = "auto", labels: str = "auto",
                state: bool | None = None):
    """Train ``skill``'s checkpoint for ``robot`` on collected demonstrations.

    Args:
        skill: a registered skill.
        robot: a registered robot or a path to a profile.
        data_dir: the dataset (default ``demos/<robot>/<skill>``).
        out_dir: the checkpoint folder (default :func:`default_out`).
        demos: use the first ``demos`` episodes by seed (default: all).
        epochs: the schedule's length (early stopping may end sooner).
        resume: continue an interrupted run from ``<out_dir>.state``; otherwise start over.
        overwrite: replace an existing checkpoint at ``out_dir``.
        config: a :class:`~skillgraph.policy.RASNetConfig` (its ``output_dim`` is set here);
            default: the ``input`` preset's.
        train_config: a :class:`~skillgraph.policy.TrainConfig` (its ``epochs`` is set here);
            default: the ``input`` preset's.
        progress: show rich progress bars.
        input: the preset (:data:`INPUT_PRESETS`) used where ``config`` or ``train_config``
            is not given: ``grounded`` or ``rgb``.
        targets: ``mirrored``: the moving arm's joints only, the other arm's episodes
            mirrored into the canonical arm (``skillgraph.demos.mirroring``; refused on a robot
            that is not mirror symmetric); ``arms``: every arm's joints, the moving arm's
            masked in (``load_demos``); ``auto`` (default): ``mirrored`` where the robot is
            mirror symmetric, else ``arms``.
        labels: the moving arm's targets (``skillgraph.demos.loading``): ``nominal``, the
            demonstrator's clutter-free key pose; ``executed``, the one it took; ``auto``
            (default): ``nominal`` where every episode records it.
        state: give the network the arm's joints as they were when the skill started
            (``RASNetConfig.state_input``); default: the skill's ``Skill.state_input``
            (deliver and pour). It replaces ``config.state_input``.

    Returns:
        ``(TrainResult, Demos)``.

    Raises:
        UnknownNameError: unknown skill, robot or preset.
        DatasetError: no dataset, one of another skill or robot, too few episodes, or (with
            a target channel) a frame in which the grounding does not find the object.
        CheckpointError: ``out_dir`` holds something that must not be replaced.

    """
    from skillgraph.demos.collecting import default_dir
    from skillgraph.demos.mirroring import check_mirror_symmetry, mirror_demos
    from skillgraph.demos.wrist import canonical_demos
    from skillgraph.policy import RASNetConfig, TrainConfig, train
    from skillgraph.registry import load_robot, skills

    model_preset, train_preset = preset(input)
    sk = skills.get(skill)
    profile = load_robot(robot)
    data = Path(data_dir) if data_dir is not None else default_dir(skill, profile.name)
    out = Path(out_dir) if out_dir is not None else default_out(sk, profile.name)
    _check_out(out, overwrite)
    d: Demos = load_demos(data, skill=skill, robot=profile.name, limit=demos, labels=labels)
    state = getattr(sk, "state_input", False) if state is None else state
    cfg = (config or model_preset).model_copy(update={"output_dim": len(d.joint_names),
                                                      "state_input": bool(state)})
    cfg = RASNetConfig.model_validate(cfg.model_dump())
    tcfg = (train_config or train_preset).model_copy(update={"epochs": epochs})
    tcfg = TrainConfig.model_validate(tcfg.model_dump())
    if targets not in TARGET_FORMS:
        raise UnknownNameError("target form", targets, TARGET_FORMS)
    if cfg.target_channel != "none":
        d = with_regions(d, cfg.target_channel, tcfg.grounding)
    mirrored: dict = {}
    if targets == "mirrored" or (targets == "auto" and check_mirror_symmetry(profile) is None):
        d, mirrored = mirror_demos(d, profile)
        cfg = RASNetConfig.model_validate({**cfg.model_dump(), "output_dim": len(d.joint_names)})
    d, _ = canonical_demos(d, profile)   # one wrist solution per grasp (skillgraph.demos.wrist)
    result = train(d.dataset, cfg, out, robot=profile.name, skill=skill,
                   joint_names=d.joint_names, train_config=tcfg, resume=resume,
                   progress=progress,
                   provenance={"source": dataset_source(data), "seeds": d.seeds,
                               "labels": d.labels},
                   mirrored_arms=mirrored)
    return result, d
