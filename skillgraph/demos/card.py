"""The dataset card: what a demonstration folder holds, as ``card.json`` and ``README.md``.

It is derived from the manifest alone (never edited by hand) and rewritten at the end of every
collection run, interrupted ones included.
"""

from __future__ import annotations

from collections import Counter
from pathlib import Path

from pydantic import BaseModel, ConfigDict

from skillgraph.demos.dataset import CARD_JSON, CARD_MD, Manifest, write_text_atomic


class ObjectCount(BaseModel):
    model_config = ConfigDict(extra="forbid")
    ok: int = 0
    failed: int = 0


class DatasetCard(BaseModel):
    """Schema of ``card.json``."""

    model_config = ConfigDict(extra="forbid")

    skill: str
    robot: str
    objects: list[str]  # the object mix asked for (object of seed s: objects[s % len])
    episodes: int  # kept (successful) demonstrations
    failures: int
    per_object: dict[str, ObjectCount]
    seeds: list[int]  # of the kept episodes
    failed_seeds: list[int]
    failure_reasons: dict[str, int]  # first clause of each reason -> count
    updated: str


def short_reason(reason: str) -> str:
    return reason.split(";")[0][:160]


def make_card(m: Manifest) -> DatasetCard:
    from skillgraph.policy.metadata import utc_now

    per = {o: ObjectCount() for o in m.objects}
    for r in m.seeds:
        c = per.setdefault(r.object, ObjectCount())
        c.ok += r.status == "ok"
        c.failed += r.status == "failed"
    reasons = Counter(short_reason(r.reason) for r in m.failed)
    return DatasetCard(skill=m.skill, robot=m.robot, objects=m.objects, episodes=len(m.ok),
                       failures=len(m.failed), per_object=per, seeds=[r.seed for r in m.ok],
                       failed_seeds=[r.seed for r in m.failed],
                       failure_reasons=dict(reasons.most_common()), updated=utc_now())


def _ranges(seeds: list[int]) -> str:
    """[0, 1, 2, 5, 7, 8] -> '0-2, 5, 7-8'."""
    out, start, prev = [], None, None
    for s in sorted(seeds):
        if start is None:
            start = prev = s
        elif s == prev + 1:
            prev = s
        else:
            out.append(f"{start}-{prev}" if prev != start else f"{start}")
            start = prev = s
    if start is not None:
        out.append(f"{start}-{prev}" if prev != start else f"{start}")
    return ", ".join(out) or "none"


def card_markdown(card: DatasetCard) -> str:
    lines = [
        f"# Demonstrations: {card.skill} on {card.robot}",
        "",
        "Scripted-expert demonstrations collected by `skillgraph collect` (format:",
        "`skillgraph/demos/dataset.py`). Each episode holds the frame of the robot's scene camera (its",
        "name is in the episode) taken just before the skill started, the expert's key pose and the",
        "executed joint trajectory.",
        "",
        f"- episodes kept: {card.episodes}; failed seeds: {card.failures}",
        f"- seeds kept: {_ranges(card.seeds)}",
        f"- seeds failed: {_ranges(card.failed_seeds)}",
        "",
        "| object | kept | failed |",
        "|---|---|---|",
    ]
    lines += [f"| {o} | {c.ok} | {c.failed} |" for o, c in card.per_object.items()]
    if card.failure_reasons:
        lines += ["", "| failure | seeds |", "|---|---|"]
        lines += [f"| {r.replace('|', '/')} | {n} |" for r, n in card.failure_reasons.items()]
    lines += ["", f"Updated {card.updated}.", ""]
    return "\n".join(lines)


def write_card(root: Path, m: Manifest) -> DatasetCard:
    card = make_card(m)
    write_text_atomic(Path(root) / CARD_JSON, card.model_dump_json(indent=1) + "\n")
    write_text_atomic(Path(root) / CARD_MD, card_markdown(card))
    return card
