"""Train a RASNet policy on demonstrations and write its checkpoint.

``train`` resizes the frames to the input contract, splits off a seeded validation set,
normalises the joint targets (mean/std of the training split's demonstrated values, stored in
the checkpoint; a joint that (nearly) never changes is only centred, see ``min_target_std``), and
optimises eq:loss with AdamW under a warmup + cosine schedule, with photometric augmentation
only (see ``augment``) and early stopping on the validation loss. The best epoch's weights and a
GMM fitted on all demonstrated targets become the checkpoint. After every epoch the full state
goes to a state folder (``<out_dir>.state`` by default), so an interrupted run resumes where it
stopped and ends with the same weights as an uninterrupted one.
"""

from __future__ import annotations

import hashlib
import io
import math
import shutil
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import NamedTuple

import numpy as np
import torch
from pydantic import BaseModel, ConfigDict, Field

from skillgraph.errors import CheckpointError
from skillgraph.policy.augment import AugmentConfig, photometric_augment
from skillgraph.policy.configuration_rasnet import RASNetConfig
from skillgraph.policy.data import (
    DemoDataset,
    dataset_hash,
    frames_to_tensor,
    normalise,
    resize_frames,
    resize_regions,
)
from skillgraph.policy.errors import OutOfDistributionError, PolicyInputError
from skillgraph.policy.gmm import ActionGMM
from skillgraph.policy.metadata import (
    IMAGENET_MEAN,
    IMAGENET_STD,
    CheckpointMeta,
    DatasetInfo,
    GroundingConfig,
    InputContract,
    TargetNormalisation,
)
from skillgraph.policy.modeling_rasnet import RASNet, count_parameters, rasnet_loss
from skillgraph.policy.policy import RASNetPolicy
from skillgraph.policy.training_state import TrainingState, has_state, load_state, save_state


