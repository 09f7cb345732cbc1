"""LGSS with a VLM: grounding and the chain-of-thought skill choice by a vision-language model.

Steps, each recorded in the trace and timed in ``plan.timings``:

1. ``parse`` the request (the rule-based planner's parser: goal and target phrases);
2. ``vlm_box`` (call 1, per object the plan needs: the targets, the recipient or the container):
   "box the target object in the instruction" -> [x1, y1, x2, y2] in pixels, checked to lie in
   the image;
3. ``segment`` the box (GrabCut, seeded by the object's colour when the vocabulary knows it) and
   read its ``shape`` and ``approach`` with our own geometry (descriptors, opening, obstacles);
4. ``vlm_plan`` (call 2): the five-skill chain-of-thought prompt with every object's box, its
   mask's shape information and the in-context examples C -> steps constrained to the registered
   skills and the grounded objects;
5. ``graph``: one node per step, validated symbolically.

Any failure of the endpoint (not configured, unreachable, timed out, refused) raises
:class:`VLMUnavailable`; a reply that is not what was asked raises :class:`VLMReplyError`. The
registered ``vlm`` planner (:func:`make_vlm_planner`) falls back to the rule-based planner on both,
with the reason in the trace. ``VLMConfig(geometry=False)`` is the semantic-only ablation: the
prompt carries no shape information.
"""

from __future__ import annotations

import time

from pydantic import BaseModel, Field
from skillgraph_planners import request as req
from skillgraph_planners.perceive import ApproachConfig, Seen, approaches, look, occluders
from skillgraph_planners.rule_based import RuleBasedPlanner, StageClock
from skillgraph_planners.vlm_client import ChatClient, VLMSettings, VLMUnavailable, image_part
from skillgraph_planners.vlm_prompt import (
    BoxReply,
    PlanReply,
    VLMReplyError,
    box_messages,
    describe_object,
    example_messages,
    geometry_text,
    load_examples,
    parse_reply,
    system_prompt,
)
from skillgraph_planners.vocabulary import VOCABULARY, match

from skillgraph import (
    ApproachClear,
    FallbackPlanner,
    GraphValidationError,
    HandEmpty,
    OnTable,
    Percept,
    Plan,
    Planner,
    PlanningContext,
    PlanningError,
    Present,
    ShapeIs,
    SkillGraph,
    SkillGraphError,
    State,
    TraceStep,
    Upright,
    skills,
)
from skillgraph.perception import SHAPES, classify, describe, iou, opening

__all__ = ["VLMConfig", "VLMPlanner", "VLMReplyError", "VLMUnavailable", "make_vlm_planner"]


class VLMConfig(BaseModel):
    settings: VLMSettings = Field(default_factory=VLMSettings.from_env)
    # in-context set C
    examples_path: str | None = None  # default: planners/data/vlm_examples.json
    max_examples: int = Field(default=20, ge=0)
    example_images: bool = True  # send each example's thumbnail (detail "low")
    # ablation: False = semantic only (no shape information in the prompt)
    geometry: bool = True
    approach: ApproachConfig = ApproachConfig()
    reuse_region_iou: float = (
        0.5  # a region our detector found that overlaps the box this much is the mask
    )


