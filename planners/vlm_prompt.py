"""The two VLM calls of LGSS: the prompts, the in-context set C, and the typed replies.

Call 1 (grounding), after the paper: "Instruction: Identify target object in image and output
bounding box [x1, y1, x2, y2]" -> :class:`BoxReply`.

Call 2 (the geometry-grounded chain-of-thought skill reasoner): "You are a robot with five skills
... choose the skill without collision and generate an action plan based on these skills", with
each object's box, the shape information of its mask (our own geometric descriptors) and the
in-context examples -> :class:`PlanReply`.

Replies are parsed into pydantic models constrained to the registered skill names, to the objects
that were grounded and to boxes inside the image. Anything else raises :class:`VLMReplyError`; a
reply that does not parse never becomes a default skill or box.
"""

from __future__ import annotations

import json
from functools import lru_cache
from pathlib import Path

from pydantic import (
    BaseModel,
    Field,
    ValidationError,
    ValidationInfo,
    field_validator,
    model_validator,
)

from skillgraph import PlanningError

EXAMPLES_PATH = Path(__file__).parent / "data" / "vlm_examples.json"
_SKILL_WORDS = {
    "side_grasp": "Side Grasp: wrap the hand around an upright cylinder (can, bottle) from the side",
    "lift_up": "Lift Up: grasp from above; for crushed or deformed objects and when the side is blocked",
    "top_pinch": "Top Pinch: pinch a thin, flat object (a tissue, a sheet) between thumb and index",
    "pour": "Pour Water: tilt the held bottle over a container until its contents are in",
    "deliver": "Delivery: bring the held object to the human hand and release it",
    "place": "Place: put the held object down upright on a free spot of the table",
}


class VLMReplyError(PlanningError):
    """The VLM answered, but not with what was asked (not JSON, a box outside the image, an
    unknown skill...). Never turned into a default.
    """


class BoxReply(BaseModel):
    """{"box": [x1, y1, x2, y2]} in pixels of the image, or {"box": null}: not visible."""

    box: list[float] | None = Field(min_length=4, max_length=4)

    @field_validator("box")
    @classmethod
    def _inside(cls, v, info: ValidationInfo):
        if v is None:
            return v
        w, h = (info.context or {}).get("size", (None, None))
        x1, y1, x2, y2 = v
        if not (x1 < x2 and y1 < y2):
            raise ValueError(f"not a box: need x1 < x2 and y1 < y2, got {v}")
        if w is not None and not (0 <= x1 and 0 <= y1 and x2 <= w and y2 <= h):
            raise ValueError(f"box {v} is outside the {w}x{h} image")
        return v


class Step(BaseModel):
    skill: str
    object: str
    target: str | None = None  # the recipient or the container, for deliver and pour

    @field_validator("skill")
    @classmethod
    def _registered(cls, v: str, info: ValidationInfo):
        names = (info.context or {}).get("skills")
        if names is not None and v not in names:
            raise ValueError(f"unknown skill {v!r}; the skills are: {', '.join(sorted(names))}")
        return v

    @model_validator(mode="after")
    def _known_objects(self, info: ValidationInfo):
        names = (info.context or {}).get("objects")
        for which in ("object", "target"):
            v = getattr(self, which)
            if names is not None and v is not None and v not in names:
                raise ValueError(
                    f"{which} {v!r} is not one of the grounded objects {sorted(names)}"
                )
        return self


class PlanReply(BaseModel):
    reasoning: str = ""
    steps: list[Step] = Field(min_length=1)
    confidence: float = Field(ge=0.0, le=1.0)


def parse_reply(text: str, model: type[BaseModel], context: dict, what: str):
    """The first JSON object in ``text`` (code fences allowed), validated as ``model``."""
    start, end = text.find("{"), text.rfind("}")
    if start < 0:
        raise VLMReplyError(f"the VLM's {what} reply is not JSON: {text[:120]!r}")
    try:
        data = json.loads(text[start : end + 1] if end > start else text[start:])
    except json.JSONDecodeError as e:
        raise VLMReplyError(
            f"the VLM's {what} reply is not valid JSON ({e.msg}): {text[:120]!r}"
        ) from None
    try:
        return model.model_validate(data, context=context)
    except ValidationError as e:
        err = e.errors()[0]
        where = ".".join(str(x) for x in err["loc"]) or "(top level)"
        raise VLMReplyError(f"the VLM's {what} reply does not fit: {where}: {err['msg']}") from None


