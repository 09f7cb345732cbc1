import numpy as np
import pytest

from skillgraph.sim import SceneSpec, SimClient, build_scene


def _inside(scene, container: str) -> np.ndarray:
    """Which drops lie inside ``container`` (within its wall radius, between floor and rim)."""
    model = scene[container].model
    inv = np.linalg.inv(scene.pose(container).matrix())
    lo, hi = model.bounds_m
    out = []
    for name in scene.names("water"):
        p = inv[:3, :3] @ scene.pose(name).position + inv[:3, 3]
        out.append(np.hypot(p[0], p[1]) < hi[0] and lo[2] < p[2] < hi[2])
    return np.array(out)


@pytest.mark.sim
def test_the_cup_holds_water(workspace):
    spec = SceneSpec(
        name="cup", objects=["cup"], water={"inside": "cup", "count": 40}, settle_s=1.5
    )
    with SimClient() as sim:
        scene = build_scene(sim, spec, workspace, 0)
        assert len(scene.names("water")) == 40
        assert _inside(scene, "cup").all()
        sim.run(1.0)
        assert _inside(scene, "cup").all()
        speeds = [
            np.linalg.norm(sim.getBaseVelocity(scene.body(n))[0]) for n in scene.names("water")
        ]
        assert max(speeds) < 0.05  # at rest, not leaking through the wall


@pytest.mark.sim
def test_the_pour_scene_starts_with_water_in_the_bottle(workspace):
    with SimClient() as sim:
        scene = build_scene(sim, "pour", workspace, 0)
        assert len(scene.names("water")) == 30
        assert _inside(scene, "bottle").all()
        up = scene.pose("bottle").rotation()[:, 2]
        assert up[2] > 0.999  # standing
