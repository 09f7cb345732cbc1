"""The on-disk format of a demonstration dataset: one skill, one robot, one folder per episode.

A dataset folder::

    manifest.json                 the index: format, skill, robot, object mix, and one record
                                  per seed tried (``ok`` with its episode folder, or ``failed``
                                  with the reason); rewritten atomically after every seed
    card.json, README.md          the dataset card: counts, seeds, object mix, failures
    episodes/seed-000012/         one successful demonstration, renamed into place complete
        frame.png                 the head camera's RGB frame just before the skill started
        episode.json              :class:`Episode`: seed, object, arm, the key pose (the arm's
                                  joint targets, rad) and the clutter-free one the
                                  demonstrator would take, every arm joint at the key pose and at
                                  the start, the trajectory's joint names, timings, versions
        trajectory.safetensors    ``t`` (T,) simulated seconds since the skill started and
                                  ``q`` (T, J) rad: the arm's and its hand's joints after every
                                  control step while the skill ran

An episode folder is written into a temporary sibling and renamed, and the manifest is replaced
with ``os.replace``, so an interrupted collection leaves no half-written episode; opening the
folder again adopts a complete episode the manifest missed and deletes temporary leftovers.
Nothing is pickled: JSON, PNG and safetensors only.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
from pathlib import Path
from typing import Literal, NamedTuple

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from skillgraph.policy.errors import DatasetError

FORMAT = "skillgraph-demos"
FORMAT_VERSION = 1
MANIFEST, CARD_JSON, CARD_MD, EPISODES = "manifest.json", "card.json", "README.md", "episodes"
FRAME, EPISODE, TRAJECTORY = "frame.png", "episode.json", "trajectory.safetensors"


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid")


class KeyPoseRecord(_Strict):
    """What the expert proposed for the skill: the training target."""

    arm: str
    joint_names: list[str]  # the arm's joints, in the profile's order
    q_rad: list[float]
    source: str = "expert"
    info: dict = {}


class Episode(_Strict):
    """Schema of ``episode.json``."""

    format_version: int = FORMAT_VERSION
    skill: str
    robot: str
    seed: int
    object: str
    # the scene object the learned policy's target channel shows (the skill's target_param:
    # a delivery's recipient); None in datasets collected before it was recorded: ``object``
    target: str | None = None
    arm: str
    scene: str
    case: str  # the bench case it ran (skillgraph.bench.CASES)
    chain: list[str]  # skills run in order; the last is the one demonstrated
    camera: str
    frame_size: tuple[int, int]  # (width, height) px of frame.png
    key_pose: KeyPoseRecord
    # the key pose the demonstrator would take with nothing else on the table (its first
    # reachable candidate, objects ignored; ExpertPolicy.nominal_key_pose), same arm; None in
    # datasets collected before it was recorded, or where no candidate is reachable
    nominal_pose: KeyPoseRecord | None = None
    key_config: dict[str, float]  # every arm joint at the key pose (rad)
    start_config: dict[str, float]  # every arm joint when the skill started (rad)
    trajectory_joints: list[str]
    trajectory_steps: int
    trajectory_seconds: float  # simulated
    sim_seconds: float  # of the whole episode, prerequisites included
    wall_seconds: float
    created: str
    skillgraph_version: str


class SeedRecord(_Strict):
    """One seed tried: a kept episode or a failure with its reason."""

    seed: int
    object: str
    status: Literal["ok", "failed"]
    reason: str = ""
    episode: str | None = None  # folder under episodes/, for ``ok``


class Manifest(_Strict):
    """Schema of ``manifest.json``."""

    format: Literal["skillgraph-demos"] = FORMAT
    format_version: int = FORMAT_VERSION
    skill: str
    robot: str
    objects: list[str]
    seeds: list[SeedRecord] = Field(default_factory=list)

    def record(self, seed: int) -> SeedRecord | None:
        return next((r for r in self.seeds if r.seed == seed), None)

    def add(self, rec: SeedRecord) -> None:
        if self.record(rec.seed) is not None:
            raise DatasetError(f"seed {rec.seed} is already in the dataset")
        self.seeds.append(rec)
        self.seeds.sort(key=lambda r: r.seed)

    @property
    def ok(self) -> list[SeedRecord]:
        return [r for r in self.seeds if r.status == "ok"]

    @property
    def failed(self) -> list[SeedRecord]:
        return [r for r in self.seeds if r.status == "failed"]


def episode_dir_name(seed: int) -> str:
    return f"seed-{seed:06d}"


def _seed_of(name: str) -> int | None:
    head, _, digits = name.partition("-")
    return int(digits) if head == "seed" and digits.isdigit() else None


def write_text_atomic(path: Path, data: str) -> None:
    """Write text to ``path`` through a temporary file in the same folder and ``os.replace``."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "w") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def _validate(model: type[BaseModel], path: Path):
    try:
        return model.model_validate_json(path.read_text())
    except (OSError, UnicodeDecodeError) as e:
        raise DatasetError(f"{path}: cannot be read ({e})") from e
    except ValidationError as e:
        err = e.errors()[0]
        loc = ".".join(str(p) for p in err["loc"]) or "(root)"
        raise DatasetError(f"{path}: field {loc!r}: {err['msg']}") from e