class TrainConfig(BaseModel):
    """Optimisation settings; stored in the checkpoint's ``training`` field."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    # --- schedule
    epochs: int = Field(300, ge=1)
    batch_size: int = Field(8, ge=1)
    lr: float = Field(1e-3, gt=0)
    min_lr_ratio: float = Field(0.05, ge=0, le=1, description="final lr / lr (cosine)")
    warmup_epochs: int = Field(5, ge=0)
    weight_decay: float = Field(0.05, ge=0)
    head_lr_scale: float = Field(
        1.0, gt=0, description="lr multiplier of the action head (the conv, pooling and "
        "linear layer of eq:ain). A low-dimensional readout (softargmax keypoints, target "
        "centroid) needs weights of order 1 on a few inputs; at lr 1e-3 Adam moves each by "
        "about 1e-3 a step, and with 4 steps an epoch the 1M-parameter body memorises the "
        "training frames long before the readout has grown")
    prior_ridge: float = Field(1e-2, ge=0, description="ridge penalty of the centroid prior's "
                               "closed-form fit (RASNetConfig.centroid_prior), on standardised "
                               "features; the intercept is not penalised")
    grad_clip: float = Field(1.0, ge=0, description="max gradient norm; 0 turns it off")
    # --- validation and early stopping
    val_fraction: float = Field(0.2, ge=0, lt=1, description="held out for validation; with "
                                "0 (or N < 2) validation runs on the training split")
    patience: int = Field(50, ge=0, description="epochs without improvement; 0: never stop")
    min_delta: float = Field(0.0, ge=0)
    # --- targets
    masked_loss: bool = Field(True, description="fit only the target values the dataset's mask "
                              "marks as demonstrated (a two-arm target's moving arm); the other "
                              "arm's joints are known at inference, not predicted. False: every "
                              "value, as in the paper (without a mask the two are the same)")
    min_target_std: float = Field(1e-3, gt=0, description="rad; a joint whose demonstrated "
                                  "values vary less than this is centred but not scaled, so "
                                  "IK noise on a joint that never moves is not blown up to "
                                  "unit variance")
    # --- data
    augment: AugmentConfig = AugmentConfig()
    grounding: GroundingConfig = Field(
        GroundingConfig(), description="how the target channel's regions were found (stored "
        "in the input contract; used only when the model has a target channel)")
    image_mean: tuple[float, float, float] = IMAGENET_MEAN
    image_std: tuple[float, float, float] = IMAGENET_STD
    seed: int = 0


class EpochRecord(NamedTuple):
    """One epoch: losses are MSE of normalised targets (1.0 = predicting the mean)."""

    epoch: int
    train_loss: float
    val_loss: float
    lr: float
    seconds: float


class TrainResult(NamedTuple):
    """What ``train`` returns.

    Attributes:
        checkpoint: The checkpoint folder written.
        policy: The trained policy (best epoch's weights + GMM).
        best_val_loss: Its validation loss (normalised MSE).
        best_epoch: The epoch (1-based) it came from.
        epochs_run: Epochs completed, including those before a resume.
        stopped_early: Whether early stopping ended the run.
        seconds: Wall time of this call.
        history: Every epoch's record.

    """

    checkpoint: Path
    policy: RASNetPolicy
    best_val_loss: float
    best_epoch: int
    epochs_run: int
    stopped_early: bool
    seconds: float
    history: list[EpochRecord]


def split_indices(n: int, val_fraction: float, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Seeded (train, val) index split; val is empty when n < 2 or val_fraction is 0."""
    perm = np.random.default_rng(seed).permutation(n)
    n_val = 0 if n < 2 or val_fraction == 0 else min(n - 1, max(1, round(n * val_fraction)))
    return np.sort(perm[n_val:]), np.sort(perm[:n_val])


def lr_at(epoch: int, cfg: TrainConfig) -> float:
    """Linear warmup for ``warmup_epochs``, then cosine from lr to lr * min_lr_ratio."""
    if epoch < cfg.warmup_epochs:
        return cfg.lr * (epoch + 1) / (cfg.warmup_epochs + 1)
    span = max(1, cfg.epochs - cfg.warmup_epochs - 1)
    t = min(1.0, (epoch - cfg.warmup_epochs) / span)
    return cfg.lr * (cfg.min_lr_ratio + (1 - cfg.min_lr_ratio) * 0.5 * (1 + math.cos(math.pi * t)))


def _param_groups(model: RASNet, tcfg: TrainConfig) -> list[dict]:
    """Split the parameters: the body at lr, the action head at lr * head_lr_scale."""
    params = [(n, p) for n, p in model.named_parameters() if p.requires_grad]
    head = [p for n, p in params if n.startswith("head.")]
    body = [p for n, p in params if not n.startswith("head.")]
    return [{"params": body, "lr_scale": 1.0},
            {"params": head, "lr_scale": tcfg.head_lr_scale}]


def fit_centroid_prior(model: RASNet, regions: torch.Tensor, targets: torch.Tensor,
                       mask: torch.Tensor | None = None, ridge: float = 1e-2,
                       states: torch.Tensor | None = None) -> None:
    """Set ``model.prior`` to the ridge fit of ``targets`` on the centroid features.

    ``regions`` (N, 1, H, W) are the target channel at the network's input size, ``targets``
    (N, D) the normalised joint targets, ``mask`` (N, D) which of them are demonstrated (a
    two-arm dataset fits each arm's joints on that arm's samples), ``states`` (N, D) the joints
    at the start, for a ``state_input`` model (the prior reads them after the centroid
    features). Features are standardised for the solve and the weights mapped back, so the
    prior reads the raw features.
    """
    if model.prior is None:
        raise ValueError("fit_centroid_prior: the model has no centroid prior "
                         "(RASNetConfig.centroid_prior)")
    with torch.no_grad():
        f = torch.cat([model.centroid_features(regions[i:i + 64])
                       for i in range(0, len(regions), 64)]).double().numpy()
    if model.config.state_input:
        model.check_state(states, len(f))
        f = np.hstack([f, states.double().numpy()])
    y = targets.double().numpy()
    m = np.ones(y.shape, bool) if mask is None else mask.numpy().astype(bool)
    mu, sd = f.mean(axis=0), f.std(axis=0)
    sd = np.where(sd > 1e-9, sd, 1.0)
    z = np.hstack([np.ones((len(f), 1)), (f - mu) / sd])
    penalty = ridge * np.diag([0.0] + [1.0] * f.shape[1])
    w = np.zeros((z.shape[1], y.shape[1]))
    for j in range(y.shape[1]):
        rows = m[:, j]
        if rows.any():
            a = z[rows]
            w[:, j] = np.linalg.lstsq(a.T @ a + penalty, a.T @ y[rows, j], rcond=None)[0]
    weight = (w[1:] / sd[:, None]).T                               # (D, E) on raw features
    bias = w[0] - (mu / sd) @ w[1:]
    with torch.no_grad():
        model.prior.weight.copy_(torch.from_numpy(weight))
        model.prior.bias.copy_(torch.from_numpy(bias))


def _train_epoch(model: RASNet, opt: torch.optim.Optimizer, data: _Data, lr: float,
                 tcfg: TrainConfig, gen: torch.Generator) -> float:
    """One pass over the training split in a seeded order; returns the mean training loss."""
    for g in opt.param_groups:
        g["lr"] = lr * g.get("lr_scale", 1.0)
    model.train()
    x_tr, y_tr, m_tr, r_tr, s_tr = (data.x_train, data.y_train, data.m_train, data.r_train,
                                    data.s_train)
    perm = torch.randperm(len(x_tr), generator=gen)
    if len(perm) % tcfg.batch_size == 1 and len(perm) > 1:
        perm = perm[:-1]   # BatchNorm cannot train on a batch of one; reshuffled next epoch
    total = 0.0
    for i in range(0, len(perm), tcfg.batch_size):
        idx = perm[i:i + tcfg.batch_size]
        x = normalise(photometric_augment(x_tr[idx], tcfg.augment, gen), tcfg.image_mean,
                      tcfg.image_std)
        if r_tr is not None:           # the target channel is geometry: never jittered
            x = torch.cat([x, r_tr[idx]], dim=1)
        out = model(x, None if s_tr is None else s_tr[idx])
        loss = rasnet_loss(out, y_tr[idx], None if m_tr is None else m_tr[idx])
        opt.zero_grad(set_to_none=True)
        loss.backward()
        if tcfg.grad_clip:
            torch.nn.utils.clip_grad_norm_(model.parameters(), tcfg.grad_clip)
        opt.step()
        total += loss.item() * len(idx)
    return total / len(perm)


def _evaluate(model: RASNet, x: torch.Tensor, y: torch.Tensor, m: torch.Tensor | None,
              batch: int, s: torch.Tensor | None = None) -> float:
    """Mean squared error over the (demonstrated) values of the evaluation split."""
    model.eval()
    err = cnt = 0.0
    with torch.inference_mode():
        for i in range(0, len(x), batch):
            out = model(x[i:i + batch], None if s is None else s[i:i + batch])
            sq = (out - y[i:i + batch]).square()
            w = torch.ones_like(sq) if m is None else m[i:i + batch].to(sq.dtype)
            err, cnt = err + float((sq * w).sum()), cnt + float(w.sum())
    return err / max(1.0, cnt)


def _loss_curve_png(history: list[EpochRecord], best_epoch: int) -> bytes:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(6, 3.5), dpi=100)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    ep = [r.epoch for r in history]
    ax.semilogy(ep, [r.train_loss for r in history], label="train")
    ax.semilogy(ep, [r.val_loss for r in history], label="validation")
    ax.axvline(best_epoch, color="grey", linestyle=":", label=f"best (epoch {best_epoch})")
    ax.set_xlabel("epoch")
    ax.set_ylabel("MSE (normalised targets)")
    ax.legend()
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    return buf.getvalue()