# -- prompts ---------------------------------------------------------------------------------------


def box_messages(phrase: str, instruction: str, width: int, height: int, image: dict) -> list[dict]:
    return [
        {
            "role": "system",
            "content": f"You locate objects in a robot's camera image of {width}x{height} "
            "pixels. Answer with one JSON object and nothing else.",
        },
        {
            "role": "user",
            "content": [
                {
                    "type": "text",
                    "text": f"Please box the target object in the instruction. Instruction: "
                    f"{instruction!r}. Target object: {phrase!r}. Identify the target object in the image and "
                    f"output its bounding box [x1, y1, x2, y2] in pixels of this {width}x{height} image, as "
                    '{"box": [x1, y1, x2, y2]}; if it is not in the image, answer {"box": null}.',
                },
                image,
            ],
        },
    ]


def system_prompt(skills: list[str], width: int, height: int) -> str:
    listed = "; ".join(_SKILL_WORDS.get(s, s) + f" (name: {s})" for s in skills)
    n = len(skills)
    count = (
        "one two three four five six seven eight nine ten".split()[n - 1]
        if 1 <= n <= 10
        else str(n)
    )
    return (
        f"You are a robot with {count} skills: {listed}. The image you are observing has a "
        f"resolution of {width}x{height}. Based on the observation, the coordinates of the bounding "
        "box and the shape information of the object, choose the skill without collision and "
        "generate an action plan based on these skills. Think step by step: what the object is, "
        "its shape from the measured geometry, whether its side and top are free, which skills "
        "fit and are feasible, then the plan. Answer with one JSON object: "
        '{"reasoning": "...", "steps": [{"skill": NAME, "object": OBJECT, "target": '
        'RECIPIENT_OR_CONTAINER_OR_NULL}], "confidence": 0..1}, using only the skill names and the '
        "object names given."
    )


def describe_object(o: dict, geometry: bool) -> str:
    line = f"- {o['name']}: box {o['box']}"
    if geometry and o.get("geometry"):
        line += f"; mask {o['geometry']}"
    return line


@lru_cache(maxsize=4)
def load_examples(path: str | None = None) -> list[dict]:
    p = Path(path) if path else EXAMPLES_PATH
    if not p.is_file():
        return []
    return json.loads(p.read_text())["examples"]


def example_messages(examples: list[dict], geometry: bool, with_images: bool) -> list[dict]:
    """The in-context set C as alternating user / assistant turns."""
    out = []
    for ex in examples:
        text = f"Instruction: {ex['instruction']!r}\nObjects:\n" + describe_object(
            {"name": ex["object"], "box": ex["box"], "geometry": ex["geometry"]}, geometry
        )
        content: list[dict] = [{"type": "text", "text": text}]
        if with_images and ex.get("image"):
            content.append(
                {"type": "image_url", "image_url": {"url": ex["image"], "detail": "low"}}
            )
        why = ex["why"] if geometry else f"a {ex['category']} is handled with {ex['skill']}"
        answer = {"reasoning": why, "steps": ex["steps"], "confidence": 0.9}
        out += [
            {"role": "user", "content": content},
            {"role": "assistant", "content": json.dumps(answer)},
        ]
    return out


def geometry_text(desc, shape: str, confidence: float, side: bool, top: bool, hollow: bool) -> str:
    """The shape information of a mask, in words: what call 2 reads about each object."""
    if desc.on_table:
        size = f"stands {desc.height_m * 100:.1f} cm tall, {desc.width_m * 100:.1f} cm wide on the table"
    else:
        size = "not standing on the table"
    return (
        f"{size}; solidity {desc.solidity:.2f}, {desc.corners} corners, aspect {desc.aspect:.2f}; "
        f"opening at the top: {'yes' if hollow else 'no'}; geometric prior: {shape} "
        f"(confidence {confidence:.2f}); side approach {'clear' if side else 'blocked'}, "
        f"top approach {'clear' if top else 'blocked'}"
    )