class VLMPlanner(Planner):
    """LGSS: Qwen-VL-style grounding and CoT skill choice through an OpenAI-compatible endpoint."""

    name = "vlm"

    def __init__(self, config: VLMConfig | None = None):
        self.config = config or VLMConfig()
        self.client = ChatClient(self.config.settings)
        self._rules = RuleBasedPlanner()  # its detector and segmenter

    def __repr__(self) -> str:
        return f"VLMPlanner({self.client!r}, geometry={self.config.geometry})"

    def plan(self, instruction: str, observation, context: PlanningContext) -> Plan:
        t0 = time.perf_counter()
        clock, trace, percepts = StageClock(), [], {}
        rgb = observation.rgb
        if rgb is None:
            raise PlanningError("the VLM planner needs a camera frame; the observation has none")
        h, w = rgb.shape[:2]
        with clock.stage("parse"):
            try:
                request = req.parse(instruction)
            except ValueError as e:
                raise PlanningError(str(e)) from None
        trace.append(
            TraceStep(
                step="parse",
                detail=f"goal {request.goal}; targets {request.targets}"
                + (f"; into {request.into}" if request.into else ""),
                data={"goal": request.goal, "targets": request.targets},
            )
        )
        if request.every or request.goal == "put":
            raise VLMReplyError(
                "the VLM planner plans one object per phrase; 'all' and 'put ... in' "
                "requests go to the rule-based planner"
            )
        image = image_part(rgb)
        with clock.stage("look"):
            seen = look(observation, self._rules.vocabulary, self._rules.detector,  # obstacles
                        learned=self._rules.learned)
        trace.append(
            TraceStep(
                step="look",
                detail="regions for segmentation and obstacles: "
                + (", ".join(f"{s.name} at {list(s.box)}" for s in seen) or "none"),
            )
        )
        phrases = list(request.targets)
        phrases += {"deliver": [request.recipient], "pour": [request.into or "cup"]}.get(
            request.goal, []
        )
        objects: dict[str, dict] = {}
        for phrase in phrases:
            name = _name(phrase)
            with clock.stage("vlm_box"):
                text = self.client.chat(box_messages(phrase, instruction, w, h, image))
            reply = parse_reply(text, BoxReply, {"size": (w, h)}, "box")
            if reply.box is None:
                raise VLMReplyError(f"the VLM sees no {phrase!r} in the image")
            box = tuple(int(round(v)) for v in reply.box)
            trace.append(
                TraceStep(
                    step="vlm_box",
                    detail=f"{phrase!r} -> {name}, box {list(box)}",
                    data={"object": name, "box": list(box)},
                )
            )
            objects[name] = self._geometry(name, box, observation, seen, trace, clock, percepts)
        with clock.stage("vlm_plan"):
            messages = self._plan_messages(instruction, objects, w, h, image)
            text = self.client.chat(messages)
        reply = parse_reply(
            text, PlanReply, {"skills": set(skills.names()), "objects": set(objects)}, "plan"
        )
        trace.append(
            TraceStep(
                step="vlm_plan",
                detail=reply.reasoning or "(no reasoning given)",
                data={
                    "confidence": reply.confidence,
                    "steps": [s.model_dump() for s in reply.steps],
                    "examples": min(self.config.max_examples, len(self._examples())),
                },
            )
        )
        with clock.stage("graph"):
            g = self._graph(reply, objects, trace)
        trace.append(TraceStep(step="graph", detail=repr(g)))
        return Plan(
            graph=g,
            trace=trace,
            confidence=reply.confidence,
            planner=self.name,
            target=_name(request.targets[0]),
            seconds=time.perf_counter() - t0,
            timings=clock.seconds,
            percepts=percepts,
        )

    # -- our geometry on the VLM's box ----------------------------------------------------------------

    def _geometry(self, name, box, obs, seen: list[Seen], trace, clock, percepts) -> dict:
        rgb = obs.rgb
        with clock.stage("segment"):
            entry = next((e for e in VOCABULARY if e.name == name), None)
            # the region our own detector found in the box (colour, trim, contour), else GrabCut
            best = max(seen, key=lambda o: iou(o.box, box), default=None)
            if best is not None and iou(best.box, box) >= self.config.reuse_region_iou:
                mask, how = best.mask, f"the {best.name} region found in it"
            else:
                mask, how = self._rules.segmenter.segment(rgb, box), "GrabCut from the box"
            if mask.sum() < 20:
                raise VLMReplyError(
                    f"nothing segments inside the VLM's box {list(box)} for {name!r}"
                )
            desc = describe(mask, obs.camera_model, obs.table_z)
        trace.append(
            TraceStep(
                step="segment",
                detail=f"{name}: mask of {int(mask.sum())} px in box {list(box)} ({how})",
                data={"mask_px": int(mask.sum())},
            )
        )
        with clock.stage("shape"):
            hollow, _ = opening(rgb, mask)
            verdict = classify(desc, skin_like=bool(entry and entry.recipient), hollow=hollow)
            target = Seen(name=name, entry=entry, box=box, score=1.0, mask=mask)
            others = [s for s in seen if s.name != name and s.mask is not mask]
            if occluders(target, others):
                verdict = verdict._replace(confidence=verdict.confidence * 0.6)
        trace.append(
            TraceStep(
                step="shape",
                detail=f"{name} is {verdict.shape}: " + "; ".join(verdict.reasons),
                data={"shape": verdict.shape, "confidence": verdict.confidence},
            )
        )
        with clock.stage("approach"):
            foot = desc.foot_xy_m if desc.on_table else None
            side, top, why = approaches(target, foot, others, self.config.approach, obs)
        trace.append(
            TraceStep(step="approach", detail=f"{name}: {why}", data={"side": side, "top": top})
        )
        percepts[name] = Percept(name, box, mask, verdict.shape)
        return {
            "name": name,
            "box": list(box),
            "foot": foot,
            "geometry": geometry_text(desc, verdict.shape, verdict.confidence, side, top, hollow),
        }

    # -- call 2 ------------------------------------------------------------------------------------

    def _examples(self) -> list[dict]:
        return load_examples(self.config.examples_path)[: self.config.max_examples]

    def _plan_messages(self, instruction, objects, w, h, image) -> list[dict]:
        geometry = self.config.geometry
        msgs = [{"role": "system", "content": system_prompt(skills.names(), w, h)}]
        msgs += example_messages(self._examples(), geometry, self.config.example_images)
        text = f"Instruction: {instruction!r}\nObjects:\n" + "\n".join(
            describe_object(o, geometry) for o in objects.values()
        )
        msgs.append({"role": "user", "content": [{"type": "text", "text": text}, image]})
        return msgs

    def _graph(self, reply: PlanReply, objects: dict, trace) -> SkillGraph:
        g = SkillGraph()
        prev, arm_of = None, {}
        for step in reply.steps:
            skill = skills.get(step.skill)
            fields = skill.Params.model_fields
            obj = step.object
            arm = arm_of.get(obj) or _arm(objects[obj]["foot"])
            raw = {"obj": obj, "arm": arm}
            extra = [
                f for f, info in fields.items() if f not in ("obj", "arm") and info.is_required()
            ]
            for f in extra:
                if step.target is None:
                    raise VLMReplyError(f"the VLM's step {step.skill}({obj}) names no {f}")
                raw[f] = step.target
            for f in ("to", "into"):
                if f in fields and f not in raw and step.target is not None:
                    raw[f] = step.target
            raw = {k: v for k, v in raw.items() if k in fields}
            try:
                skill.params(raw)
            except SkillGraphError as e:
                raise VLMReplyError(
                    f"the VLM's step {step.skill}({obj}) has bad parameters: {e}"
                ) from None
            arm_of[obj] = arm
            trace.append(
                TraceStep(
                    step="choose",
                    detail=f"{step.skill} for the {obj}",
                    data={"skill": step.skill, "object": obj},
                )
            )
            prev = g.add(step.skill, raw, after=[prev] if prev else [])
        try:
            g.validate(_anything_goes(objects))
        except GraphValidationError as e:
            raise VLMReplyError(f"the VLM's plan does not hold together: {e}") from None
        return g


def _anything_goes(objects: dict) -> State:
    """Every fact the objects could have, except that nothing is held yet: validating against it
    checks the plan's structure (grasp before deliver, a free hand) without second-guessing the
    VLM's reading of shapes and approaches.
    """
    facts = [HandEmpty("left"), HandEmpty("right")]
    for o in objects:
        facts += [
            Present(o),
            OnTable(o),
            Upright(o),
            ApproachClear(o, "side"),
            ApproachClear(o, "top"),
        ]
        facts += [ShapeIs(o, s) for s in SHAPES]
    return State(facts)


def _name(phrase: str) -> str:
    found = match(phrase)
    return found[0].name if len(found) == 1 else phrase


def _arm(foot) -> str:
    return "right" if foot is None or foot[1] <= 0 else "left"


def make_vlm_planner() -> FallbackPlanner:
    """LGSS through a VLM endpoint (SKILLGRAPH_VLM_*), falling back to the rule-based planner.

    The fallback happens when the endpoint fails or its reply is not usable; the reason is the
    first step of the plan's trace.
    """
    fb = FallbackPlanner(
        [VLMPlanner(), RuleBasedPlanner()], fallback_on=(VLMUnavailable, VLMReplyError)
    )
    fb.name = "vlm"
    return fb
