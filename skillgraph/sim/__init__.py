"""The PyBullet world: a client, procedural objects, scenes as data, cameras and ground truth.

Everything here takes an explicit :class:`SimClient`; no module touches PyBullet's default client,
so several worlds can run in one process. Units: metres, kilograms, seconds, radians.
"""

from skillgraph.sim import _quiet  # noqa: F401  (first: pybullet's import banner goes to /dev/null)

from skillgraph.sim.camera import (
    Camera,
    Frame,
    Intrinsics,
    Lighting,
    Projection,
    link_pose,
    mounted_camera,
    mounted_pose,
)
from skillgraph.sim.catalog import CATALOG, make_object
from skillgraph.sim.client import SimClient
from skillgraph.sim.ground_truth import (
    BBox,
    bounding_boxes,
    object_masks,
    projected_box,
    visible_names,
)
from skillgraph.sim.objects import SimObject
from skillgraph.sim.pose import Pose, look_at
from skillgraph.sim.scene import (
    SCENES,
    Beside,
    Near,
    ObjectEntry,
    Scene,
    SceneObject,
    SceneSpec,
    WaterSpec,
    build_scene,
    scene_spec,
)

__all__ = [
    "BBox",
    "Beside",
    "Near",
    "CATALOG",
    "Camera",
    "Frame",
    "Intrinsics",
    "Lighting",
    "ObjectEntry",
    "Pose",
    "Projection",
    "SCENES",
    "Scene",
    "SceneObject",
    "SceneSpec",
    "SimClient",
    "SimObject",
    "WaterSpec",
    "bounding_boxes",
    "build_scene",
    "link_pose",
    "look_at",
    "make_object",
    "mounted_camera",
    "mounted_pose",
    "object_masks",
    "projected_box",
    "scene_spec",
    "visible_names",
]
