import pybullet
import pytest

from skillgraph.sim import Pose, SimClient, make_object


@pytest.mark.sim
def test_context_manager_disconnects():
    with SimClient() as sim:
        cid = sim.id
        assert sim.connected
    assert not sim.connected
    assert not pybullet.isConnected(physicsClientId=cid)
    sim.close()  # twice is fine


@pytest.mark.sim
def test_worlds_are_independent():
    with SimClient() as a, SimClient() as b:
        assert a.id != b.id
        make_object("fanta").spawn(a, Pose((0.0, 0.0, 1.0)))
        assert a.getNumBodies() == 1
        assert b.getNumBodies() == 0
        a.run(0.25)
        assert a.steps == 60 and b.steps == 0
        assert a.time_s == pytest.approx(0.25)


@pytest.mark.sim
def test_stepping_is_deterministic():
    def fall() -> tuple:
        with SimClient() as sim:
            body = make_object("ball").spawn(sim, Pose((0.0, 0.0, 0.3), (0.1, 0.2, 0.0, 0.97)))
            sim.run(0.5)
            return sim.getBasePositionAndOrientation(body)

    assert fall() == fall()


@pytest.mark.sim
def test_reset_empties_the_world():
    with SimClient() as sim:
        make_object("box").spawn(sim, Pose((0.0, 0.0, 1.0)))
        sim.step(3)
        sim.reset()
        assert sim.getNumBodies() == 0 and sim.steps == 0
        make_object("box").spawn(sim, Pose((0.0, 0.0, 1.0)))  # caches were cleared too
        assert sim.getNumBodies() == 1


def test_bad_settings_raise():
    with pytest.raises(ValueError, match="time_step_s"):
        SimClient(time_step_s=0.0)
