"""The learned policy of a skill: RASNet (one RGB frame -> arm joint targets) + an action GMM.

Implements the paper's Recursive Adaptive Spiking Network (eq:stem to eq:loss) and its Gaussian
mixture refinement (eq:GMM, eq:regression); see ``README.md`` in this folder for the choices made
where the paper is ambiguous.
"""

from skillgraph.policy.augment import AugmentConfig, photometric_augment
from skillgraph.policy.checkpoint import load_checkpoint, read_meta, save_checkpoint
from skillgraph.policy.configuration_rasnet import GMMConfig, RASNetConfig
from skillgraph.policy.data import DemoDataset, dataset_hash, resize_frames
from skillgraph.policy.errors import DatasetError, OutOfDistributionError, PolicyInputError
from skillgraph.policy.gmm import ActionGMM, Refinement
from skillgraph.policy.metadata import (
    CheckpointMeta,
    DatasetInfo,
    GroundingConfig,
    InputContract,
    TargetNormalisation,
)
from skillgraph.policy.modeling_rasnet import RASNet, StageFeatures, count_parameters, rasnet_loss
from skillgraph.policy.policy import Prediction, RASNetPolicy
from skillgraph.policy.spiking import AdaptiveSpikeNeuron, SpikeResult, lif, spike
from skillgraph.policy.training import EpochRecord, TrainConfig, TrainResult, train
from skillgraph.policy.wkv import wkv_loop, wkv_scan

__all__ = [
    "ActionGMM", "AdaptiveSpikeNeuron", "AugmentConfig", "CheckpointMeta", "DatasetError",
    "DatasetInfo", "GroundingConfig",
    "DemoDataset", "EpochRecord", "GMMConfig", "InputContract", "OutOfDistributionError",
    "PolicyInputError", "Prediction", "RASNet", "RASNetConfig", "RASNetPolicy", "Refinement",
    "SpikeResult", "StageFeatures", "TargetNormalisation", "TrainConfig", "TrainResult",
    "count_parameters", "dataset_hash", "lif", "load_checkpoint", "photometric_augment",
    "rasnet_loss", "read_meta", "resize_frames", "save_checkpoint", "spike", "train",
    "wkv_loop", "wkv_scan",
]
