"""What the rule-based planner knows about things by name: aliases, category and colour.

This is the semantic knowledge a VLM brings (Fanta is an orange can); it says how to *find* an
object in the frame, never which skill to use: the skill follows from the measured geometry.
"""

from __future__ import annotations

from pydantic import BaseModel

from skillgraph.perception import ColourModel


class Entry(BaseModel):
    name: str  # the object's name in the scene and in the graph
    aliases: list[str]
    category: str  # what a generic word refers to ("can")
    colour: ColourModel
    recipient: bool = False  # a thing to deliver to, not to grasp
    trim: ColourModel | None = None  # parts of another colour that belong to it (a can's lid)


def _c(name: str, *ranges) -> ColourModel:
    return ColourModel(name=name, ranges=list(ranges))


# HSV in OpenCV units (H 0-179). Red wraps around 0.
ORANGE = _c("orange", ((8, 150, 90), (20, 255, 255)))
GREEN = _c("green", ((45, 120, 50), (80, 255, 255)))
RED = _c("red", ((0, 150, 60), (5, 255, 255)), ((172, 150, 60), (179, 255, 255)))
WHITE = _c("white", ((0, 0, 232), (179, 28, 255)))
# Silver lids and rims: a can's top is this colour, not the can's own.
METAL = _c("metal", ((100, 3, 115), (140, 30, 231)))
SKIN = _c("skin", ((5, 60, 120), (18, 150, 255)))
BLUE = _c("blue", ((95, 120, 60), (125, 255, 255)))

VOCABULARY: list[Entry] = [
    Entry(name="fanta", aliases=["fanta", "orange soda", "orange can", "orange drink"], category="can",
          colour=ORANGE, trim=METAL),
    Entry(name="sprite", aliases=["sprite", "lemonade", "green can", "lemon soda", "7up"],
          category="can", colour=GREEN, trim=METAL),
    Entry(name="coke", aliases=["coke", "cola", "coca-cola", "coca cola", "red can"], category="can",
          colour=RED, trim=METAL),
    Entry(name="tissue", aliases=["tissue", "napkin", "kleenex", "paper towel", "serviette"],
          category="paper", colour=WHITE),
    Entry(name="bottle", aliases=["bottle", "water bottle", "water"], category="bottle", colour=BLUE),
    Entry(name="hand", aliases=["hand", "human hand", "my hand"], category="hand", colour=SKIN,
          recipient=True),
]

CATEGORY_WORDS = {
    "can": ["can", "cans", "soda", "drink", "drinks", "beverage", "pop", "soft drink"],
    "paper": ["paper", "tissues"],
    "bottle": ["bottles"],
}


def _tokens(s: str) -> set[str]:
    return set(s.replace("-", " ").split())


def match(phrase: str, vocabulary: list[Entry] = VOCABULARY) -> list[Entry]:
    """Entries a phrase can mean: by alias (most specific wins), else by category word."""
    words = _tokens(phrase)
    by_alias = [(len(_tokens(a)), e) for e in vocabulary for a in e.aliases if _tokens(a) <= words]
    if by_alias:
        best = max(n for n, _ in by_alias)
        seen: dict[str, Entry] = {}
        for n, e in by_alias:
            if n == best:
                seen.setdefault(e.name, e)
        return list(seen.values())
    cats = {c for c, ws in CATEGORY_WORDS.items() for w in ws if _tokens(w) <= words}
    cats |= {e.category for e in vocabulary if e.category in words}
    return [e for e in vocabulary if e.category in cats and not e.recipient]
