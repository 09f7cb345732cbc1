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
    # What the name alone suggests (a can is a cylinder): used only by the semantic-only ablation,
    # which picks skills from names without looking at the geometry.
    typical_shape: str = "unknown"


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
# Pale blue plastic (a water bottle): blue hue, half saturated. Saturated blues (an obstacle,
# water) are not it.
LIGHT_BLUE = _c("light blue", ((99, 75, 90), (111, 140, 255)))
# Pale pink plastic (a spray bottle): the magenta ball's hue, half its saturation.
PINK = _c("pink", ((156, 60, 110), (174, 150, 255)))
TEAL = _c("teal", ((86, 170, 40), (98, 255, 255)))
# Lime plastic (a waste bin): between the yellow box (H 27) and the green can (H 65).
LIME = _c("lime", ((33, 150, 60), (43, 255, 255)))

VOCABULARY: list[Entry] = [
    Entry(name="fanta", aliases=["fanta", "orange soda", "orange can", "orange drink"], category="can",
          colour=ORANGE, trim=METAL, typical_shape="cylindrical"),
    Entry(name="sprite", aliases=["sprite", "lemonade", "green can", "lemon soda", "7up"],
          category="can", colour=GREEN, trim=METAL, typical_shape="cylindrical"),
    Entry(name="coke", aliases=["coke", "cola", "coca-cola", "coca cola", "red can"], category="can",
          colour=RED, trim=METAL, typical_shape="cylindrical"),
    Entry(name="tissue", aliases=["tissue", "napkin", "kleenex", "paper towel", "serviette"],
          category="paper", colour=WHITE, typical_shape="thin_flat"),
    Entry(name="bottle", aliases=["bottle", "water bottle", "water"], category="bottle",
          colour=LIGHT_BLUE, typical_shape="cylindrical"),
    Entry(name="spray", aliases=["spray", "spray bottle", "sprayer", "cleaner", "spray cleaner"],
          category="bottle", colour=PINK, trim=WHITE, typical_shape="cylindrical"),
    Entry(name="cup", aliases=["cup", "glass", "tumbler"], category="container", colour=TEAL,
          typical_shape="container"),
    Entry(name="bin", aliases=["bin", "trash", "trash can", "rubbish bin", "waste bin", "wastebasket",
                               "bucket", "basket"], category="container", colour=LIME,
          typical_shape="container"),
    Entry(name="hand", aliases=["hand", "human hand", "my hand"], category="hand", colour=SKIN,
          recipient=True, typical_shape="hand"),
]

CATEGORY_WORDS = {
    "can": ["can", "cans", "soda", "drink", "drinks", "beverage", "pop", "soft drink"],
    "paper": ["paper", "tissues"],
    "bottle": ["bottles"],
    "container": ["cups", "container", "containers"],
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
