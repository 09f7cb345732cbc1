"""A PyBullet physics client that owns its world.

Every call goes through this client's id, never PyBullet's implicit default client, so several
worlds can live in one process (a planner's scratch world beside the executed one). Stepping is
fixed-step (1/240 s by default) and deterministic: the same calls in the same order give the same
states.

Example::

    with SimClient() as sim:
        body = sim.createMultiBody(baseMass=1.0, ...)  # physicsClientId is filled in
        sim.run(0.5)                                    # half a simulated second
"""

from __future__ import annotations

import functools
import weakref
from collections.abc import Callable
from typing import Any

import pybullet

from skillgraph.errors import BackendError

DEFAULT_TIME_STEP_S = 1.0 / 240.0
DEFAULT_SOLVER_ITERATIONS = 50
GRAVITY_M_S2 = (0.0, 0.0, -9.81)


class SimClient:
    """One PyBullet world: DIRECT (headless) by default, GUI on request.

    Any PyBullet function is available as an attribute with ``physicsClientId`` bound to this
    client (``sim.getBasePositionAndOrientation(body)``); constants pass through unchanged.

    Args:
        gui: open the PyBullet GUI window (needs a display).
        time_step_s: fixed physics step (s).
        gravity_m_s2: gravity vector in the world frame (m/s^2).
        solver_iterations: constraint-solver iterations per step.

    Raises:
        BackendError: if PyBullet cannot start (e.g. GUI without a display).

    """

    def __init__(
        self,
        gui: bool = False,
        time_step_s: float = DEFAULT_TIME_STEP_S,
        gravity_m_s2: tuple[float, float, float] = GRAVITY_M_S2,
        solver_iterations: int = DEFAULT_SOLVER_ITERATIONS,
    ):
        if not 0.0 < time_step_s <= 0.05:
            raise ValueError(f"time_step_s must be in (0, 0.05] s, got {time_step_s}")
        if solver_iterations < 1:
            raise ValueError(f"solver_iterations must be >= 1, got {solver_iterations}")
        from skillgraph.sim._quiet import quiet_fds

        mode = pybullet.GUI if gui else pybullet.DIRECT
        with quiet_fds():
            cid = pybullet.connect(mode)
        if cid < 0:
            what = "the GUI (is there a display?)" if gui else "a DIRECT client"
            raise BackendError(f"PyBullet could not start {what}")
        self.id: int = cid
        self.gui = gui
        self.time_step_s = float(time_step_s)
        self.steps = 0  # physics steps taken since the world was created or reset
        self._cache: dict[Any, Any] = {}  # per-world resources (textures, shared shapes)
        self._finalizer = weakref.finalize(self, _disconnect, cid)
        self._gravity = tuple(float(g) for g in gravity_m_s2)
        self._iterations = int(solver_iterations)
        self._configure()

    def _configure(self) -> None:
        pybullet.setGravity(*self._gravity, physicsClientId=self.id)
        pybullet.setPhysicsEngineParameter(
            fixedTimeStep=self.time_step_s,
            numSolverIterations=self._iterations,
            deterministicOverlappingPairs=1,
            physicsClientId=self.id,
        )
        pybullet.setTimeStep(self.time_step_s, physicsClientId=self.id)
        pybullet.setRealTimeSimulation(0, physicsClientId=self.id)
        if self.gui:
            pybullet.configureDebugVisualizer(
                pybullet.COV_ENABLE_SHADOWS, 0, physicsClientId=self.id
            )

    @property
    def solver_iterations(self) -> int:
        """Contact-solver iterations per physics step."""
        return self._iterations

    # -- time --------------------------------------------------------------------------------

    @property
    def time_s(self) -> float:
        """Simulated time since creation or the last :meth:`reset` (s)."""
        return self.steps * self.time_step_s

    def step(self, n: int = 1) -> None:
        """Advance the world by ``n`` fixed steps."""
        for _ in range(n):
            pybullet.stepSimulation(physicsClientId=self.id)
        self.steps += n

    def run(self, seconds: float) -> int:
        """Advance the world by ``seconds`` of simulated time; returns the steps taken."""
        n = max(0, round(seconds / self.time_step_s))
        self.step(n)
        return n

    # -- lifetime ----------------------------------------------------------------------------

    @property
    def connected(self) -> bool:
        """True until :meth:`close` (or the server went away)."""
        return self._finalizer.alive and pybullet.isConnected(physicsClientId=self.id) == 1

    def reset(self) -> None:
        """Empty the world (bodies, textures, constraints) and keep the settings."""
        pybullet.resetSimulation(physicsClientId=self.id)
        self.steps = 0
        self._cache.clear()
        self._configure()

    def close(self) -> None:
        """Disconnect; safe to call twice."""
        self._cache.clear()
        self._finalizer()

    def __enter__(self) -> SimClient:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def cached(self, key: Any, make: Callable[[], Any]) -> Any:
        """Return a per-world resource (texture id, shared shape id), made once by ``make()``."""
        if key not in self._cache:
            self._cache[key] = make()
        return self._cache[key]

    def __getattr__(self, name: str) -> Any:
        attr = getattr(pybullet, name)  # AttributeError names the missing function
        if callable(attr):
            return functools.partial(attr, physicsClientId=self.id)
        return attr

    def __repr__(self) -> str:
        mode = "GUI" if self.gui else "DIRECT"
        return (
            f"SimClient(id={self.id}, {mode}, dt={self.time_step_s:.5f} s, t={self.time_s:.3f} s)"
        )


def _disconnect(cid: int) -> None:
    if pybullet.isConnected(physicsClientId=cid):
        pybullet.disconnect(physicsClientId=cid)
