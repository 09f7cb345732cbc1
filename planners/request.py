"""Reading a spoken-style request: what is wanted, in which order, and for whom.

"I want Fanta" -> targets ["fanta"], goal deliver; "Give me the Fanta and then a tissue" -> two
targets in order; "Hand me the squashed Coke" -> ["squashed coke"]; "Pour water into the cup" ->
goal pour; "Pick up the tissue" -> goal pick (grasp only); "Put all the cans in the bin" -> goal
put, every matching object. Phrases are matched against the planner's vocabulary afterwards; this
module only splits and cleans the words.
"""

from __future__ import annotations

import re
from typing import Literal, NamedTuple

_LEADS = [
    "could you please",
    "could you",
    "can you please",
    "can you",
    "would you",
    "please",
    "i would like",
    "i'd like",
    "i want",
    "i need",
    "can i have",
    "could i have",
    "may i have",
    "give me",
    "hand me",
    "bring me",
    "pass me",
    "get me",
    "fetch me",
    "i'll have",
    "let me have",
    "give",
    "hand",
    "bring",
    "pass",
    "get",
    "fetch",
]
_FILLERS = {"a", "an", "the", "some", "my", "me", "one", "please", "of", "that", "this", "to"}
_EVERY = {"all", "every", "each", "both"}
_SPLIT = re.compile(r"\b(?:and then|then|and also|and|after that|followed by)\b|,")
_POUR = re.compile(r"\bpour\b(?P<what>.*?)\b(?:into|in|to)\b(?P<into>.+)")
_PUT = re.compile(
    r"^(?:.*?\b)?(?:put|place|drop|throw|move)\b(?P<what>.*?)\b(?:into|inside|in|onto|on)\b"
    r"(?P<into>.+)"
)
_SHAKE = re.compile(r"\bshake\b.*\bhands?\b|\bhandshake\b")
_PICK = re.compile(r"^(?:.*?\b)?(?:pick up|pick|grab|take|lift|hold)\b(?P<what>.+)")


class Request(NamedTuple):
    goal: Literal["deliver", "pour", "pick", "put", "shake"]
    targets: list[str]  # cleaned phrases, in the order asked for
    into: str | None = None  # for pour and put: the receiving container's phrase
    recipient: str = "hand"
    every: bool = False  # "all the cans": every visible object the phrase matches


def _clean(phrase: str) -> str:
    words = [w for w in re.findall(r"[a-z0-9'-]+", phrase.lower()) if w not in _FILLERS | _EVERY]
    return " ".join(words)


def _every(phrase: str) -> bool:
    return bool(_EVERY & set(re.findall(r"[a-z]+", phrase.lower())))


def _strip_leads(text: str) -> str:
    changed = True
    while changed:
        changed = False
        for lead in _LEADS:
            if text.startswith(lead + " ") or text == lead:
                text, changed = text[len(lead) :].strip(), True
    return text


def parse(instruction: str) -> Request:
    """Split a request into goal and target phrases.

    Raises:
        ValueError: if nothing is left that could name an object.

    """
    text = " ".join(
        instruction.lower().replace("?", " ").replace("!", " ").replace(".", " ").split()
    )
    if _SHAKE.search(text):  # "Shake my hand", "shake hands", "give me a handshake"
        return Request("shake", ["hand"])
    m = _POUR.search(text)
    if m:
        what = _clean(m["what"]) or "water"
        return Request("pour", [what], into=_clean(m["into"]))
    m = _PUT.search(text)
    if m and _clean(m["what"]) and _clean(m["into"]):
        return Request(
            "put", _targets(m["what"], instruction), into=_clean(m["into"]), every=_every(m["what"])
        )
    m = _PICK.search(text)
    if m:
        return Request("pick", _targets(m["what"], instruction), every=_every(m["what"]))
    return Request("deliver", _targets(text, instruction), every=_every(text))


def _targets(text: str, instruction: str) -> list[str]:
    parts = [_clean(_strip_leads(p.strip())) for p in _SPLIT.split(text)]
    targets = [p for p in parts if p]
    if not targets:
        raise ValueError(f"no object named in {instruction!r}")
    return targets
