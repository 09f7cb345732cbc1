"""RASNetPolicy: a loaded network + GMM + input contract; one RGB frame -> joint targets."""

from __future__ import annotations

from pathlib import Path
from typing import NamedTuple

import numpy as np
import torch

from skillgraph.policy.data import (
    check_frame,
    check_frames,
    frames_to_tensor,
    normalise,
    resize_frames,
)
from skillgraph.policy.gmm import ActionGMM
from skillgraph.policy.metadata import CheckpointMeta, InputContract
from skillgraph.policy.modeling_rasnet import RASNet


class Prediction(NamedTuple):
    """What the policy says about one frame.

    Attributes:
        a_in: The network's prediction (eq:ain), (D,) radians.
        a_star: The GMM-refined action to execute, (D,) radians.
        component: Nearest GMM component (Mahalanobis).
        mahalanobis: Distance of a_in to that component (dimensionless).
        log_likelihood: log P(a_in) under the GMM (nats).

    """

    a_in: np.ndarray
    a_star: np.ndarray
    component: int
    mahalanobis: float
    log_likelihood: float


class RASNetPolicy:
    """The policy of one skill on one robot.

    Args:
        model: The network (put in eval mode here).
        gmm: The fitted action GMM.
        meta: The checkpoint metadata (input contract, joint names, normalisation...).

    """

    def __init__(self, model: RASNet, gmm: ActionGMM, meta: CheckpointMeta):
        self.model = model.eval()
        self.gmm = gmm
        self.meta = meta
        self._mean = np.asarray(meta.target.mean, dtype=np.float64)
        self._std = np.asarray(meta.target.std, dtype=np.float64)

    @property
    def contract(self) -> InputContract:
        return self.meta.input

    @property
    def joint_names(self) -> list[str]:
        return list(self.meta.joint_names)

    @property
    def skill(self) -> str:
        return self.meta.skill

    @property
    def robot(self) -> str:
        return self.meta.robot

    def preprocess(self, frames: np.ndarray) -> torch.Tensor:
        """(N, H, W, 3) uint8 RGB at any size -> (N, 3, h, w) normalised network input."""
        c = self.contract
        x = frames_to_tensor(resize_frames(frames, c.width, c.height))
        return normalise(x, c.mean, c.std)

    def predict_a_in(self, frames: np.ndarray) -> np.ndarray:
        """Predict a_in for a batch, (N, H, W, 3) uint8 -> (N, D) radians, without the GMM."""
        check_frames(frames)
        with torch.inference_mode():
            out = self.model(self.preprocess(frames)).double().numpy()
        return out * self._std + self._mean

    def predict(self, rgb: np.ndarray, mode: str | None = None) -> Prediction:
        """One head-camera frame -> the skill's key-pose joint configuration.

        Args:
            rgb: (H, W, 3) uint8 RGB, any resolution (resized to the contract with OpenCV).
            mode: GMM refinement (``snap``, ``none``, ``gate``, ``blend``); default: the
                checkpoint's.

        Raises:
            PolicyInputError: ``rgb`` is not an (H, W, 3) uint8 array.
            OutOfDistributionError: ``gate`` mode refused a_in.

        """
        a_in = self.predict_a_in(check_frame(rgb)[None])[0]
        r = self.gmm.refine(a_in, mode or self.meta.model.gmm.mode)
        return Prediction(a_in, r.a_star, r.component, r.mahalanobis, r.log_likelihood)

    # ------------------------------------------------------------------ files
    @classmethod
    def load(cls, path: str | Path, expect_skill: str | None = None,
             expect_robot: str | None = None) -> RASNetPolicy:
        """See :func:`skillgraph.policy.checkpoint.load_checkpoint`."""
        from skillgraph.policy.checkpoint import load_checkpoint

        return load_checkpoint(path, expect_skill=expect_skill, expect_robot=expect_robot)

    def save(self, path: str | Path, extra_files: dict[str, bytes] | None = None) -> Path:
        """See :func:`skillgraph.policy.checkpoint.save_checkpoint`."""
        from skillgraph.policy.checkpoint import save_checkpoint

        return save_checkpoint(path, self, extra_files=extra_files)

    def __repr__(self) -> str:
        c = self.contract
        return (f"RASNetPolicy(skill={self.skill!r}, robot={self.robot!r}, "
                f"joints={len(self.joint_names)}, input={c.width}x{c.height}, "
                f"gmm=K{self.gmm.n_components}/{self.meta.model.gmm.mode})")
