"""Collect demonstrations: the scripted expert on seeded, randomized scenes, recorded.

``collect("side_grasp", episodes=40)`` runs seeds ``first_seed, first_seed + 1, ...`` (seed s
demonstrates on ``objects[s % len(objects)]``), each as its bench case does: the case's chain
of skills on a fresh seeded scene, the expert proposing every key pose, one attempt, no
re-planning. It keeps an episode only when every skill of the chain succeeded as the executor
verifies it, and counts the other seeds as failures with their reason. It stops when the
dataset holds ``episodes`` kept episodes, or after ``max_seeds`` new seeds in this run.

Seeds already in the manifest (kept or failed) are skipped, so running the same command again
continues an interrupted collection, and asking for more episodes extends a dataset. The
on-disk format is in :mod:`skillgraph.demos.dataset`.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path
from typing import NamedTuple

import numpy as np

from skillgraph.bench import Case
from skillgraph.demos.card import DatasetCard, write_card
from skillgraph.demos.cases import cases_for
from skillgraph.demos.dataset import (
    Episode,
    KeyPoseRecord,
    SeedRecord,
    open_dataset,
    save_manifest,
    write_episode,
)
from skillgraph.errors import SkillGraphError


class Recorded(NamedTuple):
    """A successful episode, ready to be written."""

    episode: Episode
    frame: np.ndarray
    t: np.ndarray
    q: np.ndarray


class EpisodeFailed(Exception):
    """The expert did not demonstrate the skill on this seed; ``str(e)`` is the reason."""


EpisodeRunner = Callable[[Case, int, object, str], Recorded]


def default_dir(skill: str, robot: str) -> Path:
    """Where ``skillgraph collect`` writes by default: ``demos/<robot>/<skill>``."""
    return Path("demos") / robot / skill


def record_episode(case: Case, seed: int, profile, skill: str) -> Recorded:
    """Run ``case`` on ``seed`` with the expert and record ``skill`` (the chain's last).

    Raises:
        EpisodeFailed: a skill of the chain was refused or failed, or the run crashed.

    """
    from skillgraph import __version__
    from skillgraph.bench import case_world, execute_case
    from skillgraph.demos.recording import RecordingPolicy
    from skillgraph.policy.metadata import utc_now
    from skillgraph.runtime import Executor, ExecutorConfig
    from skillgraph.sim.expert import ExpertPolicy

    t_wall = time.perf_counter()
    recorder = RecordingPolicy(ExpertPolicy(), skill)
    world = case_world(case, profile, seed, recorder)
    try:
        recorder.attach(world)
        report = execute_case(case, world, Executor(ExecutorConfig(max_attempts=1, max_replans=0),
                                                    robot=profile))
        bad = next((n for n in report.nodes if n.status != "success"), None)
        if bad is not None:
            raise EpisodeFailed(f"{bad.invocation}: {bad.reason}")
        take = recorder.take
        if take is None:
            raise EpisodeFailed(f"{skill} never asked its policy for a key pose")
        t, q = recorder.trajectory()
        kp = take.key_pose
        h, w = take.frame.shape[:2]
        nominal = None if take.nominal is None else KeyPoseRecord(
            arm=take.nominal.arm, joint_names=take.arm_joints,
            q_rad=[float(v) for v in take.nominal.q_arm], source=take.nominal.source,
            info={k: v for k, v in take.nominal.info.items()
                  if isinstance(v, str | int | float | None)})
        ep = Episode(
            skill=skill, robot=profile.name, seed=seed, object=case.obj,
            target=None if take.target == case.obj else take.target, arm=kp.arm,
            scene=case.scene, case=case.name, chain=list(case.chain), camera=take.camera,
            frame_size=(w, h),
            key_pose=KeyPoseRecord(arm=kp.arm, joint_names=take.arm_joints,
                                   q_rad=[float(v) for v in kp.q_arm], source=kp.source,
                                   info={k: v for k, v in kp.info.items()
                                         if isinstance(v, str | int | float | None)}),
            nominal_pose=nominal, key_config=take.key_config, start_config=take.start_config,
            trajectory_joints=take.joints, trajectory_steps=len(t),
            trajectory_seconds=float(t[-1]) if len(t) else 0.0,
            sim_seconds=world.client.time_s, wall_seconds=time.perf_counter() - t_wall,
            created=utc_now(), skillgraph_version=__version__)
        return Recorded(ep, take.frame, t, q)
    except EpisodeFailed:
        raise
    except Exception as e:  # a crash is a failed episode, with its reason (as in the bench)
        raise EpisodeFailed(f"{type(e).__name__}: {e}") from e
    finally:
        world.close()


class CollectResult(NamedTuple):
    """What one ``collect`` call did, and what the dataset now holds."""

    path: Path
    card: DatasetCard
    new_ok: int  # episodes kept in this run
    new_failed: int  # seeds failed in this run
    skipped: int  # seeds already in the dataset, not run again
    wanted: int  # kept episodes asked for

    @property
    def complete(self) -> bool:
        """Whether the dataset holds the episodes asked for (else the seed budget ran out)."""
        return self.card.episodes >= self.wanted


def collect(skill: str, robot: str = "humanoid", episodes: int = 40,
            objects: list[str] | None = None, out_dir: str | Path | None = None,
            first_seed: int = 0, progress: Callable[[SeedRecord], None] | None = None,
            max_seeds: int | None = None, run_episode: EpisodeRunner | None = None
            ) -> CollectResult:
    """Collect until the dataset at ``out_dir`` holds ``episodes`` kept episodes.

    Args:
        skill: a registered skill some bench case demonstrates.
        robot: a registered robot or a path to a profile.
        episodes: kept episodes the dataset should hold (counting earlier runs').
        objects: the object mix (default: :data:`~skillgraph.demos.cases.DEFAULT_OBJECTS`).
        out_dir: the dataset folder (default ``demos/<robot>/<skill>``).
        first_seed: seeds run from here upwards, skipping those already in the dataset.
        progress: called with each new seed's record.
        max_seeds: new seeds to try at most in this run (default ``3 * episodes + 10``).
        run_episode: runs one episode (default :func:`record_episode`; tests replace it).

    Raises:
        UnknownNameError: unknown skill, robot, or an object with no case for the skill.
        DatasetError: ``out_dir`` holds something else, or another skill's dataset.

    """
    from skillgraph.registry import load_robot, skills

    if episodes < 0 or first_seed < 0:
        raise SkillGraphError(f"episodes and first_seed must be >= 0; got {episodes}, {first_seed}")
    skills.get(skill)  # unknown skill -> the registered names
    cases = cases_for(skill, objects)
    profile = load_robot(robot)
    root = Path(out_dir) if out_dir is not None else default_dir(skill, profile.name)
    manifest = open_dataset(root, skill, profile.name, [c.obj for c in cases])
    run = run_episode or record_episode
    budget = max_seeds if max_seeds is not None else 3 * episodes + 10
    new_ok = new_failed = skipped = 0
    seed = first_seed
    try:
        while len(manifest.ok) < episodes and new_ok + new_failed < budget:
            if manifest.record(seed) is not None:
                skipped += 1
                seed += 1
                continue
            case = cases[seed % len(cases)]
            try:
                rec = run(case, seed, profile, skill)
            except EpisodeFailed as e:
                entry = SeedRecord(seed=seed, object=case.obj, status="failed", reason=str(e))
                new_failed += 1
            else:
                name = write_episode(root, rec.episode, rec.frame, rec.t, rec.q)
                entry = SeedRecord(seed=seed, object=case.obj, status="ok", episode=name)
                new_ok += 1
            manifest.add(entry)
            save_manifest(root, manifest)
            if progress is not None:
                progress(entry)
            seed += 1
    finally:
        card = write_card(root, manifest)
    return CollectResult(root, card, new_ok, new_failed, skipped, episodes)
