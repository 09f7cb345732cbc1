"""The rule-based geometric planner (LGSS without a VLM): honest perception on the rendered pixels.

Steps, each recorded in the plan's trace:

1. parse the request into target phrases and a goal;
2. ground each phrase: find every object the vocabulary knows by colour and contour, and resolve
   the phrase to exactly one of them (none -> say what is visible; several -> list them);
3. segment the target (GrabCut from its box, seeded by its colour);
4. read its geometry (metric height and width on the table plane, solidity, dents) -> shape;
5. check the approaches: is anything within reach of the fingers beside it or in front of it;
6. choose the skill by regression from the goal: among registered skills whose effects give
   ``Holding(arm, obj)``, those whose preconditions hold in the perceived state, most specific
   first, weighted by the shape's confidence; the others become the node's alternatives;
7. emit the graph (grasp -> deliver, per target, in the order asked).
"""

from __future__ import annotations

import time

import numpy as np
from pydantic import BaseModel

from skillgraph import (
    AmbiguousTargetError,
    ApproachClear,
    Delivered,
    HandEmpty,
    Holding,
    ObjectNotFoundError,
    OnTable,
    Plan,
    Planner,
    PlanningContext,
    PlanningError,
    Poured,
    Present,
    ShapeIs,
    SkillGraph,
    SkillGraphError,
    State,
    TraceStep,
    Upright,
    skills,
)
from skillgraph.perception import ColourDetector, GrabCutSegmenter, attach_trim, classify, describe
from skillgraph_planners import request as req
from skillgraph_planners.vocabulary import VOCABULARY, Entry, match


class RuleBasedConfig(BaseModel):
    side_clearance_m: float = 0.10  # free radius around a target the wrapping fingers need
    corridor_half_width_m: float = 0.07  # the hand's path from the robot side
    corridor_length_m: float = 0.16
    top_clearance_m: float = 0.05  # free radius a top-down grasp needs
    shared_reach_m: float = 0.10  # |y| of the middle strip both arms reach


class Seen(BaseModel):
    """One object found in the frame."""

    model_config = {"arbitrary_types_allowed": True}
    entry: Entry
    box: tuple[int, int, int, int]
    score: float
    mask: np.ndarray
    foot_xy_m: tuple[float, float] | None = None


