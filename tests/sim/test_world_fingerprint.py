"""The simulated world's fingerprint: what the executor's memo of refusals is keyed on."""

import numpy as np
import pytest

from skillgraph.registry import load_robot
from skillgraph.sim.world import SimWorld

pytestmark = pytest.mark.sim


def test_the_fingerprint_is_the_same_while_nothing_moves_and_changes_when_something_does():
    w = SimWorld(load_robot("humanoid"), "bar", 3)
    try:
        before = w.fingerprint()
        w.step(240)  # a second of the settled scene
        assert w.fingerprint() == before
        body = w.scene["fanta"].body
        pos, orn = w.client.getBasePositionAndOrientation(body)
        w.client.resetBasePositionAndOrientation(body, np.add(pos, (0.01, 0, 0)).tolist(), orn)
        assert w.fingerprint() != before  # 1 cm
        w.client.resetBasePositionAndOrientation(body, pos, orn)
        assert w.fingerprint() == before
        shoulder = w.profile.arms["right"].joints[0]
        q = w.robot.q([shoulder])[shoulder]
        w.robot.reset({shoulder: q + 0.01})
        assert w.fingerprint() != before  # 10 mrad at the shoulder
        w.robot.reset({shoulder: q})
        assert w.fingerprint() == before
        w.taken["tissue"] = "hand"  # the recipient took it away
        assert w.fingerprint() != before
    finally:
        w.close()
