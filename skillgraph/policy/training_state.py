"""Resumable training state: weights, best weights, optimizer, RNGs, counters; no pickle.

A state folder holds ``training_state.safetensors`` (every tensor, the torch RNG states included)
and ``training_state.json`` (counters, history, optimizer hyper-parameters, a fingerprint of the
run; the validation split needs no state, it is drawn from the seed). It is
written atomically after each epoch, so an interrupted run continues from its last full epoch.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import torch
from torch import nn

from skillgraph.errors import CheckpointError
from skillgraph.policy._atomic import atomic_directory

STATE_TENSORS = "training_state.safetensors"
STATE_JSON = "training_state.json"


@dataclass
class TrainingState:
    """Counters of a run; tensors travel separately (see :func:`save_state`).

    Attributes:
        epoch: Epochs completed.
        best_val_loss: Lowest validation loss so far (normalised MSE).
        best_epoch: The epoch (1-based) that reached it.
        bad_epochs: Epochs since the last improvement (early stopping).
        history: One dict per epoch: epoch, train_loss, val_loss, lr, seconds.
        fingerprint: Hash of the data and settings; a resume with other ones is refused.

    """

    epoch: int = 0
    best_val_loss: float = float("inf")
    best_epoch: int = 0
    bad_epochs: int = 0
    history: list[dict[str, float]] = field(default_factory=list)
    fingerprint: str = ""


def _optimizer_tensors(opt: torch.optim.Optimizer) -> tuple[dict[str, torch.Tensor], dict]:
    sd = opt.state_dict()
    tensors, scalars = {}, {}
    for idx, st in sd["state"].items():
        for name, value in st.items():
            if isinstance(value, torch.Tensor):
                tensors[f"optim.{idx}.{name}"] = value.detach().contiguous()
            else:
                scalars[f"{idx}.{name}"] = value
    return tensors, {"param_groups": sd["param_groups"], "scalars": scalars}


def save_state(path: str | Path, state: TrainingState, model: nn.Module,
               best: dict[str, torch.Tensor], optimizer: torch.optim.Optimizer,
               generator: torch.Generator) -> None:
    """Write the state folder at ``path`` atomically."""
    from safetensors.torch import save_file

    tensors = {f"model.{k}": v.detach().contiguous() for k, v in model.state_dict().items()}
    tensors.update({f"best.{k}": v.contiguous() for k, v in best.items()})
    opt_tensors, opt_json = _optimizer_tensors(optimizer)
    tensors.update(opt_tensors)
    tensors["rng.generator"] = generator.get_state()
    tensors["rng.torch"] = torch.get_rng_state()
    doc = {"state": state.__dict__, "optimizer": opt_json}
    with atomic_directory(path) as tmp:
        save_file(tensors, str(tmp / STATE_TENSORS))
        (tmp / STATE_JSON).write_text(json.dumps(doc, indent=1))


def has_state(path: str | Path) -> bool:
    p = Path(path)
    return (p / STATE_JSON).is_file() and (p / STATE_TENSORS).is_file()


def load_state(path: str | Path, model: nn.Module, optimizer: torch.optim.Optimizer,
               generator: torch.Generator) -> tuple[TrainingState, dict[str, torch.Tensor]]:
    """Restore model, optimizer and RNGs in place from ``path``.

    Returns:
        (counters, best weights).

    Raises:
        CheckpointError: The state folder is unreadable or does not fit the model.

    """
    from safetensors.torch import load_file

    path = Path(path)
    try:
        doc = json.loads((path / STATE_JSON).read_text())
        tensors = load_file(str(path / STATE_TENSORS))
        state = TrainingState(**doc["state"])
        model.load_state_dict({k[6:]: v for k, v in tensors.items() if k.startswith("model.")})
        best = {k[5:]: v for k, v in tensors.items() if k.startswith("best.")}
        opt_json = doc["optimizer"]
        per_param: dict[int, dict[str, Any]] = {}
        for key, value in tensors.items():
            if key.startswith("optim."):
                _, idx, name = key.split(".", 2)
                per_param.setdefault(int(idx), {})[name] = value
        for key, value in opt_json["scalars"].items():
            idx, name = key.split(".", 1)
            per_param.setdefault(int(idx), {})[name] = value
        optimizer.load_state_dict({"state": per_param, "param_groups": opt_json["param_groups"]})
        generator.set_state(tensors["rng.generator"])
        torch.set_rng_state(tensors["rng.torch"])
    except (OSError, ValueError, KeyError, TypeError, RuntimeError) as exc:
        raise CheckpointError(f"{path}: cannot resume from this training state ({exc}); "
                              "delete it or train with resume=False") from exc
    return state, best
