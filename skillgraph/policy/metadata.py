"""The ``config.json`` of a checkpoint: everything needed to rebuild and trust a policy.

A checkpoint folder::

    config.json           CheckpointMeta (this schema): type tag, robot, skill, joint names,
                          units, input contract, architecture, target normalisation, data
                          provenance, metrics, training settings, creation time, versions,
                          sha256 of each tensor file
    model.safetensors     the network's state dict
    gmm.safetensors       the action GMM (skillgraph.policy.gmm)
    loss_curve.png        optional, written by training
"""

from __future__ import annotations

import datetime as _dt
from importlib import metadata as _md
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator

from skillgraph.policy.configuration_rasnet import RASNetConfig

FORMAT_VERSION = 1
IMAGENET_MEAN = (0.485, 0.456, 0.406)
IMAGENET_STD = (0.229, 0.224, 0.225)


def skillgraph_version() -> str:
    try:
        return _md.version("skillgraph")
    except _md.PackageNotFoundError:  # running from a source tree that is not installed
        return "unknown"


def utc_now() -> str:
    return _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds")


class GroundingConfig(BaseModel):
    """How the target channel's region is found in a frame (``skillgraph.policy.grounding``).

    The registered planner ``planner`` is asked ``instruction`` (``{obj}`` is replaced by the
    skill's object) on the frame, and its percept of the object (the box and mask it grounded
    and segmented) is the region. Training on demonstrations and the ``rasnet`` sim policy use
    the same call, so the channel means the same thing in both.
    """

    model_config = ConfigDict(extra="forbid", frozen=True)

    planner: str = Field("rule_based", min_length=1, description="a registered planner")
    instruction: str = Field("pick up the {obj}", description="what the planner is asked")


class InputContract(BaseModel):
    """What the network expects to be fed; ``predict`` converts any RGB frame to it.

    ``target`` (``none``, ``box`` or ``mask``) adds a channel marking the skill's target object:
    ``predict`` then needs the object's box or mask in the frame (``target=``), which the sim
    policy gets from ``grounding``.
    """

    model_config = ConfigDict(extra="forbid", frozen=True)

    width: int = Field(gt=0, description="pixels")
    height: int = Field(gt=0, description="pixels")
    channel_order: Literal["RGB"] = "RGB"
    dtype: Literal["uint8"] = "uint8"
    resize: Literal["opencv-area-or-linear"] = "opencv-area-or-linear"
    mean: tuple[float, float, float] = IMAGENET_MEAN   # of [0, 1] intensities, per channel
    std: tuple[float, float, float] = IMAGENET_STD
    target: Literal["none", "box", "mask"] = "none"
    grounding: GroundingConfig | None = None

    @model_validator(mode="after")
    def _grounded(self) -> InputContract:
        if self.target != "none" and self.grounding is None:
            raise ValueError(f"a {self.target!r} target channel needs a grounding")
        return self


class TargetNormalisation(BaseModel):
    """The network predicts (a - mean) / std; these give radians back."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    mean: list[float]
    std: list[float]

    @model_validator(mode="after")
    def _check(self) -> TargetNormalisation:
        if len(self.mean) != len(self.std):
            raise ValueError(f"mean has {len(self.mean)} values, std {len(self.std)}")
        if any(s <= 0 for s in self.std):
            raise ValueError(f"std must be positive; got {self.std}")
        return self


class DatasetInfo(BaseModel):
    """Provenance of the training data."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    hash: str
    n_samples: int
    n_train: int
    n_val: int
    val_ids: list[str] | None = None
    # where the demonstrations came from (set by ``skillgraph train``): the dataset folder and
    # the scene seeds trained on, so an evaluation can refuse to run on seen scenes
    source: str | None = None
    seeds: list[int] | None = None
    # the moving arm's targets (skillgraph.demos.loading): "executed" or "nominal" key poses
    labels: str | None = None


class CheckpointMeta(BaseModel):
    """Schema of ``config.json``."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    type: Literal["rasnet"] = "rasnet"
    format_version: int = FORMAT_VERSION
    skillgraph_version: str = Field(default_factory=skillgraph_version)
    created: str = Field(default_factory=utc_now, description="ISO 8601, UTC")
    # --- what it is for
    robot: str = Field(min_length=1)
    skill: str = Field(min_length=1)
    joint_names: list[str]
    units: Literal["rad"] = "rad"
    mirrored_arms: dict[str, list[str]] = Field(
        default_factory=dict, description="arms the checkpoint also serves through the "
        "robot's left-right mirror symmetry: arm -> its joints, one per ``joint_names`` entry. "
        "For such an arm the frame and the target region are flipped left-right before the "
        "network sees them, and the prediction is that arm's joints (``predict(mirror=True)``)")
    # --- how to run it
    input: InputContract
    model: RASNetConfig
    target: TargetNormalisation
    # --- where it came from and how good it is
    dataset: DatasetInfo | None = None
    metrics: dict[str, Any] = Field(default_factory=dict)
    training: dict[str, Any] = Field(default_factory=dict)
    files: dict[str, str] = Field(default_factory=dict, description="file name -> sha256 hex")

    @model_validator(mode="after")
    def _consistent(self) -> CheckpointMeta:
        d = self.model.output_dim
        if len(self.joint_names) != d or len(self.target.mean) != d:
            raise ValueError(f"model.output_dim is {d} but there are {len(self.joint_names)} "
                             f"joint_names and {len(self.target.mean)} target means")
        if (self.input.width, self.input.height) != (self.model.image_width,
                                                     self.model.image_height):
            raise ValueError(f"input is {self.input.width}x{self.input.height} but the model "
                             f"expects {self.model.image_width}x{self.model.image_height}")
        for arm, joints in self.mirrored_arms.items():
            if len(joints) != len(self.joint_names):
                raise ValueError(f"mirrored_arms[{arm!r}] has {len(joints)} joints, "
                                 f"joint_names {len(self.joint_names)}")
        if self.input.target != self.model.target_channel:
            raise ValueError(f"input.target is {self.input.target!r} but the model's "
                             f"target_channel is {self.model.target_channel!r}")
        if self.format_version > FORMAT_VERSION:
            raise ValueError(f"format_version {self.format_version} is newer than this "
                             f"skillgraph reads ({FORMAT_VERSION})")
        return self
