"""The metric step's heights against the simulator's truth, on the ground-truth masks of bar scenes.

The masks are the segmentation buffer's, so only ``describe``'s metric step (the mask's shadow on
the table, the square-base reading) is under test. Truth: the top of each object's box in the world.

The stated tolerances (cm, measured minus true):

* box (8 cm) and tissue (1.8 cm), flat-topped prisms: within 1 cm either way;
* upright cans (12.2 cm): 2.5 cm under to 0.5 cm over. Their lid and bottom are 6 mm narrower
  than the wall, so the far top edge stands nearer than half the measured width beyond the base's
  centre, and the reading stays 1-2 cm under;
* the squashed Coke (4.1 cm): at least 1 cm, at most 0.5 cm over. From its silhouette alone it
  cannot read its full height: the far end of its shadow is cast by the top crease (2.8-3.2 cm up,
  bulging past the lid), and its nearest point by a fold about 1 cm up, not by the base. Before
  the far top edge was taken from the base's centre (and the far end from the 99.9th percentile)
  it read 0.6 and 0.9 cm on seeds 0 and 1.
"""

import numpy as np
import pytest

from skillgraph.perception import describe

# kind -> (most under, most over) the truth, in cm
TOLERANCE_CM = {
    "box": (1.0, 1.0),
    "tissue": (1.0, 1.0),
    "can": (2.5, 0.5),
}
SQUASHED_MIN_CM = 1.0


def _heights(seed: int) -> dict[str, tuple[str, float, float]]:
    """name -> (kind, measured cm, true cm) for every object of bar scene ``seed`` but the hand."""
    from skillgraph.registry import load_robot
    from skillgraph.sim.camera import Camera
    from skillgraph.sim.ground_truth import object_masks
    from skillgraph.sim.world import SimWorld

    robot = load_robot("humanoid")
    world = SimWorld(robot, "bar", seed)
    try:
        frame = Camera.from_spec(robot.cameras[world.camera_name], world.camera_pose()).render(
            world.client, segmentation=True
        )
        obs = world.observe()
        out = {}
        for name, mask in object_masks(frame, world.scene.bodies).items():
            kind = world.scene[name].model.kind
            if kind == "hand":
                continue
            true = world.scene.box_corners(name)[:, 2].max() - obs.table_z
            d = describe(mask, obs.camera_model, obs.table_z)
            out[name] = (kind, d.height_m * 100, true * 100)
        return out
    finally:
        world.close()


@pytest.mark.parametrize("seed", [0, 1])
def test_heights_against_the_simulator(seed):
    heights = _heights(seed)
    kind, h, true = heights["coke"]
    assert kind == "squashed_can"
    assert SQUASHED_MIN_CM <= h <= true + 0.5, f"squashed Coke reads {h:.2f} cm, truly {true:.2f}"
    checked = 0
    for name, (kind, h, true) in heights.items():
        if kind not in TOLERANCE_CM:
            continue
        under, over = TOLERANCE_CM[kind]
        assert true - under <= h <= true + over, f"{name} ({kind}) reads {h:.2f} cm, truly {true:.2f}"
        checked += 1
    assert checked >= 4  # two cans, the tissue and the box at least
    assert np.isfinite([h for _, h, _ in heights.values()]).all()


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_a_tissues_top_face_cast_at_its_height_is_where_it_lies(seed):
    """The camera model's rays agree with the renderer's pixels: the tissue's grounded mask (its
    top face) cast onto the plane of its top gives its centre within 0.5 mm and its sides
    within 1 deg. With the simulator's OpenCV intrinsics taken as this model's (pixel ``i``
    centred at ``i`` against ``i + 0.5``) every centre came out 1.2-1.6 mm off the same way."""
    import math

    from skillgraph.perception.geometry import top_face
    from skillgraph.policy.grounding import ground
    from skillgraph.registry import load_robot
    from skillgraph.sim.world import SimWorld

    world = SimWorld(load_robot("humanoid"), "bar", seed)
    try:
        obs = world.observe()
        _, mask = ground(obs.rgb, "tissue", observation=obs)
        corners = world.scene.box_corners("tissue")
        top = corners[corners[:, 2] > corners[:, 2].mean()]
        face = top_face(mask, obs.camera_model, float(top[:, 2].mean()))
        centre = top.mean(axis=0)[:2]
        assert np.linalg.norm(np.array(face.centre_xy_m) - centre) < 5e-4
        side = world.scene.pose("tissue").matrix()[:3, 0]
        off = math.remainder(face.side_yaw_rad - math.atan2(side[1], side[0]), math.pi / 2)
        assert abs(math.degrees(off)) < 1.0
    finally:
        world.close()
