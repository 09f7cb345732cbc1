"""Train a skill's RASNet-GMM checkpoint on a collected dataset.

``train_skill("side_grasp")`` loads ``demos/<robot>/<skill>`` (or ``data_dir``), keeps the first
``demos`` episodes by seed, and runs :func:`skillgraph.policy.train` (validation split, early
stopping, loss curve, resumable state) into ``checkpoints/<robot>/<checkpoint name>`` (or
``out_dir``), where the ``rasnet`` policy finds it. The checkpoint records the dataset's hash,
the demonstration count, the dataset folder and the seeds trained on.
"""

from __future__ import annotations

from pathlib import Path

from skillgraph.demos.loading import Demos, load_demos
from skillgraph.errors import CheckpointError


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


def train_skill(skill: str, robot: str = "humanoid", data_dir: str | Path | None = None,
                out_dir: str | Path | None = None, demos: int | None = None,
                epochs: int = 300, resume: bool = False, overwrite: bool = False,
                config=None, train_config=None, progress: bool = True):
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
        config: a :class:`~skillgraph.policy.RASNetConfig` (its ``output_dim`` is set here).
        train_config: a :class:`~skillgraph.policy.TrainConfig` (its ``epochs`` is set here).
        progress: show rich progress bars.

    Returns:
        ``(TrainResult, Demos)``.

    Raises:
        UnknownNameError: unknown skill or robot.
        DatasetError: no dataset, one of another skill or robot, or too few episodes.
        CheckpointError: ``out_dir`` holds something that must not be replaced.

    """
    from skillgraph.demos.collecting import default_dir
    from skillgraph.policy import RASNetConfig, TrainConfig, train
    from skillgraph.registry import load_robot, skills

    sk = skills.get(skill)
    profile = load_robot(robot)
    data = Path(data_dir) if data_dir is not None else default_dir(skill, profile.name)
    out = Path(out_dir) if out_dir is not None else default_out(sk, profile.name)
    _check_out(out, overwrite)
    d: Demos = load_demos(data, skill=skill, robot=profile.name, limit=demos)
    cfg = (config or RASNetConfig()).model_copy(update={"output_dim": len(d.joint_names)})
    cfg = RASNetConfig.model_validate(cfg.model_dump())
    tcfg = (train_config or TrainConfig()).model_copy(update={"epochs": epochs})
    tcfg = TrainConfig.model_validate(tcfg.model_dump())
    result = train(d.dataset, cfg, out, robot=profile.name, skill=skill,
                   joint_names=d.joint_names, train_config=tcfg, resume=resume,
                   progress=progress,
                   provenance={"source": str(data.resolve()), "seeds": d.seeds})
    return result, d