class RuleBasedPlanner(Planner):
    """LGSS's rule-based geometric fallback: colour + contour grounding, geometric skill rules."""

    name = "rule_based"

    def __init__(self, config: RuleBasedConfig | None = None, vocabulary: list[Entry] = VOCABULARY):
        self.config = config or RuleBasedConfig()
        self.vocabulary = vocabulary
        self.detector, self.segmenter = ColourDetector(), GrabCutSegmenter()

    # -- the steps ----------------------------------------------------------------------------

    def plan(self, instruction: str, observation, context: PlanningContext) -> Plan:
        t0 = time.perf_counter()
        trace: list[TraceStep] = []
        if observation.rgb is None:
            raise PlanningError("the rule-based planner needs a camera frame; the observation has none")
        try:
            request = req.parse(instruction)
        except ValueError as e:
            raise PlanningError(str(e)) from None
        trace.append(TraceStep(step="parse", detail=f"goal {request.goal}; targets {request.targets}"
                               + (f"; into {request.into}" if request.into else ""),
                               data={"goal": request.goal, "targets": request.targets}))
        seen = self._look(observation)
        trace.append(TraceStep(step="look", detail="visible: " + (", ".join(
            f"{s.entry.name} at {list(s.box)}" for s in seen) or "nothing I know")))
        state = context.state
        g = SkillGraph()
        prev: str | None = None
        targets = []
        for phrase in request.targets:
            target = self._ground(phrase, seen, context, trace)
            targets.append(target.entry.name)
            if request.goal == "deliver" and Delivered(target.entry.name, request.recipient) in state:
                trace.append(TraceStep(step="skip", detail=f"{target.entry.name} was already delivered"))
                continue
            prev = self._fetch(g, prev, target, seen, observation, context, trace,
                               deliver=request.goal == "deliver")
            obj = target.entry.name
            arm = self._holding_arm(g, prev, obj)
            if request.goal == "deliver":
                if not any(s.entry.recipient for s in seen):
                    raise PlanningError(f"I see no hand to give the {obj} to")
                prev = g.add("deliver", {"obj": obj, "to": request.recipient, "arm": arm},
                             after=[prev] if prev else [], data={prev: "obj"} if prev else None)
            else:
                into = self._ground(request.into or "cup", seen, context, trace)
                if Poured(obj, into.entry.name) not in state:
                    prev = g.add("pour", {"obj": obj, "into": into.entry.name, "arm": arm},
                                 after=[prev] if prev else [])
        if len(g) == 0:
            raise PlanningError(f"nothing left to do for {instruction!r}: it is already done")
        trace.append(TraceStep(step="graph", detail=repr(g)))
        confidence = min([t.data.get("confidence", 1.0) for t in trace if t.step == "choose"] or [1.0])
        return Plan(graph=g, trace=trace, confidence=confidence, planner=self.name,
                    target=targets[0] if targets else None, seconds=time.perf_counter() - t0)

    def _look(self, obs) -> list[Seen]:
        """Every vocabulary object visible, with its footprint on the table when measurable."""
        found = [(e, d) for e in self.vocabulary for d in self.detector.detect(obs.rgb, e.colour, e.name)]
        for trim in {e.trim.name: e.trim for e in self.vocabulary if e.trim}.values():
            idx = [i for i, (e, _) in enumerate(found) if e.trim is not None and e.trim.name == trim.name]
            merged = attach_trim(obs.rgb, [found[i][1] for i in idx], trim)
            for i, d in zip(idx, merged, strict=True):
                found[i] = (found[i][0], d)
        out = []
        for e, d in found:
            foot = None
            if obs.camera_model is not None and obs.table_z is not None and not e.recipient:
                desc = describe(d.mask, obs.camera_model, obs.table_z)
                foot = desc.foot_xy_m if desc.on_table else None
            out.append(Seen(entry=e, box=d.box, score=d.score, mask=d.mask, foot_xy_m=foot))
        return out

    def _ground(self, phrase: str, seen: list[Seen], context: PlanningContext,
                trace: list[TraceStep]) -> Seen:
        visible = sorted({s.entry.name for s in seen})
        meant = {e.name for e in match(phrase, self.vocabulary)}
        cands = [s for s in seen if s.entry.name in meant]
        if not cands:
            raise ObjectNotFoundError(phrase, visible)
        names = sorted({s.entry.name for s in cands})
        if len(names) > 1:
            if context.pick in names:
                cands = [s for s in cands if s.entry.name == context.pick]
            else:
                raise AmbiguousTargetError(phrase, names)
        best = max(cands, key=lambda s: s.score)
        trace.append(TraceStep(step="ground", detail=f"{phrase!r} -> {best.entry.name}, box {list(best.box)} "
                               f"(colour {best.entry.colour.name}, score {best.score:.2f})",
                               data={"object": best.entry.name, "box": list(best.box)}))
        return best

    @staticmethod
    def _recipient_y(hand: Seen | None, obs) -> float | None:
        """Which side the recipient is on: the y of the ray through its centre at the table."""
        if hand is None or obs.camera_model is None or obs.table_z is None:
            return None
        x1, y1, x2, y2 = hand.box
        p = obs.camera_model.on_plane((x1 + x2) / 2, (y1 + y2) / 2, obs.table_z)
        return None if p is None else float(p[1])

    def _fetch(self, g: SkillGraph, prev: str | None, target: Seen, seen: list[Seen], obs,
               context: PlanningContext, trace: list[TraceStep], deliver: bool = False) -> str | None:
        """Add the grasp node for ``target`` (unless already held); return the last node id."""
        obj = target.entry.name
        held = [p for p in context.state if isinstance(p, Holding) and p.obj == obj]
        if held:
            trace.append(TraceStep(step="skip", detail=f"already holding {obj} in the {held[0].arm} hand"))
            return prev
        mask = self.segmenter.segment(obs.rgb, target.box, prior=target.mask)
        if mask.sum() < 0.5 * target.mask.sum():  # GrabCut lost it: the colour region is the better mask
            mask = target.mask
        desc = describe(mask, obs.camera_model, obs.table_z)
        trace.append(TraceStep(step="segment", detail=f"{obj}: mask of {int(mask.sum())} px, box {list(desc.box)}",
                               data={"mask_px": int(mask.sum())}))
        verdict = classify(desc)
        trace.append(TraceStep(step="shape", detail=f"{obj} is {verdict.shape}: " + "; ".join(verdict.reasons),
                               data={"shape": verdict.shape, "confidence": verdict.confidence,
                                     "height_m": desc.height_m, "width_m": desc.width_m}))
        side, top, why = self._approaches(target, desc, seen)
        trace.append(TraceStep(step="approach", detail=why, data={"side": side, "top": top}))
        hand = next((s for s in seen if s.entry.recipient), None)
        recipient_y = self._recipient_y(hand, obs) if deliver else None
        arm = self._choose_arm(desc, context.state, g, recipient_y)
        facts = self._perceived(obj, desc, verdict.shape, side, top, arm, context.state, g)
        excluded = {f.invocation.skill for f in context.failed if f.invocation.params.get("obj") == obj}
        ranked = self._rank(obj, arm, facts, verdict.confidence, excluded)
        if not ranked:
            raise PlanningError(
                f"no registered skill can pick up the {obj} ({verdict.shape}, side "
                f"{'clear' if side else 'blocked'}, top {'clear' if top else 'blocked'})"
                + (f"; already failed: {', '.join(sorted(excluded))}" if excluded else ""))
        (best, score), rest = ranked[0], ranked[1:]
        trace.append(TraceStep(
            step="choose",
            detail=f"{best} for the {obj} (score {score:.2f})" + (
                "; else " + ", ".join(f"{n} ({s:.2f})" for n, s in rest) if rest else "")
            + (f"; not {', '.join(sorted(excluded))}, which failed" if excluded else ""),
            data={"skill": best, "confidence": round(score, 3), "alternatives": [n for n, _ in rest]}))
        return g.add(best, {"obj": obj, "arm": arm},
                     alternatives=[(n, {"obj": obj, "arm": arm}) for n, _ in rest],
                     after=[prev] if prev else [])

    def _approaches(self, target: Seen, desc, seen: list[Seen]) -> tuple[bool, bool, str]:
        if not desc.on_table or target.foot_xy_m is None:
            return True, True, "no footprint on the table: approaches assumed clear"
        c = self.config
        p = np.array(target.foot_xy_m)
        toward_robot = -p / max(np.linalg.norm(p), 1e-9)
        side_block, top_block = [], []
        for s in seen:
            if s is target or s.foot_xy_m is None or s.entry.recipient:
                continue
            q = np.array(s.foot_xy_m) - p
            dist = float(np.linalg.norm(q))
            along = float(q @ toward_robot)
            across = abs(float(q[0] * toward_robot[1] - q[1] * toward_robot[0]))
            if dist < c.side_clearance_m or (0 < along < c.corridor_length_m and across < c.corridor_half_width_m):
                side_block.append(f"{s.entry.name} {dist * 100:.0f} cm away")
            if dist < c.top_clearance_m:
                top_block.append(s.entry.name)
        why = "side " + ("blocked by " + ", ".join(side_block) if side_block else "clear")
        why += "; top " + ("blocked by " + ", ".join(top_block) if top_block else "clear")
        return not side_block, not top_block, why

    def _choose_arm(self, desc, state: State, g: SkillGraph, recipient_y: float | None = None) -> str:
        """The arm on the object's side; for a delivery, the arm on the recipient's side as long as
        the object is within ``shared_reach_m`` of the middle (both arms reach there)."""
        y = desc.foot_xy_m[1] if desc.on_table else 0.0
        arm = "right" if y <= 0 else "left"
        if recipient_y is not None and abs(y) <= self.config.shared_reach_m:
            arm = "right" if recipient_y <= 0 else "left"
        if state and HandEmpty(arm) not in state and any(isinstance(p, HandEmpty) for p in state):
            arm = "left" if arm == "right" else "right"
        return arm

    @staticmethod
    def _holding_arm(g: SkillGraph, last: str | None, obj: str) -> str:
        if last is not None:
            return g.node(last).params.get("arm", "right")
        return "right"

    def _perceived(self, obj, desc, shape, side, top, arm, state: State, g: SkillGraph) -> State:
        facts = {ShapeIs(obj, shape), Present("hand"), HandEmpty("left"), HandEmpty("right")}
        if state and len(state):
            facts = {f for f in facts if not isinstance(f, HandEmpty)} | {
                p for p in state if isinstance(p, HandEmpty)}
        if desc.on_table:
            facts.add(OnTable(obj))
        if shape == "cylindrical":
            facts.add(Upright(obj))
        if side:
            facts.add(ApproachClear(obj, "side"))
        if top:
            facts.add(ApproachClear(obj, "top"))
        return State(facts)

    def _rank(self, obj: str, arm: str, facts: State, shape_conf: float,
              excluded: set[str]) -> list[tuple[str, float]]:
        """Skills that give Holding(arm, obj) and can run now, most specific first."""
        out = []
        for name in skills.names():
            if name in excluded:
                continue
            skill = skills.get(name)
            try:
                p = skill.params({"obj": obj, "arm": arm})
            except SkillGraphError:
                continue
            if Holding(arm, obj) not in skill.effects(p).add:
                continue
            pre = skill.preconditions(p)
            if all(facts.holds(lit) for lit in pre):
                about = sum(1 for lit in pre if obj in getattr(lit, "args", ()))
                out.append((name, shape_conf * about / (about + 1)))
        return sorted(out, key=lambda t: (-t[1], t[0]))