def _fingerprint(data_hash: str, config: RASNetConfig, tcfg: TrainConfig) -> str:
    settings = tcfg.model_dump(exclude={"epochs", "patience"})
    blob = f"{data_hash}|{config.model_dump_json()}|{settings}"
    return hashlib.sha256(blob.encode()).hexdigest()


def _progress(enabled: bool):
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        TextColumn,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )

    return Progress(TextColumn("[bold]train[/] {task.description}"), BarColumn(),
                    MofNCompleteColumn(), TimeElapsedColumn(), TimeRemainingColumn(),
                    disable=not enabled, transient=False)


def train(dataset: DemoDataset, config: RASNetConfig, out_dir: str | Path, *, robot: str,
          skill: str, joint_names: Sequence[str] | None = None,
          train_config: TrainConfig | None = None, resume: bool = True, progress: bool = True,
          state_dir: str | Path | None = None, keep_state: bool = False,
          on_epoch_end: Callable[[EpochRecord], None] | None = None,
          provenance: dict | None = None,
          mirrored_arms: dict[str, list[str]] | None = None) -> TrainResult:
    """Train RASNet + GMM on ``dataset`` and write the checkpoint folder ``out_dir``.

    Args:
        dataset: Frames (N, H, W, 3) uint8 and targets (N, D) radians.
        config: Architecture; ``output_dim`` must equal D.
        out_dir: Checkpoint folder (written atomically at the end).
        robot: The robot the checkpoint is for (checked again on load).
        skill: The skill the checkpoint is for (checked again on load).
        joint_names: D names (default ``joint_0``...).
        train_config: Optimisation settings (defaults: :class:`TrainConfig`).
        resume: Continue from the state folder if one exists; False discards it.
        progress: Show a rich progress bar.
        state_dir: Where the per-epoch state goes (default ``<out_dir>.state``).
        keep_state: Keep the state folder after success (to continue training later).
        on_epoch_end: Called after each epoch's state is saved; an exception it raises stops
            the run there (resumable).
        provenance: Further :class:`DatasetInfo` fields for the checkpoint (``source``,
            ``seeds``).
        mirrored_arms: For ``CheckpointMeta.mirrored_arms``: arms whose samples in
            ``dataset`` are already mirrored (frame flipped, targets that arm's joints in the
            order of its list), which the checkpoint then also serves.

    Returns:
        A :class:`TrainResult`.

    """
    t0 = time.perf_counter()
    tcfg = train_config or TrainConfig()
    out_dir = Path(out_dir)
    state_dir = Path(state_dir) if state_dir is not None else out_dir.with_name(
        out_dir.name + ".state")
    if dataset.dim != config.output_dim:
        raise PolicyInputError("dataset targets", f"{config.output_dim} joints (config."
                               "output_dim)", f"{dataset.dim}")
    names = list(joint_names) if joint_names is not None else [
        f"joint_{i}" for i in range(dataset.dim)]
    if len(names) != dataset.dim:
        raise PolicyInputError("joint_names", f"{dataset.dim} names", f"{len(names)}")
    data_hash = dataset_hash(dataset)

    data = _prepare_data(dataset, config, tcfg)
    if len(data.train_idx) < 2 and (config.head_norm or config.norm == "batch"):
        raise PolicyInputError("training split", "at least 2 samples (BatchNorm trains on batch "
                               "statistics)", f"{len(data.train_idx)} of {len(dataset)}")

    # --- model, optimiser, RNGs
    torch.manual_seed(tcfg.seed)
    model = RASNet(config)
    if config.centroid_prior:
        fit_centroid_prior(model, data.r_train, data.y_train, data.m_train, tcfg.prior_ridge,
                           data.s_train)
    opt = torch.optim.AdamW(_param_groups(model, tcfg), lr=tcfg.lr,
                            weight_decay=tcfg.weight_decay)
    gen = torch.Generator().manual_seed(tcfg.seed)
    fingerprint = _fingerprint(data_hash, config, tcfg)
    state = TrainingState(fingerprint=fingerprint)
    best = {k: v.detach().clone() for k, v in model.state_dict().items()}
    if resume and has_state(state_dir):
        state, best = load_state(state_dir, model, opt, gen)
        if state.fingerprint != fingerprint:
            raise CheckpointError(f"{state_dir}: this training state is from another dataset or "
                                  "other settings; delete it or train with resume=False")
    elif state_dir.exists() and not resume:
        shutil.rmtree(state_dir)

    history = [EpochRecord(**h) for h in state.history]
    stopped = bool(tcfg.patience and state.bad_epochs >= tcfg.patience)
    with _progress(progress) as bar:
        task = bar.add_task(skill, total=tcfg.epochs, completed=state.epoch)
        for epoch in range(state.epoch, 0 if stopped else tcfg.epochs):
            te = time.perf_counter()
            lr = lr_at(epoch, tcfg)
            loss = _train_epoch(model, opt, data, lr, tcfg, gen)
            val = _evaluate(model, data.x_val, data.y_val, data.m_val, max(tcfg.batch_size, 16),
                            data.s_val)
            rec = EpochRecord(epoch + 1, loss, val, lr, time.perf_counter() - te)
            history.append(rec)
            if val < state.best_val_loss - tcfg.min_delta:
                state.best_val_loss, state.best_epoch, state.bad_epochs = val, epoch + 1, 0
                best = {k: v.detach().clone() for k, v in model.state_dict().items()}
            else:
                state.bad_epochs += 1
            state.epoch = epoch + 1
            state.history = [r._asdict() for r in history]
            save_state(state_dir, state, model, best, opt, gen)
            bar.update(task, completed=epoch + 1, description=(
                f"{skill}  loss {rec.train_loss:.4f}  val {val:.4f}  best {state.best_val_loss:.4f}"
                f" @{state.best_epoch}"))
            if on_epoch_end is not None:
                on_epoch_end(rec)
            if tcfg.patience and state.bad_epochs >= tcfg.patience:
                stopped = True
                break

    # --- the checkpoint: best weights + a GMM on every demonstrated target
    model.load_state_dict(best)
    policy = _make_policy(model, dataset, data, config, tcfg, state, stopped,
                          dict(robot=robot, skill=skill, joint_names=names, data_hash=data_hash,
                               provenance=dict(provenance or {}),
                               mirrored_arms=dict(mirrored_arms or {})))
    policy.save(out_dir, extra_files={"loss_curve.png": _loss_curve_png(history,
                                                                        state.best_epoch)})
    if not keep_state and state_dir.exists():
        shutil.rmtree(state_dir)
    return TrainResult(out_dir, policy, state.best_val_loss, state.best_epoch, state.epoch,
                       stopped, time.perf_counter() - t0, history)


