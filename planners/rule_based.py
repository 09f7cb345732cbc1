"""The rule-based geometric planner (LGSS without a VLM): honest perception on the rendered pixels.

Steps, each recorded in the plan's trace (and timed in ``plan.timings``):

1. ``parse`` the request into target phrases and a goal (deliver, pour, pick, put);
2. ``look``: find every object the vocabulary knows by colour and contour, and every other
   coloured region (unnamed things are obstacles, never targets);
3. ``ground`` each phrase: resolve it to exactly one object (none -> say what is visible; several
   -> list them), or to every match for "all the cans";
4. ``segment`` the target (its colour region, or GrabCut from its box);
5. ``shape``: read its geometry (metric height and width on the table plane, solidity, an opening
   at the top) -> shape category with a confidence;
6. ``approach``: is anything within reach of the fingers beside it, in front of it, above it;
7. ``score`` every registered skill by geometric fit and feasibility, weighted by the shape's
   confidence (:mod:`skillgraph_planners.scoring`), and ``choose`` the best; the other feasible
   ones become the node's alternatives;
8. the goal: a skill whose declared effects reach it (``Delivered`` for a delivery, ``Poured``
   for a pour, then ``OnTable`` to put the bottle back down), found by regression over the
   registered skills; ``Inside`` for "put X in Y" (the container grounded and its opening seen
   first; refused with what was planned when no registered skill has that effect);
9. ``graph``: grasp -> goal, per target, in the order asked.

``RuleBasedConfig(geometry=False)`` is the semantic-only ablation (the paper's Table 1 baseline):
the shape comes from the object's name (a can is a cylinder) and the approaches are assumed
clear, so the skill follows from the name alone.
"""

from __future__ import annotations

import os
import time
from contextlib import contextmanager
from typing import Literal

import cv2
import numpy as np
from pydantic import BaseModel, Field, ValidationError
from skillgraph_planners import request as req
from skillgraph_planners.perceive import (
    ApproachConfig,
    LookConfig,
    Seen,
    approaches,
    base_hidden,
    look,
    occluders,
)
from skillgraph_planners.scoring import score_skills
from skillgraph_planners.vocabulary import VOCABULARY, Entry, match

from skillgraph import (
    AmbiguousTargetError,
    BackendError,
    ApproachClear,
    Delivered,
    HandEmpty,
    Holding,
    Inside,
    ObjectNotFoundError,
    OnTable,
    Percept,
    Plan,
    Planner,
    PlanningContext,
    PlanningError,
    Poured,
    Present,
    Shaken,
    ShapeIs,
    SkillGraph,
    SkillGraphError,
    State,
    TraceStep,
    Upright,
    skills,
)
from skillgraph.perception import ColourDetector, GrabCutSegmenter, classify, describe, opening


class RuleBasedConfig(BaseModel):
    # Approaches (m): see perceive.ApproachConfig
    side_clearance_m: float = 0.10
    corridor_half_width_m: float = 0.07
    corridor_length_m: float = 0.16
    top_clearance_m: float = 0.05
    shared_reach_m: float = 0.10  # |y| of the middle strip both arms reach
    # For a delivery, how far past the middle (m) the arm on the recipient's side tries first: a
    # direct grasp skips the pass (put down, taken by the other hand), the step that fails most.
    # Where that arm cannot reach, the kinematic check refuses it before anything moves and the
    # re-plan takes the near arm and the pass. None: everywhere on the table.
    direct_reach_m: float | None = 0.30
    fit_share: float = 0.6  # a thing put into a container is at most this share of its opening
    # Perception
    segmenter: Literal["colour", "grabcut"] = "colour"  # the target's mask: its colour region, or
    # GrabCut seeded by it
    # who finds the named objects: the colour models (no weights), or a YOLOv8-seg model
    # (skillgraph.perception.yolo; needs ultralytics and a weights file); from the environment
    # (SKILLGRAPH_DETECTOR, SKILLGRAPH_YOLO_WEIGHTS) unless given
    detector: Literal["colour", "yolo"] = Field(
        default_factory=lambda: os.environ.get("SKILLGRAPH_DETECTOR", "colour") or "colour",
        validate_default=True)
    yolo_weights: str | None = Field(default_factory=lambda: os.environ.get("SKILLGRAPH_YOLO_WEIGHTS"))
    yolo_confidence: float = 0.25
    look: LookConfig = LookConfig()
    # shape confidence factor for an object partly hidden by another (its cut edges are already
    # left out of the outline measures, so by default no further discount)
    occluded_confidence: float = 1.0
    # a partly hidden object measured low (thin_flat or crushed): its name's typical shape decides
    # between the two when that is one of them (see RuleBasedPlanner._low_shape_from_name)
    hidden_low_shape_from_name: bool = True
    hidden_low_shape_confidence: float = 0.9
    # an object whose lowest visible edge lies mostly along something in front of it (a can
    # behind a block shows only its top): its height and outline are not its own, so it takes its
    # name's typical shape, unsure (a skill that does not depend on the shape wins the grasp; a
    # cup behind a bottle is still something to pour into)
    base_hidden_share: float = 0.5
    base_hidden_confidence: float = 0.5
    # Ablation: False = semantic only (shape from the name, approaches assumed clear)
    geometry: bool = True

    def approach(self) -> ApproachConfig:
        return ApproachConfig(**self.model_dump(include=set(ApproachConfig.model_fields)))


