"""Evaluating an LGSS planner on the labelled scene set: localisation, masks, skill choice, latency.

For each labelled target of each scene (:mod:`skillgraph_planners.scenes`) the planner gets the
request a user would make and the rendered frame, and is scored on:

* localisation: its box for the target against the segmentation buffer's box, IoU >= 0.5;
* the mask: IoU of its mask against the buffer's mask (mean over targets: mIoU);
* ``Acc_s``: the skill it chose for the target equals the correct one (for a target no skill can
  pick up, the correct answer is a refusal);
* latency: the median time of each stage the plans record (parse, look, ground, segment, ...).

Requests: "Pick up the X" for things to grasp, "Give me the X" for the hand (scored on the
deliver node), "Pour water into the cup" (or "Pour the X into the cup" with no bottle) for the cup
(scored on the pour node). ``ablation="semantic"`` runs the planner's semantic-only variant (the
skill from the object's name, no geometry): the gap to the full planner is the paper's Table 1 gap.

Python twin of ``skillgraph eval-planner``::

    report = evaluate("rule_based", split="heldout", scenes=300)
    print(report.overall.acc_s)
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Literal

import numpy as np
from pydantic import BaseModel
from skillgraph_planners.scenes import LabelledScene, Split, Target, labelled_scenes

from skillgraph import PlanningContext, PlanningError, SkillGraphError, planners
from skillgraph.perception import iou, mask_iou

Ablation = Literal["none", "semantic"]
GRASPED = ("can", "can (side blocked)", "crushed can", "tissue", "bottle")


class TargetResult(BaseModel):
    seed: int
    name: str
    cls: str
    instruction: str
    expected: str | None  # the correct skill; None: a refusal is correct
    chosen: str | None  # what the planner chose; None: it refused or failed
    box_iou: float | None  # None when the planner gave no box
    mask_iou: float | None
    correct: bool
    error: str = ""
    seconds: float = 0.0
    timings: dict[str, float] = {}


class Row(BaseModel):
    cls: str
    targets: int
    localised: float  # share with box IoU >= 0.5 (targets a skill exists for)
    miou: float
    acc_s: float


class EvalReport(BaseModel):
    planner: str
    ablation: Ablation
    split: str
    seeds: tuple[int, int]  # first, last
    scenes: int
    rows: list[Row]  # per class
    overall: Row
    latency_ms: dict[str, float]  # median per stage, and "total"
    results: list[TargetResult]


def make_planner(name: str, ablation: Ablation = "none"):
    """A registered planner; for the semantic ablation, its ``geometry=False`` variant."""
    planner = planners.get(name)()
    if ablation == "semantic":
        parts = getattr(planner, "planners", [planner])  # a FallbackPlanner: every planner in it
        if not all(
            hasattr(p, "config") and "geometry" in type(p.config).model_fields for p in parts
        ):
            raise SkillGraphError(
                f"planner {name!r} has no semantic-only ablation "
                "(its config has no 'geometry' switch)"
            )
        for p in parts:
            p.config = p.config.model_copy(update={"geometry": False})
    return planner


def _requests(scene: LabelledScene) -> list[tuple[Target, str, str, str]]:
    """(target, instruction, node param naming the target, param value) for every target."""
    graspable = sorted(
        (t for t in scene.targets if t.cls in GRASPED and t.skill is not None),
        key=lambda t: -t.pixels,
    )  # the most visible one carries the hand's and cup's request
    out = []
    for t in scene.targets:
        if t.cls in GRASPED:
            out.append((t, f"Pick up the {t.name}", "obj", t.name))
        elif t.cls == "hand" and graspable:
            out.append((t, f"Give me the {graspable[0].name}", "to", t.name))
        elif t.cls == "cup" and graspable:
            bottle = next((g for g in graspable if g.cls == "bottle"), None)
            ask = (
                "Pour water into the cup"
                if bottle
                else f"Pour the {graspable[0].name} into the cup"
            )
            out.append((t, ask, "into", t.name))
    return out


def _skill_for(plan, key: str, name: str) -> str | None:
    for node in plan.graph.nodes():
        if node.params.get(key) == name:
            return node.skill
    return None


def evaluate_scene(planner, scene: LabelledScene) -> list[TargetResult]:
    out = []
    for target, ask, key, value in _requests(scene):
        t0 = time.perf_counter()
        try:
            plan = planner.plan(ask, scene.observation, PlanningContext())
        except PlanningError as e:
            seconds = time.perf_counter() - t0
            # localisation is scored on what it perceived even when it then refused
            p = getattr(e, "percepts", {}).get(target.name)
            out.append(
                TargetResult(
                    seed=scene.seed,
                    name=target.name,
                    cls=target.cls,
                    instruction=ask,
                    expected=target.skill,
                    chosen=None,
                    box_iou=iou(p.box, target.box) if p else None,
                    mask_iou=mask_iou(p.mask, target.mask) if p is not None and p.mask is not None else None,
                    correct=target.skill is None and "no registered skill" in str(e),
                    error=str(e),
                    seconds=seconds,
                )
            )
            continue
        chosen = _skill_for(plan, key, value)
        p = plan.percepts.get(target.name)
        box_iou = iou(p.box, target.box) if p else None
        m_iou = mask_iou(p.mask, target.mask) if p is not None and p.mask is not None else None
        out.append(
            TargetResult(
                seed=scene.seed,
                name=target.name,
                cls=target.cls,
                instruction=ask,
                expected=target.skill,
                chosen=chosen,
                box_iou=box_iou,
                mask_iou=m_iou,
                correct=chosen == target.skill,
                seconds=plan.seconds,
                timings=plan.timings,
            )
        )
    return out


def _row(cls: str, rs: list[TargetResult]) -> Row:
    located = [r for r in rs if r.expected is not None]
    return Row(
        cls=cls,
        targets=len(rs),
        localised=float(np.mean([(r.box_iou or 0.0) >= 0.5 for r in located]))
        if located
        else float("nan"),
        miou=float(np.mean([r.mask_iou or 0.0 for r in located])) if located else float("nan"),
        acc_s=float(np.mean([r.correct for r in rs])) if rs else float("nan"),
    )


def summarize(
    results: list[TargetResult], planner: str, ablation: Ablation, split: str, seeds: range
) -> EvalReport:
    classes = sorted({r.cls for r in results})
    stages = sorted({k for r in results for k in r.timings})
    latency = {
        k: 1000 * float(np.median([r.timings[k] for r in results if k in r.timings]))
        for k in stages
    }
    if results:
        latency["total"] = 1000 * float(np.median([r.seconds for r in results]))
    return EvalReport(
        planner=planner,
        ablation=ablation,
        split=split,
        seeds=(seeds[0], seeds[-1]),
        scenes=len(seeds),
        rows=[_row(c, [r for r in results if r.cls == c]) for c in classes],
        overall=_row("overall", results),
        latency_ms=latency,
        results=results,
    )


def evaluate(
    planner: str = "rule_based",
    split: Split = "heldout",
    scenes: int = 300,
    ablation: Ablation = "none",
    robot: str = "humanoid",
    progress: Callable[[int], None] | None = None,
) -> EvalReport:
    """Run ``planner`` over the first ``scenes`` labelled scenes of ``split``."""
    from skillgraph_planners.scenes import split_seeds

    from skillgraph.registry import load_robot

    p = make_planner(planner, ablation)
    profile = load_robot(robot)
    results: list[TargetResult] = []
    for scene in labelled_scenes(split, scenes, profile):
        results += evaluate_scene(p, scene)
        if progress:
            progress(1)
    return summarize(results, planner, ablation, split, split_seeds(split, scenes))


def bench_latency(frames: int = 20, split: Split = "train", robot: str = "humanoid") -> dict:
    """Rule-based planning time per 640x480 frame ("I want ..." for a visible can), median, with
    the time to render that frame as the baseline measured in the same process.
    """
    from skillgraph.registry import load_robot

    profile = load_robot(robot)
    planner = make_planner("rule_based")
    plan_s, render_s = [], []
    for scene in labelled_scenes(split, frames, profile):
        ask = next((f"Pick up the {t.name}" for t in scene.targets if t.cls in GRASPED), None)
        if ask is None:
            continue
        for _ in range(3):
            t0 = time.perf_counter()
            try:
                planner.plan(ask, scene.observation, PlanningContext())
            except PlanningError:
                pass
            plan_s.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        import cv2  # the baseline: one full-frame colour conversion, the cheapest whole-frame step

        cv2.cvtColor(scene.observation.rgb, cv2.COLOR_RGB2HSV)
        render_s.append(time.perf_counter() - t0)
    return {
        "stage": "plan (rule-based, 640x480, per frame)",
        "seconds": float(np.median(plan_s)),
        "baseline": "RGB->HSV of the frame",
        "baseline_s": float(np.median(render_s)),
        "note": f"{len(plan_s)} plans over {frames} labelled frames; target < 20 ms",
    }