class _Data(NamedTuple):
    """The dataset as tensors: resized, split, targets normalised on the training split."""

    x_train: torch.Tensor      # (N_train, 3, H, W) in [0, 1], augmented per batch
    y_train: torch.Tensor      # (N_train, D) normalised
    x_val: torch.Tensor        # (N_val, C, H, W) network input (normalised, + target channel)
    y_val: torch.Tensor
    train_idx: np.ndarray
    val_idx: np.ndarray        # held out (empty when there is too little data)
    eval_idx: np.ndarray       # what validation runs on: val_idx, or train_idx if that is empty
    target_mean: np.ndarray    # (D,) radians
    target_std: np.ndarray     # (D,) radians
    m_train: torch.Tensor | None = None   # (N_train, D) bool: values the loss counts
    m_val: torch.Tensor | None = None
    r_train: torch.Tensor | None = None   # (N_train, 1, H, W) target channel, or None
    s_train: torch.Tensor | None = None   # (N_train, D) joints at the start (state_input), rad
    s_val: torch.Tensor | None = None


def target_statistics(targets: np.ndarray, mask: np.ndarray, min_std: float
                      ) -> tuple[np.ndarray, np.ndarray]:
    """Per-joint mean and std (rad) over the demonstrated values; std 1 where it is < min_std.

    A joint with no demonstrated value gets mean 0, std 1. A constant or nearly constant joint
    is centred but not scaled: dividing IK noise of 1e-6 rad by its own std would make the
    network fit noise at unit variance (and any error on it would dominate the loss).
    """
    t = np.asarray(targets, dtype=np.float64)
    m = np.asarray(mask, bool)
    n = m.sum(axis=0)
    mean = np.where(n > 0, (t * m).sum(axis=0) / np.maximum(n, 1), 0.0)
    var = np.where(n > 0, (((t - mean) * m) ** 2).sum(axis=0) / np.maximum(n, 1), 1.0)
    std = np.sqrt(var)
    return mean, np.where(std >= min_std, std, 1.0)


