"""The target channel's region: where the skill's object is in a frame, from a planner's grounding.

A policy whose input contract has a target channel (``InputContract.target``: ``box`` or
``mask``) is told which object to act on: the region of the object in the frame. Both places
that need it, training on demonstrations (``skillgraph.demos.train_skill``) and the ``rasnet``
sim policy (``sim_policy``), get it the same way: the registered planner named by
``GroundingConfig.planner`` is asked ``GroundingConfig.instruction`` on the frame, and the
percept it recorded for the object (``Plan.percepts``, also attached to a ``PlanningError`` when
it gave up after grounding) gives the box and the mask. The network itself never calls this;
:meth:`RASNetPolicy.predict` takes the region as an argument.
"""

from __future__ import annotations

import numpy as np

from skillgraph.policy.data import region_map
from skillgraph.policy.errors import PolicyInputError
from skillgraph.policy.metadata import GroundingConfig


class GroundingError(PolicyInputError):
    """The planner did not ground the skill's object in the frame."""

    def __init__(self, obj: str, planner: str, why: str):
        self.obj = obj
        super().__init__(f"the target channel for {obj!r}",
                         f"the {planner} planner to find it in the frame", why)


def ground(rgb: np.ndarray, obj: str, config: GroundingConfig | None = None, observation=None,
           context=None, planner=None):
    """Ground ``obj`` in ``rgb``: ``(box, mask)``, the box (x1, y1, x2, y2) and a bool mask or None.

    Args:
        rgb: (H, W, 3) uint8 frame.
        obj: The object's name, as the skill's ``obj`` parameter names it.
        config: Which planner and what to ask (default :class:`GroundingConfig`).
        observation: The full observation when there is one (camera model etc.); else one is
            made of ``rgb`` alone (the grounding needs only the pixels).
        context: A ``PlanningContext`` (default: an empty one).
        planner: An already built planner (skips the registry lookup).

    Raises:
        GroundingError: the planner found no such object.

    """
    from skillgraph.errors import SkillGraphError
    from skillgraph.planning import PlanningContext
    from skillgraph.world import Observation

    cfg = config or GroundingConfig()
    if planner is None:
        from skillgraph.registry import planners

        planner = planners.get(cfg.planner)()
    obs = observation if observation is not None else Observation(rgb=rgb)
    try:
        percepts = planner.plan(cfg.instruction.format(obj=obj), obs,
                                context or PlanningContext()).percepts
        why = "no percept of it in the plan"
    except SkillGraphError as e:   # a planner may give up after grounding (e.g. no skill fits)
        percepts, why = getattr(e, "percepts", None) or {}, str(e)
    p = percepts.get(obj)
    if p is None:
        raise GroundingError(obj, cfg.planner, why)
    return tuple(int(v) for v in p.box), (None if p.mask is None else np.asarray(p.mask, bool))


def target_region(rgb: np.ndarray, obj: str, kind: str, config: GroundingConfig | None = None,
                  observation=None, context=None, planner=None) -> np.ndarray:
    """Return the (H, W) float32 region map of ``obj`` in ``rgb`` for a ``kind`` channel."""
    box, mask = ground(rgb, obj, config, observation, context, planner)
    return region_map(box, mask, kind, rgb.shape[:2])


def dataset_regions(frames: np.ndarray, objects: list[str], kind: str,
                    config: GroundingConfig | None = None) -> tuple[np.ndarray, dict[int, str]]:
    """(N, H, W) float32 region maps of ``objects[i]`` in ``frames[i]`` (one planner for all),
    and ``{i: why}`` for the frames in which it was not found (their maps are zero)."""
    from skillgraph.registry import planners

    cfg = config or GroundingConfig()
    planner = planners.get(cfg.planner)()
    out = np.zeros(frames.shape[:3], np.float32)
    missing: dict[int, str] = {}
    for i, (f, o) in enumerate(zip(frames, objects, strict=True)):
        try:
            out[i] = target_region(f, o, kind, cfg, planner=planner)
        except GroundingError as e:
            missing[i] = e.got
    return out, missing