def read_manifest(root: Path) -> Manifest:
    """Read the manifest of the dataset at ``root``.

    Raises:
        DatasetError: no dataset there, or its manifest does not validate.

    """
    root = Path(root)
    if not (root / MANIFEST).is_file():
        raise DatasetError(f"no demonstration dataset at {root}: {MANIFEST} not found "
                           "(collect one with `skillgraph collect`)")
    return _validate(Manifest, root / MANIFEST)


def save_manifest(root: Path, manifest: Manifest) -> None:
    write_text_atomic(Path(root) / MANIFEST, manifest.model_dump_json(indent=1) + "\n")


def open_dataset(root: Path, skill: str, robot: str, objects: list[str]) -> Manifest:
    """Create the dataset at ``root`` or open it to continue, after recovering from a crash.

    Raises:
        DatasetError: ``root`` holds something else, or a dataset of another skill, robot or
            object mix.

    """
    root = Path(root)
    if root.exists() and not root.is_dir():
        raise DatasetError(f"{root} exists and is not a folder")
    if root.is_dir() and not (root / MANIFEST).exists() and any(root.iterdir()):
        raise DatasetError(f"{root} is not empty and holds no {MANIFEST}; "
                           "name a new folder for the dataset")
    if not (root / MANIFEST).exists():
        m = Manifest(skill=skill, robot=robot, objects=list(objects))
        save_manifest(root, m)
        return m
    m = read_manifest(root)
    for field, want in (("skill", skill), ("robot", robot), ("objects", list(objects))):
        if getattr(m, field) != want:
            raise DatasetError(f"{root} holds demonstrations with {field} {getattr(m, field)!r}, "
                               f"not {want!r}; name another folder")
    if _recover(root, m):
        save_manifest(root, m)
    return m


def _recover(root: Path, m: Manifest) -> bool:
    """Delete temporary leftovers; adopt complete episodes the manifest lacks. True if changed."""
    folder = root / EPISODES
    if not folder.is_dir():
        return False
    changed = False
    for p in sorted(folder.iterdir()):
        if p.name.startswith("."):
            shutil.rmtree(p, ignore_errors=True) if p.is_dir() else p.unlink(missing_ok=True)
            continue
        seed = _seed_of(p.name)
        if seed is None or not (p / EPISODE).is_file() or m.record(seed) is not None:
            continue
        ep = _validate(Episode, p / EPISODE)
        m.add(SeedRecord(seed=ep.seed, object=ep.object, status="ok", episode=p.name))
        changed = True
    return changed


def write_episode(root: Path, episode: Episode, frame: np.ndarray, t: np.ndarray,
                  q: np.ndarray) -> str:
    """Write one episode folder atomically; returns its name under ``episodes/``."""
    import cv2
    from safetensors.numpy import save_file

    from skillgraph.policy._atomic import atomic_directory

    name = episode_dir_name(episode.seed)
    target = Path(root) / EPISODES / name
    if target.exists():
        raise DatasetError(f"{target} already exists; not overwriting a recorded episode")
    with atomic_directory(target) as tmp:
        if not cv2.imwrite(str(tmp / FRAME), np.ascontiguousarray(frame[:, :, ::-1])):
            raise DatasetError(f"could not write {tmp / FRAME}")
        save_file({"t": np.ascontiguousarray(t, dtype=np.float64),
                   "q": np.ascontiguousarray(q, dtype=np.float64)}, str(tmp / TRAJECTORY),
                  metadata={"joint_names": json.dumps(episode.trajectory_joints),
                            "units": "t: s, q: rad"})
        (tmp / EPISODE).write_text(episode.model_dump_json(indent=1) + "\n")
    return name


class EpisodeFiles(NamedTuple):
    """One episode read back."""

    episode: Episode
    frame: np.ndarray  # (H, W, 3) uint8 RGB
    t: np.ndarray  # (T,) s
    q: np.ndarray  # (T, J) rad


def read_episode(root: Path, name: str, trajectory: bool = True) -> EpisodeFiles:
    """Read an episode folder (``trajectory=False`` skips the safetensors file)."""
    import cv2
    from safetensors.numpy import load_file

    folder = Path(root) / EPISODES / name
    ep = _validate(Episode, folder / EPISODE)
    bgr = cv2.imread(str(folder / FRAME), cv2.IMREAD_COLOR)
    if bgr is None:
        raise DatasetError(f"{folder / FRAME}: missing or not a readable PNG")
    t = q = np.zeros(0)
    if trajectory:
        try:
            tensors = load_file(str(folder / TRAJECTORY))
            t, q = tensors["t"], tensors["q"]
        except Exception as e:  # safetensors raises several types for a bad or missing file
            raise DatasetError(f"{folder / TRAJECTORY}: not a readable trajectory ({e})") from e
    return EpisodeFiles(ep, np.ascontiguousarray(bgr[:, :, ::-1]), t, q)
