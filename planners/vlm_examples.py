"""Build the VLM's in-context set C from our own labelled simulated scenes (train split only).

Each example is what the paper primes Qwen-VL with: an RGB image with the object's box drawn
(a small JPEG thumbnail), the shape information of its segmentation mask (our geometric
descriptors of the ground-truth mask), the annotated shape category, and the skill, with the plan
for one request. Examples come from train seeds 50_000 and up (never the held-out split), chosen
to cover every class::

    python -m skillgraph_planners.vlm_examples            # rewrites planners/data/vlm_examples.json
"""

from __future__ import annotations

import base64
import json
import os
import sys
import tempfile
from pathlib import Path

import cv2
import numpy as np
from skillgraph_planners.scenes import labelled_scenes
from skillgraph_planners.vlm_prompt import EXAMPLES_PATH, geometry_text

from skillgraph.perception import describe, opening

# class -> how many examples (20 in all, as in the paper)
QUOTA = {
    "can": 4,
    "can (side blocked)": 3,
    "crushed can": 3,
    "tissue": 3,
    "bottle": 3,
    "hand": 2,
    "cup": 2,
}
SHAPE = {
    "can": "cylindrical",
    "can (side blocked)": "cylindrical",
    "crushed can": "crushed",
    "tissue": "thin_flat",
    "bottle": "cylindrical",
    "hand": "hand",
    "cup": "container",
}
CATEGORY = {
    "can": "can",
    "can (side blocked)": "can",
    "crushed can": "can",
    "tissue": "tissue",
    "bottle": "bottle",
    "hand": "hand",
    "cup": "cup",
}
FIRST_SEED = 50_000


def thumbnail(rgb: np.ndarray, box, width: int = 160) -> str:
    """The frame with the box drawn, downscaled, as a JPEG data URL."""
    img = np.ascontiguousarray(rgb[:, :, ::-1]).copy()
    x1, y1, x2, y2 = box
    cv2.rectangle(img, (x1, y1), (x2 - 1, y2 - 1), (0, 0, 255), 2)
    s = width / img.shape[1]
    img = cv2.resize(img, (width, round(img.shape[0] * s)), interpolation=cv2.INTER_AREA)
    ok, buf = cv2.imencode(".jpg", img, [cv2.IMWRITE_JPEG_QUALITY, 70])
    assert ok
    return "data:image/jpeg;base64," + base64.b64encode(buf.tobytes()).decode("ascii")


def _example(scene, t, graspable) -> dict | None:
    obs = scene.observation
    desc = describe(t.mask, obs.camera_model, obs.table_z)
    hollow, _ = opening(obs.rgb, t.mask)
    side, top = t.side_clear, t.top_clear
    shape = SHAPE[t.cls]
    if t.cls == "hand":
        if not graspable:
            return None
        g = graspable[0]
        instruction, steps = (
            f"Give me the {g.name}",
            [
                {"skill": g.skill, "object": g.name, "target": None},
                {"skill": "deliver", "object": g.name, "target": t.name},
            ],
        )
        why = (
            f"The hand is the recipient; first {g.skill} the {g.name}, then deliver it to the hand."
        )
    elif t.cls == "cup":
        bottle = next((g for g in graspable if g.cls == "bottle"), None)
        if bottle is None:
            return None
        instruction = "Pour water into the cup"
        steps = [
            {"skill": bottle.skill, "object": bottle.name, "target": None},
            {"skill": "pour", "object": bottle.name, "target": t.name},
        ]
        why = "The cup shows an opening at the top: a container. Grasp the bottle, then pour into the cup."
    else:
        if t.skill is None:
            return None
        instruction, steps = (
            f"Pick up the {t.name}",
            [{"skill": t.skill, "object": t.name, "target": None}],
        )
        why = (
            f"The {t.name} is {shape}: {desc.height_m * 100:.1f} cm tall, {desc.width_m * 100:.1f} cm wide. "
            f"Side approach {'clear' if side else 'blocked'}, top {'clear' if top else 'blocked'}. "
            f"So {t.skill}."
        )
    return {
        "seed": scene.seed,
        "instruction": instruction,
        "object": t.name,
        "category": CATEGORY[t.cls],
        "class": t.cls,
        "box": list(t.box),
        "shape": shape,
        "skill": steps[-1]["skill"],
        "geometry": geometry_text(desc, shape, 1.0, side, top, hollow),
        "steps": steps,
        "why": why,
        "image": thumbnail(obs.rgb, t.box),
    }


def build_examples(
    quota: dict[str, int] = QUOTA, first_seed: int = FIRST_SEED, max_scenes: int = 400
) -> list[dict]:
    """Walk train scenes from ``first_seed`` until every class has its quota."""
    left = dict(quota)
    out: list[dict] = []
    for scene in labelled_scenes("train", max_scenes, start=first_seed):
        graspable = [
            t for t in scene.targets if t.skill is not None and t.cls not in ("hand", "cup")
        ]
        for t in scene.targets:
            if left.get(t.cls, 0) <= 0:
                continue
            ex = _example(scene, t, graspable)
            if ex is not None:
                out.append(ex)
                left[t.cls] -= 1
                break  # one example per scene: more variety
        if not any(v > 0 for v in left.values()):
            break
    return out


def write(path: Path = EXAMPLES_PATH) -> Path:
    examples = build_examples()
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, suffix=".tmp")
    with os.fdopen(fd, "w") as f:
        json.dump(
            {
                "version": 1,
                "source": "skillgraph_planners.vlm_examples (train seeds >= 50000)",
                "examples": examples,
            },
            f,
            indent=1,
        )
    os.replace(tmp, path)
    return path


if __name__ == "__main__":
    p = write(Path(sys.argv[1]) if len(sys.argv) > 1 else EXAMPLES_PATH)
    print(f"wrote {p} ({p.stat().st_size / 1024:.0f} KiB)")