def _prepare_data(dataset: DemoDataset, config: RASNetConfig, tcfg: TrainConfig) -> _Data:
    w, h = config.image_width, config.image_height
    images = frames_to_tensor(resize_frames(dataset.frames, w, h))
    regions = None
    if config.target_channel != "none":
        if dataset.regions is None:
            raise PolicyInputError("dataset regions", "the target object's region in every "
                                   f"frame (the model has a {config.target_channel!r} target "
                                   "channel)", "none")
        regions = torch.from_numpy(resize_regions(dataset.regions, w, h))[:, None]
    tr, va = split_indices(len(dataset), tcfg.val_fraction, tcfg.seed)
    targets = np.asarray(dataset.targets, dtype=np.float64)
    mask = dataset.target_mask if tcfg.masked_loss else np.ones(targets.shape, bool)
    mean, std = target_statistics(targets[tr], mask[tr], tcfg.min_target_std)
    y = torch.from_numpy((targets - mean) / std).float()
    m = None if mask.all() else torch.from_numpy(mask)
    ev = va if len(va) else tr
    x_ev = normalise(images[ev], tcfg.image_mean, tcfg.image_std)
    if regions is not None:
        x_ev = torch.cat([x_ev, regions[ev]], dim=1)
    states = None
    if config.state_input:
        if dataset.states is None:
            raise PolicyInputError("dataset states", "the joints at the start of every "
                                   "demonstration (the model has state_input)", "none")
        states = torch.from_numpy(np.asarray(dataset.states, dtype=np.float32))
    return _Data(images[tr], y[tr], x_ev, y[ev], tr, va, ev, mean, std,
                 None if m is None else m[tr], None if m is None else m[ev],
                 None if regions is None else regions[tr],
                 None if states is None else states[tr], None if states is None else states[ev])


