"""Skills: typed, declarative nodes of a skill graph.

A skill is one small class: a registered ``name``, typed ``Params`` (pydantic), preconditions and
effects written as predicates of those params, the robot capabilities it needs, the hand posture it
uses and the checkpoint it is tied to. Declaring, validating and drawing skills needs neither torch
nor a simulator: how a skill moves a robot is the world's business (see :mod:`skillgraph.world`),
which looks the skill's ``motion`` up and loads heavy things only in ``Behaviour.setup``.

Example::

    class Wave(Skill):
        name = "wave"
        motion = "gesture"

        class Params(SkillParams):
            arm: Arm = "right"

        def preconditions(self, p):
            return [HandEmpty(p.arm)]

        def effects(self, p):
            return Effects(add=[Waved(p.arm)])
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Any, ClassVar, Literal, NamedTuple, get_args, get_origin

from pydantic import BaseModel, ConfigDict, ValidationError

from skillgraph.errors import GraphValidationError
from skillgraph.predicates import Literal_, Predicate

Arm = Literal["left", "right"]


class SkillParams(BaseModel):
    """Base of every skill's parameters: frozen, no unknown fields."""

    model_config = ConfigDict(extra="forbid", frozen=True)


class Effects(NamedTuple):
    """What a skill makes true (``add``) and false (``delete``)."""

    add: list[Predicate] = []
    delete: list[Predicate] = []


class Skill(ABC):
    """A manipulation skill. Subclass it, set the class attributes, implement the two methods."""

    name: ClassVar[str]
    description: ClassVar[str] = ""
    Params: ClassVar[type[SkillParams]] = SkillParams
    # Capabilities the robot profile must list (e.g. "dexterous_hand").
    requires: ClassVar[frozenset[str]] = frozenset()
    # Hand posture (a key of the profile's hand postures) the skill closes the hand to, if any,
    # and the pre-shape it opens to before approaching (default: "open").
    posture: ClassVar[str | None] = None
    preshape: ClassVar[str | None] = None
    # How the hand closes: "posture" drives it to the posture, past contact, so the force-limited
    # fingers squeeze; "guarded" stops once two links touch the object and squeezes only a little
    # further (a fingertip pinch: driven on, the tips' arcs rise and ride over a thin object).
    closing: ClassVar[str] = "posture"
    # How far a later carry may tip the hand holding what this skill grasped, beyond the tilt
    # the carry ends with (deg); None: any (a parallel gripper is always held to the world's own
    # limit, since two jaws let a tipped object turn between them).
    max_carry_tilt_deg: ClassVar[float | None] = None
    # How far (m) the hand's fingertips may rest in the table at the grasp (where the profile
    # names ``fingertip_links``): force-limited fingertips yield, and sliding along the table
    # is how a thumb gets under something flat.
    tip_rest_m: ClassVar[float] = 0.0
    # Name of the learned policy checkpoint for this skill, if it has one.
    checkpoint: ClassVar[str | None] = None
    # The parameter naming the scene object a learned policy is shown (its target channel):
    # what the key pose is set by (a grasp's object; a delivery's recipient).
    target_param: ClassVar[str] = "obj"
    # Whether the learned policy is also given the arm's joints as they are when the skill
    # starts (``RASNetConfig.state_input``, the default of ``skillgraph train``): a key pose
    # that depends on how the arm already holds something (a delivery, a pour).
    state_input: ClassVar[bool] = False
    # How a world carries it out: a motion template name that worlds register handlers for.
    motion: ClassVar[str] = "symbolic"

    @abstractmethod
    def preconditions(self, p: SkillParams) -> list[Literal_]:
        """Literals that must hold before the skill runs."""

    @abstractmethod
    def effects(self, p: SkillParams) -> Effects:
        """Predicates the skill makes true and false when it succeeds."""

    def params(self, raw: dict[str, Any] | SkillParams, node: str | None = None) -> SkillParams:
        """Validate raw parameters into ``Params``.

        Raises:
            GraphValidationError: naming the node, the field, what was expected and what was got.
        """
        if isinstance(raw, self.Params):
            return raw
        try:
            return self.Params.model_validate(raw)
        except ValidationError as e:
            err = e.errors()[0]
            field = ".".join(str(x) for x in err["loc"]) or "(params)"
            fields = ", ".join(
                f"{k}: {type_name(f.annotation)}" for k, f in self.Params.model_fields.items()
            )
            raise GraphValidationError(
                node,
                f"{self.name}.{field}: {err['msg']} (got {err.get('input')!r}); "
                f"{self.name} takes ({fields})",
            ) from None

    def describe(self, p: SkillParams) -> str:
        """A short human-readable phrase for a bound invocation, e.g. ``side_grasp(fanta, arm=right)``."""
        args = ", ".join(f"{k}={v}" for k, v in p.model_dump().items())
        return f"{self.name}({args})"


def type_name(t: Any) -> str:
    """A readable name for a parameter annotation: ``str``, ``left|right``, ``float | None``."""
    if get_origin(t) is Literal:
        return "|".join(map(str, get_args(t)))
    return getattr(t, "__name__", None) or str(t).replace("typing.", "")
