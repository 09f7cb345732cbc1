"""RASNetPolicy: a loaded network + GMM + input contract; one RGB frame -> joint targets."""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import NamedTuple

import numpy as np
import torch

from skillgraph.policy.data import (
    box_region_resized,
    check_frame,
    check_frames,
    frames_to_tensor,
    normalise,
    region_map,
    resize_frames,
    resize_regions,
)
from skillgraph.policy.errors import PolicyInputError
from skillgraph.policy.gmm import ActionGMM
from skillgraph.policy.metadata import CheckpointMeta, InputContract
from skillgraph.policy.modeling_rasnet import RASNet

# torch threads for predict() / predict_a_in() (preprocessing and network). Batch-1 inference
# is a chain of some thousand small ops; splitting each over two threads gains ~10 % on an idle
# 2-core machine, and when another process keeps a core busy (a simulation beside the policy)
# every op waits for its descheduled half, several times slower than one thread. None: leave
# torch's setting (torch.set_num_threads) as it is.
INFERENCE_THREADS: int | None = 1


@contextmanager
def torch_threads(n: int | None) -> Iterator[None]:
    """Run the block with ``n`` torch intra-op threads (None: unchanged), then restore them."""
    before = torch.get_num_threads()
    if n is None or n == before:
        yield
        return
    torch.set_num_threads(n)
    try:
        yield
    finally:
        torch.set_num_threads(before)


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
        threads: torch threads for preprocessing and network (see ``INFERENCE_THREADS``, the
            default: 1); None keeps torch's setting. Settable later as ``policy.threads``.

    """

    def __init__(self, model: RASNet, gmm: ActionGMM, meta: CheckpointMeta, *,
                 threads: int | None = INFERENCE_THREADS):
        self.model = model.eval()
        self.gmm = gmm
        self.meta = meta
        self.threads = threads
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

    @property
    def needs_target(self) -> bool:
        """Whether the input contract has a target channel (``predict`` then needs ``target``)."""
        return self.contract.target != "none"

    @property
    def needs_state(self) -> bool:
        """Whether predictions need the joints as they are now (``RASNetConfig.state_input``)."""
        return self.meta.model.state_input

    def preprocess(self, frames: np.ndarray, regions: np.ndarray | None = None) -> torch.Tensor:
        """(N, H, W, 3) uint8 RGB at any size -> (N, C, h, w) network input.

        ``regions`` (N, H, W) in [0, 1], the target object's region per frame at the frames'
        resolution, is required when the contract has a target channel, and refused otherwise.
        """
        c = self.contract
        x = self._image_input(frames)
        if not self.needs_target:
            if regions is not None:
                raise PolicyInputError("target", "none (this checkpoint has no target channel)",
                                       "a target region")
            return x
        if regions is None:
            raise PolicyInputError("target", f"the target object's {c.target} (this "
                                   "checkpoint's input has a target channel)", "none")
        regions = np.asarray(regions, dtype=np.float32)
        if regions.shape != frames.shape[:3]:
            raise PolicyInputError("target regions", f"shape {frames.shape[:3]}",
                                   f"shape {regions.shape}")
        r = torch.from_numpy(resize_regions(regions, c.width, c.height))[:, None]
        return torch.cat([x, r], dim=1)

    def _image_input(self, frames: np.ndarray) -> torch.Tensor:
        """(N, H, W, 3) uint8 -> the (N, 3, h, w) normalised image channels."""
        c = self.contract
        return normalise(frames_to_tensor(resize_frames(frames, c.width, c.height)), c.mean,
                         c.std)

    def region(self, rgb: np.ndarray, target) -> np.ndarray:
        """Return the (H, W) region map of ``target`` for ``rgb``, as the contract's channel needs.

        ``target``: an (H, W) mask or region map, a box (x1, y1, x2, y2), or anything with
        ``box`` and ``mask`` attributes (a planner's ``Percept``).
        """
        box = self.target_box(rgb, target)
        if box is not None:
            return region_map(box, None, "box", rgb.shape[:2])
        if hasattr(target, "box"):
            return region_map(target.box, getattr(target, "mask", None), self.contract.target,
                              rgb.shape[:2])
        t = np.asarray(target)
        if t.ndim == 2:
            return t.astype(np.float32)
        return region_map(tuple(t.tolist()), None, self.contract.target, rgb.shape[:2])

    def target_box(self, rgb: np.ndarray, target) -> tuple | None:
        """Return the box (x1, y1, x2, y2) whose filled map is ``region(rgb, target)``, or None.

        Only a ``box`` contract's channel is a box: of a Percept's box, of a given box, or of
        a mask's occupied rows and columns. Raises as :meth:`region` for malformed targets.
        """
        box_contract = self.contract.target == "box"
        if hasattr(target, "box"):
            return target.box if box_contract else None
        t = np.asarray(target)
        if t.ndim == 2:
            if t.shape != rgb.shape[:2]:
                raise PolicyInputError("target mask", f"shape {rgb.shape[:2]}", f"{t.shape}")
            if not box_contract:
                return None
            inside = t > 0.5     # the box of the given mask, so the channel means one thing
            # the occupied rows and columns: ~10x faster than np.nonzero's pixel list
            ys, xs = np.flatnonzero(inside.any(axis=1)), np.flatnonzero(inside.any(axis=0))
            if not len(xs):
                raise PolicyInputError("target mask", "some pixels", "an empty mask")
            return (xs[0], ys[0], xs[-1] + 1, ys[-1] + 1)
        if t.shape == (4,):
            return tuple(t.tolist()) if box_contract else None
        raise PolicyInputError("target", "a box, an (H, W) mask or a Percept", f"shape {t.shape}")

    def _box_input(self, rgb: np.ndarray, target, mirror: bool) -> torch.Tensor | None:
        """predict()'s network input for a box target, without the full-size region map.

        None when the box's channel needs the map (see ``data.box_region_resized``).
        """
        box = self.target_box(rgb, target) if self.needs_target and target is not None \
            else None
        if box is None:
            return None
        c, (h, w) = self.contract, rgb.shape[:2]
        if mirror:           # the columns [x1, x2) of the filled map, flipped left-right
            x1, x2 = (min(w, max(0, int(round(v)))) for v in (box[0], box[2]))
            box = (w - max(x1, x2), box[1], w - x1, box[3])
        small = box_region_resized(box, (h, w), c.width, c.height)
        if small is None:
            return None
        if mirror:
            rgb = np.ascontiguousarray(rgb[:, ::-1])
        return torch.cat([self._image_input(rgb[None]), torch.from_numpy(small)[None, None]], 1)

    def predict_a_in(self, frames: np.ndarray, regions: np.ndarray | None = None,
                     states: np.ndarray | None = None) -> np.ndarray:
        """Predict a_in for a batch, (N, H, W, 3) uint8 -> (N, D) radians, without the GMM.

        ``states`` (N, D) radians: the joints now, for a checkpoint with the state input.
        """
        check_frames(frames)
        return self._a_in(lambda: self.preprocess(frames, regions),
                          self._state_tensor(states, len(frames)))

    def _state_tensor(self, states, n: int) -> torch.Tensor | None:
        """Return the state input as the network takes it; None for a network without one."""
        if not self.needs_state:
            if states is not None:
                raise PolicyInputError("state", "none (this checkpoint has no state input)",
                                       "a state")
            return None
        d = len(self.joint_names)
        if states is None:
            raise PolicyInputError("state", f"the {d} joints as they are now (this checkpoint "
                                   "was trained with the state input)", "none")
        st = np.asarray(states, dtype=np.float64)
        if st.shape != (n, d) or not np.isfinite(st).all():
            raise PolicyInputError("state", f"({n}, {d}) finite radians",
                                   f"shape {st.shape}")
        return torch.from_numpy(st.astype(np.float32))

    def _a_in(self, network_input, state: torch.Tensor | None = None) -> np.ndarray:
        """Run ``network_input()`` and the network with the policy's threads: (N, D) radians."""
        # The preprocessing's torch ops too: at two threads under load its few small ops were
        # measured at ~30 ms (each waits for the descheduled second thread), at one 0.1 ms.
        with torch_threads(self.threads), torch.inference_mode():
            out = self.model(network_input(), state).double().numpy()
        return out * self._std + self._mean

    def predict(self, rgb: np.ndarray, mode: str | None = None, *, target=None,
                known: dict[str, float] | None = None, mirror: bool = False,
                state: dict[str, float] | None = None) -> Prediction:
        """One head-camera frame -> the skill's key-pose joint configuration.

        Args:
            rgb: (H, W, 3) uint8 RGB, any resolution (resized to the contract with OpenCV).
            mode: GMM refinement (``snap``, ``none``, ``gate``, ``blend``); default: the
                checkpoint's.
            target: The skill's object in ``rgb`` (see :meth:`region`); required when the
                contract has a target channel.
            known: Joint values that the skill does not set (e.g. the other arm's joints as
                they are now): they replace the network's values before the GMM refinement
                and are returned unchanged, so the mixture judges the prediction against
                demonstrations in which those joints were as they are.
            mirror: Flip the frame and the target left-right before the network sees them:
                the key pose of an arm in ``meta.mirrored_arms`` (the values are then that
                arm's joints, in the order of its list there; see :meth:`joints_for`).
            state: Every predicted joint as it is now (by the names the prediction stands for:
                ``joint_names``, or with ``mirror`` the mirrored arm's), for a checkpoint with
                the state input (:attr:`needs_state`).

        Raises:
            PolicyInputError: ``rgb`` is not an (H, W, 3) uint8 array, a target or the state
                is missing or not wanted, or ``known`` or ``state`` names a joint the policy
                lacks.
            OutOfDistributionError: ``gate`` mode refused a_in.

        """
        check_frame(rgb)
        a_in = None
        states = None if state is None else self._state_row(state, mirror)
        with torch_threads(self.threads):
            x = self._box_input(rgb, target, mirror)
        if x is not None:
            a_in = self._a_in(lambda: x, self._state_tensor(states, 1))[0]
        else:
            regions = None if target is None and not self.needs_target else (
                self.region(rgb, target)[None] if target is not None else None)
            if mirror:
                rgb = np.ascontiguousarray(rgb[:, ::-1])
                regions = None if regions is None else np.ascontiguousarray(regions[:, :, ::-1])
            a_in = self.predict_a_in(rgb[None], regions, states)[0]
        idx = self._known_index(known)
        for i, v in idx:
            a_in[i] = v
        r = self.gmm.refine(a_in, mode or self.meta.model.gmm.mode)
        a_star = r.a_star.copy()
        for i, v in idx:
            a_star[i] = v
        return Prediction(a_in, a_star, r.component, r.mahalanobis, r.log_likelihood)

    def joints_for(self, arm_joints: list[str]) -> tuple[list[str], bool] | None:
        """How this policy predicts the joints ``arm_joints`` (one arm, in any order).

        Returns ``(names, mirror)``: ``names`` are the joints the prediction's values stand for
        (``joint_names``, or the mirrored arm's list), ``mirror`` whether to predict with
        ``mirror=True``; None when it predicts none of them for that arm.
        """
        want = set(arm_joints)
        if want <= set(self.joint_names):
            return list(self.joint_names), False
        for names in self.meta.mirrored_arms.values():
            if want <= set(names):
                return list(names), True
        return None

    def _state_row(self, state: dict[str, float], mirror: bool) -> np.ndarray:
        """``state`` by joint name -> (1, D) in the network's order.

        Mirrored: the other arm's values as they are, which the symmetry makes the same.
        """
        names = self.joint_names
        if mirror:
            names = next(iter(self.meta.mirrored_arms.values()), names)
        missing = [j for j in names if j not in state]
        if missing:
            raise PolicyInputError("state", f"a value for each of {', '.join(names)}",
                                   f"none for {missing[0]!r}")
        return np.array([[float(state[j]) for j in names]])

    def _known_index(self, known: dict[str, float] | None) -> list[tuple[int, float]]:
        names = self.joint_names
        unknown = [j for j in (known or {}) if j not in names]
        if unknown:
            raise PolicyInputError("known joints", f"joints of this policy ({', '.join(names)})",
                                   repr(unknown[0]))
        return [(names.index(j), float(v)) for j, v in (known or {}).items()]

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
