"""Save and load policy checkpoints: a folder of JSON metadata + safetensors; never pickle.

``load_checkpoint`` rebuilds the policy from ``config.json`` alone (the architecture is in it),
validates everything, and turns every defect into a one-line :class:`CheckpointError`.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Mapping
from pathlib import Path

import torch
from pydantic import ValidationError

from skillgraph.errors import CheckpointError
from skillgraph.policy._atomic import atomic_directory
from skillgraph.policy.configuration_rasnet import RASNetConfig
from skillgraph.policy.gmm import ActionGMM
from skillgraph.policy.metadata import CheckpointMeta
from skillgraph.policy.modeling_rasnet import RASNet
from skillgraph.policy.policy import RASNetPolicy

CONFIG_FILE = "config.json"
MODEL_FILE = "model.safetensors"
GMM_FILE = "gmm.safetensors"
# checkpoint type tag -> architecture config; a new policy type registers here.
CONFIG_TYPES: dict[str, type] = {"rasnet": RASNetConfig}


def sha256_file(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def save_checkpoint(path: str | Path, policy: RASNetPolicy, *,
                    extra_files: Mapping[str, bytes] | None = None) -> Path:
    """Write ``policy`` as a checkpoint folder at ``path``, atomically.

    Everything is written into a temporary sibling folder which then replaces ``path``; on any
    failure an existing checkpoint at ``path`` is left as it was.

    Args:
        path: The checkpoint folder.
        policy: Network, GMM and metadata.
        extra_files: Further files to include, name -> bytes (e.g. ``loss_curve.png``).

    Returns:
        ``path``.

    """
    from safetensors.torch import save_file

    path = Path(path)
    reserved = {CONFIG_FILE, MODEL_FILE, GMM_FILE}
    for name in extra_files or {}:
        if name in reserved or Path(name).name != name:
            raise CheckpointError(f"cannot add extra file {name!r} to a checkpoint")
    with atomic_directory(path) as tmp:
        state = {k: v.detach().contiguous().cpu() for k, v in policy.model.state_dict().items()}
        save_file(state, str(tmp / MODEL_FILE), metadata={"type": policy.meta.type})
        policy.gmm.save(tmp / GMM_FILE)
        files = {name: sha256_file(tmp / name) for name in (MODEL_FILE, GMM_FILE)}
        for name, data in (extra_files or {}).items():
            (tmp / name).write_bytes(data)
        meta = policy.meta.model_copy(update={"files": files})
        (tmp / CONFIG_FILE).write_text(meta.model_dump_json(indent=2) + "\n")
    return path


def _one_line(exc: ValidationError) -> str:
    errs = exc.errors()
    first = errs[0]
    loc = ".".join(str(p) for p in first["loc"]) or "(root)"
    more = f" (and {len(errs) - 1} more)" if len(errs) > 1 else ""
    return f"field {loc!r}: {first['msg']}{more}"


def read_meta(path: str | Path) -> CheckpointMeta:
    """Read and validate ``config.json`` of the checkpoint at ``path`` (no tensors)."""
    path = Path(path)
    if not path.is_dir():
        raise CheckpointError(f"no checkpoint at {path}: folder not found")
    cfg = path / CONFIG_FILE
    if not cfg.is_file():
        raise CheckpointError(f"{path}: {CONFIG_FILE} is missing")
    try:
        raw = json.loads(cfg.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise CheckpointError(f"{cfg}: not valid JSON ({exc})") from exc
    if not isinstance(raw, dict):
        raise CheckpointError(f"{cfg}: expected a JSON object, got {type(raw).__name__}")
    kind = raw.get("type")
    if kind not in CONFIG_TYPES:
        raise CheckpointError(f"{cfg}: unknown checkpoint type {kind!r}; available: "
                              f"{', '.join(sorted(CONFIG_TYPES))}")
    try:
        return CheckpointMeta.model_validate(raw)
    except ValidationError as exc:
        raise CheckpointError(f"{cfg}: {_one_line(exc)}") from exc


def _verify(path: Path, name: str, meta: CheckpointMeta) -> Path:
    f = path / name
    if not f.is_file():
        raise CheckpointError(f"{path}: {name} is missing")
    want = meta.files.get(name)
    if want is not None and sha256_file(f) != want:
        raise CheckpointError(f"{f}: corrupt (sha256 does not match config.json)")
    return f


def _load_model(path: Path, meta: CheckpointMeta) -> RASNet:
    from safetensors.torch import load_file

    f = _verify(path, MODEL_FILE, meta)
    try:
        state = load_file(str(f))
    except Exception as exc:  # safetensors raises several types for a bad header or body
        raise CheckpointError(f"{f}: not a readable safetensors file ({exc})") from exc
    model = RASNet(meta.model)
    expected = model.state_dict()
    missing = sorted(expected.keys() - state.keys())
    if missing:
        more = f" (and {len(missing) - 1} more)" if len(missing) > 1 else ""
        raise CheckpointError(f"{f}: missing tensor {missing[0]!r}{more}")
    unexpected = sorted(state.keys() - expected.keys())
    if unexpected:
        raise CheckpointError(f"{f}: unexpected tensor {unexpected[0]!r} for this architecture")
    for k, t in expected.items():
        if state[k].shape != t.shape:
            raise CheckpointError(f"{f}: tensor {k!r} has shape {tuple(state[k].shape)}, the "
                                  f"architecture in config.json needs {tuple(t.shape)}")
        if not torch.isfinite(state[k].float()).all():
            raise CheckpointError(f"{f}: tensor {k!r} holds NaN or inf")
    model.load_state_dict(state, strict=True)
    return model.eval()


def load_checkpoint(path: str | Path, expect_skill: str | None = None,
                    expect_robot: str | None = None) -> RASNetPolicy:
    """Rebuild a :class:`RASNetPolicy` from the checkpoint folder at ``path``.

    Args:
        path: The checkpoint folder.
        expect_skill: Refuse a checkpoint trained for another skill.
        expect_robot: Refuse a checkpoint trained for another robot.

    Raises:
        CheckpointError: A file is missing, corrupt or does not fit (wrong skill or robot,
            missing tensor, shape mismatch, bad JSON); the message is one line.

    """
    path = Path(path)
    meta = read_meta(path)
    if expect_skill is not None and meta.skill != expect_skill:
        raise CheckpointError(f"{path}: checkpoint is for skill {meta.skill!r}, "
                              f"expected {expect_skill!r}")
    if expect_robot is not None and meta.robot != expect_robot:
        raise CheckpointError(f"{path}: checkpoint is for robot {meta.robot!r}, "
                              f"expected {expect_robot!r}")
    model = _load_model(path, meta)
    gmm = ActionGMM.load(_verify(path, GMM_FILE, meta))
    if gmm.dim != meta.model.output_dim:
        raise CheckpointError(f"{path / GMM_FILE}: GMM is {gmm.dim}-D, the model predicts "
                              f"{meta.model.output_dim} joints")
    return RASNetPolicy(model, gmm, meta)