class StageClock:
    def __init__(self) -> None:
        self.seconds: dict[str, float] = {}

    @contextmanager
    def stage(self, name: str):
        t0 = time.perf_counter()
        try:
            yield
        finally:
            self.seconds[name] = self.seconds.get(name, 0.0) + time.perf_counter() - t0


class RuleBasedPlanner(Planner):
    """LGSS's rule-based geometric fallback: colour + contour grounding, geometric skill rules."""

    name = "rule_based"

    def __init__(self, config: RuleBasedConfig | None = None, vocabulary: list[Entry] = VOCABULARY):
        if config is None:
            try:
                config = RuleBasedConfig()
            except ValidationError:  # only the environment can make the defaults invalid
                raise BackendError(
                    f"SKILLGRAPH_DETECTOR={os.environ.get('SKILLGRAPH_DETECTOR')!r}: "
                    "expected 'colour' or 'yolo'") from None
        self.config = config
        self.vocabulary = vocabulary
        self.detector, self.segmenter = ColourDetector(), GrabCutSegmenter()
        self.learned = None
        if self.config.detector == "yolo":
            if not self.config.yolo_weights:
                raise BackendError("the yolo detector needs a weights file: set "
                                   "SKILLGRAPH_YOLO_WEIGHTS=/path/to/yolov8-seg.pt")
            from skillgraph.perception.yolo import YoloSegDetector

            self.learned = YoloSegDetector(self.config.yolo_weights, self.config.yolo_confidence)

    # -- the plan --------------------------------------------------------------------------------

    def plan(self, instruction: str, observation, context: PlanningContext) -> Plan:
        percepts: dict[str, Percept] = {}
        try:
            return self._plan(instruction, observation, context, percepts)
        except PlanningError as e:
            e.percepts = percepts  # what it had perceived when it gave up (for evaluation)
            raise

    def _plan(self, instruction: str, observation, context: PlanningContext, percepts: dict) -> Plan:
        t0 = time.perf_counter()
        clock, trace = StageClock(), []
        if observation.rgb is None:
            raise PlanningError(
                "the rule-based planner needs a camera frame; the observation has none"
            )
        with clock.stage("parse"):
            try:
                request = req.parse(instruction)
            except ValueError as e:
                raise PlanningError(str(e)) from None
        trace.append(
            TraceStep(
                step="parse",
                detail=f"goal {request.goal}; "
                + ("every " if request.every else "")
                + f"targets {request.targets}"
                + (f"; into {request.into}" if request.into else ""),
                data={"goal": request.goal, "targets": request.targets, "every": request.every},
            )
        )
        with clock.stage("look"):
            seen = self.look(observation)
        trace.append(
            TraceStep(
                step="look",
                detail="visible: "
                + (", ".join(f"{s.name} at {list(s.box)}" for s in seen) or "nothing I know"),
            )
        )
        g = SkillGraph()
        prev: str | None = None
        targets: list[str] = []
        planned: list[str] = []
        into = None
        if request.goal == "put":  # the container first: without it there is nothing to plan
            into = self._container(request, seen, observation, context, trace, clock, percepts)
        if request.goal == "shake":
            targets.append(self._shake(g, seen, observation, context, trace, clock, percepts))
        for phrase in request.targets if request.goal != "shake" else ():
            with clock.stage("ground"):
                found = self._ground(phrase, seen, context, trace, every=request.every)
            for target in found:
                obj = target.name
                targets.append(obj)
                if request.goal == "deliver" and Delivered(obj, request.recipient) in context.state:
                    trace.append(TraceStep(step="skip", detail=f"{obj} was already delivered"))
                    continue
                if into is not None and Inside(obj, into[0]) in context.state:
                    trace.append(TraceStep(step="skip", detail=f"{obj} is already in the {into[0]}"))
                    continue
                hand = next((s for s in seen if s.recipient), None)
                if request.goal == "deliver" and hand is None:
                    raise PlanningError(f"I see no hand to give the {obj} to")
                if request.goal == "deliver":
                    percepts[hand.name] = Percept(hand.name, hand.box, hand.mask, "hand")
                prev = self._fetch(
                    g,
                    prev,
                    target,
                    seen,
                    observation,
                    context,
                    trace,
                    clock,
                    percepts,
                    recipient=hand if request.goal == "deliver" else None,
                )
                arm = self._holding_arm(g, prev, obj)
                planned.append(f"{obj}: {g.node(prev).skill}" if prev else obj)
                if request.goal == "deliver":
                    prev = self._goal(
                        g,
                        prev,
                        Delivered(obj, hand.name),
                        obj,
                        arm,
                        {"to": hand.name},
                        State({Present(hand.name)}),
                        trace,
                    )
                elif request.goal == "put":
                    name, facts, opening_m = into
                    self._fits(target, observation, name, opening_m, planned)
                    prev = self._goal(g, prev, Inside(obj, name), obj, arm, {"into": name},
                                      facts, trace, so_far=planned)
                elif request.goal == "pour":
                    prev = self._pour(
                        g,
                        prev,
                        obj,
                        arm,
                        request,
                        seen,
                        observation,
                        context,
                        trace,
                        clock,
                        percepts,
                    )
        if len(g) == 0:
            raise PlanningError(f"nothing left to do for {instruction!r}: it is already done")
        trace.append(TraceStep(step="graph", detail=repr(g)))
        confidence = min(
            [t.data.get("confidence", 1.0) for t in trace if t.step == "choose"] or [1.0]
        )
        return Plan(
            graph=g,
            trace=trace,
            confidence=confidence,
            planner=self.name,
            target=targets[0] if targets else None,
            seconds=time.perf_counter() - t0,
            timings=clock.seconds,
            percepts=percepts,
        )

    def look(self, obs) -> list[Seen]:
        """Every vocabulary object visible, and every unnamed coloured region (an obstacle)."""
        return look(obs, self.vocabulary, self.detector, self.config.look, learned=self.learned)

    # -- grounding ---------------------------------------------------------------------------------

    def _ground(
        self,
        phrase: str,
        seen: list[Seen],
        context: PlanningContext,
        trace: list[TraceStep],
        every: bool = False,
    ) -> list[Seen]:
        visible = sorted({s.name for s in seen if s.entry is not None})
        meant = {e.name for e in match(phrase, self.vocabulary)}
        cands = [s for s in seen if s.name in meant]
        if not cands:
            raise ObjectNotFoundError(phrase, visible)
        names = sorted({s.name for s in cands})
        if every:
            chosen = [max((s for s in cands if s.name == n), key=lambda s: s.score) for n in names]
        else:
            if len(names) > 1:
                if context.pick not in names:
                    raise AmbiguousTargetError(phrase, names)
                cands = [s for s in cands if s.name == context.pick]
            chosen = [max(cands, key=lambda s: s.score)]
        for best in chosen:
            colour = best.entry.colour.name if best.entry else "?"
            trace.append(
                TraceStep(
                    step="ground",
                    detail=f"{phrase!r} -> {best.name}, box {list(best.box)} "
                    f"(colour {colour}, score {best.score:.2f})",
                    data={"object": best.name, "box": list(best.box)},
                )
            )
        return chosen

    # -- one object: segment, shape, approaches, score, choose ---------------------------------------

    def _percept(
        self, target: Seen, obs, trace: list[TraceStep], clock: StageClock, seen: list[Seen] = ()
    ):
        """Segment the target and read its shape: (descriptors, shape verdict, mask)."""
        obj = target.name
        with clock.stage("segment"):
            hidden = occluders(target, seen) if self.config.geometry else []
            zone = None
            if hidden:  # where its outline is the edge of something in front of it
                front = np.logical_or.reduce([s.mask for s in seen if s.name in hidden])
                k = 2 * self.config.look.unknown_margin_px + 7
                zone = cv2.dilate(front.astype(np.uint8), np.ones((k, k), np.uint8)) > 0
            mask = target.mask
            if self.config.segmenter == "grabcut":
                cut = self.segmenter.segment(obs.rgb, target.box, prior=target.mask)
                if (
                    cut.sum() >= 0.5 * target.mask.sum()
                ):  # else GrabCut lost it: keep the colour region
                    mask = cut
            desc = describe(mask, obs.camera_model, obs.table_z, ignore=zone)
        trace.append(
            TraceStep(
                step="segment",
                detail=f"{obj}: mask of {int(mask.sum())} px, box {list(desc.box)}",
                data={"mask_px": int(mask.sum()), "box": list(desc.box)},
            )
        )
        with clock.stage("shape"):
            if self.config.geometry:
                hollow, why_hollow = opening(obs.rgb, mask)
                verdict = classify(desc, skin_like=target.recipient, hollow=hollow)
                reasons = verdict.reasons + ([why_hollow] if hollow else [])
                verdict = verdict._replace(reasons=reasons)
                if hidden:
                    verdict = verdict._replace(
                        confidence=verdict.confidence * self.config.occluded_confidence,
                        reasons=verdict.reasons
                        + [
                            f"partly hidden by {', '.join(hidden)}: the edges it cuts are not "
                            "the object's own and were left out"
                        ],
                    )
                    share = base_hidden(mask, zone)
                    if share >= self.config.base_hidden_share:
                        # its measures are not its own: the name's typical shape, unsure
                        typical = target.entry.typical_shape if target.entry else verdict.shape
                        verdict = verdict._replace(
                            shape=typical,
                            confidence=verdict.confidence * self.config.base_hidden_confidence,
                            reasons=verdict.reasons
                            + [
                                f"its lowest edge ({share:.0%} of it) is the top of what stands "
                                "in front: its base is hidden, so its height and outline are not "
                                f"its own; by its name, an unsure {typical}"
                            ],
                        )
                    verdict = self._low_shape_from_name(target, verdict)
            else:
                shape = target.entry.typical_shape if target.entry else "unknown"
                verdict = classify(desc)._replace(
                    shape=shape,
                    confidence=1.0,
                    reasons=[
                        f"semantic only: a {target.entry.category if target.entry else 'thing'} is {shape}"
                    ],
                )
        trace.append(
            TraceStep(
                step="shape",
                detail=f"{obj} is {verdict.shape}: " + "; ".join(verdict.reasons),
                data={
                    "shape": verdict.shape,
                    "confidence": verdict.confidence,
                    "height_m": desc.height_m,
                    "width_m": desc.width_m,
                },
            )
        )
        return desc, verdict, mask

    def _low_shape_from_name(self, target: Seen, verdict):
        """A partly hidden object measured low: which low shape it is, from its name.

        Behind something, an object's outline is mostly the edge of what stands in front, and its
        nearest visible pixels are not its base, so neither the outline (straight sheet or ragged
        crumple) nor the height tells a flat thing from a crushed one. The geometry still says it
        is low (neither upright nor open); when the name's typical shape is one of the two low
        shapes (a tissue: thin_flat), it decides between them. A name whose typical shape is not
        low (a coke is a can, typically upright) changes nothing: the geometry saw it crushed.
        """
        low = ("thin_flat", "crushed")
        typical = target.entry.typical_shape if target.entry else None
        if not self.config.hidden_low_shape_from_name:
            return verdict
        if verdict.shape not in low or typical not in low:
            return verdict
        return verdict._replace(
            shape=typical,
            confidence=self.config.hidden_low_shape_confidence,
            reasons=verdict.reasons
            + [f"too hidden to tell a flat from a crushed outline: a {target.name} is {typical}"],
        )

    def _fetch(
        self,
        g: SkillGraph,
        prev: str | None,
        target: Seen,
        seen: list[Seen],
        obs,
        context: PlanningContext,
        trace: list[TraceStep],
        clock: StageClock,
        percepts: dict,
        recipient: Seen | None = None,
    ) -> str | None:
        """Add the grasp node for ``target`` (unless already held); return the last node id."""
        obj = target.name
        held = [p for p in context.state if isinstance(p, Holding) and p.obj == obj]
        if held:
            arm = held[0].arm
            trace.append(
                TraceStep(step="skip", detail=f"already holding {obj} in the {arm} hand")
            )
            # re-planning after a failed pass: the hand that holds it may not reach the recipient
            recipient_y = self._recipient_y(recipient, obs)
            taker = None if recipient_y is None else ("right" if recipient_y <= 0 else "left")
            if taker is None or taker == arm:
                if not self._delivery_refused(obj, arm, context):
                    return prev
                # no way to the recipient from how the hand holds it (forearm into the human
                # fingers on every route, "Hand me the squashed Coke" seed 12): put it down and
                # take it again, from where the hand comes to it next
                trace.append(TraceStep(step="recover", detail=(
                    f"the {arm} hand's delivery of the {obj} was refused as it holds it: it puts "
                    f"the {obj} down in the middle and takes it again")))
                taker = arm
            return self._pass(g, prev, obj, arm, taker, self._regrasp(obj, taker, context.state),
                              trace)
        desc, verdict, mask = self._percept(target, obs, trace, clock, seen)
        percepts[obj] = Percept(obj, desc.box, mask, verdict.shape,
                                desc.foot_xy_m if desc.on_table else None)
        with clock.stage("approach"):
            if self.config.geometry:
                foot = desc.foot_xy_m if desc.on_table else None
                side, top, why = approaches(target, foot, seen, self.config.approach(), obs)
            else:
                side, top, why = True, True, "semantic only: approaches not checked"
        trace.append(TraceStep(step="approach", detail=why, data={"side": side, "top": top}))
        recipient_y = self._recipient_y(recipient, obs)
        failed = [f for f in context.failed if f.invocation.params.get("obj") == obj]
        arm = self._choose_arm(desc, context.state, g, recipient_y,
                               tried={f.invocation.params.get("arm") for f in failed})
        if failed and any(f.invocation.params.get("arm") != arm for f in failed):
            trace.append(TraceStep(step="recover", detail=(
                f"the {obj} was tried with the other arm and failed: the {arm} arm now")))
        with clock.stage("score"):
            facts = self._perceived(obj, desc, verdict.shape, side, top, arm, context.state)
            # what failed with this arm (another arm may still do it)
            excluded = {f.invocation.skill for f in failed
                        if f.invocation.params.get("arm", arm) == arm}
            scores = score_skills(obj, arm, facts, verdict.confidence, excluded)
        grasps = [s for s in scores if s.applicable]
        others = [s.skill for s in scores if not s.applicable]
        trace.append(
            TraceStep(
                step="score",
                detail=f"{obj}, {arm} arm: "
                + "; ".join(s.line() for s in grasps)
                + (f"; ({', '.join(others)}: not for picking up)" if others else ""),
                data={"object": obj, "scores": [s._asdict() for s in scores]},
            )
        )
        ranked = [s for s in scores if s.feasible]
        if not ranked:
            raise PlanningError(
                f"no registered skill can pick up the {obj} ({verdict.shape}, side "
                f"{'clear' if side else 'blocked'}, top {'clear' if top else 'blocked'})"
                + (f"; already failed: {', '.join(sorted(excluded))}" if excluded else "")
            )
        best, rest = ranked[0], ranked[1:]
        trace.append(
            TraceStep(
                step="choose",
                detail=f"{best.skill} for the {obj} (score {best.score:.2f})"
                + (
                    "; else " + ", ".join(f"{s.skill} ({s.score:.2f})" for s in rest)
                    if rest
                    else ""
                )
                + (f"; not {', '.join(sorted(excluded))}, which failed" if excluded else ""),
                data={
                    "skill": best.skill,
                    "object": obj,
                    "confidence": round(best.score, 3),
                    "alternatives": [s.skill for s in rest],
                },
            )
        )
        alternatives = [(s.skill, {"obj": obj, "arm": arm}) for s in rest]
        y = desc.foot_xy_m[1] if desc.on_table else 0.0
        near = "right" if y <= 0 else "left"
        if recipient_y is not None and arm != near and abs(y) > self.config.shared_reach_m:
            trace.append(TraceStep(step="reach", detail=(
                f"the {obj} is on the {near} side, the recipient on the {arm}: the {arm} arm "
                f"reaches across; if it cannot (refused or failed), the {near} arm takes it and "
                "passes it over")))
        other = "left" if arm == "right" else "right"
        middle = desc.on_table and abs(y) <= self.config.shared_reach_m
        free = not context.state or HandEmpty(other) in context.state
        if recipient_y is None and middle and free:  # both arms reach: the other one may fit
            alternatives.insert(0, (best.skill, {"obj": obj, "arm": other}))
        node = g.add(best.skill, {"obj": obj, "arm": arm}, alternatives=alternatives,
                     after=[prev] if prev else [])
        taker = None if recipient_y is None else ("right" if recipient_y <= 0 else "left")
        if taker is None or taker == arm:
            return node
        return self._pass(g, node, obj, arm, taker, best.skill, trace)

    @staticmethod
    def _delivery_refused(obj: str, arm: str, context: PlanningContext) -> bool:
        """Whether a delivery of ``obj`` by ``arm`` (a skill whose declared effects give
        ``Delivered``, as the goal's regression finds it) was refused before moving since the
        object last moved (the executor forgets the failures of an object a node has moved)."""
        def delivers(f) -> bool:
            skill = skills.get(f.invocation.skill)
            try:
                add = skill.effects(skill.params(f.invocation.params)).add
            except SkillGraphError:
                return False
            return any(isinstance(p, Delivered) and p.obj == obj for p in add)

        return any(f.refused and f.invocation.params.get("obj") == obj
                   and f.invocation.params.get("arm") == arm and delivers(f)
                   for f in context.failed)

    @staticmethod
    def _regrasp(obj: str, arm: str, state: State) -> str:
        """The grasp ``arm`` takes a held ``obj`` with once it is put down for a pass: the best
        skill for its known shape standing on the table with both approaches clear (what the
        place promises)."""
        shape = next((p.shape for p in state if isinstance(p, ShapeIs) and p.obj == obj),
                     "unknown")
        facts = {ShapeIs(obj, shape), OnTable(obj), HandEmpty(arm), Present("hand"),
                 ApproachClear(obj, "side"), ApproachClear(obj, "top")}
        if shape == "cylindrical":
            facts.add(Upright(obj))
        ranked = [s for s in score_skills(obj, arm, State(facts), 1.0) if s.feasible]
        if not ranked:
            raise PlanningError(f"no registered skill can take the {obj} ({shape}) back up "
                                f"with the {arm} hand after passing it over")
        return ranked[0].skill

    def _pass(self, g: SkillGraph, prev: str | None, obj: str, arm: str, taker: str, grasp: str,
              trace: list[TraceStep]) -> str:
        """The arm that reaches the object is not the one that reaches the recipient: put the
        object down in the middle, where both arms reach, and take it with the other hand (with
        the same hand, ``taker == arm``: a regrasp)."""
        if "place" not in skills.names():
            trace.append(TraceStep(step="note", detail=(
                f"the {arm} arm holds the {obj} but no registered 'place' skill can put it down "
                f"for the {taker} hand to take")))
            return prev
        if taker != arm:
            trace.append(TraceStep(step="pass", detail=(
                f"the recipient is on the {taker} side: the {arm} hand puts the {obj} down in "
                f"the middle, the {taker} hand takes it"), data={"from": arm, "to": taker}))
        approach = getattr(skills.get(grasp), "approach", "side")  # what the second grasp needs
        put = g.add("place", {"obj": obj, "arm": arm, "region": "middle", "toward": taker,
                              "approach": approach, "then": grasp}, after=[prev] if prev else [])
        return g.add(grasp, {"obj": obj, "arm": taker}, after=[put])

    # -- goals ---------------------------------------------------------------------------------------

    def _goal(
        self,
        g: SkillGraph,
        prev: str | None,
        goal,
        obj: str,
        arm: str,
        extra: dict,
        facts: State,
        trace: list[TraceStep],
        so_far: list[str] = (),
    ) -> str:
        """Add the node of a registered skill whose effects give ``goal`` (regression);
        ``so_far``: what was planned before, for the refusal's message."""
        facts = State([*facts, Holding(arm, obj)])
        tried = []
        for name in skills.names():
            skill = skills.get(name)
            fields = skill.Params.model_fields
            raw = {k: v for k, v in {"obj": obj, "arm": arm, **extra}.items() if k in fields}
            try:
                p = skill.params(raw)
            except SkillGraphError:
                continue
            if goal not in skill.effects(p).add:
                continue
            unmet = [str(lit) for lit in skill.preconditions(p) if not facts.holds(lit)]
            if unmet:
                tried.append(f"{name} (unmet: {', '.join(unmet)})")
                continue
            trace.append(
                TraceStep(
                    step="goal", detail=f"{goal} by {name}", data={"skill": name, "goal": str(goal)}
                )
            )
            return g.add(
                name, raw, after=[prev] if prev else [], data={prev: "obj"} if prev else None
            )
        raise PlanningError(
            f"no registered skill can make {goal} true" + (f": {'; '.join(tried)}" if tried else "")
            + (f"; planned so far: {', '.join(so_far)}" if so_far else "")
        )

    def _shake(self, g, seen, obs, context, trace, clock, percepts) -> str:
        """Plan a handshake: the offered hand, taken by the arm on its side (the other when
        that one is full, or when it failed already); return the hand's name."""
        with clock.stage("ground"):
            hand = self._ground("hand", seen, context, trace)[0]
        percepts[hand.name] = Percept(hand.name, hand.box, hand.mask, "hand")
        y = self._recipient_y(hand, obs)
        arm = "right" if y is None or y <= 0 else "left"
        other = "left" if arm == "right" else "right"
        state = context.state
        if state and HandEmpty(arm) not in state and HandEmpty(other) in state:
            arm = other
        # re-planning after a failed handshake: the other arm, once
        tried = {f.invocation.params.get("arm") for f in context.failed
                 if f.invocation.skill == "handshake" and f.invocation.params.get("obj") == hand.name}
        if arm in tried:
            if other in tried:
                raise PlanningError(f"the handshake failed with both arms; the {hand.name} may "
                                    "not be offered for one (upright, thumb up)")
            arm = other
        side = "" if y is None else f" (y {y:+.2f} m)"
        trace.append(TraceStep(step="choose", data={"object": hand.name, "arm": arm},
                               detail=f"shake the {hand.name} with the {arm} hand (its side{side})"))
        empty = not context.state or HandEmpty(arm) in context.state
        facts = State({Present(hand.name), ShapeIs(hand.name, "hand"),
                       *([HandEmpty(arm)] if empty else [])})
        self._goal(g, None, Shaken(hand.name, arm), hand.name, arm, {}, facts, trace)
        return hand.name

    def _pour(self, g, prev, obj, arm, request, seen, obs, context, trace, clock, percepts) -> str:
        with clock.stage("ground"):
            into = self._ground(request.into or "cup", seen, context, trace)[0]
        _, verdict, mask = self._percept(into, obs, trace, clock, seen)
        percepts[into.name] = Percept(into.name, into.box, mask, verdict.shape)
        if Poured(obj, into.name) in context.state:
            trace.append(
                TraceStep(step="skip", detail=f"the {obj} was already poured into the {into.name}")
            )
            return prev
        facts = State({Present(into.name), ShapeIs(into.name, verdict.shape)})
        node = self._goal(
            g, prev, Poured(obj, into.name), obj, arm, {"into": into.name}, facts, trace
        )
        return self._put_down(g, node, obj, arm, trace)

    def _put_down(self, g: SkillGraph, prev: str, obj: str, arm: str, trace: list[TraceStep]) -> str:
        """After pouring, put the container back on the table: a registered skill whose effects
        give ``OnTable(obj)`` from holding it; if there is none, say so and leave it held."""
        try:
            return self._goal(g, prev, OnTable(obj), obj, arm, {}, State(), trace)
        except PlanningError:
            trace.append(TraceStep(step="note", detail=(
                f"no registered skill puts a held object back on the table, so the {obj} stays in "
                f"the {arm} hand after pouring")))
            return prev

    def _container(self, request, seen, obs, context, trace, clock, percepts):
        """ "Put X in Y": ground Y and read its shape; (its name, the facts a skill putting
        things into it may rely on). Y must be in view: a container nowhere to be seen is
        refused before anything is planned."""
        visible = sorted({s.name for s in seen if s.entry is not None})
        meant = {e.name for e in match(request.into or "", self.vocabulary)}
        if not any(s.name in meant for s in seen):
            raise ObjectNotFoundError(request.into or "container", visible)
        with clock.stage("ground"):
            into = self._ground(request.into, seen, context, trace)[0]
        desc, verdict, mask = self._percept(into, obs, trace, clock, seen)
        percepts[into.name] = Percept(into.name, into.box, mask, verdict.shape)
        facts = State({Present(into.name), ShapeIs(into.name, verdict.shape)})
        return into.name, facts, desc.width_m if desc.on_table else float("nan")

    def _fits(self, target: Seen, obs, into: str, opening_m: float, planned: list[str]) -> None:
        """Refuse to put a thing into a container whose opening it does not clear with room to
        spare (a can into a cup): both widths measured on the table plane."""
        if obs.camera_model is None or obs.table_z is None or not opening_m > 0:
            return  # nothing measured: the skill's own check decides
        d = describe(target.mask, obs.camera_model, obs.table_z)
        if d.on_table and d.width_m > self.config.fit_share * opening_m:
            raise PlanningError(
                f"the {target.name} ({d.width_m * 100:.1f} cm wide) does not fit into the {into} "
                f"(opening {opening_m * 100:.1f} cm; it needs {self.config.fit_share:.0%} of it at "
                "most)" + (f"; planned so far: {', '.join(planned)}" if planned else ""))

    # -- helpers -------------------------------------------------------------------------------------

    @staticmethod
    def _recipient_y(hand: Seen | None, obs) -> float | None:
        """Which side the recipient is on: the y of the ray through its centre at the table."""
        if hand is None or obs.camera_model is None or obs.table_z is None:
            return None
        x1, y1, x2, y2 = hand.box
        p = obs.camera_model.on_plane((x1 + x2) / 2, (y1 + y2) / 2, obs.table_z)
        return None if p is None else float(p[1])

    def _choose_arm(
        self, desc, state: State, g: SkillGraph, recipient_y: float | None = None,
        tried: set = frozenset(),
    ) -> str:
        """The arm on the object's side; for a delivery, the arm on the recipient's side as long as
        the object is within ``direct_reach_m`` of the middle (it may reach across). When
        re-planning, an arm that has not ``tried`` the object yet, if it reaches it (a grasp
        refused as infeasible by one arm, or slipped from it, may suit the other, and a pass
        brings the object back to the recipient's side).
        """
        y = desc.foot_xy_m[1] if desc.on_table else 0.0
        arm = "right" if y <= 0 else "left"
        direct = self.config.direct_reach_m
        if recipient_y is not None and (direct is None or abs(y) <= direct):
            arm = "right" if recipient_y <= 0 else "left"
        other = "left" if arm == "right" else "right"
        if arm in tried and other not in tried:
            reaches = y >= -self.config.shared_reach_m if other == "left" else y <= self.config.shared_reach_m
            if reaches:
                arm = other
        if state and HandEmpty(arm) not in state and any(isinstance(p, HandEmpty) for p in state):
            arm = "left" if arm == "right" else "right"
        return arm

    @staticmethod
    def _holding_arm(g: SkillGraph, last: str | None, obj: str) -> str:
        if last is not None:
            return g.node(last).params.get("arm", "right")
        return "right"

    @staticmethod
    def _perceived(obj, desc, shape, side, top, arm, state: State) -> State:
        facts = {ShapeIs(obj, shape), Present("hand"), HandEmpty("left"), HandEmpty("right")}
        if state and len(state):
            facts = {f for f in facts if not isinstance(f, HandEmpty)} | {
                p for p in state if isinstance(p, HandEmpty)
            }
        if desc.on_table:
            facts.add(OnTable(obj))
        if shape == "cylindrical":
            facts.add(Upright(obj))
        if side:
            facts.add(ApproachClear(obj, "side"))
        if top:
            facts.add(ApproachClear(obj, "top"))
        return State(facts)