def _make_policy(model: RASNet, dataset: DemoDataset, data: _Data, config: RASNetConfig,
                 tcfg: TrainConfig, state: TrainingState, stopped: bool,
                 what: dict) -> RASNetPolicy:
    """Wrap the trained model with a GMM fitted on all demonstrated targets and the metadata."""
    model.eval()
    gmm = ActionGMM(config.gmm).fit(np.asarray(dataset.targets, dtype=np.float64))
    va = data.val_idx
    meta = CheckpointMeta(
        robot=what["robot"], skill=what["skill"], joint_names=what["joint_names"],
        mirrored_arms=what.get("mirrored_arms", {}),
        input=InputContract(width=config.image_width, height=config.image_height,
                            mean=tcfg.image_mean, std=tcfg.image_std,
                            target=config.target_channel,
                            grounding=tcfg.grounding if config.target_channel != "none"
                            else None),
        model=config,
        target=TargetNormalisation(mean=data.target_mean.tolist(),
                                   std=data.target_std.tolist()),
        dataset=DatasetInfo(hash=what["data_hash"], n_samples=len(dataset),
                            n_train=len(data.train_idx), n_val=len(va),
                            val_ids=[dataset.ids[i] for i in va]
                            if dataset.ids is not None else None,
                            **what.get("provenance", {})),
        training={**tcfg.model_dump(mode="json"), "epochs_run": state.epoch,
                  "best_epoch": state.best_epoch, "stopped_early": stopped,
                  "torch": torch.__version__, "threads": torch.get_num_threads()},
    )
    policy = RASNetPolicy(model, gmm, meta)
    metrics = _metrics(policy, dataset, data.eval_idx, state, model)
    policy.meta = meta.model_copy(update={"metrics": metrics})
    return policy


def _metrics(policy: RASNetPolicy, dataset: DemoDataset, val_idx: np.ndarray,
             state: TrainingState, model: RASNet) -> dict:
    """Measure validation errors in radians, of a_in and of the configured GMM refinement.

    ``val_rmse_rad`` counts the demonstrated values (the dataset's mask: on a two-arm target,
    the arm that moved), the values the policy is used for; ``val_rmse_all_rad`` every value.
    The refinement is given the other values as known, as the sim policy does.
    """
    truth = np.asarray(dataset.targets, dtype=np.float64)[val_idx]
    mask = dataset.target_mask[val_idx]
    regions = None if dataset.regions is None or not policy.needs_target else \
        dataset.regions[val_idx]
    states = None if dataset.states is None or not policy.needs_state else \
        dataset.states[val_idx]
    a_in = policy.predict_a_in(dataset.frames[val_idx], regions, states)
    refined, refused = [], 0
    for a, t, m in zip(a_in, truth, mask, strict=True):
        a = a.copy()
        a[~m] = t[~m]       # known, as RASNetPolicy.predict(known=...) does
        try:
            r = policy.gmm.refine(a).a_star.copy()
            r[~m] = t[~m]
            refined.append(r)
        except OutOfDistributionError:
            refused += 1
            refined.append(np.full_like(a, np.nan))
    refined = np.asarray(refined)
    ok = ~np.isnan(refined).any(axis=1)
    sq = (a_in - truth) ** 2
    per_joint = np.sqrt((sq * mask).sum(axis=0) / np.maximum(mask.sum(axis=0), 1))
    sq_ref = (refined[ok] - truth[ok]) ** 2
    return {
        "best_val_loss": state.best_val_loss,
        "best_epoch": state.best_epoch,
        "val_rmse_rad": float(np.sqrt(sq[mask].mean())),
        "val_rmse_all_rad": float(np.sqrt(sq.mean())),
        "val_rmse_per_joint_rad": per_joint.tolist(),
        "val_rmse_refined_rad": float(np.sqrt(sq_ref[mask[ok]].mean())) if ok.any() else None,
        "val_refused": refused,
        "gmm_components": policy.gmm.n_components,
        "parameters": count_parameters(model),
    }
